//! The parameter value as ROS 2 types it (`rcl_interfaces/msg/ParameterValue`), read from YAML
//! the way rcl reads parameter files and `-p NAME:=VALUE`, and shown in messages with its type.

use std::fmt;

use serde_norway::Value;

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
    /// declared type decides later, see [`super::NodeParams::set`]); a null is an empty string.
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
/// Whether `t` is an integer literal (a sign, then digits), as YAML would read one.
pub(super) fn looks_like_integer(t: &str) -> bool {
    let digits = t.strip_prefix(['-', '+']).unwrap_or(t).replace('_', "");
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

#[cfg(test)]
mod tests {
    use super::*;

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
}
