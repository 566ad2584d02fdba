//! hsfm: reconstructing people, places and cameras (HSfM, CVPR 2025) from synchronised
//! multi-camera rigs, as a library, a command line and a ROS 2 node.
//!
//! Modules, from the bottom up: [`geometry`] (Lie groups, pinhole camera, Umeyama), [`body`]
//! (SMPL-X-layout body models, keypoints and their Jacobians), [`observation`] (what one
//! timestamp delivers), [`scene`] (pointmap global alignment, L_Places), [`solver`] (the HSfM
//! problem), [`metrics`] (the paper's metrics), [`sim`] (synthetic rigs with ground truth),
//! [`msgs`] (ROS 2 message types, CDR, `.msg` schemas), [`bag`] (rosbag2-compatible MCAP),
//! [`simbag`] (simulated rigs recorded as input bags), [`pipeline`] (synchroniser, sequence
//! solver and outputs shared by the node and replay), [`eval`] (metrics of an output bag against
//! ground truth), [`node`] (the live ROS 2 node and the DDS feeder), [`render`] (pictures), [`progress`] (progress reports of long calls) and [`bench`] (the `hsfm bench` measurements).

pub mod bag;
#[cfg(feature = "cli")]
pub mod bench;
pub mod body;
#[cfg(feature = "cli")]
pub mod demo;
pub mod eval;
pub mod geometry;
pub mod metrics;
pub mod msgs;
#[cfg(feature = "ros")]
pub mod node;
pub mod observation;
pub mod parallel;
pub mod pipeline;
pub mod process;
pub mod progress;
pub mod render;
pub mod scene;
#[cfg(feature = "shm")]
pub mod shm;
pub mod sim;
pub mod simbag;
pub mod solver;
