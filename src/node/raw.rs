//! Raw CDR through ros2-client: the node sends and receives message bytes, and [`crate::msgs`]
//! encodes and decodes them (one CDR implementation for bags and DDS, tested against rosbags).
//!
//! RustDDS strips the 4-byte encapsulation header on receipt and writes its own on sending
//! (little-endian CDR). [`RawCdr`] is the CDR body: it serializes as a tuple of bytes (no length
//! prefix, alignment 1, so the body goes out exactly as given), and [`RawSeed`] reads every byte
//! of a received body back.

use std::fmt;

use serde::de::{DeserializeSeed, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserializer, Serialize, Serializer};

/// The little-endian CDR encapsulation header.
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A CDR message body (encapsulation header not included).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RawCdr(pub Vec<u8>);

impl RawCdr {
    /// From a full CDR message (header included, as [`crate::msgs::encode`] writes it): `None`
    /// when the header is not little-endian plain CDR.
    pub fn from_message(bytes: &[u8]) -> Option<RawCdr> {
        match bytes {
            [0x00, 0x01, _, _, body @ ..] => Some(RawCdr(body.to_vec())),
            _ => None,
        }
    }

    /// The full message with a little-endian header, for [`crate::msgs::decode`] (RustDDS
    /// decodes both byte orders but does not say which one arrived; every ROS 2 vendor on
    /// x86-64 and ARM sends little-endian).
    pub fn to_message(&self) -> Vec<u8> {
        let mut v = Vec::with_capacity(self.0.len() + 4);
        v.extend_from_slice(&CDR_LE_HEADER);
        v.extend_from_slice(&self.0);
        v
    }
}

impl Serialize for RawCdr {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut t = serializer.serialize_tuple(self.0.len())?;
        for b in &self.0 {
            t.serialize_element(b)?;
        }
        t.end()
    }
}

impl<'de> serde::Deserialize<'de> for RawCdr {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<RawCdr, D::Error> {
        RawSeed.deserialize(deserializer)
    }
}

/// Reads a whole CDR body as bytes.
#[derive(Debug, Clone, Copy, Default)]
pub struct RawSeed;

impl<'de> DeserializeSeed<'de> for RawSeed {
    type Value = RawCdr;

    fn deserialize<D: Deserializer<'de>>(self, deserializer: D) -> Result<RawCdr, D::Error> {
        // CDR is not self-describing: ask for a fixed-length tuple longer than any message and
        // stop at the end of the input.
        deserializer.deserialize_tuple(usize::MAX, RawVisitor)
    }
}

struct RawVisitor;

impl<'de> Visitor<'de> for RawVisitor {
    type Value = RawCdr;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("CDR bytes")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawCdr, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
        // The end of the input is the only error reading a single byte can meet.
        while let Ok(Some(b)) = seq.next_element::<u8>() {
            out.push(b);
        }
        Ok(RawCdr(out))
    }
}

#[cfg(test)]
mod tests {
    use std::marker::PhantomData;

    use ros2_client::dds::rustdds::{
        self,
        no_key::{DeserializerAdapter, SerializerAdapter},
        serialization::{CDRDeserializerAdapter, CDRSerializerAdapter, CdrDeserializeSeedDecoder},
        RepresentationIdentifier,
    };

    use super::*;
    use crate::msgs::{self, sample::sample, RosMessage};

    fn through_rustdds(raw: &RawCdr) -> RawCdr {
        let bytes = CDRSerializerAdapter::<RawCdr>::to_bytes(raw).expect("rustdds serializes");
        assert_eq!(
            CDRSerializerAdapter::<RawCdr>::output_encoding(),
            RepresentationIdentifier::CDR_LE
        );
        CDRDeserializerAdapter::<RawCdr>::from_bytes_with(
            &bytes,
            RepresentationIdentifier::CDR_LE,
            CdrDeserializeSeedDecoder::new(RawSeed, PhantomData::<()>),
        )
        .expect("rustdds deserializes")
    }

    #[test]
    fn bodies_cross_rustdds_unchanged() {
        for len in [0usize, 1, 3, 4, 5, 1000, 70_001] {
            let raw = RawCdr((0..len).map(|i| (i * 7 + 3) as u8).collect());
            assert_eq!(through_rustdds(&raw), raw, "{len} bytes");
        }
    }

    #[test]
    fn our_messages_equal_rustdds_own_encoding() {
        // RustDDS's serde CDR encoding of our types is byte-identical to ours, so typed peers
        // and raw bytes agree on the wire.
        macro_rules! check {
            ($t:ty) => {{
                let m: $t = sample::<$t>().unwrap();
                let ours = msgs::encode(&m).unwrap();
                let theirs = CDRSerializerAdapter::<$t>::to_bytes(&m).unwrap();
                assert_eq!(&ours[4..], &theirs[..], "{}", <$t as RosMessage>::TYPE_NAME);
                let raw = RawCdr::from_message(&ours).unwrap();
                let back = through_rustdds(&raw);
                let decoded: $t = msgs::decode(&back.to_message()).unwrap();
                assert_eq!(decoded, m, "{}", <$t as RosMessage>::TYPE_NAME);
            }};
        }
        crate::for_each_message_type!(check);
        let _ = rustdds::GUID::GUID_UNKNOWN;
    }

    #[test]
    fn headers() {
        assert_eq!(
            RawCdr::from_message(&[0, 1, 0, 0, 9]),
            Some(RawCdr(vec![9]))
        );
        assert_eq!(RawCdr::from_message(&[0, 0, 0, 0, 9]), None);
        assert_eq!(RawCdr::from_message(&[0, 1]), None);
        assert_eq!(RawCdr(vec![5]).to_message(), [0, 1, 0, 0, 5]);
    }
}
