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

use std::fmt;
use std::path::{Path, PathBuf};

use serde_norway::Value;

use crate::pipeline::{OutputConfig, SyncConfig, SyncPolicy};
use crate::solver::cold::ColdOptions;
use crate::solver::sequence::SequenceOptions;
pub use crate::solver::SolverMode;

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

/// A parameter value as ROS 2 types it (`rcl_interfaces/msg/ParameterValue`).
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    /// `bool`.
    Bool(bool),
    /// `integer` (64-bit).
    Integer(i64),
    /// `double`.
    Double(f64),
    /// `string`.
    String(String),
    /// `bool_array`.
    BoolArray(Vec<bool>),
    /// `integer_array`.
    IntegerArray(Vec<i64>),
    /// `double_array`.
    DoubleArray(Vec<f64>),
    /// `string_array`.
    StringArray(Vec<String>),
}

impl ParamValue {
    /// The ROS 2 type name (`bool`, `integer`, `double`, `string`, `string_array`, …).
    pub fn type_name(&self) -> &'static str {
        match self {
            ParamValue::Bool(_) => "bool",
            ParamValue::Integer(_) => "integer",
            ParamValue::Double(_) => "double",
            ParamValue::String(_) => "string",
            ParamValue::BoolArray(_) => "bool_array",
            ParamValue::IntegerArray(_) => "integer_array",
            ParamValue::DoubleArray(_) => "double_array",
            ParamValue::StringArray(_) => "string_array",
        }
    }

    /// A YAML scalar or sequence of one scalar type; `None` for anything else (mappings, mixed
    /// sequences, nulls inside sequences). An empty sequence is an empty string array (the
    /// declared type decides later, see [`NodeParams::set`]); a null is an empty string.
    pub fn from_yaml(v: &Value) -> Option<ParamValue> {
        Some(match v {
            Value::Null => ParamValue::String(String::new()),
            Value::Bool(b) => ParamValue::Bool(*b),
            Value::Number(n) => match n.as_i64() {
                Some(i) if n.is_i64() || n.is_u64() => ParamValue::Integer(i),
                // Beyond int64: kept as its digits, so that an integer parameter can say so.
                None if n.is_u64() => ParamValue::String(n.to_string()),
                _ => ParamValue::Double(n.as_f64()?),
            },
            Value::String(s) => ParamValue::String(s.clone()),
            Value::Sequence(items) => {
                let scalars: Option<Vec<ParamValue>> = items
                    .iter()
                    .map(|x| match x {
                        Value::Bool(_) | Value::Number(_) | Value::String(_) => {
                            ParamValue::from_yaml(x)
                        }
                        _ => None,
                    })
                    .collect();
                let scalars = scalars?;
                let all = |t: &str| scalars.iter().all(|s| s.type_name() == t);
                if scalars.is_empty() || all("string") {
                    ParamValue::StringArray(
                        scalars
                            .into_iter()
                            .filter_map(|s| match s {
                                ParamValue::String(s) => Some(s),
                                _ => None,
                            })
                            .collect(),
                    )
                } else if all("bool") {
                    ParamValue::BoolArray(
                        scalars
                            .into_iter()
                            .filter_map(|s| match s {
                                ParamValue::Bool(b) => Some(b),
                                _ => None,
                            })
                            .collect(),
                    )
                } else if all("integer") {
                    ParamValue::IntegerArray(
                        scalars
                            .into_iter()
                            .filter_map(|s| match s {
                                ParamValue::Integer(i) => Some(i),
                                _ => None,
                            })
                            .collect(),
                    )
                } else if scalars
                    .iter()
                    .all(|s| matches!(s, ParamValue::Integer(_) | ParamValue::Double(_)))
                {
                    ParamValue::DoubleArray(
                        scalars
                            .into_iter()
                            .filter_map(|s| match s {
                                ParamValue::Integer(i) => Some(i as f64),
                                ParamValue::Double(d) => Some(d),
                                _ => None,
                            })
                            .collect(),
                    )
                } else {
                    return None;
                }
            }
            Value::Mapping(_) | Value::Tagged(_) => return None,
        })
    }

    /// Parses a `-p NAME:=VALUE` value as rcl does: as a YAML value.
    pub fn parse_cli(text: &str) -> Option<ParamValue> {
        match serde_norway::from_str::<Value>(text) {
            Ok(v) => ParamValue::from_yaml(&v),
            // Not YAML (e.g. an unbalanced bracket): a plain string, as rcl falls back to.
            Err(_) => Some(ParamValue::String(text.to_string())),
        }
    }
}

impl fmt::Display for ParamValue {
    /// The value as YAML would write it, with its type: `0.5 (double)`, `[cam0, cam1]
    /// (string_array)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn list<T: fmt::Display>(xs: &[T]) -> String {
            format!(
                "[{}]",
                xs.iter()
                    .map(ToString::to_string)
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
        let text = match self {
            ParamValue::Bool(b) => b.to_string(),
            ParamValue::Integer(i) => i.to_string(),
            ParamValue::Double(d) => format!("{d:?}"),
            ParamValue::String(s) => format!("{s:?}"),
            ParamValue::BoolArray(v) => list(v),
            ParamValue::IntegerArray(v) => list(v),
            ParamValue::DoubleArray(v) => list(v),
            ParamValue::StringArray(v) => {
                list(&v.iter().map(|s| format!("{s:?}")).collect::<Vec<String>>())
            }
        };
        write!(f, "{text} ({})", self.type_name())
    }
}

/// The node's identity and its parameter sources, from the command line.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RosArgs {
    /// `--params-file`, in order.
    pub params_files: Vec<PathBuf>,
    /// `-p NAME:=VALUE`, in order.
    pub overrides: Vec<(String, ParamValue)>,
    /// `-r __ns:=…` (the last one).
    pub namespace: Option<String>,
    /// `-r __node:=…` (the last one).
    pub node_name: Option<String>,
    /// Topic remaps `FROM:=TO`, in order, with the node they are limited to (`NODE:FROM:=TO`).
    pub remaps: Vec<Remap>,
    /// `--log-level [NAME:=]LEVEL`, in order.
    pub log_levels: Vec<LogLevelRule>,
}

/// One `--log-level`: `LEVEL` sets every logger's level, `NAME:=LEVEL` one logger's. The
/// node's loggers are `log` targets: `hsfm` (and `hsfm::node`, …), `rustdds`, `ros2_client`;
/// ROS's `.` separator reads as `::` (`hsfm.node` is `hsfm::node`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LogLevelRule {
    /// The logger (a target prefix); `None`: every logger.
    pub logger: Option<String>,
    /// The level, ROS's mapped onto `log`'s (`fatal` is `error`).
    pub level: log::LevelFilter,
}

/// The levels `--log-level` takes.
pub const LOG_LEVELS: &str = "debug, info, warn, error, fatal";

impl LogLevelRule {
    /// Parses `--log-level`'s value, `LEVEL` or `NAME:=LEVEL` (levels in any case).
    pub fn parse(value: &str) -> Result<LogLevelRule, ParamError> {
        let (logger, level) = match value.split_once(":=") {
            Some((name, level)) => (Some(name), level),
            None => (None, value),
        };
        let level = match level.to_ascii_lowercase().as_str() {
            "debug" => log::LevelFilter::Debug,
            "info" => log::LevelFilter::Info,
            "warn" => log::LevelFilter::Warn,
            "error" | "fatal" => log::LevelFilter::Error,
            _ => {
                return Err(ParamError::Usage(format!(
                    "--log-level {value}: `{level}` is not a log level (valid: {LOG_LEVELS}; \
                     or NAME:=LEVEL for one logger)"
                )))
            }
        };
        let logger = match logger {
            Some("") => {
                return Err(ParamError::Usage(format!(
                    "--log-level {value}: the logger name before := is empty (expected \
                     NAME:=LEVEL, e.g. rustdds:=warn)"
                )))
            }
            Some(name) => Some(name.replace('.', "::")),
            None => None,
        };
        Ok(LogLevelRule { logger, level })
    }
}

/// One `-r FROM:=TO`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Remap {
    /// Only for the node of this name, when given (`NODE:FROM:=TO`).
    pub node: Option<String>,
    /// `FROM`: the topic name to replace, as written on the command line.
    pub from: String,
    /// `TO`: the topic name used instead, as written.
    pub to: String,
}

