//! CDR (XCDR1, as ROS 2 uses it) through serde, for messages whose Rust types mirror their
//! `.msg` definitions field by field: the `cdr-encoding` crate's serializer and deserializer
//! behind a shim that checks what ROS 2 requires and says where a message went wrong.
//!
//! Layout: a 4-byte encapsulation header (`00 01 00 00` little-endian, `00 00 00 00` big-endian;
//! written little-endian, read either), then the body. Primitives are aligned to their own size
//! counted from the end of the header; `bool` is one byte; strings are a u32 length including
//! the NUL terminator, the bytes and the NUL; sequences (`T[]`, `Vec<T>`) and `uint8[]`
//! (`serde_bytes`) are a u32 count and the elements; fixed arrays (`[T; N]`), tuples and structs
//! are their elements with no prefix. Options, enums and maps have no ROS 2 counterpart and are
//! refused.
//!
//! `cdr-encoding` does the encoding: every primitive's bytes in the buffer's byte order and the
//! alignment padding before it (it counts alignment from the first byte it writes or reads, and
//! is given the body, after the header), the framing of strings and byte sequences, the u32
//! count before a sequence's elements, and bounds on every read (it never reads past the slice
//! it is given and borrows byte sequences from it).
//!
//! The shim adds what ROS 2 messages and hostile input need, and `cdr-encoding` does not do:
//! - the encapsulation header: written little-endian; read, choosing `cdr-encoding`'s
//!   little- or big-endian deserializer;
//! - errors that say where and what: the byte offset (from the start of the buffer, header
//!   included), the field's path (`people[2].bbox[1]`), and what was expected there (a `u32`,
//!   a string length, alignment padding), with `cdr-encoding`'s error or the UTF-8 error as
//!   their source; `cdr-encoding` alone says "unexpected end of input";
//! - lengths never trusted: every count is checked against the bytes left before anything is
//!   visited or allocated, and a count that cannot fit is named a corrupt length;
//! - strict strings: a length of at least 1 whose last byte is the NUL terminator and no other
//!   byte is NUL, and UTF-8 (`cdr-encoding` accepts a missing terminator with a logged warning);
//!   a string is read framed as the byte sequence it is laid out as, and checked here;
//! - on writing, lengths beyond CDR's u32 and strings holding a NUL byte are refused
//!   (`cdr-encoding` would truncate the length, or write a string no peer reads back);
//! - shapes without a ROS 2 counterpart are refused: Options, enums, maps and Rust `char`s
//!   (`cdr-encoding` encodes them as a u32 discriminant or code point);
//! - whole messages: [`from_slice`] refuses more than 3 bytes left over after the message, and
//!   [`from_slice_prefix`] decodes the leading fields only.

use std::cell::Cell;
use std::fmt;
use std::io;
use std::sync::Arc;

use byteorder::{BigEndian, ByteOrder, LittleEndian};
use cdr_encoding::{CdrDeserializer, CdrSerializer};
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
    pub reason: Box<str>,
    /// The field and the error beneath ([`CdrError::field`], [`CdrError::cause`]). Boxed, as
    /// the reason is: the error stays four words, and so do the `Result`s it travels in.
    context: Option<Box<Context>>,
}

#[derive(Debug, Clone, PartialEq, Default)]
struct Context {
    field: String,
    source: Option<CdrSource>,
}

/// The error beneath a [`CdrError`].
#[derive(Debug, Clone, thiserror::Error)]
pub enum CdrSource {
    /// `cdr-encoding`'s error (in an `Arc`: [`CdrError`] is `Clone`, `cdr-encoding`'s error is
    /// not).
    #[error(transparent)]
    Codec(Arc<cdr_encoding::Error>),
    /// A string's bytes that are not UTF-8.
    #[error(transparent)]
    Utf8(std::str::Utf8Error),
}

impl PartialEq for CdrSource {
    /// UTF-8 errors are equal when they say the same; `cdr-encoding`'s errors (which have no
    /// equality) when they are the same error.
    fn eq(&self, other: &Self) -> bool {
        match (self, other) {
            (CdrSource::Codec(a), CdrSource::Codec(b)) => Arc::ptr_eq(a, b),
            (CdrSource::Utf8(a), CdrSource::Utf8(b)) => a == b,
            _ => false,
        }
    }
}

impl CdrError {
    fn new(offset: usize, reason: impl Into<String>, source: Option<CdrSource>) -> Self {
        CdrError {
            offset,
            reason: reason.into().into_boxed_str(),
            context: source.map(|source| {
                Box::new(Context {
                    field: String::new(),
                    source: Some(source),
                })
            }),
        }
    }

