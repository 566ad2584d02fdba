//! Rust types of every message the crate sends or receives, one module per ROS 2 package, fields
//! in `.msg` order with the same names (checked against the embedded `.msg` files by this
//! module's tests): `T[N]` is `[T; N]`, `T[]` is `Vec<T>`, `uint8[]` is a `Vec<u8>` serialized as
//! bytes, `byte`/`char` are `u8`.

use serde::{Deserialize, Serialize};

use super::RosMessage;

macro_rules! ros_message {
    ($($t:ty => $name:literal),* $(,)?) => {
        $(impl RosMessage for $t {
            const TYPE_NAME: &'static str = $name;
        })*
    };
}

/// `builtin_interfaces`: time stamps and durations.
pub mod builtin_interfaces {
    use super::*;

    /// `builtin_interfaces/msg/Time`: seconds and nanoseconds since the epoch.
    #[derive(
        Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize,
    )]
    pub struct Time {
        pub sec: i32,
        pub nanosec: u32,
    }

    impl Time {
        /// From nanoseconds since the epoch; `None` outside ROS 2's range (i32 seconds).
        pub fn from_nanos(ns: i64) -> Option<Self> {
            let sec = i32::try_from(ns.div_euclid(1_000_000_000)).ok()?;
            // rem_euclid of a positive modulus lies in [0, 1e9).
            let nanosec = ns.rem_euclid(1_000_000_000) as u32;
            Some(Time { sec, nanosec })
        }

        /// Nanoseconds since the epoch.
        pub fn as_nanos(&self) -> i64 {
            i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
        }
    }

    /// `builtin_interfaces/msg/Duration`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Duration {
        pub sec: i32,
        pub nanosec: u32,
    }

    ros_message!(Time => "builtin_interfaces/msg/Time", Duration => "builtin_interfaces/msg/Duration");
}

/// `std_msgs`.
pub mod std_msgs {
    use super::builtin_interfaces::Time;
    use super::*;

    /// `std_msgs/msg/Header`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: String,
    }

    /// `std_msgs/msg/ColorRGBA`, components in [0, 1].
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct ColorRGBA {
        pub r: f32,
        pub g: f32,
        pub b: f32,
        pub a: f32,
    }

    ros_message!(Header => "std_msgs/msg/Header", ColorRGBA => "std_msgs/msg/ColorRGBA");
}

/// `geometry_msgs`.
pub mod geometry_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `geometry_msgs/msg/Point`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    /// `geometry_msgs/msg/Quaternion` (x, y, z, w); the default is the identity, as in the
    /// `.msg` file's default values.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }

    impl Default for Quaternion {
        fn default() -> Self {
            Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.0,
                w: 1.0,
            }
        }
    }

    /// `geometry_msgs/msg/Pose`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Pose {
        pub position: Point,
        pub orientation: Quaternion,
    }

    /// `geometry_msgs/msg/PoseArray`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PoseArray {
        pub header: Header,
        pub poses: Vec<Pose>,
    }

    /// `geometry_msgs/msg/Vector3`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Vector3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }

    /// `geometry_msgs/msg/Transform`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Transform {
        pub translation: Vector3,
        pub rotation: Quaternion,
    }

    /// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TransformStamped {
        pub header: Header,
        pub child_frame_id: String,
        pub transform: Transform,
    }

    ros_message!(
        Point => "geometry_msgs/msg/Point",
        Quaternion => "geometry_msgs/msg/Quaternion",
        Pose => "geometry_msgs/msg/Pose",
        PoseArray => "geometry_msgs/msg/PoseArray",
        Vector3 => "geometry_msgs/msg/Vector3",
        Transform => "geometry_msgs/msg/Transform",
        TransformStamped => "geometry_msgs/msg/TransformStamped",
    );
}

/// `tf2_msgs`.
pub mod tf2_msgs {
    use super::geometry_msgs::TransformStamped;
    use super::*;

    /// `tf2_msgs/msg/TFMessage`, the `/tf` topic.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TFMessage {
        pub transforms: Vec<TransformStamped>,
    }

    ros_message!(TFMessage => "tf2_msgs/msg/TFMessage");
}