impl RosArgs {
    /// Parses `hsfm node`'s arguments (everything after `node`).
    pub fn parse<S: AsRef<str>>(args: &[S]) -> Result<RosArgs, ParamError> {
        let mut out = RosArgs::default();
        let mut in_block = false;
        let mut i = 0;
        let usage = |s: String| Err(ParamError::Usage(s));
        while i < args.len() {
            let a = args[i].as_ref();
            i += 1;
            if a == "--ros-args" {
                in_block = true;
                continue;
            }
            if !in_block {
                return usage(format!(
                    "unexpected argument `{a}`: hsfm node takes only ROS arguments \
                     (--ros-args --params-file FILE -p NAME:=VALUE -r __ns:=/NS ...)"
                ));
            }
            if a == "--" {
                in_block = false;
                continue;
            }
            let mut value = |flag: &str| -> Result<String, ParamError> {
                match args.get(i) {
                    Some(v) => {
                        i += 1;
                        Ok(v.as_ref().to_string())
                    }
                    None => Err(ParamError::Usage(format!("{flag} needs a value"))),
                }
            };
            match a {
                "--params-file" => out.params_files.push(PathBuf::from(value(a)?)),
                "-p" | "--param" => {
                    let rule = value(a)?;
                    let Some((name, text)) = rule.split_once(":=") else {
                        return usage(format!(
                            "{a} {rule}: expected NAME:=VALUE, e.g. -p world_frame:=map"
                        ));
                    };
                    // `NODE:NAME:=VALUE` limits the rule to one node.
                    let name = match name.rsplit_once(':') {
                        Some((node, name)) => {
                            if node != "hsfm" && Some(node) != out.node_name.as_deref() {
                                continue;
                            }
                            name
                        }
                        None => name,
                    };
                    let Some(v) = ParamValue::parse_cli(text) else {
                        return Err(ParamError::Invalid {
                            origin: "command line (-p)".into(),
                            name: name.to_string(),
                            value: text.to_string(),
                            expected: "a scalar or a list of one scalar type".into(),
                        });
                    };
                    out.overrides.push((name.to_string(), v));
                }
                "-r" | "--remap" => {
                    let rule = value(a)?;
                    let Some((lhs, to)) = rule.split_once(":=") else {
                        return usage(format!(
                            "{a} {rule}: expected FROM:=TO, e.g. -r __ns:=/rig_a"
                        ));
                    };
                    let (node, from) = match lhs.rsplit_once(':') {
                        Some((n, f)) => (Some(n.to_string()), f),
                        None => (None, lhs),
                    };
                    match from {
                        "__ns" => out.namespace = Some(to.to_string()),
                        "__node" | "__name" => out.node_name = Some(to.to_string()),
                        _ => out.remaps.push(Remap {
                            node,
                            from: from.to_string(),
                            to: to.to_string(),
                        }),
                    }
                }
                "--log-level" => out.log_levels.push(LogLevelRule::parse(&value(a)?)?),
                "-e" | "--enclave" | "--log-config-file" | "--log-file-name" => {
                    value(a)?;
                }
                "--enable-rosout-logs"
                | "--disable-rosout-logs"
                | "--enable-stdout-logs"
                | "--disable-stdout-logs"
                | "--enable-external-lib-logs"
                | "--disable-external-lib-logs" => {}
                other => {
                    return usage(format!(
                    "unknown ROS argument `{other}` (known: --params-file FILE, -p NAME:=VALUE, \
                         -r FROM:=TO, --log-level [NAME:=]LEVEL, --)"
                ))
                }
            }
        }
        Ok(out)
    }

    /// The node's namespace (`/` unless `-r __ns:=` gave one), normalised to start with `/`
    /// and not end with one.
    pub fn namespace(&self) -> Result<String, ParamError> {
        let ns = self.namespace.as_deref().unwrap_or("/");
        let ns = format!("/{}", ns.trim_matches('/'));
        if ns != "/" && !valid_name_tokens(&ns[1..]) {
            return Err(ParamError::Usage(format!(
                "-r __ns:={ns}: a namespace is /-separated tokens of letters, digits and _, \
                 each starting with a letter or _"
            )));
        }
        Ok(ns)
    }

    /// The node's name (`hsfm` unless `-r __node:=` gave one).
    pub fn node_name(&self) -> Result<String, ParamError> {
        let name = self.node_name.as_deref().unwrap_or(DEFAULT_NODE_NAME);
        if !valid_token(name) {
            return Err(ParamError::Usage(format!(
                "-r __node:={name}: a node name is letters, digits and _, starting with a letter \
                 or _"
            )));
        }
        Ok(name.to_string())
    }

    /// `/ns/name`.
    pub fn fully_qualified_name(&self) -> Result<String, ParamError> {
        let ns = self.namespace()?;
        let name = self.node_name()?;
        Ok(if ns == "/" {
            format!("/{name}")
        } else {
            format!("{ns}/{name}")
        })
    }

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

    /// Resolves a topic name for this node (absolute, relative to the namespace, or `~/`
    /// private) and applies the remaps.
    pub fn resolve_topic(&self, name: &str) -> Result<String, ParamError> {
        let ns = self.namespace()?;
        let node = self.node_name()?;
        let resolved = resolve_name(name, &ns, &node).ok_or_else(|| {
            ParamError::Usage(format!(
                "topic `{name}`: a topic name is /-separated tokens of letters, digits and _ \
                 (optionally starting with / or ~/)"
            ))
        })?;
        let mut out = resolved.clone();
        for r in &self.remaps {
            if r.node.as_deref().is_some_and(|n| n != node) {
                continue;
            }
            if resolve_name(&r.from, &ns, &node).as_deref() == Some(resolved.as_str()) {
                out = resolve_name(&r.to, &ns, &node).ok_or_else(|| {
                    ParamError::Usage(format!(
                        "-r {}:={}: `{}` is not a topic name",
                        r.from, r.to, r.to
                    ))
                })?;
            }
        }
        Ok(out)
    }
}

/// The node's default name.
pub const DEFAULT_NODE_NAME: &str = "hsfm";

