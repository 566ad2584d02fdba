//! ROS 2 messages: Rust types of every message the crate uses ([`types`]), CDR encoding through
//! serde and `cdr-encoding` ([`cdr`]), and their `.msg` definitions and `ros2msg` schema texts
//! ([`definition`]), embedded from `msg/` (the single source of truth; a test checks every Rust
//! type's field names, types and order against its `.msg` file). [`convert`] maps the wire types
//! to and from the solver's [`crate::observation`] types, validating shapes and values.
//!
//! Names: a type is known as `pkg/msg/Type` in bags ([`RosMessage::TYPE_NAME`]) and as
//! `pkg::msg::dds_::Type_` on DDS ([`dds_type_name`]).

pub mod cdr;
pub mod convert;
pub mod definition;
#[cfg(test)]
mod reflect;
pub mod sample;
pub mod types;

pub use types::{
    builtin_interfaces, diagnostic_msgs, geometry_msgs, hsfm_msgs, sensor_msgs, std_msgs, tf2_msgs,
    visualization_msgs,
};

use serde::de::DeserializeOwned;
use serde::Serialize;

/// Errors of message definitions, encoding, decoding and conversion.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MsgError {
    /// A type name the crate has no `.msg` definition for.
    #[error("unknown message type `{0}` (known: the .msg files under msg/ and msg/std/)")]
    UnknownType(String),
    /// A `.msg` file that does not parse.
    #[error("{package}: .msg line {line} `{text}`: {reason}")]
    MsgSyntax {
        /// The package of the `.msg` file, e.g. `hsfm_msgs`.
        package: String,
        /// Line number in the file, from 1.
        line: usize,
        /// The line as written.
        text: String,
        /// What does not parse.
        reason: String,
    },
    /// A message that could not be encoded.
    #[error("encoding {type_name} as CDR: {source}")]
    Encode {
        /// `pkg/msg/Type` of the message.
        type_name: &'static str,
        /// The CDR encoder's error.
        source: cdr::CdrError,
    },
    /// A message that could not be decoded as the expected type.
    #[error("decoding {type_name} from {len} bytes of CDR: {source}")]
    Decode {
        /// `pkg/msg/Type` expected.
        type_name: &'static str,
        /// Bytes of the message (encapsulation header included).
        len: usize,
        /// The CDR decoder's error.
        source: cdr::CdrError,
    },
    /// A message read from a bag that does not decode as its topic's type.
    #[error(
        "topic {topic} ({type_name}): field `CDR`: {len}-byte message at log time {log_time} \
         does not decode: {source}"
    )]
    Undecodable {
        /// The topic.
        topic: String,
        /// `pkg/msg/Type` expected.
        type_name: &'static str,
        /// Bytes of the message (encapsulation header included).
        len: usize,
        /// The message's log time, nanoseconds.
        log_time: u64,
        /// The CDR decoder's error.
        source: cdr::CdrError,
    },
    /// A message on a topic whose type is not the one the reader expects.
    #[error("topic {topic}: message type is {found}, expected {expected}")]
    WrongType {
        /// The topic.
        topic: String,
        /// `pkg/msg/Type` the reader expects.
        expected: &'static str,
        /// The type the topic carries.
        found: String,
        /// When the type's name is right but its definition is not this build's: how they
        /// differ (boxed: the error stays small).
        #[source]
        definition: Option<Box<definition::SchemaMismatch>>,
    },
    /// A field whose value or length does not fit its documented shape.
    #[error("{context}: field `{field}`: {problem}")]
    Invalid {
        /// What was being converted, e.g. `topic /cam0/pointmaps (hsfm_msgs/msg/PairPointmap)`.
        context: String,
        /// The field, e.g. `pts_i` or `people[2].bbox`.
        field: String,
        /// What is wrong with its value or length.
        problem: String,
    },
}

/// A ROS 2 message type with a `.msg` definition embedded in the crate.
pub trait RosMessage: Serialize + DeserializeOwned + 'static {
    /// `pkg/msg/Type`: the name rosbag2 writes as schema name and topic type.
    const TYPE_NAME: &'static str;

    /// `pkg::msg::dds_::Type_`: the DDS type name.
    fn dds_type_name() -> String {
        dds_type_name(Self::TYPE_NAME)
    }

    /// The `ros2msg` schema text with every nested definition, as written into bags.
    fn schema_text() -> Result<&'static str, MsgError> {
        definition::schema_text(Self::TYPE_NAME)
    }
}

/// `pkg/msg/Type` → `pkg::msg::dds_::Type_`.
pub fn dds_type_name(type_name: &str) -> String {
    match definition::split_type_name(type_name) {
        Some((pkg, name)) => format!("{pkg}::msg::dds_::{name}_"),
        None => type_name.to_string(),
    }
}