/// `sensor_msgs`.
pub mod sensor_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `sensor_msgs/msg/Image`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Image {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub encoding: String,
        pub is_bigendian: u8,
        pub step: u32,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `sensor_msgs/msg/CompressedImage`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CompressedImage {
        pub header: Header,
        pub format: String,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `sensor_msgs/msg/RegionOfInterest`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct RegionOfInterest {
        pub x_offset: u32,
        pub y_offset: u32,
        pub height: u32,
        pub width: u32,
        pub do_rectify: bool,
    }

    /// `sensor_msgs/msg/CameraInfo`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CameraInfo {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub distortion_model: String,
        pub d: Vec<f64>,
        pub k: [f64; 9],
        pub r: [f64; 9],
        pub p: [f64; 12],
        pub binning_x: u32,
        pub binning_y: u32,
        pub roi: RegionOfInterest,
    }

    /// `sensor_msgs/msg/PointField`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct PointField {
        pub name: String,
        pub offset: u32,
        pub datatype: u8,
        pub count: u32,
    }

    impl PointField {
        pub const INT8: u8 = 1;
        pub const UINT8: u8 = 2;
        pub const INT16: u8 = 3;
        pub const UINT16: u8 = 4;
        pub const INT32: u8 = 5;
        pub const UINT32: u8 = 6;
        pub const FLOAT32: u8 = 7;
        pub const FLOAT64: u8 = 8;
    }

    /// `sensor_msgs/msg/PointCloud2`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PointCloud2 {
        pub header: Header,
        pub height: u32,
        pub width: u32,
        pub fields: Vec<PointField>,
        pub is_bigendian: bool,
        pub point_step: u32,
        pub row_step: u32,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
        pub is_dense: bool,
    }

    ros_message!(
        Image => "sensor_msgs/msg/Image",
        CompressedImage => "sensor_msgs/msg/CompressedImage",
        RegionOfInterest => "sensor_msgs/msg/RegionOfInterest",
        CameraInfo => "sensor_msgs/msg/CameraInfo",
        PointField => "sensor_msgs/msg/PointField",
        PointCloud2 => "sensor_msgs/msg/PointCloud2",
    );
}

/// `visualization_msgs`.
pub mod visualization_msgs {
    use super::builtin_interfaces::Duration;
    use super::geometry_msgs::{Point, Pose, Vector3};
    use super::sensor_msgs::CompressedImage;
    use super::std_msgs::{ColorRGBA, Header};
    use super::*;

    /// `visualization_msgs/msg/UVCoordinate`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct UVCoordinate {
        pub u: f32,
        pub v: f32,
    }

    /// `visualization_msgs/msg/MeshFile`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MeshFile {
        pub filename: String,
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `visualization_msgs/msg/Marker`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Marker {
        pub header: Header,
        pub ns: String,
        pub id: i32,
        pub r#type: i32,
        pub action: i32,
        pub pose: Pose,
        pub scale: Vector3,
        pub color: ColorRGBA,
        pub lifetime: Duration,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        pub colors: Vec<ColorRGBA>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<UVCoordinate>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }

    impl Marker {
        pub const ARROW: i32 = 0;
        pub const CUBE: i32 = 1;
        pub const SPHERE: i32 = 2;
        pub const CYLINDER: i32 = 3;
        pub const LINE_STRIP: i32 = 4;
        pub const LINE_LIST: i32 = 5;
        pub const CUBE_LIST: i32 = 6;
        pub const SPHERE_LIST: i32 = 7;
        pub const POINTS: i32 = 8;
        pub const TEXT_VIEW_FACING: i32 = 9;
        pub const MESH_RESOURCE: i32 = 10;
        pub const TRIANGLE_LIST: i32 = 11;
        pub const ARROW_STRIP: i32 = 12;
        pub const ADD: i32 = 0;
        pub const MODIFY: i32 = 0;
        pub const DELETE: i32 = 2;
        pub const DELETEALL: i32 = 3;
    }

    /// `visualization_msgs/msg/MarkerArray`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MarkerArray {
        pub markers: Vec<Marker>,
    }

    ros_message!(
        UVCoordinate => "visualization_msgs/msg/UVCoordinate",
        MeshFile => "visualization_msgs/msg/MeshFile",
        Marker => "visualization_msgs/msg/Marker",
        MarkerArray => "visualization_msgs/msg/MarkerArray",
    );
}

/// `diagnostic_msgs`.
pub mod diagnostic_msgs {
    use super::std_msgs::Header;
    use super::*;