fn valid_token(t: &str) -> bool {
    let mut chars = t.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn valid_name_tokens(s: &str) -> bool {
    !s.is_empty() && s.split('/').all(valid_token)
}

/// Resolves `name` in namespace `ns` (`/` or `/a/b`) of node `node`: `/x` stays, `~/x` is
/// `ns/node/x`, `x` is `ns/x`. `None` for an invalid name.
pub fn resolve_name(name: &str, ns: &str, node: &str) -> Option<String> {
    let base = |ns: &str| {
        if ns == "/" {
            String::new()
        } else {
            ns.to_string()
        }
    };
    let full = if let Some(rest) = name.strip_prefix("~/") {
        format!("{}/{node}/{rest}", base(ns))
    } else if name.starts_with('/') {
        name.to_string()
    } else {
        format!("{}/{name}", base(ns))
    };
    valid_name_tokens(&full[1..]).then_some(full)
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

/// Reads a ROS 2 parameter file: the assignments for the node `fqn`, wildcard sections first.
pub fn load_params_file(path: &Path, fqn: &str) -> Result<Vec<Assignment>, ParamError> {
    let text = std::fs::read_to_string(path).map_err(|e| ParamError::File {
        path: path.display().to_string(),
        source: std::sync::Arc::new(e),
    })?;
    parse_params_yaml(&text, &path.display().to_string(), fqn)
}

/// Parses ROS 2 parameter YAML (`source` names it in errors): the assignments for the node
/// `fqn` (e.g. `/hsfm`, `/rig_a/hsfm`), sections with wildcards first, then those naming it.
pub fn parse_params_yaml(
    text: &str,
    source: &str,
    fqn: &str,
) -> Result<Vec<Assignment>, ParamError> {
    let syntax = |reason: String| ParamError::Syntax {
        path: source.to_string(),
        reason,
    };
    let doc: Value = serde_norway::from_str(text).map_err(|e| ParamError::Yaml {
        path: source.to_string(),
        reason: yaml_error(&e, text),
        source: std::sync::Arc::new(e),
    })?;
    let Value::Mapping(top) = doc else {
        if doc.is_null() {
            return Ok(Vec::new());
        }
        return Err(syntax(
            "expected a mapping of node names to `ros__parameters` (e.g. `hsfm: ros__parameters: \
             ...` or `/**: ros__parameters: ...`)"
                .into(),
        ));
    };
    let mut sections = Vec::new();
    collect_sections(&top, "", source, &mut sections)?;
    let mut wildcard = Vec::new();
    let mut exact = Vec::new();
    for (pattern, params) in sections {
        if !node_pattern_matches(&pattern, fqn) {
            continue;
        }
        let is_wild = pattern.contains('*');
        let origin = format!("parameter file {source} (section {pattern})");
        let mut flat = Vec::new();
        flatten(params, "", &origin, &mut flat)?;
        for (name, value) in flat {
            let a = Assignment {
                name,
                value,
                origin: origin.clone(),
                strict: !is_wild,
            };
            if is_wild {
                wildcard.push(a);
            } else {
                exact.push(a);
            }
        }
    }
    wildcard.extend(exact);
    Ok(wildcard)
}

/// A YAML parse error in words a user can act on: an integer too large for 64 bits is named
/// with its line instead of the parser's internal "u128 is not supported".
fn yaml_error(e: &serde_norway::Error, text: &str) -> String {
    let message = e.to_string();
    if !(message.contains("u128") || message.contains("i128")) {
        return message;
    }
    let too_big =
        |tok: &str| looks_like_integer(tok) && tok.replace('_', "").parse::<i64>().is_err();
    let line = text.lines().enumerate().find_map(|(k, line)| {
        line.split(|c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == '+' || c == '_'))
            .find(|tok| too_big(tok))
            .map(|tok| (k + 1, tok.to_string()))
    });
    let what = match line {
        Some((k, tok)) => format!("line {k}: the integer {tok}"),
        None => "an integer".to_string(),
    };
    format!(
        "{what} does not fit in 64 bits (ROS 2 integer parameters are int64, {} ..= {}; each \
         parameter's own range is in launch_configs/README.md)",
        i64::MIN,
        i64::MAX
    )
}

fn key_text(k: &Value, source: &str) -> Result<String, ParamError> {
    match k {
        Value::String(s) => Ok(s.clone()),
        Value::Number(n) => Ok(n.to_string()),
        Value::Bool(b) => Ok(b.to_string()),
        other => Err(ParamError::Syntax {
            path: source.to_string(),
            reason: format!("key {other:?} is not a string"),
        }),
    }
}

/// Walks node-name keys (nested keys are namespaces) down to `ros__parameters`.
fn collect_sections<'v>(
    map: &'v serde_norway::Mapping,
    prefix: &str,
    source: &str,
    out: &mut Vec<(String, &'v serde_norway::Mapping)>,
) -> Result<(), ParamError> {
    for (k, v) in map {
        let key = key_text(k, source)?;
        if key == "ros__parameters" {
            if prefix.is_empty() {
                return Err(ParamError::Syntax {
                    path: source.to_string(),
                    reason: "`ros__parameters` at the top level: put it under the node's name \
                             (`hsfm:`) or `/**:`"
                        .into(),
                });
            }
            match v {
                Value::Mapping(m) => out.push((prefix.to_string(), m)),
                Value::Null => {}
                _ => {
                    return Err(ParamError::Syntax {
                        path: source.to_string(),
                        reason: format!("{prefix}: `ros__parameters` is not a mapping"),
                    })
                }
            }
            continue;
        }
        let path = format!("{}/{}", prefix.trim_end_matches('/'), key.trim_matches('/'));
        match v {
            Value::Mapping(m) => collect_sections(m, &path, source, out)?,
            _ => {
                return Err(ParamError::Syntax {
                    path: source.to_string(),
                    reason: format!(
                        "`{path}` is not a node section: a node's parameters go under \
                         `{path}: ros__parameters:`"
                    ),
                })
            }
        }
    }
    Ok(())
}

/// rcl's node-name wildcards: `**` matches any number of tokens (none too), `*` one token.
pub fn node_pattern_matches(pattern: &str, fqn: &str) -> bool {
    fn tokens(s: &str) -> Vec<&str> {
        s.split('/').filter(|t| !t.is_empty()).collect()
    }
    fn m(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => m(&p[1..], n) || (!n.is_empty() && m(p, &n[1..])),
            (Some(&"*"), Some(_)) => m(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && m(&p[1..], &n[1..]),
            _ => false,
        }
    }
    m(&tokens(pattern), &tokens(fqn))
}

fn flatten(
    map: &serde_norway::Mapping,
    prefix: &str,
    origin: &str,
    out: &mut Vec<(String, ParamValue)>,
) -> Result<(), ParamError> {
    for (k, v) in map {
        let key = key_text(k, origin)?;
        let name = if prefix.is_empty() {
            key
        } else {
            format!("{prefix}.{key}")
        };
        match v {
            Value::Mapping(m) => flatten(m, &name, origin, out)?,
            other => {
                let value = ParamValue::from_yaml(other).ok_or_else(|| ParamError::Invalid {
                    origin: origin.to_string(),
                    name: name.clone(),
                    value: format!("{other:?}"),
                    expected: "a scalar or a list of one scalar type (ROS 2 parameters have no \
                               mixed lists)"
                        .into(),
                })?;
                out.push((name, value));
            }
        }
    }
    Ok(())
}

/// An iceoryx2 service name template: contains `{camera}`, at most 200 bytes (camera ids
/// make it longer; iceoryx2 takes 255), letters, digits and `_ - . /`, no empty `/` segment.
fn valid_service_template(s: &str) -> bool {
    let probe = s.replace("{camera}", "c");
    s.contains("{camera}")
        && s.len() <= 200
        && !probe.starts_with('/')
        && !probe.ends_with('/')
        && !probe.contains("//")
        && probe
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
}

impl NodeParams {
    /// The iceoryx2 service of camera `camera` from a service template.
    pub fn service_for(template: &str, camera: &str) -> String {
        template.replace("{camera}", camera)
    }
}

/// Transport of pointmaps (and images) into the node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointmapTransport {
    /// Over DDS, as ROS 2 messages on the pointmaps topics.
    Dds,
    /// Over iceoryx2 shared memory, same host only (`iceoryx2.*_service`).
    Iceoryx2,
}

/// A QoS choice of a stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QosChoice {
    /// rclcpp's sensor-data profile: best effort, keep last 5, volatile.
    SensorData,
    /// Reliable, keep last 10, volatile.
    Reliable,
}

/// The node's parameters, typed and validated. `Default` is every parameter's default.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeParams {
    /// `cameras`: the rig's camera ids in rig order (the first is the reference camera).
    pub cameras: Vec<String>,
    /// `topics.keypoints`, `topics.image`, `topics.pointmaps`: input topic names per camera,
    /// `{camera}` standing for the camera id; relative names resolve in the node's namespace.
    ///
    /// `topics.keypoints`: the `HumanObservations` topic of each camera.
    pub keypoints_topic: String,
    /// `topics.image`: the `sensor_msgs/Image` topic of each camera.
    pub image_topic: String,
    /// `topics.pointmaps`: the `PairPointmap` topic of each camera (pairs whose camera i it is).
    pub pointmaps_topic: String,
    /// `topics.output_prefix`: prefix of the `hsfm` output topics (`hsfm` → `hsfm/cameras`).
    pub output_prefix: String,
    /// `world_frame`.
    pub world_frame: String,
    /// `body_model`: an SMPL-X-layout `.npz`; empty: the built-in open body.
    pub body_model: String,
    /// `solver.mode`.
    pub mode: SolverMode,
    /// `solver.retire_after`: a person unseen for this many solved timestamps is retired
    /// (1..=1 000 000).
    pub retire_after: usize,
    /// `solver.keypoints_iterations`: LM iterations of a keypoints-only timestamp
    /// (1..=[`MAX_KEYPOINTS_ITERATIONS`]).
    pub keypoints_iterations: usize,
    /// `sync.policy`: true for `approximate` stamp matching across cameras, false for `exact`.
    pub approximate: bool,
    /// `sync.slop_s` (approximate policy only): stamps this close join one frame, seconds (≥ 0).
    pub slop_s: f64,
    /// `sync.camera_timeout_s`: a frame is solved this long after its first message even with
    /// cameras missing, seconds (> 0).
    pub camera_timeout_s: f64,
    /// `sync.pointmap_timeout_s`: a pointmap group is used this long after its first pair even
    /// if incomplete, seconds (> 0).
    pub pointmap_timeout_s: f64,
    /// `sync.pointmap_hold_s`: a frame whose own pointmaps have begun to arrive waits this long
    /// for the rest, seconds (≥ 0).
    pub pointmap_hold_s: f64,
    /// `sync.queue_size`: frames waiting at most (1..=[`MAX_QUEUE_SIZE`]).
    pub queue_size: usize,
    /// `sync.require_images`: a frame also waits for every camera's image.
    pub require_images: bool,
    /// `pointmaps.transport`.
    pub pointmap_transport: PointmapTransport,
    /// `iceoryx2.pointmaps_service`, `iceoryx2.images_service`: iceoryx2 service names per
    /// camera (`{camera}` = the id), used when `pointmaps.transport` is `iceoryx2`.
    ///
    /// `iceoryx2.pointmaps_service`: the service of each camera's pair pointmaps.
    pub iceoryx2_pointmaps_service: String,
    /// `iceoryx2.images_service`: the service of each camera's images (`iceoryx2.images`).
    pub iceoryx2_images_service: String,
    /// `iceoryx2.images`: with `pointmaps.transport` = `iceoryx2`, images come over iceoryx2
    /// too (else over DDS).
    pub iceoryx2_images: bool,
    /// `qos.inputs`: QoS of the keypoints and image subscriptions.
    pub qos_inputs: QosChoice,
    /// `qos.pointmaps`: QoS of the pointmaps subscriptions.
    pub qos_pointmaps: QosChoice,
    /// `qos.outputs`: QoS of the output publishers (the rig estimate is always reliable,
    /// transient local).
    pub qos_outputs: QosChoice,
    /// `publish.tf`: publish the cameras on `/tf`.
    pub publish_tf: bool,
    /// `publish.cloud`: publish the scene point cloud.
    pub publish_cloud: bool,
    /// `publish.meshes`: publish the body meshes.
    pub publish_meshes: bool,
    /// `publish.init`: also publish each joint solve's world initialisation (`init/rig`,
    /// `init/bodies`).
    pub publish_init: bool,
    /// `cloud.stride`: every this-many-th pointmap pixel and row goes into the cloud (1..=4096).
    pub cloud_stride: usize,
    /// `cloud.min_confidence`: pixels below this DUSt3R confidence are left out of the cloud
    /// (≥ 0).
    pub cloud_min_confidence: f64,
    /// `mesh.cell_m`: mesh decimation grid cell, metres (≥ 0; 0 keeps the full mesh).
    pub mesh_cell_m: f64,
    /// `limits.max_message_bytes`: larger input messages are refused before decoding, and
    /// pointmaps or images whose declared size would need more are refused (`oversized`).
    pub max_message_bytes: usize,
    /// `limits.max_cameras`: a `cameras` list longer than this is refused.
    pub max_cameras: usize,
    /// `diagnostics.period_s`: `/diagnostics` is also published this often between frames.
    pub diagnostics_period_s: f64,
    /// `use_sim_time` (every ROS 2 node has it; this node runs on the receive clock either way).
    pub use_sim_time: bool,
}

