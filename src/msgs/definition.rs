//! The `.msg` texts (the single source of truth, `msg/` in the repository, embedded with
//! `include_str!`), a small parser of the ROS 2 `.msg` syntax, and the `ros2msg` schema text that
//! rosbag2 writes into bags: the type's own definition followed, for every nested type, by a line
//! of 80 `=`, a line `MSG: pkg/Type` and that type's definition.

use std::collections::HashMap;
use std::sync::OnceLock;

use super::MsgError;

/// One embedded `.msg` file.
#[derive(Debug, Clone, Copy)]
pub struct MsgFile {
    /// Package, e.g. `sensor_msgs`.
    pub package: &'static str,
    /// Type name, e.g. `Image`.
    pub name: &'static str,
    /// The file's text, verbatim.
    pub text: &'static str,
}

impl MsgFile {
    /// `pkg/msg/Type`, the name rosbag2 uses for schemas and topic types.
    pub fn full_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }
}

macro_rules! msg_files {
    ($( $dir:literal, $pkg:literal, $name:literal; )*) => {
        &[$( MsgFile {
            package: $pkg,
            name: $name,
            text: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/msg/", $dir, $name, ".msg")),
        }, )*]
    };
}

/// Every `.msg` file the crate knows: `hsfm_msgs` (from `msg/`) and the standard ROS 2 Kilted
/// types it uses (verbatim copies under `msg/std/<pkg>/`).
pub static MSG_FILES: &[MsgFile] = msg_files! {
    "", "hsfm_msgs", "PersonObservation";
    "", "hsfm_msgs", "HumanObservations";
    "", "hsfm_msgs", "PairPointmap";
    "", "hsfm_msgs", "SmplxBody";
    "", "hsfm_msgs", "SmplxBodies";
    "", "hsfm_msgs", "CameraEstimate";
    "", "hsfm_msgs", "RigEstimate";
    "std/builtin_interfaces/", "builtin_interfaces", "Time";
    "std/builtin_interfaces/", "builtin_interfaces", "Duration";
    "std/std_msgs/", "std_msgs", "Header";
    "std/std_msgs/", "std_msgs", "ColorRGBA";
    "std/geometry_msgs/", "geometry_msgs", "Point";
    "std/geometry_msgs/", "geometry_msgs", "Quaternion";
    "std/geometry_msgs/", "geometry_msgs", "Pose";
    "std/geometry_msgs/", "geometry_msgs", "PoseArray";
    "std/geometry_msgs/", "geometry_msgs", "Vector3";
    "std/geometry_msgs/", "geometry_msgs", "Transform";
    "std/geometry_msgs/", "geometry_msgs", "TransformStamped";
    "std/tf2_msgs/", "tf2_msgs", "TFMessage";
    "std/sensor_msgs/", "sensor_msgs", "Image";
    "std/sensor_msgs/", "sensor_msgs", "CompressedImage";
    "std/sensor_msgs/", "sensor_msgs", "CameraInfo";
    "std/sensor_msgs/", "sensor_msgs", "RegionOfInterest";
    "std/sensor_msgs/", "sensor_msgs", "PointCloud2";
    "std/sensor_msgs/", "sensor_msgs", "PointField";
    "std/visualization_msgs/", "visualization_msgs", "Marker";
    "std/visualization_msgs/", "visualization_msgs", "MarkerArray";
    "std/visualization_msgs/", "visualization_msgs", "UVCoordinate";
    "std/visualization_msgs/", "visualization_msgs", "MeshFile";
    "std/diagnostic_msgs/", "diagnostic_msgs", "DiagnosticArray";
    "std/diagnostic_msgs/", "diagnostic_msgs", "DiagnosticStatus";
    "std/diagnostic_msgs/", "diagnostic_msgs", "KeyValue";
};

/// The embedded `.msg` file of `pkg/msg/Type` (or `pkg/Type`).
pub fn msg_file(type_name: &str) -> Option<&'static MsgFile> {
    let (pkg, name) = split_type_name(type_name)?;
    MSG_FILES
        .iter()
        .find(|f| f.package == pkg && f.name == name)
}