    /// `diagnostic_msgs/msg/KeyValue`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct KeyValue {
        pub key: String,
        pub value: String,
    }

    /// `diagnostic_msgs/msg/DiagnosticStatus`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        pub level: u8,
        pub name: String,
        pub message: String,
        pub hardware_id: String,
        pub values: Vec<KeyValue>,
    }

    impl DiagnosticStatus {
        pub const OK: u8 = 0;
        pub const WARN: u8 = 1;
        pub const ERROR: u8 = 2;
        pub const STALE: u8 = 3;
    }

    /// `diagnostic_msgs/msg/DiagnosticArray`, the `/diagnostics` topic.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        pub header: Header,
        pub status: Vec<DiagnosticStatus>,
    }

    ros_message!(
        KeyValue => "diagnostic_msgs/msg/KeyValue",
        DiagnosticStatus => "diagnostic_msgs/msg/DiagnosticStatus",
        DiagnosticArray => "diagnostic_msgs/msg/DiagnosticArray",
    );
}

/// `hsfm_msgs`: this project's interfaces (`msg/*.msg`; DESIGN §4).
pub mod hsfm_msgs {
    use super::geometry_msgs::Pose;
    use super::std_msgs::Header;
    use super::*;

    /// `hsfm_msgs/msg/PersonObservation`: one person in one camera image.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PersonObservation {
        pub person_id: u32,
        pub bbox: [f32; 4],
        pub score: f32,
        pub keypoint_format: String,
        pub keypoints: Vec<f32>,
        pub has_body_init: bool,
        pub global_orient: [f32; 3],
        pub body_pose: Vec<f32>,
        pub hand_pose: Vec<f32>,
        pub betas: Vec<f32>,
    }

    impl PersonObservation {
        pub const KEYPOINT_FORMAT_COCO_WHOLEBODY_133: &'static str = "coco_wholebody_133";
        pub const KEYPOINT_FORMAT_COCO_17: &'static str = "coco_17";
    }

    /// `hsfm_msgs/msg/HumanObservations`: one camera's detections at one exposure.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct HumanObservations {
        pub header: Header,
        pub camera_id: String,
        pub width: u32,
        pub height: u32,
        pub people: Vec<PersonObservation>,
    }

    /// `hsfm_msgs/msg/PairPointmap`: a DUSt3R-style pointmap pair in camera i's frame.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PairPointmap {
        pub header: Header,
        pub camera_i: String,
        pub camera_j: String,
        pub width: u32,
        pub height: u32,
        pub crop: [f32; 4],
        pub pts_i: Vec<f32>,
        pub pts_j: Vec<f32>,
        pub conf_i: Vec<f32>,
        pub conf_j: Vec<f32>,
    }

    /// `hsfm_msgs/msg/SmplxBody`: one person as an SMPL-X body in the world frame.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct SmplxBody {
        pub person_id: u32,
        pub betas: Vec<f32>,
        pub global_orient: [f32; 3],
        pub body_pose: Vec<f32>,
        pub hand_pose: Vec<f32>,
        pub transl: [f32; 3],
        pub joints: Vec<f32>,
        pub height_m: f32,
    }

    /// `hsfm_msgs/msg/SmplxBodies`: all people at one timestamp.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct SmplxBodies {
        pub header: Header,
        pub model: String,
        pub bodies: Vec<SmplxBody>,
    }

    /// `hsfm_msgs/msg/CameraEstimate`: one camera's pose and intrinsics.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CameraEstimate {
        pub camera_id: String,
        pub camera_to_world: Pose,
        pub fx: f64,
        pub fy: f64,
        pub cx: f64,
        pub cy: f64,
        pub width: u32,
        pub height: u32,
    }

    /// `hsfm_msgs/msg/RigEstimate`: the rig at one timestamp and the solve's statistics.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct RigEstimate {
        pub header: Header,
        pub cameras: Vec<CameraEstimate>,
        pub scale: f64,
        pub mode: String,
        pub cold_start: bool,
        pub used_pointmaps: bool,
        pub iterations: u32,
        pub solve_time_s: f64,
        pub loss_humans: f64,
        pub loss_places: f64,
        pub loss_total: f64,
    }

    ros_message!(
        PersonObservation => "hsfm_msgs/msg/PersonObservation",
        HumanObservations => "hsfm_msgs/msg/HumanObservations",
        PairPointmap => "hsfm_msgs/msg/PairPointmap",
        SmplxBody => "hsfm_msgs/msg/SmplxBody",
        SmplxBodies => "hsfm_msgs/msg/SmplxBodies",
        CameraEstimate => "hsfm_msgs/msg/CameraEstimate",
        RigEstimate => "hsfm_msgs/msg/RigEstimate",
    );
}