impl Default for NodeParams {
    fn default() -> Self {
        let sync = SyncConfig::new(Vec::new());
        let seq = SequenceOptions::default();
        let out = OutputConfig::default();
        Self {
            cameras: Vec::new(),
            keypoints_topic: "{camera}/keypoints".into(),
            image_topic: "{camera}/image".into(),
            pointmaps_topic: "{camera}/pointmaps".into(),
            output_prefix: out.topic_prefix.trim_start_matches('/').to_string(),
            world_frame: out.world_frame,
            body_model: String::new(),
            mode: SolverMode::Fast,
            retire_after: seq.retire_after,
            keypoints_iterations: seq.keypoints_iterations,
            approximate: false,
            slop_s: 0.005,
            camera_timeout_s: sync.camera_timeout_ns as f64 * 1e-9,
            pointmap_timeout_s: sync.pointmap_timeout_ns as f64 * 1e-9,
            pointmap_hold_s: sync.pointmap_hold_ns as f64 * 1e-9,
            queue_size: sync.queue_size,
            require_images: sync.require_images,
            pointmap_transport: PointmapTransport::Dds,
            iceoryx2_pointmaps_service: "hsfm/{camera}/pointmaps".into(),
            iceoryx2_images_service: "hsfm/{camera}/image".into(),
            iceoryx2_images: true,
            qos_inputs: QosChoice::SensorData,
            qos_pointmaps: QosChoice::Reliable,
            qos_outputs: QosChoice::Reliable,
            publish_tf: out.publish_tf,
            publish_cloud: out.publish_cloud,
            publish_meshes: out.publish_meshes,
            publish_init: false,
            cloud_stride: out.cloud_stride,
            cloud_min_confidence: f64::from(out.cloud_min_confidence),
            mesh_cell_m: out.mesh_cell_m,
            max_message_bytes: crate::pipeline::DEFAULT_MAX_MESSAGE_BYTES,
            max_cameras: crate::pipeline::DEFAULT_MAX_CAMERAS,
            diagnostics_period_s: 1.0,
            use_sim_time: false,
        }
    }
}

/// The largest `sync.queue_size`: frames held waiting (each holds every camera's keypoints and
/// images).
pub const MAX_QUEUE_SIZE: i64 = 1024;
/// The largest `solver.keypoints_iterations`.
pub const MAX_KEYPOINTS_ITERATIONS: i64 = 1000;
/// The largest `limits.max_message_bytes` (1 GiB, the bag reader's record limit).
pub const MAX_MESSAGE_BYTES_LIMIT: i64 = 1 << 30;
/// The largest `limits.max_cameras`.
pub const MAX_CAMERAS_LIMIT: i64 = 65_536;

/// Whether `t` is an integer literal (a sign, then digits), as YAML would read one.
fn looks_like_integer(t: &str) -> bool {
    let digits = t.strip_prefix(['-', '+']).unwrap_or(t).replace('_', "");
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

/// What a parameter accepts.
#[derive(Debug, Clone, Copy)]
enum Kind {
    Bool,
    /// An integer in `min..=max`.
    Int(i64, i64),
    /// A finite double ≥ the bound (`true`: strictly greater).
    Double(f64, bool),
    String,
    /// A TF frame id: non-empty, no whitespace or control characters.
    Frame,
    /// A topic name template.
    Topic,
    Choice(&'static [&'static str]),
    /// Camera ids.
    Cameras,
    /// An iceoryx2 service name template.
    Service,
}

impl Kind {
    fn expected(&self) -> String {
        match self {
            Kind::Bool => "a bool (true or false)".into(),
            Kind::Int(min, max) => format!("an integer in {min}..={max}"),
            Kind::Double(min, false) => format!("a finite double >= {min}"),
            Kind::Double(min, true) => format!("a finite double > {min}"),
            Kind::String => "a string".into(),
            Kind::Frame => "a non-empty TF frame id without spaces or control characters, \
                            e.g. hsfm_world"
                .into(),
            Kind::Topic => "a topic name (tokens of letters, digits and _ separated by /, \
                            `{camera}` for the camera id, optionally starting with / or ~/)"
                .into(),
            Kind::Choice(c) => format!("one of {}", c.join(", ")),
            Kind::Service => "an iceoryx2 service name containing `{camera}` (for the camera \
                              id), at most 200 bytes of letters, digits and _ - . /, e.g. \
                              hsfm/{camera}/pointmaps"
                .into(),
            Kind::Cameras => "a non-empty string array of distinct camera ids (tokens of \
                              letters, digits and _, starting with a letter or _; / may separate \
                              tokens), e.g. [cam0, cam1]"
                .into(),
        }
    }
}

/// Every parameter: name, kind, what it sets.
const SPECS: &[(&str, Kind, &str)] = &[
    (
        "cameras",
        Kind::Cameras,
        "the rig's camera ids, rig order; the first is the reference camera",
    ),
    (
        "topics.keypoints",
        Kind::Topic,
        "keypoints input topic per camera ({camera} = id)",
    ),
    ("topics.image", Kind::Topic, "image input topic per camera"),
    (
        "topics.pointmaps",
        Kind::Topic,
        "pointmaps input topic per camera (pairs whose first view is the camera)",
    ),
    (
        "topics.output_prefix",
        Kind::Topic,
        "prefix of the hsfm output topics",
    ),
    (
        "world_frame",
        Kind::Frame,
        "frame_id of every world-frame output",
    ),
    (
        "body_model",
        Kind::String,
        "SMPL-X-layout .npz body model; empty: the built-in open body",
    ),
    (
        "solver.mode",
        Kind::Choice(&["fast", "reference"]),
        "solver mode",
    ),
    (
        "solver.retire_after",
        Kind::Int(1, 1_000_000),
        "a person unseen for this many solved timestamps is retired",
    ),
    (
        "solver.keypoints_iterations",
        Kind::Int(1, MAX_KEYPOINTS_ITERATIONS),
        "LM iterations of a keypoints-only timestamp",
    ),
    (
        "sync.policy",
        Kind::Choice(&["exact", "approximate"]),
        "stamp matching across cameras",
    ),
    (
        "sync.slop_s",
        Kind::Double(0.0, false),
        "approximate policy: stamps this close join one frame",
    ),
    (
        "sync.camera_timeout_s",
        Kind::Double(0.0, true),
        "a frame is solved this long after its first message even with cameras missing",
    ),
    (
        "sync.pointmap_timeout_s",
        Kind::Double(0.0, true),
        "a pointmap group is used this long after its first pair even if incomplete",
    ),
    (
        "sync.pointmap_hold_s",
        Kind::Double(0.0, false),
        "a frame whose own pointmaps have begun to arrive waits this long for the rest",
    ),
    (
        "sync.queue_size",
        Kind::Int(1, MAX_QUEUE_SIZE),
        "frames waiting at most",
    ),
    (
        "sync.require_images",
        Kind::Bool,
        "a frame also waits for every camera's image",
    ),
    (
        "pointmaps.transport",
        Kind::Choice(&["dds", "iceoryx2"]),
        "how pointmaps arrive (iceoryx2: shared memory, same host only)",
    ),
    (
        "iceoryx2.pointmaps_service",
        Kind::Service,
        "iceoryx2 service of each camera's pair pointmaps (pointmaps.transport = iceoryx2)",
    ),
    (
        "iceoryx2.images_service",
        Kind::Service,
        "iceoryx2 service of each camera's images (iceoryx2.images = true)",
    ),
    (
        "iceoryx2.images",
        Kind::Bool,
        "with pointmaps.transport = iceoryx2, images also come over iceoryx2 (else DDS)",
    ),
    (
        "qos.inputs",
        Kind::Choice(&["sensor_data", "reliable"]),
        "QoS of the keypoints and image subscriptions",
    ),
    (
        "qos.pointmaps",
        Kind::Choice(&["sensor_data", "reliable"]),
        "QoS of the pointmaps subscriptions",
    ),
    (
        "qos.outputs",
        Kind::Choice(&["reliable", "sensor_data"]),
        "QoS of the output publishers (/hsfm rig estimate: always reliable, transient local)",
    ),
    ("publish.tf", Kind::Bool, "publish /tf"),
    ("publish.cloud", Kind::Bool, "publish the point cloud"),
    ("publish.meshes", Kind::Bool, "publish the body meshes"),
    (
        "publish.init",
        Kind::Bool,
        "also publish each joint solve's world initialisation (init/rig, init/bodies)",
    ),
    (
        "cloud.stride",
        Kind::Int(1, 4096),
        "every this-many-th pointmap pixel and row goes into the cloud",
    ),
    (
        "cloud.min_confidence",
        Kind::Double(0.0, false),
        "pixels below this DUSt3R confidence are left out of the cloud",
    ),
    (
        "mesh.cell_m",
        Kind::Double(0.0, false),
        "mesh decimation grid, metres; 0 keeps the full mesh",
    ),
    (
        "limits.max_message_bytes",
        Kind::Int(1, MAX_MESSAGE_BYTES_LIMIT),
        "input messages larger than this (bytes) are refused before decoding, and pointmaps or \
         images whose declared size needs more (oversized on /diagnostics)",
    ),
    (
        "limits.max_cameras",
        Kind::Int(1, MAX_CAMERAS_LIMIT),
        "cameras accepted at most; a longer cameras list is refused",
    ),
    (
        "diagnostics.period_s",
        Kind::Double(0.0, true),
        "/diagnostics is also published this often (seconds), between solved frames too",
    ),
    (
        "use_sim_time",
        Kind::Bool,
        "ROS 2's own; the node runs on the receive clock",
    ),
];

