//! The node's ROS 2 parameters: the `--ros-args` command line, ROS 2 parameter YAML files, and the
//! typed, validated [`NodeParams`] mapped onto the pipeline's settings.
//!
//! # Command line
//!
//! [`RosArgs::parse`] reads what rcl reads: `--ros-args` opens a block of ROS arguments, `--`
//! closes it (several blocks may follow one another). Inside a block:
//!
//! | argument | meaning |
//! |---|---|
//! | `--params-file FILE` | a ROS 2 parameter YAML file |
//! | `-p NAME:=VALUE`, `--param NAME:=VALUE` | one parameter; VALUE is parsed as YAML (`[cam0,cam1]` is a string array, `0.5` a double, `true` a bool) |
//! | `-r __ns:=/NS`, `-r __node:=NAME` (`__name`) | the node's namespace and name |
//! | `-r FROM:=TO`, `--remap` | a topic remap (resolved names; `NODE:FROM:=TO` applies when NODE is this node's name) |
//! | `--log-level LEVEL`, `--log-level NAME:=LEVEL` | the log level ([`LogLevelRule`]): `debug`, `info`, `warn`, `error` or `fatal` (as `error`), of every logger or of logger NAME |
//! | `--enclave E`, `--disable-rosout-logs`, … | accepted and ignored; logging goes to stderr |
//!
//! # Parameter files
//!
//! The ROS 2 layout: node-name keys (the node's name `hsfm`, or its fully qualified name
//! `/ns/hsfm`, namespaces as nested keys `/ns: hsfm: …`, or the wildcards `/**` — any node — and
//! `*` — one name token) hold a `ros__parameters` mapping whose nested keys are flattened with
//! `.`: `sync: {policy: exact}` is the parameter `sync.policy`.
//!
//! # Precedence
//!
//! As for a ROS 2 node, the later source wins: parameter files in command-line order, then every
//! `-p` in order (so `-p` beats any file). Within one file, a wildcard section is applied before
//! the sections naming this node, so a section naming the node wins over `/**`. Parameters in a
//! wildcard section that this node does not know are ignored (they belong to other nodes);
//! unknown parameters anywhere else are errors, as are values of the wrong type or out of range.
//!
//! # Layout
//!
//! - `rcl_args`: the command line ([`RosArgs`]) and ROS 2 name resolution;
//! - `param_file`: parameter files, down to [`Assignment`]s for this node;
//! - `value`: [`ParamValue`], the ROS 2 value read from YAML;
//! - `kind`: what each kind of parameter accepts;
//! - `typed`: the table of parameters and [`NodeParams`].
//!
//! They share one error, [`ParamError`], the module's boundary (the node reports it as
//! `NodeError::Params`): a variant per source, the I/O and YAML errors kept as sources.
//!
//! Each parameter is declared once, in `typed`'s table: a `macro_rules!` table rather than serde
//! sections, because one declaration has to drive more than deserialisation — the checked
//! assignment from ROS 2 values with the kind's message, the ordered list the node declares for
//! `ros2 param list/get/describe/dump`, and the docs table of `launch_configs/README.md` (a test
//! holds the file to it) — and because the accepted values follow rcl (YAML 1.1 bools, integers
//! widened to doubles, one value per dotted name, unknown names ignored in wildcard sections),
//! which serde's derive would have to be bent to. The macro checks at compile time that each
//! field's type is its kind's and that a choice covers its type's values, so there is no second
//! list of names to keep in step.

mod kind;
mod param_file;
mod rcl_args;
#[cfg(test)]
mod tests;
mod typed;
mod value;

pub use crate::solver::SolverMode;
pub use param_file::{load_params_file, node_pattern_matches, parse_params_yaml};
pub use rcl_args::{resolve_name, LogLevelRule, Remap, RosArgs, DEFAULT_NODE_NAME, LOG_LEVELS};
pub use typed::{
    parameter_docs, parameter_table, NodeParams, PointmapTransport, QosChoice, MAX_CAMERAS_LIMIT,
    MAX_KEYPOINTS_ITERATIONS, MAX_MESSAGE_BYTES_LIMIT, MAX_QUEUE_SIZE,
};
pub use value::ParamValue;

/// Errors of the command line, parameter files and parameter values.
#[derive(Debug, Clone, thiserror::Error)]
pub enum ParamError {
    /// A command-line argument that is not a ROS argument, or one missing its value.
    #[error("command line: {0}")]
    Usage(String),
    /// A parameter file that could not be read.
    #[error("parameter file {path}: {source}")]
    File {
        /// The parameter file.
        path: String,
        /// The I/O error (in an `Arc`: `ParamError` is `Clone`, `std::io::Error` is not).
        #[source]
        source: std::sync::Arc<std::io::Error>,
    },
    /// A parameter file that is not ROS 2 parameter YAML.
    #[error("parameter file {path}: {reason}")]
    Syntax {
        /// The parameter file.
        path: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A parameter file that does not parse as YAML.
    #[error("parameter file {path}: {reason}")]
    Yaml {
        /// The parameter file.
        path: String,
        /// The YAML parser's message (for an integer beyond 64 bits: which one, and the range).
        reason: String,
        /// The YAML parser's error (in an `Arc`: `ParamError` is `Clone`).
        #[source]
        source: std::sync::Arc<serde_norway::Error>,
    },
    /// A parameter this node does not have.
    #[error("{origin}: unknown parameter `{name}` (the node's parameters: {known})")]
    Unknown {
        /// Where the assignment came from (`parameter file PATH (section KEY)` or `command line (-p)`).
        origin: String,
        /// The parameter name given.
        name: String,
        /// The node's parameter names, comma-separated.
        known: String,
    },
    /// A value of the wrong type or out of range.
    #[error("{origin}: parameter `{name}` = {value}: expected {expected}")]
    Invalid {
        /// Where the assignment came from (`parameter file PATH (section KEY)` or `command line (-p)`).
        origin: String,
        /// The parameter name.
        name: String,
        /// The value given, as written.
        value: String,
        /// What the parameter accepts (type and range).
        expected: String,
    },
}

/// One parameter assignment from a source.
#[derive(Debug, Clone, PartialEq)]
pub struct Assignment {
    /// Fully qualified parameter name, nested keys joined with `.` (e.g. `sync.policy`).
    pub name: String,
    /// The value assigned.
    pub value: ParamValue,
    /// `parameter file PATH (section KEY)` or `command line (-p)`.
    pub origin: String,
    /// Unknown names are errors (false for wildcard sections).
    pub strict: bool,
}

impl RosArgs {
    /// Every parameter from the files (in order) and then the `-p` rules, as
    /// `(name, value, origin, strict)`: `strict` is false for wildcard sections, whose unknown
    /// names are ignored.
    pub fn parameter_assignments(&self) -> Result<Vec<Assignment>, ParamError> {
        let fqn = self.fully_qualified_name()?;
        let mut out = Vec::new();
        for path in &self.params_files {
            out.extend(load_params_file(path, &fqn)?);
        }
        out.extend(self.overrides.iter().map(|(name, value)| Assignment {
            name: name.clone(),
            value: value.clone(),
            origin: "command line (-p)".into(),
            strict: true,
        }));
        Ok(out)
    }

    /// The typed parameters: defaults, then the files, then `-p`.
    pub fn node_params(&self) -> Result<NodeParams, ParamError> {
        NodeParams::from_assignments(&self.parameter_assignments()?)
    }
}
