//! CDR (XCDR1, as ROS 2 uses it) through serde: a serializer and a deserializer for messages
//! whose Rust types mirror their `.msg` definitions field by field.
//!
//! Layout: a 4-byte encapsulation header (`00 01 00 00` little-endian, `00 00 00 00` big-endian;
//! written little-endian, read either), then the body. Primitives are aligned to their own size
//! counted from the end of the header; `bool` is one byte; strings are a u32 length including
//! the NUL terminator, the bytes and the NUL; sequences (`T[]`, `Vec<T>`) and `uint8[]`
//! (`serde_bytes`) are a u32 count and the elements; fixed arrays (`[T; N]`), tuples and structs
//! are their elements with no prefix. Options, enums and maps have no ROS 2 counterpart and are
//! refused.
//!
//! Decoding never trusts a length: every count is checked against the bytes left before
//! anything is allocated, and errors carry the byte offset (from the start of the buffer,
//! header included).

use std::fmt;

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};
use serde::ser::{self, Serialize};

/// The encapsulation header of little-endian plain CDR.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];
const HEADER_LEN: usize = 4;

/// A CDR encoding or decoding failure.
#[derive(Debug, Clone, PartialEq)]
pub struct CdrError {
    /// Byte offset in the buffer (header included) where it happened.
    pub offset: usize,
    /// What went wrong.
    pub reason: String,
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at byte {}: {}", self.offset, self.reason)
    }
}

impl std::error::Error for CdrError {}

impl ser::Error for CdrError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CdrError {
            offset: 0,
            reason: msg.to_string(),
        }
    }
}

impl de::Error for CdrError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CdrError {
            offset: 0,
            reason: msg.to_string(),
        }
    }
}

/// Serializes `value` to little-endian CDR, header included.
pub fn to_vec<T: Serialize + ?Sized>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut ser = Serializer {
        out: Vec::with_capacity(256),
    };
    ser.out.extend_from_slice(&CDR_LE_HEADER);
    value.serialize(&mut ser)?;
    Ok(ser.out)
}

/// Deserializes a CDR buffer (header included). Up to 3 trailing padding bytes are accepted
/// (some middlewares pad to a multiple of 4); more is an error, which catches most messages
/// decoded as the wrong type.
pub fn from_slice<'de, T: de::Deserialize<'de>>(bytes: &'de [u8]) -> Result<T, CdrError> {
    let (value, pos) = from_slice_prefix(bytes)?;
    let left = bytes.len() - pos;
    if left > 3 {
        return Err(CdrError {
            offset: pos,
            reason: format!(
                "{left} bytes left over after the message (wrong message type, or a corrupt \
                 length?)"
            ),
        });
    }
    Ok(value)
}

/// Deserializes the leading fields of a CDR buffer (header included) as `T`, bytes after them
/// ignored; returns the value and the offset where it ended. Reads a large message's first
/// fields (stamp, ids) without decoding the rest.
pub fn from_slice_prefix<'de, T: de::Deserialize<'de>>(
    bytes: &'de [u8],
) -> Result<(T, usize), CdrError> {
    if bytes.len() < HEADER_LEN {
        return Err(CdrError {
            offset: 0,
            reason: format!(
                "{} bytes: too short for the 4-byte CDR encapsulation header",
                bytes.len()
            ),
        });
    }
    let big_endian = match (bytes[0], bytes[1]) {
        (0x00, 0x01) => false,
        (0x00, 0x00) => true,
        (a, b) => {
            return Err(CdrError {
                offset: 0,
                reason: format!(
                    "encapsulation {a:02x} {b:02x} is not plain CDR (expected 00 01 or 00 00)"
                ),
            })
        }
    };
    let mut de = Deserializer {
        input: bytes,
        pos: HEADER_LEN,
        big_endian,
    };
    let value = T::deserialize(&mut de).map_err(|mut e| {
        if e.offset == 0 {
            e.offset = de.pos;
        }
        e
    })?;
    Ok((value, de.pos))
}

