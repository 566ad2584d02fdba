//! Sample values of message types for tests (here and downstream, e.g. transport tests): every
//! field set to a distinct non-trivial value through serde, so a sample exercises every field of
//! a type without hand-written constructors.

use serde::de::{self, DeserializeSeed, SeqAccess, Visitor};

use super::cdr::CdrError;

/// A value of `T` with every field set to a distinct non-trivial value (sequences of two
/// elements, strings of varying length, byte arrays of odd length), for round-trip tests.
///
/// # Errors
///
/// A [`CdrError`] if `T` has a serde shape message types never have (an `Option`, an enum, a
/// map, a `char`, a unit or newtype struct): the message types in [`super::types`] are plain
/// structs of primitives, strings, sequences and arrays, and always succeed.
pub fn sample<T: de::DeserializeOwned>() -> Result<T, CdrError> {
    let mut n = 0u32;
    T::deserialize(Sampler { n: &mut n })
}

struct Sampler<'a> {
    n: &'a mut u32,
}

impl Sampler<'_> {
    fn next(&mut self) -> u32 {
        *self.n += 1;
        *self.n
    }
}

struct SampleItems<'a> {
    n: &'a mut u32,
    left: usize,
}

impl<'de> SeqAccess<'de> for SampleItems<'_> {
    type Error = CdrError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, CdrError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(Sampler { n: &mut *self.n }).map(Some)
    }
}

macro_rules! sample_num {
    ($fn:ident, $visit:ident, $t:ty) => {
        fn $fn<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
            let n = self.next();
            visitor.$visit((n % 100) as $t)
        }
    };
}

impl<'de> de::Deserializer<'de> for Sampler<'_> {
    type Error = CdrError;
    fn deserialize_bool<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.next();
        visitor.visit_bool(n % 2 == 1)
    }
    sample_num!(deserialize_i8, visit_i8, i8);
    sample_num!(deserialize_i16, visit_i16, i16);
    sample_num!(deserialize_i32, visit_i32, i32);
    sample_num!(deserialize_i64, visit_i64, i64);
    sample_num!(deserialize_u8, visit_u8, u8);
    sample_num!(deserialize_u16, visit_u16, u16);
    sample_num!(deserialize_u32, visit_u32, u32);
    sample_num!(deserialize_u64, visit_u64, u64);
    fn deserialize_f32<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.next();
        visitor.visit_f32(n as f32 * 0.25 - 3.0)
    }
    fn deserialize_f64<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.next();
        visitor.visit_f64(f64::from(n) * 0.125 - 7.0)
    }
    fn deserialize_str<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.next();
        visitor.visit_string("s".repeat(n as usize % 7))
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        self.deserialize_str(visitor)
    }
    fn deserialize_bytes<V: Visitor<'de>>(mut self, visitor: V) -> Result<V::Value, CdrError> {
        let n = self.next();
        visitor.visit_byte_buf((0..(n % 5 + 1) as u8).collect())
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        self.deserialize_bytes(visitor)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, CdrError> {
        visitor.visit_seq(SampleItems { n: self.n, left: 2 })
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(SampleItems {
            n: self.n,
            left: len,
        })
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, CdrError> {
        visitor.visit_seq(SampleItems {
            n: self.n,
            left: fields.len(),
        })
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
