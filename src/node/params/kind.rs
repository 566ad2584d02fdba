//! What a parameter accepts: the kinds of the table in `typed` (bool, integer range,
//! double bound, string, TF frame, topic template, iceoryx2 service template, camera ids, a
//! choice of names), each with its check of a [`ParamValue`], its message for a refused value
//! and its short form for the docs table.

use super::rcl_args::{resolve_name, valid_name_tokens, DEFAULT_NODE_NAME};
use super::value::looks_like_integer;
use super::ParamValue;

/// What a parameter accepts.
#[derive(Debug, Clone, Copy)]
pub(super) enum Kind {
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
    /// One of these names.
    Choice(&'static [&'static str]),
    /// Camera ids.
    Cameras,
    /// An iceoryx2 service name template.
    Service,
}

impl Kind {
    /// What the kind accepts, in a refused value's message.
    pub(super) fn expected(&self) -> String {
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

    /// What the kind accepts, in the docs table's "type, allowed" column (Markdown).
    pub(super) fn doc(&self) -> String {
        match self {
            Kind::Bool => "bool".into(),
            Kind::Int(min, max) => format!("integer in {min}..={max}"),
            Kind::Double(min, false) => format!("double ≥ {min}"),
            Kind::Double(min, true) => format!("double > {min}"),
            Kind::String => "string".into(),
            Kind::Frame => "non-empty TF frame id (no spaces or control characters)".into(),
            Kind::Topic => "topic name".into(),
            Kind::Choice(c) => c
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", "),
            Kind::Service => "iceoryx2 service name with `{camera}`: ≤ 200 bytes of letters, \
                              digits, `_ - . /`"
                .into(),
            Kind::Cameras => "string array of distinct ids".into(),
        }
    }
}

/// Why a value was refused (the message is the parameter kind's [`Kind::expected`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Reject {
    /// The wrong type, or out of range.
    Value,
    /// An integer literal beyond 64 bits (YAML hands it over as its digits).
    TooLarge,
}

/// A bool, or one of the YAML 1.1 spellings rcl also reads as bools.
pub(super) fn bool_param(v: &ParamValue) -> Result<bool, Reject> {
    match v {
        ParamValue::Bool(b) => Ok(*b),
        ParamValue::String(s) => match s.as_str() {
            "yes" | "Yes" | "YES" | "on" | "On" | "ON" => Ok(true),
            "no" | "No" | "NO" | "off" | "Off" | "OFF" => Ok(false),
            _ => Err(Reject::Value),
        },
        _ => Err(Reject::Value),
    }
}

/// An integer in `min..=max`, as a count.
pub(super) fn int_param(v: &ParamValue, min: i64, max: i64) -> Result<usize, Reject> {
    let i = match v {
        ParamValue::Integer(i) => *i,
        // A YAML integer too large for 64 bits arrives as its digits.
        ParamValue::String(t) if looks_like_integer(t) => return Err(Reject::TooLarge),
        _ => return Err(Reject::Value),
    };
    if i < min || i > max {
        return Err(Reject::Value);
    }
    usize::try_from(i).map_err(|_| Reject::Value)
}

/// A count as a ROS 2 integer.
pub(super) fn int_value(n: usize) -> ParamValue {
    ParamValue::Integer(i64::try_from(n).unwrap_or(i64::MAX))
}

/// A finite double ≥ `min` (`> min` when `strict_min`); an integer is accepted, widened
/// (`slop_s: 0`).
pub(super) fn double_param(v: &ParamValue, min: f64, strict_min: bool) -> Result<f64, Reject> {
    let d = match v {
        ParamValue::Double(d) => *d,
        ParamValue::Integer(i) => *i as f64,
        _ => return Err(Reject::Value),
    };
    if !d.is_finite() || d < min || (strict_min && d <= min) {
        return Err(Reject::Value);
    }
    Ok(d)
}

/// Any string.
pub(super) fn string_param(v: &ParamValue) -> Result<String, Reject> {
    match v {
        ParamValue::String(s) => Ok(s.clone()),
        _ => Err(Reject::Value),
    }
}

/// A TF frame id: non-empty, no whitespace or control characters.
pub(super) fn frame_param(v: &ParamValue) -> Result<String, Reject> {
    let s = string_param(v)?;
    if s.is_empty() || s.chars().any(|c| c.is_whitespace() || c.is_control()) {
        return Err(Reject::Value);
    }
    Ok(s)
}

/// A topic name template: a valid topic name once `{camera}` stands for an id.
pub(super) fn topic_param(v: &ParamValue) -> Result<String, Reject> {
    let s = string_param(v)?;
    let probe = s.replace("{camera}", "cam");
    if resolve_name(&probe, "/", DEFAULT_NODE_NAME).is_none() {
        return Err(Reject::Value);
    }
    Ok(s)
}

/// An iceoryx2 service name template ([`valid_service_template`]).
pub(super) fn service_param(v: &ParamValue) -> Result<String, Reject> {
    let s = string_param(v)?;
    if !valid_service_template(&s) {
        return Err(Reject::Value);
    }
    Ok(s)
}

/// A non-empty string array of distinct camera ids (name tokens, `/`-separated).
pub(super) fn cameras_param(v: &ParamValue) -> Result<Vec<String>, Reject> {
    let ParamValue::StringArray(ids) = v else {
        return Err(Reject::Value);
    };
    let mut seen = std::collections::BTreeSet::new();
    if ids.is_empty()
        || !ids
            .iter()
            .all(|c| valid_name_tokens(c) && seen.insert(c.as_str()))
    {
        return Err(Reject::Value);
    }
    Ok(ids.clone())
}

/// One of a choice's names, as a string; the caller maps it to its value.
pub(super) fn choice_name(v: &ParamValue) -> Result<&str, Reject> {
    match v {
        ParamValue::String(s) => Ok(s.as_str()),
        _ => Err(Reject::Value),
    }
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
