//! `hsfm node`: the live ROS 2 node ([`hsfm::node::run`]) until SIGINT or SIGTERM, its closing
//! summary on stderr (and `--summary-json`), and exit code 3 for settings it does not offer.

use std::path::PathBuf;

use clap::Args;

use crate::outcome::{Error, Outcome};

/// `hsfm node`'s arguments: ROS arguments only, besides `--summary-json`.
#[derive(Debug, Args)]
pub struct NodeArgs {
    /// Also write the closing summary (counters, latency percentiles per solve kind, peak
    /// memory) as one JSON object to this file (`hsfm bench node` reads it).
    #[arg(long, value_name = "FILE")]
    summary_json: Option<PathBuf>,
    /// ROS arguments: `--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NS
    /// -r __node:=NAME -r FROM:=TO` (parameters: launch_configs/README.md).
    #[arg(
        value_name = "ROS_ARGS",
        trailing_var_arg = true,
        allow_hyphen_values = true,
        num_args = 0..
    )]
    pub ros_args: Vec<String>,
}

/// Runs `hsfm node`; the node sets up its own logging from its ROS arguments.
pub fn run(args: &NodeArgs) -> Result<Outcome, Error> {
    match hsfm::node::run(&args.ros_args) {
        Ok(summary) => {
            eprint!("{summary}");
            if let Some(path) = &args.summary_json {
                std::fs::write(path, serde_json::to_string(&summary)?)
                    .map_err(|e| format!("writing the node summary to {}: {e}", path.display()))?;
            }
            Ok(Outcome::Done)
        }
        Err(hsfm::node::NodeError::NotOffered(why)) => Ok(Outcome::NotOffered {
            command: "node".into(),
            why,
        }),
        Err(e) => Err(e.into()),
    }
}
