//! rosbag2-compatible MCAP bags (in progress).