    /// The field it happened in, e.g. `people[2].bbox[1]`; empty for the message as a whole.
    pub fn field(&self) -> &str {
        self.context.as_ref().map_or("", |c| &c.field)
    }

    /// The error beneath, if there is one: `cdr-encoding`'s, or a string's UTF-8 error.
    pub fn cause(&self) -> Option<&CdrSource> {
        self.context.as_ref().and_then(|c| c.source.as_ref())
    }

    /// `self`, one level down: in field `name` of a struct, or element `index` of a sequence,
    /// an array or a tuple. Fills in the offset of errors made without one.
    fn inside(mut self, name: Option<&str>, index: usize, offset: usize) -> Self {
        let outer = name.map_or_else(|| format!("[{index}]"), str::to_string);
        let field = &mut self.context.get_or_insert_with(Box::default).field;
        *field = if field.is_empty() {
            outer
        } else if field.starts_with('[') {
            outer + field
        } else {
            format!("{outer}.{field}")
        };
        if self.offset == 0 {
            self.offset = offset;
        }
        self
    }
}

impl fmt::Display for CdrError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "at byte {}: ", self.offset)?;
        if !self.field().is_empty() {
            write!(f, "field `{}`: ", self.field())?;
        }
        f.write_str(&self.reason)
    }
}

impl std::error::Error for CdrError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        self.cause().map(|s| s as _)
    }
}

impl ser::Error for CdrError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CdrError::new(0, msg.to_string(), None)
    }
}

impl de::Error for CdrError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        CdrError::new(0, msg.to_string(), None)
    }
}

/// Serializes `value` to little-endian CDR, header included.
pub fn to_vec<T: Serialize + ?Sized>(value: &T) -> Result<Vec<u8>, CdrError> {
    let mut out = Vec::with_capacity(256);
    out.extend_from_slice(&CDR_LE_HEADER);
    let written = Cell::new(out.len());
    let mut ser = Serializer {
        inner: CdrSerializer::new(Sink {
            out: &mut out,
            written: &written,
        }),
        written: &written,
    };
    value.serialize(&mut ser)?;
    Ok(out)
}

/// Deserializes a CDR buffer (header included). Up to 3 trailing padding bytes are accepted
/// (some middlewares pad to a multiple of 4); more is an error, which catches most messages
/// decoded as the wrong type.
pub fn from_slice<'de, T: de::Deserialize<'de>>(bytes: &'de [u8]) -> Result<T, CdrError> {
    let (value, pos) = from_slice_prefix(bytes)?;
    let left = bytes.len() - pos;
    if left > 3 {
        return Err(CdrError::new(
            pos,
            format!(
                "{left} bytes left over after the message (wrong message type, or a corrupt \
                 length?)"
            ),
            None,
        ));
    }
    Ok(value)
}

/// Deserializes the leading fields of a CDR buffer (header included) as `T`, bytes after them
/// ignored; returns the value and the offset where it ended. Reads a large message's first
/// fields (stamp, ids) without decoding the rest.
pub fn from_slice_prefix<'de, T: de::Deserialize<'de>>(
    bytes: &'de [u8],
) -> Result<(T, usize), CdrError> {
    let Some((header, body)) = bytes.split_first_chunk::<HEADER_LEN>() else {
        return Err(CdrError::new(
            0,
            format!(
                "{} bytes: too short for the 4-byte CDR encapsulation header",
                bytes.len()
            ),
            None,
        ));
    };
    match (header[0], header[1]) {
        (0x00, 0x01) => decode_body::<T, LittleEndian>(body),
        (0x00, 0x00) => decode_body::<T, BigEndian>(body),
        (a, b) => Err(CdrError::new(
            0,
            format!("encapsulation {a:02x} {b:02x} is not plain CDR (expected 00 01 or 00 00)"),
            None,
        )),
    }
}

fn decode_body<'de, T: de::Deserialize<'de>, BO: ByteOrder>(
    body: &'de [u8],
) -> Result<(T, usize), CdrError> {
    let mut de = Deserializer {
        body,
        inner: CdrDeserializer::<BO>::new(body),
    };
    let value = T::deserialize(&mut de).map_err(|mut e| {
        if e.offset == 0 {
            e.offset = de.pos();
        }
        e
    })?;
    Ok((value, de.pos()))
}

/// The `io::Write` `cdr-encoding` writes into: the output buffer, with its length kept where
/// the shim reads it for error offsets.
struct Sink<'a> {
    out: &'a mut Vec<u8>,
    written: &'a Cell<usize>,
}

impl io::Write for Sink<'_> {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.out.extend_from_slice(buf);
        self.written.set(self.out.len());
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

