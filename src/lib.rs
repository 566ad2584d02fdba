//! hsfm: reconstructing people, places and cameras (HSfM, CVPR 2025) from synchronised
//! multi-camera rigs, as a library, a command line and a ROS 2 node.
//!
//! Modules, from the bottom up: [`geometry`] (Lie groups, pinhole camera, Umeyama) and
//! [`metrics`] (the paper's evaluation metrics).

pub mod geometry;
pub mod metrics;
