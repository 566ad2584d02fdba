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
        /// Whole seconds since the epoch (any `i32`).
        pub sec: i32,
        /// Nanoseconds past `sec`, in [0, 1e9).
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
        /// Whole seconds of the duration (any `i32`).
        pub sec: i32,
        /// Nanoseconds added to `sec`, in [0, 1e9).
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
        /// Acquisition (or solution) time of the data.
        pub stamp: Time,
        /// Coordinate frame the data is expressed in (e.g. a camera's optical frame, the world frame).
        pub frame_id: String,
    }

    /// `std_msgs/msg/ColorRGBA`, components in [0, 1].
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct ColorRGBA {
        /// Red, in [0, 1].
        pub r: f32,
        /// Green, in [0, 1].
        pub g: f32,
        /// Blue, in [0, 1].
        pub b: f32,
        /// Alpha (opacity), in [0, 1].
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
        /// x coordinate (metres in this crate's frames).
        pub x: f64,
        /// y coordinate (metres in this crate's frames).
        pub y: f64,
        /// z coordinate (metres in this crate's frames).
        pub z: f64,
    }

    /// `geometry_msgs/msg/Quaternion` (x, y, z, w); the default is the identity, as in the
    /// `.msg` file's default values.
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        /// x component of the vector part.
        pub x: f64,
        /// y component of the vector part.
        pub y: f64,
        /// z component of the vector part.
        pub z: f64,
        /// Scalar part (1 for the identity).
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
        /// Position of the frame's origin in the parent frame.
        pub position: Point,
        /// Rotation from the posed frame to the parent frame (unit quaternion).
        pub orientation: Quaternion,
    }

    /// `geometry_msgs/msg/PoseArray`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PoseArray {
        /// Stamp and frame the poses are expressed in.
        pub header: Header,
        /// The poses, all in `header.frame_id`.
        pub poses: Vec<Pose>,
    }

    /// `geometry_msgs/msg/Vector3`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Vector3 {
        /// x component.
        pub x: f64,
        /// y component.
        pub y: f64,
        /// z component.
        pub z: f64,
    }

    /// `geometry_msgs/msg/Transform`.
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Transform {
        /// Position of the child frame's origin in the parent frame.
        pub translation: Vector3,
        /// Rotation from the child frame to the parent frame (unit quaternion).
        pub rotation: Quaternion,
    }

    /// `geometry_msgs/msg/TransformStamped`: the pose of `child_frame_id` in `header.frame_id`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TransformStamped {
        /// Stamp of the transform; `frame_id` is the parent (reference) frame.
        pub header: Header,
        /// Frame whose pose this transform gives in `header.frame_id`.
        pub child_frame_id: String,
        /// The pose of `child_frame_id` in `header.frame_id`.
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
        /// The transforms, each parent → child.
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
        /// Exposure time and the camera's optical frame.
        pub header: Header,
        /// Image height: number of rows, pixels.
        pub height: u32,
        /// Image width: number of columns, pixels.
        pub width: u32,
        /// Pixel encoding (channel meaning, order and size), e.g. `rgb8`, `mono8`.
        pub encoding: String,
        /// 1 if multi-byte pixel values are big-endian, 0 if little-endian.
        pub is_bigendian: u8,
        /// Length of one row in bytes.
        pub step: u32,
        /// Pixel bytes, `step * height` of them, row-major from the top-left pixel.
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `sensor_msgs/msg/CompressedImage`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CompressedImage {
        /// Exposure time and the camera's optical frame.
        pub header: Header,
        /// Compression format, e.g. `jpeg` or `png` (`rgb8; png compressed rgb8` for image_transport).
        pub format: String,
        /// The compressed image bytes.
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `sensor_msgs/msg/RegionOfInterest`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct RegionOfInterest {
        /// Leftmost pixel column of the region (0 if it includes the left edge).
        pub x_offset: u32,
        /// Topmost pixel row of the region (0 if it includes the top edge).
        pub y_offset: u32,
        /// Height of the region, pixels (0 with `width` 0: the full image).
        pub height: u32,
        /// Width of the region, pixels (0 with `height` 0: the full image).
        pub width: u32,
        /// Whether a rectified region should be computed from this raw one.
        pub do_rectify: bool,
    }

    /// `sensor_msgs/msg/CameraInfo`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CameraInfo {
        /// Acquisition time and the camera's optical frame (x right, y down, z forward).
        pub header: Header,
        /// Image height the camera was calibrated at, pixels.
        pub height: u32,
        /// Image width the camera was calibrated at, pixels.
        pub width: u32,
        /// Distortion model of `d`, e.g. `plumb_bob`.
        pub distortion_model: String,
        /// Distortion coefficients of `distortion_model` (`plumb_bob`: k1, k2, t1, t2, k3).
        pub d: Vec<f64>,
        /// Intrinsic matrix K of the raw image, 3×3 row-major: fx, fy, cx, cy in pixels.
        pub k: [f64; 9],
        /// Rectification rotation, 3×3 row-major (identity for a monocular camera).
        pub r: [f64; 9],
        /// Projection matrix P of the rectified image, 3×4 row-major, pixels.
        pub p: [f64; 12],
        /// Horizontal binning factor (0 or 1: none).
        pub binning_x: u32,
        /// Vertical binning factor (0 or 1: none).
        pub binning_y: u32,
        /// Region of the full-resolution sensor actually captured (all zero: the full image).
        pub roi: RegionOfInterest,
    }

    /// `sensor_msgs/msg/PointField`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct PointField {
        /// Channel name, e.g. `x`, `y`, `z`, `rgb`.
        pub name: String,
        /// Byte offset of the channel from the start of a point.
        pub offset: u32,
        /// Element type, one of the constants `INT8` … `FLOAT64`.
        pub datatype: u8,
        /// Number of elements of the channel per point.
        pub count: u32,
    }

    impl PointField {
        /// `datatype` of a signed 8-bit integer.
        pub const INT8: u8 = 1;
        /// `datatype` of an unsigned 8-bit integer.
        pub const UINT8: u8 = 2;
        /// `datatype` of a signed 16-bit integer.
        pub const INT16: u8 = 3;
        /// `datatype` of an unsigned 16-bit integer.
        pub const UINT16: u8 = 4;
        /// `datatype` of a signed 32-bit integer.
        pub const INT32: u8 = 5;
        /// `datatype` of an unsigned 32-bit integer.
        pub const UINT32: u8 = 6;
        /// `datatype` of a 32-bit float.
        pub const FLOAT32: u8 = 7;
        /// `datatype` of a 64-bit float.
        pub const FLOAT64: u8 = 8;
    }

    /// `sensor_msgs/msg/PointCloud2`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PointCloud2 {
        /// Acquisition time and the frame the points are expressed in.
        pub header: Header,
        /// Rows of the cloud (1 for an unordered cloud).
        pub height: u32,
        /// Points per row (the point count for an unordered cloud).
        pub width: u32,
        /// Channels of a point and their layout in `data`.
        pub fields: Vec<PointField>,
        /// Whether multi-byte values in `data` are big-endian.
        pub is_bigendian: bool,
        /// Length of one point in bytes.
        pub point_step: u32,
        /// Length of one row in bytes.
        pub row_step: u32,
        /// The points, `row_step * height` bytes.
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
        /// True if no point is invalid (NaN or infinite).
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
        /// Horizontal texture coordinate, as a fraction of the texture width, in [0, 1].
        pub u: f32,
        /// Vertical texture coordinate, as a fraction of the texture height, in [0, 1].
        pub v: f32,
    }

    /// `visualization_msgs/msg/MeshFile`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MeshFile {
        /// File name, for debugging and to tell the parser the file extension.
        pub filename: String,
        /// Raw contents of the mesh file.
        #[serde(with = "serde_bytes")]
        pub data: Vec<u8>,
    }

    /// `visualization_msgs/msg/Marker`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Marker {
        /// Stamp and frame the marker's pose is expressed in.
        pub header: Header,
        /// Namespace; with `id`, names the marker for later modification or deletion.
        pub ns: String,
        /// Identifier within `ns`.
        pub id: i32,
        /// Shape: one of `ARROW` … `ARROW_STRIP`.
        pub r#type: i32,
        /// What to do: `ADD` (or modify), `DELETE` or `DELETEALL`.
        pub action: i32,
        /// Pose of the marker in `header.frame_id`.
        pub pose: Pose,
        /// Size of the marker, metres per axis (1, 1, 1: the default size).
        pub scale: Vector3,
        /// Colour of the whole marker, components in [0, 1].
        pub color: ColorRGBA,
        /// How long the marker lasts before rviz deletes it (0: forever).
        pub lifetime: Duration,
        /// Whether rviz re-transforms the marker into its frame at every time step.
        pub frame_locked: bool,
        /// Points of `POINTS`, `LINE_STRIP`, `LINE_LIST`, `*_LIST` and `TRIANGLE_LIST` markers.
        pub points: Vec<Point>,
        /// Per-point colours: empty or one per entry of `points`.
        pub colors: Vec<ColorRGBA>,
        /// Texture URI (a resource-retriever URI or `embedded://name`).
        pub texture_resource: String,
        /// Embedded texture image, used when `texture_resource` is `embedded://…`.
        pub texture: CompressedImage,
        /// Texture coordinates of each vertex.
        pub uv_coordinates: Vec<UVCoordinate>,
        /// Text of `TEXT_VIEW_FACING` markers.
        pub text: String,
        /// Mesh URI of `MESH_RESOURCE` markers (a resource-retriever URI or `embedded://name`).
        pub mesh_resource: String,
        /// Embedded mesh file, used when `mesh_resource` is `embedded://…`.
        pub mesh_file: MeshFile,
        /// Whether a `MESH_RESOURCE` marker uses the mesh's own materials.
        pub mesh_use_embedded_materials: bool,
    }

    impl Marker {
        /// `type`: an arrow.
        pub const ARROW: i32 = 0;
        /// `type`: a cube.
        pub const CUBE: i32 = 1;
        /// `type`: a sphere.
        pub const SPHERE: i32 = 2;
        /// `type`: a cylinder.
        pub const CYLINDER: i32 = 3;
        /// `type`: a polyline through `points`.
        pub const LINE_STRIP: i32 = 4;
        /// `type`: line segments between consecutive pairs of `points`.
        pub const LINE_LIST: i32 = 5;
        /// `type`: a cube at each of `points`.
        pub const CUBE_LIST: i32 = 6;
        /// `type`: a sphere at each of `points`.
        pub const SPHERE_LIST: i32 = 7;
        /// `type`: a square point at each of `points`.
        pub const POINTS: i32 = 8;
        /// `type`: `text`, facing the viewer.
        pub const TEXT_VIEW_FACING: i32 = 9;
        /// `type`: the mesh of `mesh_resource`.
        pub const MESH_RESOURCE: i32 = 10;
        /// `type`: triangles, three consecutive `points` each.
        pub const TRIANGLE_LIST: i32 = 11;
        /// `type`: a chain of arrows through `points`.
        pub const ARROW_STRIP: i32 = 12;
        /// `action`: add the marker, or replace the one with the same `ns` and `id`.
        pub const ADD: i32 = 0;
        /// `action`: modify the marker (the same value as `ADD`).
        pub const MODIFY: i32 = 0;
        /// `action`: delete the marker with the same `ns` and `id`.
        pub const DELETE: i32 = 2;
        /// `action`: delete every marker (of `ns`, if set).
        pub const DELETEALL: i32 = 3;
    }

    /// `visualization_msgs/msg/MarkerArray`.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MarkerArray {
        /// The markers, processed in order.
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
        /// Label of the value.
        pub key: String,
        /// The value, as text.
        pub value: String,
    }

    /// `diagnostic_msgs/msg/DiagnosticStatus`.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        /// Level of operation: `OK`, `WARN`, `ERROR` or `STALE`.
        pub level: u8,
        /// Name of the component reporting (e.g. `hsfm: cam0`).
        pub name: String,
        /// Human-readable description of the status.
        pub message: String,
        /// Unique identifier of the hardware (e.g. the camera id).
        pub hardware_id: String,
        /// Values associated with the status.
        pub values: Vec<KeyValue>,
    }

    impl DiagnosticStatus {
        /// `level`: the component works normally.
        pub const OK: u8 = 0;
        /// `level`: the component works, degraded.
        pub const WARN: u8 = 1;
        /// `level`: the component has failed.
        pub const ERROR: u8 = 2;
        /// `level`: the component has not reported recently.
        pub const STALE: u8 = 3;
    }

    /// `diagnostic_msgs/msg/DiagnosticArray`, the `/diagnostics` topic.
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        /// Time of the report.
        pub header: Header,
        /// One status per component reported on.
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
        /// Identity of this person across cameras and timestamps.
        pub person_id: u32,
        /// Bounding box (x1, y1, x2, y2), image pixels, x1 ≤ x2 and y1 ≤ y2.
        pub bbox: [f32; 4],
        /// Detection score, in [0, 1].
        pub score: f32,
        /// Layout of `keypoints`: one of the `KEYPOINT_FORMAT_*` constants.
        pub keypoint_format: String,
        /// K × 3 row-major (u, v, confidence): pixels and confidence in [0, 1]; K = 133 or 17.
        pub keypoints: Vec<f32>,
        /// Whether the fields below carry an HMR-style SMPL-X body initialisation.
        pub has_body_init: bool,
        /// Pelvis orientation in the camera's optical frame, axis-angle, radians.
        pub global_orient: [f32; 3],
        /// 21 × 3 row-major axis-angle of SMPL-X body joints 1..21 relative to their parents, radians.
        pub body_pose: Vec<f32>,
        /// 30 × 3 row-major finger-joint axis-angle (left hand, then right), radians; may be empty.
        pub hand_pose: Vec<f32>,
        /// SMPL-X shape coefficients (1 to 300, usually 10), unitless, each in [-10, 10].
        pub betas: Vec<f32>,
    }

    impl PersonObservation {
        /// `keypoint_format` of COCO-WholeBody: 133 keypoints (body, feet, face, hands).
        pub const KEYPOINT_FORMAT_COCO_WHOLEBODY_133: &'static str = "coco_wholebody_133";
        /// `keypoint_format` of COCO: the 17 body keypoints.
        pub const KEYPOINT_FORMAT_COCO_17: &'static str = "coco_17";
    }

    /// `hsfm_msgs/msg/HumanObservations`: one camera's detections at one exposure.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct HumanObservations {
        /// Exposure time (the rig's trigger time) and the camera's optical frame.
        pub header: Header,
        /// Camera identifier, the same string as in `PairPointmap` and `RigEstimate`; not empty.
        pub camera_id: String,
        /// Width of the camera image the keypoints refer to, pixels (> 0).
        pub width: u32,
        /// Height of the camera image the keypoints refer to, pixels (> 0).
        pub height: u32,
        /// The people detected in this image (may be empty).
        pub people: Vec<PersonObservation>,
    }

    /// `hsfm_msgs/msg/PairPointmap`: a DUSt3R-style pointmap pair in camera i's frame.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PairPointmap {
        /// Exposure time of the two images; `frame_id` is camera i's optical frame.
        pub header: Header,
        /// Camera i, whose optical frame both pointmaps are expressed in.
        pub camera_i: String,
        /// Camera j (≠ `camera_i`).
        pub camera_j: String,
        /// Pointmap width, pixels (1..=8192), the same for both views.
        pub width: u32,
        /// Pointmap height, pixels (1..=8192), the same for both views.
        pub height: u32,
        /// (sx, sy, ox, oy): image pixel (u, v) → pointmap pixel (sx·u − ox, sy·v − oy).
        pub crop: [f32; 4],
        /// height × width × 3 row-major: view i's points in camera i's frame, up to scale.
        pub pts_i: Vec<f32>,
        /// height × width × 3 row-major: view j's points in camera i's frame, same scale.
        pub pts_j: Vec<f32>,
        /// height × width row-major confidences of view i (≥ 1).
        pub conf_i: Vec<f32>,
        /// height × width row-major confidences of view j (≥ 1).
        pub conf_j: Vec<f32>,
    }

    /// `hsfm_msgs/msg/SmplxBody`: one person as an SMPL-X body in the world frame.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct SmplxBody {
        /// Identity across timestamps (the input `PersonObservation::person_id`).
        pub person_id: u32,
        /// SMPL-X shape coefficients (usually 10), unitless.
        pub betas: Vec<f32>,
        /// Pelvis orientation in the world frame, axis-angle, radians.
        pub global_orient: [f32; 3],
        /// 21 × 3 row-major axis-angle of SMPL-X body joints 1..21 relative to their parents, radians.
        pub body_pose: Vec<f32>,
        /// 30 × 3 row-major finger-joint axis-angle (left hand, then right), radians; may be empty.
        pub hand_pose: Vec<f32>,
        /// SMPL-X root translation in the world frame, metres.
        pub transl: [f32; 3],
        /// J × 3 row-major posed joint positions in the world frame, metres (J = 55 for SMPL-X).
        pub joints: Vec<f32>,
        /// Standing height of the body with these betas, metres.
        pub height_m: f32,
    }

    /// `hsfm_msgs/msg/SmplxBodies`: all people at one timestamp.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct SmplxBodies {
        /// Exposure time of the input this solution belongs to; `frame_id` is the world frame.
        pub header: Header,
        /// Body model the parameters refer to, e.g. `smplx_neutral` or `hsfm_open_body`.
        pub model: String,
        /// One body per person.
        pub bodies: Vec<SmplxBody>,
    }

    /// `hsfm_msgs/msg/CameraEstimate`: one camera's pose and intrinsics.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CameraEstimate {
        /// Camera identifier (as in `HumanObservations::camera_id`).
        pub camera_id: String,
        /// Camera-to-world pose: optical centre in the world frame (metres), optical → world rotation.
        pub camera_to_world: Pose,
        /// Focal length along x, pixels of the full camera image.
        pub fx: f64,
        /// Focal length along y, pixels of the full camera image.
        pub fy: f64,
        /// Principal point x, pixels.
        pub cx: f64,
        /// Principal point y, pixels.
        pub cy: f64,
        /// Width of the camera image the intrinsics refer to, pixels.
        pub width: u32,
        /// Height of the camera image the intrinsics refer to, pixels.
        pub height: u32,
    }

    /// `hsfm_msgs/msg/RigEstimate`: the rig at one timestamp and the solve's statistics.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct RigEstimate {
        /// Exposure time of the input this solution belongs to; `frame_id` is the world frame.
        pub header: Header,
        /// One estimate per camera that has one.
        pub cameras: Vec<CameraEstimate>,
        /// Scene scale α: metres per unit of the pointmaps' common frame (unitless).
        pub scale: f64,
        /// Solver mode that produced the estimate: `fast` or `reference`.
        pub mode: String,
        /// Whether this timestamp ran the cold-start world initialisation.
        pub cold_start: bool,
        /// Whether pointmaps took part in this solve (false: keypoints only, scene of the last full solve).
        pub used_pointmaps: bool,
        /// Solver iterations run in this solve.
        pub iterations: u32,
        /// Wall-clock time of this solve, seconds.
        pub solve_time_s: f64,
        /// Final L_Humans (unitless).
        pub loss_humans: f64,
        /// Final L_Places (unitless).
        pub loss_places: f64,
        /// Final weighted total objective (unitless).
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