struct Serializer<'a> {
    inner: CdrSerializer<Sink<'a>, LittleEndian>,
    /// Bytes in the buffer, header included.
    written: &'a Cell<usize>,
}

impl Serializer<'_> {
    fn err(&self, reason: impl Into<String>) -> CdrError {
        CdrError::new(self.written.get(), reason, None)
    }

    fn codec(&self, e: cdr_encoding::Error) -> CdrError {
        CdrError::new(
            self.written.get(),
            e.to_string(),
            Some(CdrSource::Codec(Arc::new(e))),
        )
    }

    fn len_u32(&self, len: usize) -> Result<u32, CdrError> {
        u32::try_from(len).map_err(|_| self.err(format!("length {len} does not fit CDR's u32")))
    }

    fn refuse(&self, what: &str) -> CdrError {
        self.err(format!("{what} has no ROS 2 message counterpart"))
    }
}

macro_rules! ser_prim {
    ($($fn:ident: $t:ty),*) => {$(
        fn $fn(self, v: $t) -> Result<(), CdrError> {
            ser::Serializer::$fn(&mut self.inner, v).map_err(|e| self.codec(e))
        }
    )*};
}

impl<'s, 'a> ser::Serializer for &'s mut Serializer<'a> {
    type Ok = ();
    type Error = CdrError;
    type SerializeSeq = Compound<'s, 'a>;
    type SerializeTuple = Compound<'s, 'a>;
    type SerializeTupleStruct = Compound<'s, 'a>;
    type SerializeTupleVariant = ser::Impossible<(), CdrError>;
    type SerializeMap = ser::Impossible<(), CdrError>;
    type SerializeStruct = Compound<'s, 'a>;
    type SerializeStructVariant = ser::Impossible<(), CdrError>;

    ser_prim!(serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32,
        serialize_i64: i64, serialize_u8: u8, serialize_u16: u16, serialize_u32: u32,
        serialize_u64: u64, serialize_f32: f32, serialize_f64: f64);

    fn serialize_char(self, _v: char) -> Result<(), CdrError> {
        Err(self.refuse("a Rust char (use u8 for ROS char)"))
    }
    fn serialize_str(self, v: &str) -> Result<(), CdrError> {
        if v.as_bytes().contains(&0) {
            return Err(self.err("string contains a NUL byte"));
        }
        self.len_u32(v.len() + 1)?;
        ser::Serializer::serialize_str(&mut self.inner, v).map_err(|e| self.codec(e))
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<(), CdrError> {
        self.len_u32(v.len())?;
        ser::Serializer::serialize_bytes(&mut self.inner, v).map_err(|e| self.codec(e))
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
    fn serialize_seq(self, len: Option<usize>) -> Result<Compound<'s, 'a>, CdrError> {
        let len = len.ok_or_else(|| self.refuse("a sequence of unknown length"))?;
        self.len_u32(len)?;
        ser::Serializer::serialize_seq(&mut self.inner, Some(len))
            .map(|_| ())
            .map_err(|e| self.codec(e))?;
        Ok(Compound {
            ser: self,
            index: 0,
        })
    }
    fn serialize_tuple(self, _len: usize) -> Result<Compound<'s, 'a>, CdrError> {
        Ok(Compound {
            ser: self,
            index: 0,
        })
    }
    fn serialize_tuple_struct(
        self,
        _: &'static str,
        _len: usize,
    ) -> Result<Compound<'s, 'a>, CdrError> {
        Ok(Compound {
            ser: self,
            index: 0,
        })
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
    fn serialize_struct(self, _: &'static str, _len: usize) -> Result<Compound<'s, 'a>, CdrError> {
        Ok(Compound {
            ser: self,
            index: 0,
        })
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
    fn is_human_readable(&self) -> bool {
        false
    }
}

/// The elements of a sequence, array, tuple or struct being written, counted so that an error
/// names the element it happened in.
struct Compound<'s, 'a> {
    ser: &'s mut Serializer<'a>,
    index: usize,
}

impl Compound<'_, '_> {
    fn element<T: Serialize + ?Sized>(
        &mut self,
        name: Option<&str>,
        v: &T,
    ) -> Result<(), CdrError> {
        let index = self.index;
        self.index += 1;
        v.serialize(&mut *self.ser)
            .map_err(|e| e.inside(name, index, self.ser.written.get()))
    }
}

macro_rules! ser_compound {
    ($($tr:ident::$fn:ident),*) => {$(
        impl ser::$tr for Compound<'_, '_> {
            type Ok = ();
            type Error = CdrError;
            fn $fn<T: Serialize + ?Sized>(&mut self, v: &T) -> Result<(), CdrError> {
                self.element(None, v)
            }
            fn end(self) -> Result<(), CdrError> {
                Ok(())
            }
        }
    )*};
}

ser_compound!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field
);

impl ser::SerializeStruct for Compound<'_, '_> {
    type Ok = ();
    type Error = CdrError;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        v: &T,
    ) -> Result<(), CdrError> {
        self.element(Some(key), v)
    }
    fn end(self) -> Result<(), CdrError> {
        Ok(())
    }
}

struct Deserializer<'de, BO> {
    /// The body (the buffer after the header), which `inner` reads.
    body: &'de [u8],
    inner: CdrDeserializer<'de, BO>,
}

impl<'de, BO: ByteOrder> Deserializer<'de, BO> {
    /// The offset in the buffer, header included.
    fn pos(&self) -> usize {
        HEADER_LEN + self.inner.bytes_consumed()
    }