/// Parameter names and what they set, for documentation and errors.
pub fn parameter_docs() -> impl Iterator<Item = (&'static str, String, &'static str)> {
    SPECS.iter().map(|(n, k, d)| (*n, k.expected(), *d))
}

fn known_names() -> String {
    SPECS
        .iter()
        .map(|(n, _, _)| *n)
        .collect::<Vec<_>>()
        .join(", ")
}

fn choice(v: &str, allowed: &[&str]) -> Option<usize> {
    allowed.iter().position(|a| *a == v)
}

impl NodeParams {
    /// Defaults, then every assignment in order.
    pub fn from_assignments(assignments: &[Assignment]) -> Result<Self, ParamError> {
        let mut p = NodeParams::default();
        for a in assignments {
            p.set(&a.name, &a.value, &a.origin, a.strict)?;
        }
        Ok(p)
    }

    /// Defaults, then `NAME:=VALUE` pairs (a test helper and for `-p`-only use).
    pub fn from_pairs(pairs: &[(&str, ParamValue)]) -> Result<Self, ParamError> {
        let mut p = NodeParams::default();
        for (n, v) in pairs {
            p.set(n, v, "parameters", true)?;
        }
        Ok(p)
    }

    /// Sets one parameter from a value, checking its type and range. Unknown names are errors
    /// when `strict`, else ignored.
    pub fn set(
        &mut self,
        name: &str,
        value: &ParamValue,
        origin: &str,
        strict: bool,
    ) -> Result<(), ParamError> {
        let Some((_, kind, _)) = SPECS.iter().find(|(n, _, _)| *n == name) else {
            if strict {
                return Err(ParamError::Unknown {
                    origin: origin.to_string(),
                    name: name.to_string(),
                    known: known_names(),
                });
            }
            return Ok(());
        };
        let bad = || ParamError::Invalid {
            origin: origin.to_string(),
            name: name.to_string(),
            value: value.to_string(),
            expected: kind.expected(),
        };
        match *kind {
            Kind::Bool => {
                let b = match value {
                    ParamValue::Bool(b) => *b,
                    // YAML 1.1 spellings rcl also reads as bools.
                    ParamValue::String(s) => match s.as_str() {
                        "yes" | "Yes" | "YES" | "on" | "On" | "ON" => true,
                        "no" | "No" | "NO" | "off" | "Off" | "OFF" => false,
                        _ => return Err(bad()),
                    },
                    _ => return Err(bad()),
                };
                match name {
                    "sync.require_images" => self.require_images = b,
                    "publish.tf" => self.publish_tf = b,
                    "publish.cloud" => self.publish_cloud = b,
                    "publish.meshes" => self.publish_meshes = b,
                    "publish.init" => self.publish_init = b,
                    "iceoryx2.images" => self.iceoryx2_images = b,
                    "use_sim_time" => self.use_sim_time = b,
                    _ => unreachable!("bool parameter {name} has no field"),
                }
            }
            Kind::Int(min, max) => {
                let i = match value {
                    ParamValue::Integer(i) => *i,
                    // A YAML integer too large for 64 bits arrives as its digits.
                    ParamValue::String(t) if looks_like_integer(t) => {
                        return Err(ParamError::Invalid {
                            origin: origin.to_string(),
                            name: name.to_string(),
                            value: value.to_string(),
                            expected: format!(
                                "{} (this one does not fit in a 64-bit ROS 2 integer)",
                                kind.expected()
                            ),
                        });
                    }
                    _ => return Err(bad()),
                };
                if i < min || i > max {
                    return Err(bad());
                }
                let n = usize::try_from(i).map_err(|_| bad())?;
                match name {
                    "solver.retire_after" => self.retire_after = n,
                    "solver.keypoints_iterations" => self.keypoints_iterations = n,
                    "sync.queue_size" => self.queue_size = n,
                    "cloud.stride" => self.cloud_stride = n,
                    "limits.max_message_bytes" => self.max_message_bytes = n,
                    "limits.max_cameras" => self.max_cameras = n,
                    _ => unreachable!("integer parameter {name} has no field"),
                }
            }
            Kind::Double(min, strict_min) => {
                // An integer is accepted for a double (`slop_s: 0`), widened.
                let d = match value {
                    ParamValue::Double(d) => *d,
                    ParamValue::Integer(i) => *i as f64,
                    _ => return Err(bad()),
                };
                if !d.is_finite() || d < min || (strict_min && d <= min) {
                    return Err(bad());
                }
                match name {
                    "sync.slop_s" => self.slop_s = d,
                    "sync.camera_timeout_s" => self.camera_timeout_s = d,
                    "sync.pointmap_timeout_s" => self.pointmap_timeout_s = d,
                    "sync.pointmap_hold_s" => self.pointmap_hold_s = d,
                    "cloud.min_confidence" => self.cloud_min_confidence = d,
                    "mesh.cell_m" => self.mesh_cell_m = d,
                    "diagnostics.period_s" => self.diagnostics_period_s = d,
                    _ => unreachable!("double parameter {name} has no field"),
                }
            }
            Kind::String => {
                let ParamValue::String(s) = value else {
                    return Err(bad());
                };
                match name {
                    "body_model" => self.body_model = s.clone(),
                    _ => unreachable!("string parameter {name} has no field"),
                }
            }
            Kind::Frame => {
                let ParamValue::String(s) = value else {
                    return Err(bad());
                };
                if s.is_empty() || s.chars().any(|c| c.is_whitespace() || c.is_control()) {
                    return Err(bad());
                }
                match name {
                    "world_frame" => self.world_frame = s.clone(),
                    _ => unreachable!("frame parameter {name} has no field"),
                }
            }
            Kind::Topic => {
                let ParamValue::String(s) = value else {
                    return Err(bad());
                };
                let probe = s.replace("{camera}", "cam");
                if resolve_name(&probe, "/", DEFAULT_NODE_NAME).is_none() {
                    return Err(bad());
                }
                match name {
                    "topics.keypoints" => self.keypoints_topic = s.clone(),
                    "topics.image" => self.image_topic = s.clone(),
                    "topics.pointmaps" => self.pointmaps_topic = s.clone(),
                    "topics.output_prefix" => self.output_prefix = s.clone(),
                    _ => unreachable!("topic parameter {name} has no field"),
                }
            }
            Kind::Choice(allowed) => {
                let ParamValue::String(s) = value else {
                    return Err(bad());
                };
                let k = choice(s, allowed).ok_or_else(bad)?;
                match name {
                    "solver.mode" => {
                        self.mode = [SolverMode::Fast, SolverMode::Reference][k];
                    }
                    "sync.policy" => self.approximate = k == 1,
                    "pointmaps.transport" => {
                        self.pointmap_transport =
                            [PointmapTransport::Dds, PointmapTransport::Iceoryx2][k];
                    }
                    "qos.inputs" | "qos.pointmaps" => {
                        let q = [QosChoice::SensorData, QosChoice::Reliable][k];
                        if name == "qos.inputs" {
                            self.qos_inputs = q;
                        } else {
                            self.qos_pointmaps = q;
                        }
                    }
                    "qos.outputs" => {
                        self.qos_outputs = [QosChoice::Reliable, QosChoice::SensorData][k];
                    }
                    _ => unreachable!("choice parameter {name} has no field"),
                }
            }
            Kind::Service => {
                let ParamValue::String(s) = value else {
                    return Err(bad());
                };
                if !valid_service_template(s) {
                    return Err(bad());
                }
                match name {
                    "iceoryx2.pointmaps_service" => self.iceoryx2_pointmaps_service = s.clone(),
                    "iceoryx2.images_service" => self.iceoryx2_images_service = s.clone(),
                    _ => unreachable!("service parameter {name} has no field"),
                }
            }
            Kind::Cameras => {
                let ParamValue::StringArray(ids) = value else {
                    return Err(bad());
                };
                let mut seen = std::collections::BTreeSet::new();
                if ids.is_empty()
                    || !ids
                        .iter()
                        .all(|c| valid_name_tokens(c) && seen.insert(c.as_str()))
                {
                    return Err(bad());
                }
                self.cameras = ids.clone();
            }
        }
        Ok(())
    }

