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
//! ground truth), [`node`] (the live ROS 2 node and the DDS feeder), [`render`] (pictures),
//! [`progress`] (progress reports of long calls) and [`bench`] (the `hsfm bench`
//! measurements).
//!
//! # Build, solve, print
//!
//! One timestamp of a simulated rig (the simulator stands in for the keypoint detector, the
//! body regressor and DUSt3R: its [`observation::Frame`] is what a user builds from their
//! own), solved by the sequence solver as the node and replay do, scored against the truth:
//!
//! ```
//! use hsfm::body::{BodyModel, COCO17_COUNT};
//! use hsfm::metrics::{MetricsConfig, MetricsReport, ScoredFrame};
//! use hsfm::sim::{PointmapSize, SimConfig, Simulation};
//! use hsfm::solver::sequence::{SequenceOptions, SequenceSolver};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let body = BodyModel::open_body()?;
//! let mut config = SimConfig::preset("rig4")?;
//! config.images = false;
//! config.pointmap_size = PointmapSize::Fixed { width: 64, height: 36 };
//! let simulated = Simulation::new(config, &body, 0)?.frame(0)?;
//!
//! let mut solver = SequenceSolver::new(&body, SequenceOptions::default());
//! let solution = solver.solve(&simulated.frame)?;
//!
//! let coco: Vec<usize> = (0..COCO17_COUNT).collect();
//! let scored = ScoredFrame {
//!     pred_camera_from_world: solution
//!         .cameras
//!         .iter()
//!         .map(|c| c.camera_from_world.clone())
//!         .collect(),
//!     true_camera_from_world: simulated.truth.camera_from_world.clone(),
//!     pred_joints: solution
//!         .people
//!         .iter()
//!         .map(|(_, params)| body.keypoints(params, &coco).map(|k| k.positions))
//!         .collect::<Result<_, _>>()?,
//!     true_joints: solution
//!         .people
//!         .iter()
//!         .filter_map(|(id, _)| simulated.truth.person(*id).map(|p| p.coco17()))
//!         .collect(),
//! };
//! let report = MetricsReport::evaluate_scored([&scored], &MetricsConfig::default())?;
//! println!("{report}");
//! assert!(report.ae_deg.is_some_and(|ae| ae < 10.0));
//! # Ok(())
//! # }
//! ```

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