/// Splits `pkg/msg/Type` or `pkg/Type` into (`pkg`, `Type`).
pub fn split_type_name(type_name: &str) -> Option<(&str, &str)> {
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(p), Some("msg"), Some(t), None) | (Some(p), Some(t), None, None)
            if !p.is_empty() && !t.is_empty() =>
        {
            Some((p, t))
        }
        _ => None,
    }
}

/// How many elements a field holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ArrayKind {
    /// A single value.
    Single,
    /// `T[N]`: exactly N, no length prefix on the wire.
    Fixed(usize),
    /// `T[]`: any number, u32 count prefix.
    Unbounded,
    /// `T[<=N]`: at most N, u32 count prefix.
    Bounded(usize),
}

/// A field's element type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BaseType {
    /// A primitive (`bool`, `byte`, `char`, `int8` … `uint64`, `float32`, `float64`, `string`,
    /// `wstring`), spelled as in the file (bounded strings `string<=N` keep only `string`).
    Primitive(String),
    /// A nested message, resolved to its package: (`pkg`, `Type`).
    Message(String, String),
}

/// One field of a `.msg` definition.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Field {
    /// Element type.
    pub base: BaseType,
    /// Single value or array, and its length.
    pub array: ArrayKind,
    /// Field name.
    pub name: String,
}

/// One constant of a `.msg` definition (`TYPE NAME=VALUE`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Constant {
    /// Type as written, e.g. `uint8` or `string`.
    pub ty: String,
    /// Constant name, e.g. `OK`.
    pub name: String,
    /// Value as written after `=`, trimmed.
    pub value: String,
}

/// A parsed `.msg` definition.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct MsgDefinition {
    /// Fields, in file order.
    pub fields: Vec<Field>,
    /// Constants, in file order.
    pub constants: Vec<Constant>,
}

const PRIMITIVES: &[&str] = &[
    "bool", "byte", "char", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64",
    "uint64", "float32", "float64", "string", "wstring",
];

/// Parses the text of a `.msg` file of package `package` (relative type names resolve there).
///
/// Comments (`#` to the end of the line) and blank lines are skipped; default values are
/// accepted and ignored. Errors name the line.
pub fn parse_msg(package: &str, text: &str) -> Result<MsgDefinition, MsgError> {
    let mut def = MsgDefinition::default();
    for (i, raw) in text.lines().enumerate() {
        let line = raw.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let bad = |why: &str| MsgError::MsgSyntax {
            package: package.to_string(),
            line: i + 1,
            text: raw.to_string(),
            reason: why.to_string(),
        };
        let (ty, rest) = line
            .split_once(char::is_whitespace)
            .ok_or_else(|| bad("expected `TYPE NAME`"))?;
        let rest = rest.trim();
        // A constant: `TYPE NAME=VALUE` (spaces allowed around `=`).
        if let Some((name, value)) = rest.split_once('=') {
            let name = name.trim();
            if !is_identifier(name) {
                return Err(bad("constant name is not an identifier"));
            }
            def.constants.push(Constant {
                ty: ty.to_string(),
                name: name.to_string(),
                value: value.trim().to_string(),
            });
            continue;
        }
        let name = rest.split_whitespace().next().unwrap_or("");
        if !is_identifier(name) {
            return Err(bad("field name is not an identifier"));
        }
        let (base, array) = match ty.find('[') {
            None => (ty, ArrayKind::Single),
            Some(open) => {
                let inner = ty[open + 1..]
                    .strip_suffix(']')
                    .ok_or_else(|| bad("unclosed `[` in the type"))?;
                let array = if inner.is_empty() {
                    ArrayKind::Unbounded
                } else if let Some(n) = inner.strip_prefix("<=") {
                    ArrayKind::Bounded(n.parse().map_err(|_| bad("bad array bound"))?)
                } else {
                    ArrayKind::Fixed(inner.parse().map_err(|_| bad("bad array size"))?)
                };
                (&ty[..open], array)
            }
        };
        let base = base.split("<=").next().unwrap_or(base);
        let base = if PRIMITIVES.contains(&base) {
            BaseType::Primitive(base.to_string())
        } else {
            match base.split('/').collect::<Vec<_>>().as_slice() {
                [t] if is_identifier(t) => BaseType::Message(package.to_string(), t.to_string()),
                [p, t] | [p, "msg", t] if is_identifier(p) && is_identifier(t) => {
                    BaseType::Message(p.to_string(), t.to_string())
                }
                _ => return Err(bad("unknown type")),
            }
        };
        def.fields.push(Field {
            base,
            array,
            name: name.to_string(),
        });
    }
    Ok(def)
}

fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some(c) if c.is_ascii_alphabetic())
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

/// The parsed definition of an embedded type (`pkg/msg/Type` or `pkg/Type`).
pub fn definition(type_name: &str) -> Result<MsgDefinition, MsgError> {
    let file = msg_file(type_name).ok_or_else(|| MsgError::UnknownType(type_name.to_string()))?;
    parse_msg(file.package, file.text)
}

/// The `ros2msg` schema text of an embedded type, as rosbag2 writes it into a bag's schema
/// record. Computed once per type.
pub fn schema_text(type_name: &str) -> Result<&'static str, MsgError> {
    static CACHE: OnceLock<HashMap<String, Result<String, MsgError>>> = OnceLock::new();
    let cache = CACHE.get_or_init(|| {
        MSG_FILES
            .iter()
            .map(|f| (f.full_name(), build_schema_text(f)))
            .collect()
    });
    let (pkg, name) =
        split_type_name(type_name).ok_or_else(|| MsgError::UnknownType(type_name.to_string()))?;
    match cache.get(&format!("{pkg}/msg/{name}")) {
        Some(Ok(text)) => Ok(text.as_str()),
        Some(Err(e)) => Err(e.clone()),
        None => Err(MsgError::UnknownType(type_name.to_string())),
    }
}

fn build_schema_text(root: &MsgFile) -> Result<String, MsgError> {
    // Depth-first, each nested type once, in order of first use.
    let mut order: Vec<&MsgFile> = Vec::new();
    let mut stack = vec![root];
    fn visit<'a>(
        file: &'a MsgFile,
        order: &mut Vec<&'a MsgFile>,
        stack: &mut Vec<&'a MsgFile>,
    ) -> Result<(), MsgError> {
        let def = parse_msg(file.package, file.text)?;
        for field in def.fields {
            if let BaseType::Message(pkg, name) = field.base {
                let nested = msg_file(&format!("{pkg}/{name}"))
                    .ok_or_else(|| MsgError::UnknownType(format!("{pkg}/msg/{name}")))?;
                if stack.iter().any(|f| std::ptr::eq(*f, nested)) {
                    return Err(MsgError::UnknownType(format!(
                        "{pkg}/msg/{name} (recursive definition)"
                    )));
                }
                if !order.iter().any(|f| std::ptr::eq(*f, nested)) {
                    order.push(nested);
                    stack.push(nested);
                    visit(nested, order, stack)?;
                    stack.pop();
                }
            }
        }
        Ok(())
    }
    visit(root, &mut order, &mut stack)?;
    let mut text = root.text.to_string();
    for nested in order {
        if !text.ends_with('\n') {
            text.push('\n');
        }
        text.push_str(&"=".repeat(80));
        text.push('\n');
        text.push_str(&format!("MSG: {}/{}\n", nested.package, nested.name));
        text.push_str(nested.text);
    }
    Ok(text)
}