struct Serializer {
    out: Vec<u8>,
}

impl Serializer {
    fn align(&mut self, n: usize) {
        let rel = (self.out.len() - HEADER_LEN) % n;
        if rel != 0 {
            self.out.resize(self.out.len() + n - rel, 0);
        }
    }

    fn len_u32(&self, len: usize) -> Result<u32, CdrError> {
        u32::try_from(len).map_err(|_| CdrError {
            offset: self.out.len(),
            reason: format!("length {len} does not fit CDR's u32"),
        })
    }

    fn refuse(&self, what: &str) -> CdrError {
        CdrError {
            offset: self.out.len(),
            reason: format!("{what} has no ROS 2 message counterpart"),
        }
    }
}

macro_rules! ser_prim {
    ($fn:ident, $t:ty) => {
        fn $fn(self, v: $t) -> Result<(), CdrError> {
            self.align(std::mem::size_of::<$t>());
            self.out.extend_from_slice(&v.to_le_bytes());
            Ok(())
        }
    };
}

impl ser::Serializer for &mut Serializer {
    type Ok = ();
    type Error = CdrError;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = ser::Impossible<(), CdrError>;
    type SerializeMap = ser::Impossible<(), CdrError>;
    type SerializeStruct = Self;
    type SerializeStructVariant = ser::Impossible<(), CdrError>;

    fn serialize_bool(self, v: bool) -> Result<(), CdrError> {
        self.out.push(u8::from(v));
        Ok(())
    }
    ser_prim!(serialize_i8, i8);
    ser_prim!(serialize_i16, i16);
    ser_prim!(serialize_i32, i32);
    ser_prim!(serialize_i64, i64);
    ser_prim!(serialize_u8, u8);
    ser_prim!(serialize_u16, u16);
    ser_prim!(serialize_u32, u32);
    ser_prim!(serialize_u64, u64);
    ser_prim!(serialize_f32, f32);
    ser_prim!(serialize_f64, f64);

    fn serialize_char(self, _v: char) -> Result<(), CdrError> {
        Err(self.refuse("a Rust char (use u8 for ROS char)"))
    }
    fn serialize_str(self, v: &str) -> Result<(), CdrError> {
        if v.as_bytes().contains(&0) {
            return Err(CdrError {
                offset: self.out.len(),
                reason: "string contains a NUL byte".into(),
            });
        }
        let n = self.len_u32(v.len() + 1)?;
        self.serialize_u32(n)?;
        self.out.extend_from_slice(v.as_bytes());
        self.out.push(0);
        Ok(())
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), CdrError> {
        let n = self.len_u32(v.len())?;
        self.serialize_u32(n)?;
        self.out.extend_from_slice(v);
        Ok(())
    }
    fn serialize_none(self) -> Result<(), CdrError> {
        Err(self.refuse("an Option"))
    }
    fn serialize_some<T: Serialize + ?Sized>(self, _v: &T) -> Result<(), CdrError> {
        Err(self.refuse("an Option"))
    }
    fn serialize_unit(self) -> Result<(), CdrError> {
        Ok(())
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<(), CdrError> {
        Ok(())
    }
    fn serialize_unit_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
    ) -> Result<(), CdrError> {
        Err(self.refuse("an enum"))
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        v: &T,
    ) -> Result<(), CdrError> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: &T,
    ) -> Result<(), CdrError> {
        Err(self.refuse("an enum"))
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<Self, CdrError> {
        let len = len.ok_or_else(|| self.refuse("a sequence of unknown length"))?;
        let n = self.len_u32(len)?;
        self.serialize_u32(n)?;
        Ok(self)
    }
    fn serialize_tuple(self, _len: usize) -> Result<Self, CdrError> {
        Ok(self)
    }
    fn serialize_tuple_struct(self, _: &'static str, _len: usize) -> Result<Self, CdrError> {
        Ok(self)
    }
    fn serialize_tuple_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeTupleVariant, CdrError> {
        Err(self.refuse("an enum"))
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self::SerializeMap, CdrError> {
        Err(self.refuse("a map"))
    }
    fn serialize_struct(self, _: &'static str, _len: usize) -> Result<Self, CdrError> {
        Ok(self)
    }
    fn serialize_struct_variant(
        self,
        _: &'static str,
        _: u32,
        _: &'static str,
        _: usize,
    ) -> Result<Self::SerializeStructVariant, CdrError> {
        Err(self.refuse("an enum"))
    }
}

impl ser::SerializeSeq for &mut Serializer {
    type Ok = ();
    type Error = CdrError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), CdrError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CdrError> {
        Ok(())
    }
}

