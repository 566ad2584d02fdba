//! iceoryx2 ingestion of pointmaps and images for the node on one host (DESIGN §2, §4): a
//! 512×288 pair pointmap is ≈ 4.7 MB, too large for RustDDS, so on the same host pair
//! pointmaps (and, when configured, images) travel through iceoryx2 shared memory while
//! keypoints stay on DDS.
//!
//! - [`layout`]: the payload layout and its pure encoder and decoder (no I/O). A payload carries
//!   everything the DDS `hsfm_msgs/msg/PairPointmap` or `sensor_msgs/msg/Image` carries, so a
//!   decoded sample is exactly the [`crate::pipeline::InputMessage`] the DDS path would produce
//!   and goes through the same validation in [`crate::pipeline::Ingest`].
//! - [`transport`]: publisher and subscriber on iceoryx2 publish–subscribe services with a
//!   dynamic `[u8]` slice payload, each paired with an iceoryx2 event service of the same name
//!   whose notifications wake the subscriber side's WaitSet (nothing busy-polls), and the
//!   ingestion thread of the node.
//!
//! # Payload layout (version 1)
//!
//! All integers and floats little-endian; offsets in bytes from the start of the payload.
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `b"HSFMSHM1"` |
//! | 8 | 2 | `u16` layout version = 1 |
//! | 10 | 2 | `u16` kind: 1 = pair pointmap (`hsfm_msgs/msg/PairPointmap`), 2 = image (`sensor_msgs/msg/Image`) |
//! | 12 | 4 | `u32` payload length in bytes, this header included |
//! | 16 | 4 | `i32` `header.stamp.sec` of the ROS message it replaces |
//! | 20 | 4 | `u32` `header.stamp.nanosec` |
//! | 24 | 4 | `u32` width (pixels) |
//! | 28 | 4 | `u32` height (pixels) |
//! | 32 | … | strings, each a `u16` byte length then UTF-8 bytes (no terminator): pair: `header.frame_id`, `camera_i`, `camera_j`; image: `header.frame_id`, the camera id, `encoding` |
//! | … | 0–3 | zero padding to a multiple of 4 bytes (the arrays below are 4-byte aligned) |
//!
//! Then, for a pair pointmap (N = width × height):
//!
//! | size | field |
//! |---|---|
//! | 16 | `crop`: 4 × `f32` (sx, sy, ox, oy) |
//! | 12 N | `pts_i`: N × 3 `f32`, row-major (x, y, z) |
//! | 12 N | `pts_j`: N × 3 `f32` |
//! | 4 N | `conf_i`: N `f32` |
//! | 4 N | `conf_j`: N `f32` |
//!
//! and for an image:
//!
//! | size | field |
//! |---|---|
//! | 1 | `u8` `is_bigendian` |
//! | 3 | zero padding |
//! | 4 | `u32` `step` (bytes per row) |
//! | step × height | `data` |
//!
//! The array lengths follow from width and height, so a payload whose length does not match
//! them is refused ([`ShmError::Shape`]); a 512×288 pair is 32 + strings + 16 + 32 × 147 456
//! ≈ 4.72 MB ([`pair_payload_len`]).

pub mod layout;
pub mod transport;

pub use layout::{
    decode, decode_input, encode_image, encode_pointmap, pair_payload_len, ShmKind, ShmMessage,
    LAYOUT_VERSION, MAGIC,
};
pub use transport::{spawn_ingestion, Ingestion, ShmPublisher, ShmSample, ShmStream};

/// What goes wrong encoding, decoding or moving a payload. Each message names the iceoryx2
/// service (or the message field) and what was expected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShmError {
    /// The payload ends before a field it must hold.
    #[error(
        "iceoryx2 service `{service}`: payload truncated: {field} needs {need} bytes, the \
         payload has {have}"
    )]
    Truncated {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The field being read.
        field: String,
        /// Bytes the field needs, counted from the payload's start.
        need: usize,
        /// Bytes the payload has.
        have: usize,
    },
    /// Not an hsfm payload.
    #[error(
        "iceoryx2 service `{service}`: payload starts with {found:02x?}, not the magic \
         \"HSFMSHM1\": the publisher does not write the hsfm payload layout"
    )]
    BadMagic {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The payload's first bytes (at most 8).
        found: Vec<u8>,
    },
    /// A layout version this build does not read.
    #[error(
        "iceoryx2 service `{service}`: payload layout version {found}, this build reads \
         version {supported}: publisher and node are from different hsfm versions"
    )]
    Version {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The payload's layout version.
        found: u16,
        /// The layout version this build reads ([`LAYOUT_VERSION`]).
        supported: u16,
    },
    /// The payload's kind is not what the service carries.
    #[error("iceoryx2 service `{service}`: payload kind {found}, expected {expected}")]
    Kind {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The payload's kind.
        found: String,
        /// The kind the service carries.
        expected: String,
    },
    /// Array lengths that do not match width and height.
    #[error("iceoryx2 service `{service}`: {field}: expected {expected}, found {found}")]
    Shape {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The array field, e.g. `pts_i`.
        field: String,
        /// The length width and height call for.
        expected: String,
        /// The length found.
        found: String,
    },
    /// A string field that is not UTF-8.
    #[error("iceoryx2 service `{service}`: field {field} is not valid UTF-8")]
    Utf8 {
        /// The iceoryx2 service the payload came from.
        service: String,
        /// The string field.
        field: String,
    },
    /// An image whose camera id is not the service's camera.
    #[error(
        "iceoryx2 service `{service}`: image of camera `{found}`, but the service carries \
         camera `{expected}`'s images"
    )]
    Camera {
        /// The iceoryx2 service the image came from.
        service: String,
        /// The camera whose images the service carries.
        expected: String,
        /// The camera id in the image.
        found: String,
    },
    /// A ROS message that the layout cannot carry (arrays not matching width × height, a string
    /// longer than 65 535 bytes, a payload over 4 GiB).
    #[error("cannot encode {message} for iceoryx2: {field}: {reason}")]
    Encode {
        /// The message being encoded (its type name).
        message: String,
        /// The field that does not fit.
        field: String,
        /// Why it does not fit.
        reason: String,
    },
    /// A service name that iceoryx2 refuses.
    #[error("iceoryx2 service name `{name}`: {reason}")]
    ServiceName {
        /// The service name.
        name: String,
        /// iceoryx2's reason.
        reason: String,
    },
    /// iceoryx2 itself failed (creating a node, service or port, loaning, sending, receiving).
    #[error("iceoryx2 service `{service}`: {what}: {reason}")]
    Iceoryx2 {
        /// The iceoryx2 service.
        service: String,
        /// The operation that failed (e.g. `opening the event service`).
        what: String,
        /// iceoryx2's error, debug-formatted.
        reason: String,
    },
}