    /// Checks what needs every parameter at once: the node needs cameras.
    pub fn validate_for_node(&self) -> Result<(), ParamError> {
        if self.cameras.len() > self.max_cameras {
            return Err(ParamError::Invalid {
                origin: "parameters".into(),
                name: "cameras".into(),
                value: format!("a list of {} cameras", self.cameras.len()),
                expected: format!(
                    "at most limits.max_cameras = {} cameras (raise limits.max_cameras, up to \
                     {MAX_CAMERAS_LIMIT}, for a larger rig)",
                    self.max_cameras
                ),
            });
        }
        if self.cameras.is_empty() {
            return Err(ParamError::Invalid {
                origin: "parameters".into(),
                name: "cameras".into(),
                value: ParamValue::StringArray(Vec::new()).to_string(),
                expected: Kind::Cameras.expected()
                    + " (set it in a parameter file or with \
                                                      -p cameras:=[cam0,cam1,cam2,cam3])",
            });
        }
        Ok(())
    }

    /// Every parameter with its current value, in declaration order (what the node declares).
    pub fn values(&self) -> Vec<(&'static str, ParamValue)> {
        let s = |x: &str| ParamValue::String(x.to_string());
        let i = |x: usize| ParamValue::Integer(i64::try_from(x).unwrap_or(i64::MAX));
        let qos = |q: QosChoice| {
            s(match q {
                QosChoice::SensorData => "sensor_data",
                QosChoice::Reliable => "reliable",
            })
        };
        SPECS
            .iter()
            .map(|(name, _, _)| {
                let v = match *name {
                    "cameras" => ParamValue::StringArray(self.cameras.clone()),
                    "topics.keypoints" => s(&self.keypoints_topic),
                    "topics.image" => s(&self.image_topic),
                    "topics.pointmaps" => s(&self.pointmaps_topic),
                    "topics.output_prefix" => s(&self.output_prefix),
                    "world_frame" => s(&self.world_frame),
                    "body_model" => s(&self.body_model),
                    "solver.mode" => s(match self.mode {
                        SolverMode::Fast => "fast",
                        SolverMode::Reference => "reference",
                    }),
                    "solver.retire_after" => i(self.retire_after),
                    "solver.keypoints_iterations" => i(self.keypoints_iterations),
                    "sync.policy" => s(if self.approximate {
                        "approximate"
                    } else {
                        "exact"
                    }),
                    "sync.slop_s" => ParamValue::Double(self.slop_s),
                    "sync.camera_timeout_s" => ParamValue::Double(self.camera_timeout_s),
                    "sync.pointmap_timeout_s" => ParamValue::Double(self.pointmap_timeout_s),
                    "sync.pointmap_hold_s" => ParamValue::Double(self.pointmap_hold_s),
                    "sync.queue_size" => i(self.queue_size),
                    "sync.require_images" => ParamValue::Bool(self.require_images),
                    "pointmaps.transport" => s(match self.pointmap_transport {
                        PointmapTransport::Dds => "dds",
                        PointmapTransport::Iceoryx2 => "iceoryx2",
                    }),
                    "iceoryx2.pointmaps_service" => s(&self.iceoryx2_pointmaps_service),
                    "iceoryx2.images_service" => s(&self.iceoryx2_images_service),
                    "iceoryx2.images" => ParamValue::Bool(self.iceoryx2_images),
                    "qos.inputs" => qos(self.qos_inputs),
                    "qos.pointmaps" => qos(self.qos_pointmaps),
                    "qos.outputs" => qos(self.qos_outputs),
                    "publish.tf" => ParamValue::Bool(self.publish_tf),
                    "publish.cloud" => ParamValue::Bool(self.publish_cloud),
                    "publish.meshes" => ParamValue::Bool(self.publish_meshes),
                    "publish.init" => ParamValue::Bool(self.publish_init),
                    "cloud.stride" => i(self.cloud_stride),
                    "cloud.min_confidence" => ParamValue::Double(self.cloud_min_confidence),
                    "mesh.cell_m" => ParamValue::Double(self.mesh_cell_m),
                    "limits.max_message_bytes" => i(self.max_message_bytes),
                    "limits.max_cameras" => i(self.max_cameras),
                    "diagnostics.period_s" => ParamValue::Double(self.diagnostics_period_s),
                    "use_sim_time" => ParamValue::Bool(self.use_sim_time),
                    other => unreachable!("parameter {other} has no value"),
                };
                (*name, v)
            })
            .collect()
    }

    /// The synchroniser's settings.
    pub fn sync_config(&self) -> SyncConfig {
        let ns = |s: f64| (s * 1e9).round().min(i64::MAX as f64) as i64;
        SyncConfig {
            cameras: self.cameras.clone(),
            policy: if self.approximate {
                SyncPolicy::Approximate {
                    slop_ns: ns(self.slop_s),
                }
            } else {
                SyncPolicy::Exact
            },
            camera_timeout_ns: ns(self.camera_timeout_s),
            pointmap_timeout_ns: ns(self.pointmap_timeout_s),
            pointmap_hold_ns: ns(self.pointmap_hold_s),
            queue_size: self.queue_size,
            require_images: self.require_images,
        }
    }

    /// The sequence solver's settings.
    pub fn sequence_options(&self) -> SequenceOptions {
        SequenceOptions {
            retire_after: self.retire_after,
            keypoints_iterations: self.keypoints_iterations,
            cold: ColdOptions {
                mode: self.mode,
                ..ColdOptions::default()
            },
            ..SequenceOptions::default()
        }
    }

    /// The output builders' settings.
    pub fn output_config(&self) -> OutputConfig {
        OutputConfig {
            world_frame: self.world_frame.clone(),
            topic_prefix: format!("/{}", self.output_prefix.trim_matches('/')),
            mode: match self.mode {
                SolverMode::Fast => "fast".into(),
                SolverMode::Reference => "reference".into(),
            },
            publish_tf: self.publish_tf,
            publish_cloud: self.publish_cloud,
            publish_meshes: self.publish_meshes,
            publish_init: self.publish_init,
            cloud_stride: self.cloud_stride,
            cloud_min_confidence: self.cloud_min_confidence as f32,
            mesh_cell_m: self.mesh_cell_m,
        }
    }

    /// A camera's input topic from a template (before namespace resolution and remaps).
    pub fn input_topic(template: &str, camera_id: &str) -> String {
        template.replace("{camera}", camera_id)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
    }

    #[test]
    fn cli_values_parse_as_yaml() {
        assert_eq!(
            ParamValue::parse_cli("[cam0,cam1]"),
            Some(ParamValue::StringArray(vec!["cam0".into(), "cam1".into()]))
        );
        assert_eq!(ParamValue::parse_cli("0.5"), Some(ParamValue::Double(0.5)));
        assert_eq!(ParamValue::parse_cli("3"), Some(ParamValue::Integer(3)));
        assert_eq!(
            ParamValue::parse_cli("false"),
            Some(ParamValue::Bool(false))
        );
        assert_eq!(
            ParamValue::parse_cli("map"),
            Some(ParamValue::String("map".into()))
        );
        assert_eq!(
            ParamValue::parse_cli(""),
            Some(ParamValue::String("".into()))
        );
        assert_eq!(
            ParamValue::parse_cli("[1, 2.5]"),
            Some(ParamValue::DoubleArray(vec![1.0, 2.5]))
        );
        assert_eq!(ParamValue::parse_cli("[1, a]"), None);
        assert_eq!(ParamValue::parse_cli("{a: 1}"), None);
    }

    #[test]
    fn ros_args_parse() {
        let a = RosArgs::parse(&args(
            "--ros-args --params-file a.yaml -p cameras:=[c0,c1] -r __ns:=/rig_a \
             -r __node:=solver -p sync.slop_s:=0.01 --params-file b.yaml -r /x:=/y \
             --log-level info -- --ros-args -p publish.tf:=false",
        ))
        .unwrap();
        assert_eq!(
            a.params_files,
            [PathBuf::from("a.yaml"), PathBuf::from("b.yaml")]
        );
        assert_eq!(
            a.overrides,
            [
                (
                    "cameras".to_string(),
                    ParamValue::StringArray(vec!["c0".into(), "c1".into()])
                ),
                ("sync.slop_s".to_string(), ParamValue::Double(0.01)),
                ("publish.tf".to_string(), ParamValue::Bool(false)),
            ]
        );
        assert_eq!(a.namespace().unwrap(), "/rig_a");
        assert_eq!(a.node_name().unwrap(), "solver");
        assert_eq!(a.fully_qualified_name().unwrap(), "/rig_a/solver");
        assert_eq!(
            a.log_levels,
            vec![LogLevelRule {
                logger: None,
                level: log::LevelFilter::Info
            }]
        );
        assert_eq!(
            a.remaps,
            [Remap {
                node: None,
                from: "/x".into(),
                to: "/y".into()
            }]
        );
        let d = RosArgs::parse::<&str>(&[]).unwrap();
        assert_eq!(d.fully_qualified_name().unwrap(), "/hsfm");

        for bad in [
            "stray",
            "--ros-args -p",
            "--ros-args -p nothing",
            "--ros-args --bogus",
            "--ros-args -r x",
            "--ros-args -- stray",
        ] {
            let e = RosArgs::parse(&args(bad)).expect_err(bad);
            assert!(matches!(e, ParamError::Usage(_)), "{bad}: {e}");
        }
        let e = RosArgs::parse(&args("--ros-args -r __ns:=/bad-ns"))
            .unwrap()
            .namespace()
            .unwrap_err();
        assert!(e.to_string().contains("__ns"), "{e}");
    }