    fn left(&self) -> usize {
        self.body.len() - self.inner.bytes_consumed()
    }

    fn err(&self, reason: impl Into<String>) -> CdrError {
        CdrError::new(self.pos(), reason, None)
    }

    /// Reads a primitive of `size` bytes (`what`, for errors) with `cdr-encoding`.
    fn read<T: de::Deserialize<'de>>(&mut self, size: usize, what: &str) -> Result<T, CdrError> {
        let before = self.inner.bytes_consumed();
        T::deserialize(&mut self.inner).map_err(|e| self.codec(e, before, size, what))
    }

    /// `cdr-encoding`'s error `e` in a read of `size` bytes that started `before` bytes into the
    /// body, explained: `cdr-encoding` skips the alignment padding if it is there, and reads
    /// nothing more when the value is not.
    fn codec(&self, e: cdr_encoding::Error, before: usize, size: usize, what: &str) -> CdrError {
        let mut offset = self.pos();
        let reason = match e {
            cdr_encoding::Error::Eof
                if self.inner.bytes_consumed() == before && !before.is_multiple_of(size) =>
            {
                "message ends inside alignment padding".to_string()
            }
            cdr_encoding::Error::Eof => format!(
                "message ends early: {what} needs {size} bytes, {} left",
                self.left()
            ),
            cdr_encoding::Error::BadBoolean(b) => {
                offset = offset.saturating_sub(1);
                format!("bool byte is {b}, not 0 or 1")
            }
            ref other => other.to_string(),
        };
        CdrError::new(offset, reason, Some(CdrSource::Codec(Arc::new(e))))
    }

    /// A u32 count (`what`, for errors) that the bytes left can hold.
    fn read_count(&mut self, what: &str) -> Result<usize, CdrError> {
        let n = self.read::<u32>(4, what)? as usize;
        let left = self.left();
        if n > left {
            return Err(self.err(format!(
                "{what} of {n} elements cannot fit the {left} bytes left (corrupt length?)"
            )));
        }
        Ok(n)
    }

    /// A u32 count and the bytes it counts (a byte sequence, or a string with its NUL),
    /// borrowed from the buffer; `what` names the count, for errors.
    fn read_framed(&mut self, what: &str) -> Result<&'de [u8], CdrError> {
        let before = self.inner.bytes_consumed();
        <&'de [u8] as de::Deserialize>::deserialize(&mut self.inner).map_err(|e| {
            let after = self.inner.bytes_consumed();
            // Past the count: the bytes it counts are not all there.
            let count = after
                .checked_sub(4)
                .filter(|_| after == before.next_multiple_of(4) + 4)
                .and_then(|at| self.body.get(at..after));
            match (&e, count) {
                (cdr_encoding::Error::Eof, Some(count)) => {
                    let n = BO::read_u32(count);
                    let left = self.left();
                    CdrError::new(
                        self.pos(),
                        format!(
                            "{what} of {n} elements cannot fit the {left} bytes left (corrupt \
                             length?)"
                        ),
                        Some(CdrSource::Codec(Arc::new(e))),
                    )
                }
                _ => self.codec(e, before, 4, what),
            }
        })
    }

    fn read_str(&mut self) -> Result<&'de str, CdrError> {
        let start = self.pos();
        let s = self.read_framed("string length")?;
        let Some((&last, text)) = s.split_last() else {
            return Err(self.err("string length 0 (CDR strings count their NUL terminator)"));
        };
        if last != 0 {
            return Err(CdrError::new(start, "string is not NUL-terminated", None));
        }
        if let Some(k) = text.iter().position(|b| *b == 0) {
            // A string's only NUL is its terminator: one inside means the length is wrong (one
            // too long keeps the terminator and swallows the next byte).
            return Err(CdrError::new(
                start,
                format!(
                    "string of declared length {} holds a NUL byte at position {k}; a CDR \
                     string's only NUL is its terminator (is its length {} too long?)",
                    s.len(),
                    text.len() - k
                ),
                None,
            ));
        }
        std::str::from_utf8(text).map_err(|e| {
            CdrError::new(
                start,
                format!("string is not UTF-8: {e}"),
                Some(CdrSource::Utf8(e)),
            )
        })
    }

    fn elements(
        &mut self,
        names: Option<&'static [&'static str]>,
        len: usize,
    ) -> Elements<'_, 'de, BO> {
        Elements {
            de: self,
            names,
            index: 0,
            len,
        }
    }
}

