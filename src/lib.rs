//! hsfm: reconstructing people, places and cameras (HSfM, CVPR 2025) from synchronised
//! multi-camera rigs, as a library, a command line and a ROS 2 node.
//!
//! Modules, from the bottom up: [`geometry`] (Lie groups, pinhole camera, Umeyama), [`body`]
//! (SMPL-X-layout body models, keypoints and their Jacobians),
//! [`metrics`] (the paper's evaluation metrics), [`observation`] (one timestamp's inputs) and
//! [`sim`] (synthetic captures with ground truth).

pub mod bench;
pub mod body;
pub mod geometry;
pub mod metrics;
pub mod observation;
pub mod sim;