/// Splits a `ros2msg` schema text into (`pkg/Type` or `""` for the root, definition text)
/// sections. Used to read schemas from bags written by others.
pub fn split_schema_text(schema: &str) -> Vec<(String, String)> {
    let mut sections = vec![(String::new(), String::new())];
    let mut lines = schema.lines().peekable();
    while let Some(line) = lines.next() {
        if line.len() >= 3 && line.chars().all(|c| c == '=') {
            let name = lines
                .next()
                .and_then(|l| l.trim().strip_prefix("MSG:"))
                .map(|n| n.trim().to_string())
                .unwrap_or_default();
            sections.push((name, String::new()));
            continue;
        }
        if let Some(last) = sections.last_mut() {
            last.1.push_str(line);
            last.1.push('\n');
        }
    }
    sections
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_file_parses_and_resolves() {
        for f in MSG_FILES {
            let def = parse_msg(f.package, f.text).unwrap();
            assert!(!def.fields.is_empty(), "{} has no fields", f.full_name());
            for field in &def.fields {
                if let BaseType::Message(p, t) = &field.base {
                    assert!(
                        msg_file(&format!("{p}/{t}")).is_some(),
                        "{}: field {} has unknown type {p}/{t}",
                        f.full_name(),
                        field.name
                    );
                }
            }
            schema_text(&f.full_name()).unwrap();
        }
    }

    #[test]
    fn parser_handles_arrays_constants_defaults() {
        let d = parse_msg(
            "p",
            "# c\nint32 A=3\nstring S = x y\nfloat64[9] k # 3x3\nfloat64 w 1\nuint8[] data\n\
             Foo[<=4] foos\nq/Bar bar\nstring<=8 s\n",
        )
        .unwrap();
        assert_eq!(d.constants.len(), 2);
        assert_eq!(d.constants[1].value, "x y");
        let kinds: Vec<_> = d
            .fields
            .iter()
            .map(|f| (f.name.as_str(), f.array))
            .collect();
        assert_eq!(
            kinds,
            vec![
                ("k", ArrayKind::Fixed(9)),
                ("w", ArrayKind::Single),
                ("data", ArrayKind::Unbounded),
                ("foos", ArrayKind::Bounded(4)),
                ("bar", ArrayKind::Single),
                ("s", ArrayKind::Single),
            ]
        );
        assert_eq!(
            d.fields[3].base,
            BaseType::Message("p".into(), "Foo".into())
        );
        assert_eq!(
            d.fields[4].base,
            BaseType::Message("q".into(), "Bar".into())
        );
        assert_eq!(d.fields[5].base, BaseType::Primitive("string".into()));
        assert!(parse_msg("p", "int32\n").is_err());
        assert!(parse_msg("p", "float64[x] a\n").is_err());
    }

    #[test]
    fn schema_text_layout() {
        let s = schema_text("geometry_msgs/msg/PoseArray").unwrap();
        let sections = split_schema_text(s);
        let names: Vec<_> = sections.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(
            names,
            vec![
                "",
                "std_msgs/Header",
                "builtin_interfaces/Time",
                "geometry_msgs/Pose",
                "geometry_msgs/Point",
                "geometry_msgs/Quaternion"
            ]
        );
        let sep = format!("\n{}\nMSG: std_msgs/Header\n", "=".repeat(80));
        assert!(s.contains(&sep), "{s}");
        assert!(s.starts_with(msg_file("geometry_msgs/PoseArray").unwrap().text));
    }
}

/// How a bag's schema differs from this build's definition of the same type.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SchemaMismatch {
    /// A section of the schema text names no `pkg/Type`.
    #[error("section `{section}` has no pkg/Type name")]
    Unnamed {
        /// The section's name as written.
        section: String,
    },
    /// A section's definition does not parse as `.msg` text.
    #[error("{type_name}: {source}")]
    Unparsable {
        /// The section's `pkg/msg/Type`.
        type_name: String,
        /// The parse error.
        #[source]
        source: Box<MsgError>,
    },
    /// A type's fields are not this build's.
    #[error("{type_name} has fields [{theirs}], this build expects [{ours}]")]
    Fields {
        /// The type, `pkg/msg/Type`.
        type_name: String,
        /// The bag's field names, comma-separated.
        theirs: String,
        /// This build's field names, comma-separated.
        ours: String,
    },
}

/// Compares every definition in a bag's schema text (`schema_name` the root's type) that this
/// build also has with this build's; types it does not know are not compared.
pub fn check_schema(schema_name: &str, schema: &str) -> Result<(), SchemaMismatch> {
    for (i, (name, text)) in split_schema_text(schema).into_iter().enumerate() {
        let full = if i == 0 {
            schema_name.to_string()
        } else {
            name
        };
        let Some((pkg, _)) = split_type_name(&full) else {
            return Err(SchemaMismatch::Unnamed { section: full });
        };
        let Ok(ours) = definition(&full) else {
            continue;
        };
        let theirs = parse_msg(pkg, &text).map_err(|e| SchemaMismatch::Unparsable {
            type_name: full.clone(),
            source: Box::new(e),
        })?;
        if theirs.fields != ours.fields {
            let names = |d: &MsgDefinition| {
                d.fields
                    .iter()
                    .map(|f| f.name.clone())
                    .collect::<Vec<_>>()
                    .join(", ")
            };
            return Err(SchemaMismatch::Fields {
                type_name: full,
                theirs: names(&theirs),
                ours: names(&ours),
            });
        }
    }
    Ok(())
}
