//! The `--ros-args` command line, read as rcl reads it: parameter files (`--params-file`), single
//! parameters (`-p NAME:=VALUE`), the node's name and namespace (`-r __node:=`, `-r __ns:=`),
//! topic remaps (`-r FROM:=TO`) and log levels (`--log-level`); and ROS 2 name resolution
//! (tokens, namespaces, `~/` private names) for the node and its topics.

use std::path::PathBuf;

use super::{ParamError, ParamValue};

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

/// One name token: letters, digits and `_`, starting with a letter or `_`.
fn valid_token(t: &str) -> bool {
    let mut chars = t.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// `/`-separated tokens, none empty.
pub(super) fn valid_name_tokens(s: &str) -> bool {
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

#[cfg(test)]
mod tests {
    use std::path::PathBuf;

    use super::*;

    fn args(s: &str) -> Vec<String> {
        s.split_whitespace().map(String::from).collect()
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
}
