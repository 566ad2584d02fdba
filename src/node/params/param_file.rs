//! ROS 2 parameter YAML files: the node-name sections that apply to this node (its name, its
//! fully qualified name, namespaces as nested keys, the `/**` and `*` wildcards), wildcard
//! sections first, each section's nested keys flattened with `.` into [`Assignment`]s.

use std::path::Path;

use serde_norway::Value;

use super::value::looks_like_integer;
use super::{Assignment, ParamError, ParamValue};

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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::node::params::NodeParams;
    use crate::pipeline::SyncPolicy;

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
}