macro_rules! de_prim {
    ($($fn:ident: $t:ty => $visit:ident),*) => {$(
        fn $fn<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
            let v: $t = self.read(std::mem::size_of::<$t>(), stringify!($t))?;
            visitor.$visit(v)
        }
    )*};
}

impl<'de, BO: ByteOrder> de::Deserializer<'de> for &mut Deserializer<'de, BO> {
    type Error = CdrError;

    fn deserialize_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, CdrError> {
        Err(self.err("CDR is not self-describing: the Rust type must give the layout"))
    }
    de_prim!(deserialize_bool: bool => visit_bool, deserialize_i8: i8 => visit_i8,
        deserialize_i16: i16 => visit_i16, deserialize_i32: i32 => visit_i32,
        deserialize_i64: i64 => visit_i64, deserialize_u8: u8 => visit_u8,
        deserialize_u16: u16 => visit_u16, deserialize_u32: u32 => visit_u32,
        deserialize_u64: u64 => visit_u64, deserialize_f32: f32 => visit_f32,
        deserialize_f64: f64 => visit_f64);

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
        visitor.visit_borrowed_bytes(self.read_framed("byte sequence length")?)
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_borrowed_bytes(self.read_framed("byte sequence length")?)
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
        visitor.visit_seq(self.elements(None, n))
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(self.elements(None, len))
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(self.elements(None, len))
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
        visitor.visit_seq(self.elements(Some(fields), fields.len()))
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

/// The elements of a sequence, array, tuple or struct being read; `names` are a struct's
/// field names, for errors.
struct Elements<'a, 'de, BO> {
    de: &'a mut Deserializer<'de, BO>,
    names: Option<&'static [&'static str]>,
    index: usize,
    len: usize,
}

impl<'de, BO: ByteOrder> SeqAccess<'de> for Elements<'_, 'de, BO> {
    type Error = CdrError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, CdrError> {
        if self.index == self.len {
            return Ok(None);
        }
        let index = self.index;
        self.index += 1;
        let name = self.names.and_then(|names| names.get(index).copied());
        seed.deserialize(&mut *self.de)
            .map(Some)
            .map_err(|e| e.inside(name, index, self.de.pos()))
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.len - self.index)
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

    #[test]
    fn errors_name_the_field_and_keep_their_source() {
        #[derive(Debug, Serialize, Deserialize)]
        struct Inner {
            s: String,
        }
        #[derive(Debug, Serialize, Deserialize)]
        struct Outer {
            n: u8,
            inner: Vec<Inner>,
        }
        let outer = |s: &str| Outer {
            n: 1,
            inner: vec![Inner { s: "a".into() }, Inner { s: s.into() }],
        };
        let e = to_vec(&outer("a\0")).unwrap_err();
        assert_eq!(e.field(), "inner[1].s");
        assert!(
            e.to_string()
                .contains("field `inner[1].s`: string contains a NUL"),
            "{e}"
        );

        // n at 4, the count at 8, "a" at 12..18, padding, "é" (c3 a9) at 20..27.
        let mut bytes = to_vec(&outer("é")).unwrap();
        assert_eq!(bytes[24..27], [0xc3, 0xa9, 0]);
        bytes[25] = 0x28;
        let e = from_slice::<Outer>(&bytes).unwrap_err();
        assert_eq!((e.offset, e.field()), (18, "inner[1].s"));
        assert!(e.reason.starts_with("string is not UTF-8"), "{e}");
        assert!(matches!(e.cause(), Some(CdrSource::Utf8(_))), "{e:?}");
        assert!(std::error::Error::source(&e).is_some());

        let e = from_slice::<Outer>(&bytes[..22]).unwrap_err();
        assert_eq!((e.offset, e.field()), (20, "inner[1].s"));
        assert!(matches!(e.cause(), Some(CdrSource::Codec(_))), "{e:?}");
    }
}