/// Encodes a message as little-endian CDR with its encapsulation header (`00 01 00 00`).
pub fn encode<T: RosMessage>(msg: &T) -> Result<Vec<u8>, MsgError> {
    cdr::to_vec(msg).map_err(|source| MsgError::Encode {
        type_name: T::TYPE_NAME,
        source,
    })
}

/// Decodes a CDR message (encapsulation header included).
pub fn decode<T: RosMessage>(bytes: &[u8]) -> Result<T, MsgError> {
    cdr::from_slice(bytes).map_err(|source| MsgError::Decode {
        type_name: T::TYPE_NAME,
        len: bytes.len(),
        source,
    })
}

/// Calls `$m!(Type)` for every message type of [`types`]; used by the tests.
#[macro_export]
#[doc(hidden)]
macro_rules! for_each_message_type {
    ($m:ident) => {
        $m!($crate::msgs::builtin_interfaces::Time);
        $m!($crate::msgs::builtin_interfaces::Duration);
        $m!($crate::msgs::std_msgs::Header);
        $m!($crate::msgs::std_msgs::ColorRGBA);
        $m!($crate::msgs::geometry_msgs::Point);
        $m!($crate::msgs::geometry_msgs::Quaternion);
        $m!($crate::msgs::geometry_msgs::Pose);
        $m!($crate::msgs::geometry_msgs::PoseArray);
        $m!($crate::msgs::geometry_msgs::Vector3);
        $m!($crate::msgs::geometry_msgs::Transform);
        $m!($crate::msgs::geometry_msgs::TransformStamped);
        $m!($crate::msgs::tf2_msgs::TFMessage);
        $m!($crate::msgs::sensor_msgs::Image);
        $m!($crate::msgs::sensor_msgs::CompressedImage);
        $m!($crate::msgs::sensor_msgs::RegionOfInterest);
        $m!($crate::msgs::sensor_msgs::CameraInfo);
        $m!($crate::msgs::sensor_msgs::PointField);
        $m!($crate::msgs::sensor_msgs::PointCloud2);
        $m!($crate::msgs::visualization_msgs::UVCoordinate);
        $m!($crate::msgs::visualization_msgs::MeshFile);
        $m!($crate::msgs::visualization_msgs::Marker);
        $m!($crate::msgs::visualization_msgs::MarkerArray);
        $m!($crate::msgs::diagnostic_msgs::KeyValue);
        $m!($crate::msgs::diagnostic_msgs::DiagnosticStatus);
        $m!($crate::msgs::diagnostic_msgs::DiagnosticArray);
        $m!($crate::msgs::hsfm_msgs::PersonObservation);
        $m!($crate::msgs::hsfm_msgs::HumanObservations);
        $m!($crate::msgs::hsfm_msgs::PairPointmap);
        $m!($crate::msgs::hsfm_msgs::SmplxBody);
        $m!($crate::msgs::hsfm_msgs::SmplxBodies);
        $m!($crate::msgs::hsfm_msgs::CameraEstimate);
        $m!($crate::msgs::hsfm_msgs::RigEstimate);
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dds_names() {
        assert_eq!(
            sensor_msgs::Image::dds_type_name(),
            "sensor_msgs::msg::dds_::Image_"
        );
        assert_eq!(
            dds_type_name("hsfm_msgs/msg/PairPointmap"),
            "hsfm_msgs::msg::dds_::PairPointmap_"
        );
    }

    #[test]
    fn every_rust_type_has_a_definition_and_every_definition_a_type() {
        let mut names = Vec::new();
        macro_rules! collect {
            ($t:ty) => {
                names.push(<$t as RosMessage>::TYPE_NAME);
                <$t as RosMessage>::schema_text().unwrap();
            };
        }
        crate::for_each_message_type!(collect);
        for f in definition::MSG_FILES {
            assert!(
                names.contains(&f.full_name().as_str()),
                "{} has no Rust type",
                f.full_name()
            );
        }
        assert_eq!(names.len(), definition::MSG_FILES.len());
    }

    #[test]
    fn wrong_type_decoding_fails() {
        let img = sensor_msgs::Image {
            encoding: "rgb8".into(),
            width: 2,
            height: 1,
            step: 6,
            data: vec![1, 2, 3, 4, 5, 6],
            ..Default::default()
        };
        let bytes = encode(&img).unwrap();
        let e = decode::<hsfm_msgs::PairPointmap>(&bytes).unwrap_err();
        assert!(e.to_string().contains("hsfm_msgs/msg/PairPointmap"), "{e}");
    }
}