    #[test]
    fn log_levels_parse_as_rcl_reads_them() {
        let a = RosArgs::parse(&args(
            "--ros-args --log-level DEBUG --log-level rustdds:=fatal --log-level hsfm.node:=warn",
        ))
        .unwrap();
        let rule = |logger: Option<&str>, level| LogLevelRule {
            logger: logger.map(String::from),
            level,
        };
        assert_eq!(
            a.log_levels,
            [
                rule(None, log::LevelFilter::Debug),
                rule(Some("rustdds"), log::LevelFilter::Error),
                rule(Some("hsfm::node"), log::LevelFilter::Warn),
            ]
        );
        for bad in ["loud", "rustdds:=loud", ":=info", "trace"] {
            let e = RosArgs::parse(&args(&format!("--ros-args --log-level {bad}"))).expect_err(bad);
            let text = e.to_string();
            assert!(matches!(e, ParamError::Usage(_)), "{bad}: {e}");
            assert!(text.contains("--log-level"), "{bad}: {text}");
            if bad != ":=info" {
                assert!(text.contains(LOG_LEVELS), "{bad}: {text}");
            }
        }
        let e = RosArgs::parse(&args("--ros-args --log-level")).unwrap_err();
        assert!(e.to_string().contains("--log-level needs a value"), "{e}");
    }

    #[test]
    fn topics_resolve_in_the_namespace_and_remap() {
        assert_eq!(
            resolve_name("cam0/keypoints", "/", "hsfm").unwrap(),
            "/cam0/keypoints"
        );
        assert_eq!(
            resolve_name("cam0/keypoints", "/rig", "hsfm").unwrap(),
            "/rig/cam0/keypoints"
        );
        assert_eq!(resolve_name("/tf", "/rig", "hsfm").unwrap(), "/tf");
        assert_eq!(
            resolve_name("~/state", "/rig", "hsfm").unwrap(),
            "/rig/hsfm/state"
        );
        assert_eq!(resolve_name("a//b", "/", "hsfm"), None);
        assert_eq!(resolve_name("a/", "/", "hsfm"), None);
        assert_eq!(resolve_name("9a", "/", "hsfm"), None);
        let a = RosArgs::parse(&args(
            "--ros-args -r __ns:=/rig -r cam0/keypoints:=/left/kp -r other:/tf:=/nope",
        ))
        .unwrap();
        assert_eq!(a.resolve_topic("cam0/keypoints").unwrap(), "/left/kp");
        assert_eq!(a.resolve_topic("/rig/cam0/keypoints").unwrap(), "/left/kp");
        assert_eq!(a.resolve_topic("/tf").unwrap(), "/tf");
        assert_eq!(a.resolve_topic("cam1/image").unwrap(), "/rig/cam1/image");
    }

    #[test]
    fn yaml_files_flatten_nested_keys() {
        let text = "\
hsfm:
  ros__parameters:
    cameras: [cam0, cam1]
    sync:
      policy: approximate
      slop_s: 0.01
    cloud: {stride: 4}
";
        let a = parse_params_yaml(text, "t.yaml", "/hsfm").unwrap();
        let names: Vec<&str> = a.iter().map(|x| x.name.as_str()).collect();
        assert_eq!(
            names,
            ["cameras", "sync.policy", "sync.slop_s", "cloud.stride"]
        );
        let p = NodeParams::from_assignments(&a).unwrap();
        assert_eq!(p.cameras, ["cam0", "cam1"]);
        assert!(p.approximate);
        assert_eq!(p.slop_s, 0.01);
        assert_eq!(p.cloud_stride, 4);
        assert_eq!(
            p.sync_config().policy,
            SyncPolicy::Approximate {
                slop_ns: 10_000_000
            }
        );
    }

    #[test]
    fn node_name_sections_and_wildcards_match() {
        let text = "\
/**:
  ros__parameters:
    world_frame: from_wildcard
    some_other_nodes_param: 3
/rig_a:
  hsfm:
    ros__parameters:
      world_frame: from_nested_namespace
/rig_b/hsfm:
  ros__parameters:
    world_frame: from_rig_b
/*/hsfm:
  ros__parameters:
    cloud:
      stride: 7
other_node:
  ros__parameters:
    world_frame: never
";
        let get = |fqn: &str| {
            NodeParams::from_assignments(&parse_params_yaml(text, "t.yaml", fqn).unwrap()).unwrap()
        };
        let a = get("/rig_a/hsfm");
        assert_eq!(a.world_frame, "from_nested_namespace");
        assert_eq!(a.cloud_stride, 7);
        let b = get("/rig_b/hsfm");
        assert_eq!(b.world_frame, "from_rig_b");
        let root = get("/hsfm");
        assert_eq!(root.world_frame, "from_wildcard");
        assert_eq!(root.cloud_stride, 2, "/*/hsfm needs one namespace token");

        assert!(node_pattern_matches("/**", "/hsfm"));
        assert!(node_pattern_matches("/**", "/a/b/hsfm"));
        assert!(node_pattern_matches("/**/hsfm", "/a/b/hsfm"));
        assert!(node_pattern_matches("/**/hsfm", "/hsfm"));
        assert!(node_pattern_matches("hsfm", "/hsfm"));
        assert!(!node_pattern_matches("hsfm", "/a/hsfm"));
        assert!(node_pattern_matches("/a/*", "/a/hsfm"));
        assert!(!node_pattern_matches("/a/*", "/a/b/hsfm"));
    }

