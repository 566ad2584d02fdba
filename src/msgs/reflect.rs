//! Test-only reflection: a serde deserializer that records the shape a Rust type asks for
//! (field names, primitive kinds, sequences, fixed arrays, nested structs), checked against the
//! `.msg` definitions so that the hand-written types cannot drift from the files, and a
//! generator of non-trivial sample values for round-trip tests.

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

use super::cdr::CdrError;
use super::definition::{self, ArrayKind, BaseType};

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Prim(&'static str),
    Bytes,
    Seq(Box<Shape>),
    Array(usize, Box<Shape>),
    Struct(&'static str, Vec<(&'static str, Shape)>),
}

/// The shape `T` deserializes as.
pub fn trace<T: de::DeserializeOwned>() -> Shape {
    let mut out = None;
    T::deserialize(Tracer { out: &mut out }).expect("tracing a message type");
    out.expect("the type asked for something")
}

struct Tracer<'a> {
    out: &'a mut Option<Shape>,
}

macro_rules! prim {
    ($fn:ident, $name:literal, $visit:ident, $v:expr) => {
        fn $fn<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
            *self.out = Some(Shape::Prim($name));
            visitor.$visit($v)
        }
    };
}

struct Items<'a> {
    shapes: &'a mut Vec<Shape>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Items<'_> {
    type Error = CdrError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, CdrError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        let mut out = None;
        let v = seed.deserialize(Tracer { out: &mut out })?;
        self.shapes.push(out.unwrap_or(Shape::Prim("?")));
        Ok(Some(v))
    }
}

impl<'de> de::Deserializer<'de> for Tracer<'_> {
    type Error = CdrError;
    prim!(deserialize_bool, "bool", visit_bool, false);
    prim!(deserialize_i8, "int8", visit_i8, 0);
    prim!(deserialize_i16, "int16", visit_i16, 0);
    prim!(deserialize_i32, "int32", visit_i32, 0);
    prim!(deserialize_i64, "int64", visit_i64, 0);
    prim!(deserialize_u8, "uint8", visit_u8, 0);
    prim!(deserialize_u16, "uint16", visit_u16, 0);
    prim!(deserialize_u32, "uint32", visit_u32, 0);
    prim!(deserialize_u64, "uint64", visit_u64, 0);
    prim!(deserialize_f32, "float32", visit_f32, 0.0);
    prim!(deserialize_f64, "float64", visit_f64, 0.0);
    prim!(deserialize_str, "string", visit_str, "");
    prim!(deserialize_string, "string", visit_str, "");

    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        *self.out = Some(Shape::Bytes);
        visitor.visit_bytes(&[])
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        *self.out = Some(Shape::Bytes);
        visitor.visit_bytes(&[])
    }
    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        let mut shapes = Vec::new();
        let v = visitor.visit_seq(Items {
            shapes: &mut shapes,
            left: 1,
        })?;
        *self.out = Some(Shape::Seq(Box::new(shapes.remove(0))));
        Ok(v)
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        let mut shapes = Vec::new();
        let v = visitor.visit_seq(Items {
            shapes: &mut shapes,
            left: len,
        })?;
        assert!(
            shapes.windows(2).all(|w| w[0] == w[1]),
            "mixed tuple {shapes:?}"
        );
        *self.out = Some(Shape::Array(len, Box::new(shapes.remove(0))));
        Ok(v)
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        let mut shapes = Vec::new();
        let v = visitor.visit_seq(Items {
            shapes: &mut shapes,
            left: fields.len(),
        })?;
        *self.out = Some(Shape::Struct(
            name,
            fields.iter().copied().zip(shapes).collect(),
        ));
        Ok(v)
    }

    serde::forward_to_deserialize_any! {
        char option unit unit_struct newtype_struct tuple_struct map enum identifier ignored_any
    }
    fn deserialize_any<V: Visitor<'de>>(self, _visitor: V) -> Result<V::Value, CdrError> {
        Err(de::Error::custom(
            "unsupported serde shape in a message type",
        ))
    }
}

fn expected_shape_of_base(base: &BaseType) -> Result<Option<Shape>, String> {
    Ok(match base {
        BaseType::Primitive(p) => Some(Shape::Prim(match p.as_str() {
            "byte" | "char" | "uint8" => "uint8",
            "bool" => "bool",
            "int8" => "int8",
            "int16" => "int16",
            "uint16" => "uint16",
            "int32" => "int32",
            "uint32" => "uint32",
            "int64" => "int64",
            "uint64" => "uint64",
            "float32" => "float32",
            "float64" => "float64",
            "string" => "string",
            other => return Err(format!("primitive {other} is not supported")),
        })),
        BaseType::Message(..) => None,
    })
}

/// Checks a traced shape against the `.msg` definition of `pkg/Type`; returns every mismatch.
pub fn check(type_name: &str, shape: &Shape) -> Vec<String> {
    let mut problems = Vec::new();
    check_into(type_name, shape, &mut problems);
    problems
}