impl ser::SerializeTuple for &mut Serializer {
    type Ok = ();
    type Error = CdrError;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), CdrError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CdrError> {
        Ok(())
    }
}

impl ser::SerializeTupleStruct for &mut Serializer {
    type Ok = ();
    type Error = CdrError;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), CdrError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CdrError> {
        Ok(())
    }
}

impl ser::SerializeStruct for &mut Serializer {
    type Ok = ();
    type Error = CdrError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        _key: &'static str,
        v: &T,
    ) -> Result<(), CdrError> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), CdrError> {
        Ok(())
    }
}

struct Deserializer<'de> {
    input: &'de [u8],
    pos: usize,
    big_endian: bool,
}

impl<'de> Deserializer<'de> {
    fn err(&self, reason: impl Into<String>) -> CdrError {
        CdrError {
            offset: self.pos,
            reason: reason.into(),
        }
    }

    fn align(&mut self, n: usize) -> Result<(), CdrError> {
        let rel = (self.pos - HEADER_LEN) % n;
        if rel != 0 {
            let pad = n - rel;
            if self.input.len() - self.pos < pad {
                return Err(self.err("message ends inside alignment padding"));
            }
            self.pos += pad;
        }
        Ok(())
    }

    fn take(&mut self, n: usize, what: &str) -> Result<&'de [u8], CdrError> {
        let left = self.input.len() - self.pos;
        if left < n {
            return Err(self.err(format!(
                "message ends early: {what} needs {n} bytes, {left} left"
            )));
        }
        let s = &self.input[self.pos..self.pos + n];
        self.pos += n;
        Ok(s)
    }

    fn read<const N: usize>(&mut self, what: &str) -> Result<[u8; N], CdrError> {
        self.align(N)?;
        let s = self.take(N, what)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        if self.big_endian {
            a.reverse();
        }
        Ok(a)
    }

    fn read_u32(&mut self, what: &str) -> Result<u32, CdrError> {
        Ok(u32::from_le_bytes(self.read::<4>(what)?))
    }

    fn read_count(&mut self, what: &str) -> Result<usize, CdrError> {
        let n = self.read_u32(what)? as usize;
        let left = self.input.len() - self.pos;
        if n > left {
            return Err(self.err(format!(
                "{what} of {n} elements cannot fit the {left} bytes left (corrupt length?)"
            )));
        }
        Ok(n)
    }

    fn read_bytes(&mut self) -> Result<&'de [u8], CdrError> {
        let n = self.read_count("byte sequence length")?;
        self.take(n, "byte sequence")
    }

    fn read_str(&mut self) -> Result<&'de str, CdrError> {
        let start = self.pos;
        let n = self.read_count("string length")?;
        if n == 0 {
            return Err(self.err("string length 0 (CDR strings count their NUL terminator)"));
        }
        let s = self.take(n, "string")?;
        if s[n - 1] != 0 {
            return Err(CdrError {
                offset: start,
                reason: "string is not NUL-terminated".into(),
            });
        }
        let text = &s[..n - 1];
        if let Some(k) = text.iter().position(|b| *b == 0) {
            // A string's only NUL is its terminator: one inside means the length is wrong (one
            // too long keeps the terminator and swallows the next byte).
            return Err(CdrError {
                offset: start,
                reason: format!(
                    "string of declared length {n} holds a NUL byte at position {k}; a CDR \
                     string's only NUL is its terminator (is its length {} too long?)",
                    n - 1 - k
                ),
            });
        }
        std::str::from_utf8(text).map_err(|e| CdrError {
            offset: start,
            reason: format!("string is not UTF-8: {e}"),
        })
    }
}