    #[test]
    fn precedence_later_wins_and_p_beats_files() {
        let dir = std::env::temp_dir().join(format!("hsfm-params-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f1 = dir.join("one.yaml");
        let f2 = dir.join("two.yaml");
        std::fs::write(
            &f1,
            "hsfm:\n  ros__parameters:\n    world_frame: one\n    cloud: {stride: 3}\n    mesh: {cell_m: 0.1}\n",
        )
        .unwrap();
        std::fs::write(
            &f2,
            "hsfm:\n  ros__parameters:\n    world_frame: two\n    cloud: {stride: 5}\n/**:\n  ros__parameters:\n    mesh: {cell_m: 0.2}\n",
        )
        .unwrap();
        // -p given before the files still wins over them.
        let a = RosArgs::parse(&[
            "--ros-args",
            "-p",
            "world_frame:=cli",
            "--params-file",
            f1.to_str().unwrap(),
            "--params-file",
            f2.to_str().unwrap(),
            "-p",
            "world_frame:=cli_last",
        ])
        .unwrap();
        let p = a.node_params().unwrap();
        assert_eq!(p.world_frame, "cli_last");
        assert_eq!(p.cloud_stride, 5, "the later file wins");
        assert_eq!(
            p.mesh_cell_m, 0.2,
            "a later file's wildcard beats an earlier file"
        );
        // Within one file the section naming the node beats the wildcard.
        let t = "hsfm:\n  ros__parameters:\n    cloud: {stride: 9}\n/**:\n  ros__parameters:\n    cloud: {stride: 4}\n";
        let p = NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap();
        assert_eq!(p.cloud_stride, 9);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn bad_values_name_the_parameter_value_and_what_is_allowed() {
        let cases: &[(&str, ParamValue, &[&str])] = &[
            (
                "sync.policy",
                ParamValue::String("fuzzy".into()),
                &["sync.policy", "fuzzy", "exact, approximate"],
            ),
            (
                "cloud.stride",
                ParamValue::String("two".into()),
                &["cloud.stride", "two", "(string)", "integer in 1..=4096"],
            ),
            (
                "cloud.stride",
                ParamValue::Integer(0),
                &["cloud.stride", "0 (integer)", "in 1..=4096"],
            ),
            (
                "sync.camera_timeout_s",
                ParamValue::Double(0.0),
                &["camera_timeout_s", "> 0"],
            ),
            (
                "sync.slop_s",
                ParamValue::Double(f64::NAN),
                &["slop_s", "finite"],
            ),
            (
                "publish.tf",
                ParamValue::Integer(1),
                &["publish.tf", "bool"],
            ),
            (
                "cameras",
                ParamValue::String("cam0".into()),
                &["cameras", "string array"],
            ),
            (
                "cameras",
                ParamValue::StringArray(vec!["a".into(), "a".into()]),
                &["cameras", "distinct"],
            ),
            (
                "cameras",
                ParamValue::StringArray(vec!["bad id".into()]),
                &["cameras", "bad id"],
            ),
            (
                "topics.keypoints",
                ParamValue::String("a//b".into()),
                &["topics.keypoints", "topic name"],
            ),
            (
                "qos.inputs",
                ParamValue::String("fast".into()),
                &["qos.inputs", "sensor_data, reliable"],
            ),
            (
                "pointmaps.transport",
                ParamValue::String("zenoh".into()),
                &["dds, iceoryx2"],
            ),
            (
                "iceoryx2.pointmaps_service",
                ParamValue::String("hsfm/pointmaps".into()),
                &["iceoryx2.pointmaps_service", "{camera}"],
            ),
            (
                "iceoryx2.images_service",
                ParamValue::String("hsfm//{camera} x".into()),
                &["iceoryx2.images_service", "iceoryx2 service name"],
            ),
            (
                "iceoryx2.images",
                ParamValue::String("maybe".into()),
                &["iceoryx2.images", "bool"],
            ),
            (
                "solver.mode",
                ParamValue::Bool(true),
                &["solver.mode", "true (bool)", "fast, reference"],
            ),
        ];
        for (name, value, needles) in cases {
            let e = NodeParams::from_pairs(&[(name, value.clone())]).expect_err(name);
            let msg = e.to_string();
            for n in *needles {
                assert!(msg.contains(n), "{name}: `{msg}` lacks `{n}`");
            }
        }
        let e = NodeParams::from_pairs(&[("sync.slop", ParamValue::Double(0.1))]).unwrap_err();
        assert!(matches!(e, ParamError::Unknown { .. }));
        assert!(
            e.to_string().contains("sync.slop_s"),
            "lists the known names: {e}"
        );
        // Unknown names in a wildcard section belong to other nodes.
        let t = "/**:\n  ros__parameters:\n    other_nodes_param: 1\n";
        NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap();
        let t = "hsfm:\n  ros__parameters:\n    other_nodes_param: 1\n";
        let e =
            NodeParams::from_assignments(&parse_params_yaml(t, "t", "/hsfm").unwrap()).unwrap_err();
        assert!(
            e.to_string().contains("parameter file t (section /hsfm)"),
            "{e}"
        );
    }

    #[test]
    fn lenient_spellings_and_types() {
        let p = NodeParams::from_pairs(&[
            ("sync.slop_s", ParamValue::Integer(0)),
            ("publish.meshes", ParamValue::String("off".into())),
            ("publish.cloud", ParamValue::String("yes".into())),
        ])
        .unwrap();
        assert_eq!(p.slop_s, 0.0);
        assert!(!p.publish_meshes);
        assert!(p.publish_cloud);
    }

    #[test]
    fn malformed_files_are_errors() {
        for (text, needle) in [
            ("hsfm: [1, 2", "t.yaml"),
            ("- a\n- b\n", "mapping of node names"),
            ("ros__parameters:\n  a: 1\n", "top level"),
            ("hsfm: 3\n", "not a node section"),
            ("hsfm:\n  ros__parameters: 3\n", "not a mapping"),
            (
                "hsfm:\n  ros__parameters:\n    cameras: [a, {b: 1}]\n",
                "mixed",
            ),
        ] {
            let e = parse_params_yaml(text, "t.yaml", "/hsfm").expect_err(text);
            assert!(e.to_string().contains(needle), "{text}: {e}");
        }
        assert!(parse_params_yaml("", "t", "/hsfm").unwrap().is_empty());
        let e = load_params_file(Path::new("/nonexistent/p.yaml"), "/hsfm").unwrap_err();
        assert!(e.to_string().contains("/nonexistent/p.yaml"), "{e}");
    }

    #[test]
    fn defaults_map_onto_the_pipeline_defaults() {
        let p = NodeParams::default();
        assert_eq!(p.sync_config(), SyncConfig::new(Vec::new()));
        // The live node leaves the world initialisation's topics off (replay records them).
        assert_eq!(
            p.output_config(),
            OutputConfig {
                publish_init: false,
                ..OutputConfig::default()
            }
        );
        let seq = p.sequence_options();
        let d = SequenceOptions::default();
        assert_eq!(
            (seq.retire_after, seq.keypoints_iterations),
            (d.retire_after, d.keypoints_iterations)
        );
        assert!(p.validate_for_node().is_err(), "the node needs cameras");
        // Every declared value reads back into the same parameters.
        let mut q =
            NodeParams::from_pairs(&[("cameras", ParamValue::StringArray(vec!["cam0".into()]))])
                .unwrap();
        q.validate_for_node().unwrap();
        let vals = q.values();
        assert_eq!(vals.len(), SPECS.len());
        let pairs: Vec<(&str, ParamValue)> = vals.iter().map(|(n, v)| (*n, v.clone())).collect();
        assert_eq!(NodeParams::from_pairs(&pairs).unwrap(), q);
        q.mesh_cell_m = 0.5;
        assert_eq!(q.output_config().mesh_cell_m, 0.5);
        assert_eq!(
            NodeParams::input_topic(&q.keypoints_topic, "cam0"),
            "cam0/keypoints"
        );
    }
}

#[cfg(test)]
mod launch_config_tests {
    use std::collections::BTreeMap;

    use super::*;

    fn dir() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("launch_configs")
    }

    #[test]
    fn every_parameter_file_in_launch_configs_parses() {
        let mut seen = Vec::new();
        for entry in std::fs::read_dir(dir()).expect("launch_configs/") {
            let path = entry.expect("entry").path();
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string();
            if !name.ends_with(".yaml") || name.ends_with(".launch.yaml") {
                continue;
            }
            for fqn in ["/hsfm", "/rig_a/hsfm"] {
                let a = load_params_file(&path, fqn).unwrap_or_else(|e| panic!("{e}"));
                // Strict: every name in the file is a parameter of the node.
                let strict: Vec<Assignment> = a
                    .into_iter()
                    .map(|x| Assignment { strict: true, ..x })
                    .collect();
                let p = NodeParams::from_assignments(&strict).unwrap_or_else(|e| panic!("{e}"));
                if fqn == "/hsfm" {
                    p.validate_for_node()
                        .unwrap_or_else(|e| panic!("{name}: {e}"));
                    assert!(
                        p.cameras
                            .iter()
                            .enumerate()
                            .all(|(i, c)| *c == format!("cam{i}")),
                        "{name}: the simulator's camera ids: {:?}",
                        p.cameras
                    );
                    seen.push((name.clone(), p.cameras.len()));
                }
            }
        }
        seen.sort();
        assert_eq!(
            seen,
            [
                ("replay.yaml".to_string(), 4),
                ("rig2.yaml".to_string(), 2),
                ("rig4.yaml".to_string(), 4),
                ("rig8.yaml".to_string(), 8)
            ]
        );
    }

    #[test]
    fn the_readme_documents_every_parameter() {
        let readme = std::fs::read_to_string(dir().join("README.md")).expect("README.md");
        for (name, _, _) in parameter_docs() {
            assert!(
                readme.contains(&format!("| `{name}` |")),
                "launch_configs/README.md has no row for `{name}`"
            );
        }
    }

    #[test]
    fn every_launch_file_starts_the_node_with_an_existing_parameter_file() {
        let mut n = 0;
        for entry in std::fs::read_dir(dir()).expect("launch_configs/") {
            let path = entry.expect("entry").path();
            let name = path
                .file_name()
                .and_then(|n| n.to_str())
                .unwrap_or("")
                .to_string();
            if !name.ends_with(".launch.yaml") {
                continue;
            }
            n += 1;
            let text = std::fs::read_to_string(&path).expect("read");
            let doc: Value =
                serde_norway::from_str(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
            let actions = doc
                .get("launch")
                .and_then(Value::as_sequence)
                .unwrap_or_else(|| panic!("{name}: no `launch:` list"));
            let mut defaults = BTreeMap::new();
            let mut cmds = Vec::new();
            for a in actions {
                if let Some(arg) = a.get("arg") {
                    let k = arg.get("name").and_then(Value::as_str).expect("arg name");
                    let v = arg.get("default").and_then(Value::as_str).unwrap_or("");
                    defaults.insert(k.to_string(), v.to_string());
                }
                if let Some(cmd) = a
                    .get("executable")
                    .and_then(|e| e.get("cmd"))
                    .and_then(Value::as_str)
                {
                    cmds.push(cmd.to_string());
                }
            }
            let node_cmd = cmds
                .iter()
                .find(|c| c.starts_with("hsfm node "))
                .unwrap_or_else(|| panic!("{name}: no `hsfm node` executable"));
            let mut cmd = node_cmd.clone();
            for (k, v) in &defaults {
                cmd = cmd.replace(&format!("$(var {k})"), v);
            }
            assert!(
                !cmd.contains("$("),
                "{name}: unresolved substitution in {cmd}"
            );
            let words: Vec<String> = cmd.split_whitespace().map(String::from).collect();
            let args = RosArgs::parse(&words[2..]).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(args.params_files.len(), 1, "{name}");
            let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(&args.params_files[0]);
            let resolved = RosArgs {
                params_files: vec![file],
                ..args
            };
            let p = resolved
                .node_params()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
            p.validate_for_node()
                .unwrap_or_else(|e| panic!("{name}: {e}"));
        }
        assert!(n >= 4, "{n} launch files");
    }
}