fn check_into(type_name: &str, shape: &Shape, problems: &mut Vec<String>) {
    let Some((_, short)) = definition::split_type_name(type_name) else {
        problems.push(format!("bad type name {type_name}"));
        return;
    };
    let Shape::Struct(rust_name, fields) = shape else {
        problems.push(format!(
            "{type_name}: the Rust type is not a struct: {shape:?}"
        ));
        return;
    };
    if *rust_name != short {
        problems.push(format!("{type_name}: Rust struct is named {rust_name}"));
    }
    let def = match definition::definition(type_name) {
        Ok(d) => d,
        Err(e) => {
            problems.push(e.to_string());
            return;
        }
    };
    if def.fields.len() != fields.len() {
        problems.push(format!(
            "{type_name}: .msg has {} fields {:?}, Rust has {} {:?}",
            def.fields.len(),
            def.fields.iter().map(|f| &f.name).collect::<Vec<_>>(),
            fields.len(),
            fields.iter().map(|f| f.0).collect::<Vec<_>>()
        ));
        return;
    }
    for (f, (rname, rshape)) in def.fields.iter().zip(fields) {
        let at = format!("{type_name}.{}", f.name);
        if f.name != *rname {
            problems.push(format!("{at}: Rust field in this position is `{rname}`"));
            continue;
        }
        let elem_is_byte =
            matches!(&f.base, BaseType::Primitive(p) if p == "uint8" || p == "byte" || p == "char");
        let elem_rust = match (f.array, rshape) {
            (ArrayKind::Single, s) => s,
            (ArrayKind::Unbounded | ArrayKind::Bounded(_), Shape::Bytes) if elem_is_byte => {
                continue
            }
            (ArrayKind::Unbounded | ArrayKind::Bounded(_), _) if elem_is_byte => {
                problems.push(format!(
                    "{at}: uint8[] must be bytes (serde_bytes), Rust is {rshape:?}"
                ));
                continue;
            }
            (ArrayKind::Unbounded | ArrayKind::Bounded(_), Shape::Seq(e)) => e.as_ref(),
            (ArrayKind::Fixed(n), Shape::Array(m, e)) if n == *m => e.as_ref(),
            (kind, s) => {
                problems.push(format!("{at}: .msg array kind {kind:?}, Rust shape {s:?}"));
                continue;
            }
        };
        match expected_shape_of_base(&f.base) {
            Err(e) => problems.push(format!("{at}: {e}")),
            Ok(Some(want)) => {
                if *elem_rust != want {
                    problems.push(format!("{at}: .msg {want:?}, Rust {elem_rust:?}"));
                }
            }
            Ok(None) => {
                if let BaseType::Message(p, t) = &f.base {
                    check_into(&format!("{p}/msg/{t}"), elem_rust, problems);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::msgs::RosMessage;

    #[test]
    fn every_rust_type_matches_its_msg_file() {
        let mut problems = Vec::new();
        macro_rules! check_type {
            ($t:ty) => {
                problems.extend(check(<$t as RosMessage>::TYPE_NAME, &trace::<$t>()));
            };
        }
        crate::for_each_message_type!(check_type);
        assert!(problems.is_empty(), "{}", problems.join("\n"));
    }

    #[test]
    fn the_check_catches_drift() {
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        struct Point {
            x: f64,
            z: f64,
            y: f64,
        }
        let p = check("geometry_msgs/msg/Point", &trace::<Point>());
        assert_eq!(p.len(), 2, "{p:?}");
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        struct MeshFile {
            filename: String,
            data: Vec<u8>,
        }
        let p = check("visualization_msgs/msg/MeshFile", &trace::<MeshFile>());
        assert!(p[0].contains("serde_bytes"), "{p:?}");
        #[derive(serde::Deserialize)]
        #[allow(dead_code)]
        struct Pose {
            position: [f64; 3],
            orientation: [f64; 4],
        }
        assert_eq!(check("geometry_msgs/msg/Pose", &trace::<Pose>()).len(), 2);
    }
}

#[cfg(test)]
mod round_trip {
    use crate::msgs::sample::sample;
    use crate::msgs::{decode, encode, RosMessage};

    #[test]
    fn every_type_round_trips_through_cdr() {
        macro_rules! rt {
            ($t:ty) => {
                let v: $t = sample().unwrap();
                let bytes = encode(&v).unwrap();
                assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
                let back: $t = decode(&bytes).unwrap();
                assert_eq!(back, v, "{}", <$t as RosMessage>::TYPE_NAME);
                assert_ne!(
                    v,
                    <$t>::default(),
                    "{} sample is trivial",
                    <$t as RosMessage>::TYPE_NAME
                );
                // Every strict prefix fails to decode (no silent truncation).
                for cut in [bytes.len() - 4, bytes.len() / 2, 4] {
                    if cut < bytes.len() - 3 {
                        assert!(
                            decode::<$t>(&bytes[..cut]).is_err(),
                            "{} cut {cut}",
                            <$t as RosMessage>::TYPE_NAME
                        );
                    }
                }
            };
        }
        crate::for_each_message_type!(rt);
    }
}