macro_rules! de_prim {
    ($fn:ident, $t:ty, $visit:ident) => {
        fn $fn<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
            let b = self.read::<{ std::mem::size_of::<$t>() }>(stringify!($t))?;
            visitor.$visit(<$t>::from_le_bytes(b))
        }
    };
}

impl<'de> de::Deserializer<'de> for &mut Deserializer<'de> {
    type Error = CdrError;

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("CDR is not self-describing: the Rust type must give the layout"))
    }
    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        match self.take(1, "bool")?[0] {
            0 => visitor.visit_bool(false),
            1 => visitor.visit_bool(true),
            b => {
                self.pos -= 1;
                Err(self.err(format!("bool byte is {b}, not 0 or 1")))
            }
        }
    }
    de_prim!(deserialize_i8, i8, visit_i8);
    de_prim!(deserialize_i16, i16, visit_i16);
    de_prim!(deserialize_i32, i32, visit_i32);
    de_prim!(deserialize_i64, i64, visit_i64);
    de_prim!(deserialize_u8, u8, visit_u8);
    de_prim!(deserialize_u16, u16, visit_u16);
    de_prim!(deserialize_u32, u32, visit_u32);
    de_prim!(deserialize_u64, u64, visit_u64);
    de_prim!(deserialize_f32, f32, visit_f32);
    de_prim!(deserialize_f64, f64, visit_f64);

    fn deserialize_char<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("a Rust char has no ROS 2 counterpart (use u8)"))
    }
    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_borrowed_str(self.read_str()?)
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_borrowed_str(self.read_str()?)
    }
    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_borrowed_bytes(self.read_bytes()?)
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_borrowed_bytes(self.read_bytes()?)
    }
    fn deserialize_option<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("an Option has no ROS 2 counterpart"))
    }
    fn deserialize_unit<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_unit()
    }
    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_unit()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.read_count("sequence length")?;
        visitor.visit_seq(Elements { de: self, left: n })
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(Elements {
            de: self,
            left: len,
        })
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(Elements {
            de: self,
            left: len,
        })
    }
    fn deserialize_map<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("a map has no ROS 2 counterpart"))
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(Elements {
            de: self,
            left: fields.len(),
        })
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        _v: V,
    ) -> Result<V::Value, CdrError> {
        Err(self.err("an enum has no ROS 2 counterpart"))
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("CDR carries no field names"))
    }
    fn deserialize_ignored_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("CDR cannot skip a value of unknown type"))
    }
    fn is_human_readable(&self) -> bool {
        false
    }
}

struct Elements<'a, 'de> {
    de: &'a mut Deserializer<'de>,
    left: usize,
}

impl<'de> SeqAccess<'de> for Elements<'_, 'de> {
    type Error = CdrError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, CdrError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(&mut *self.de).map(Some).map_err(|mut e| {
            if e.offset == 0 {
                e.offset = self.de.pos;
            }
            e
        })
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.left)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Mixed {
        a: u8,
        b: f64,
        s: String,
        c: u16,
        arr: [f32; 3],
        v: Vec<i32>,
        #[serde(with = "serde_bytes")]
        bytes: Vec<u8>,
        t: bool,
        i: i64,
    }

    fn sample() -> Mixed {
        Mixed {
            a: 7,
            b: -1.5,
            s: "ab".into(),
            c: 0x1234,
            arr: [1.0, 2.0, 3.0],
            v: vec![-1, 2],
            bytes: vec![9, 8, 7],
            t: true,
            i: -3,
        }
    }

    #[test]
    fn layout_by_hand() {
        let bytes = to_vec(&sample()).unwrap();
        let mut want: Vec<u8> = vec![0, 1, 0, 0];
        want.push(7); // body offsets (buffer offset - 4): a at 0
        want.extend([0; 7]); // pad to 8
        want.extend((-1.5f64).to_le_bytes()); // b at 8
        want.extend(3u32.to_le_bytes()); // s len at 16
        want.extend(b"ab\0"); // 20..23
        want.push(0); // pad to 24
        want.extend(0x1234u16.to_le_bytes()); // c at 24
        want.extend([0; 2]); // pad to 28
        for x in [1.0f32, 2.0, 3.0] {
            want.extend(x.to_le_bytes()); // 28..40
        }
        want.extend(2u32.to_le_bytes()); // 40
        want.extend((-1i32).to_le_bytes());
        want.extend(2i32.to_le_bytes()); // ..52
        want.extend(3u32.to_le_bytes()); // 52
        want.extend([9, 8, 7]); // 56..59
        want.push(1); // t at 59
        want.extend([0; 4]); // pad to 64
        want.extend((-3i64).to_le_bytes()); // i at 64
        assert_eq!(bytes, want);
        assert_eq!(from_slice::<Mixed>(&bytes).unwrap(), sample());
    }

    #[test]
    fn big_endian_reads() {
        #[derive(Debug, PartialEq, Deserialize)]
        struct P {
            a: u16,
            b: u32,
        }
        let bytes = [0, 0, 0, 0, 0x12, 0x34, 0, 0, 0, 0, 0, 5];
        assert_eq!(from_slice::<P>(&bytes).unwrap(), P { a: 0x1234, b: 5 });
    }

    #[test]
    fn every_truncation_fails_cleanly() {
        let bytes = to_vec(&sample()).unwrap();
        for n in 0..bytes.len() {
            let e = from_slice::<Mixed>(&bytes[..n]).unwrap_err();
            assert!(e.offset <= n, "{e}");
        }
    }

    #[test]
    fn corrupt_lengths_are_refused_without_allocating() {
        let mut bytes = to_vec(&sample()).unwrap();
        // The string's length sits at body offset 16, buffer offset 20.
        bytes[20..24].copy_from_slice(&u32::MAX.to_le_bytes());
        let e = from_slice::<Mixed>(&bytes).unwrap_err();
        assert!(e.reason.contains("corrupt length"), "{e}");
        assert_eq!(e.offset, 24);
    }

    #[test]
    fn a_string_one_byte_too_long_is_refused_not_kept_with_its_nul() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct S {
            s: String,
            n: u8,
            m: u8,
            k: u8,
        }
        let mut bytes = to_vec(&S {
            s: "ab".into(),
            n: 0,
            m: 0,
            k: 0,
        })
        .unwrap();
        // Length 3 ("ab" + NUL) at buffer offset 4; one too long swallows the next byte (0).
        bytes[4..8].copy_from_slice(&4u32.to_le_bytes());
        let e = from_slice_prefix::<S>(&bytes).unwrap_err();
        assert!(e.reason.contains("NUL byte at position 2"), "{e}");
        assert!(e.reason.contains("1 too long"), "{e}");
        assert_eq!(e.offset, 4);
    }

    #[test]
    fn trailing_bytes_and_bad_header() {
        let mut bytes = to_vec(&sample()).unwrap();
        bytes.extend([0; 3]);
        from_slice::<Mixed>(&bytes).unwrap();
        bytes.push(0);
        assert!(from_slice::<Mixed>(&bytes)
            .unwrap_err()
            .reason
            .contains("left over"));
        assert!(from_slice::<Mixed>(&[1, 2, 0, 0, 0])
            .unwrap_err()
            .reason
            .contains("encapsulation"));
    }
}
