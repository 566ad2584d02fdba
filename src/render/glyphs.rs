//! What a panel draws, in world coordinates: camera frusta, skeletons, meshes and a coloured
//! point cloud; plus the SMPL-X and COCO-17 bone lists and a colour palette.

use nalgebra::Vector3;

use super::Rgb;
use crate::body::SMPLX_PARENTS;
use crate::geometry::{Se3, Sim3};

/// The 16 bones of the COCO-17 body keypoints (the usual COCO skeleton without the
/// ear–shoulder links).
pub const COCO17_BONES: [(usize, usize); 16] = [
    (0, 1),
    (0, 2),
    (1, 3),
    (2, 4),
    (5, 6),
    (5, 7),
    (7, 9),
    (6, 8),
    (8, 10),
    (5, 11),
    (6, 12),
    (11, 12),
    (11, 13),
    (13, 15),
    (12, 14),
    (14, 16),
];

/// The 54 (parent, child) bones of the SMPL-X kinematic tree, from [`SMPLX_PARENTS`].
pub fn smplx_bones() -> Vec<(usize, usize)> {
    SMPLX_PARENTS
        .iter()
        .enumerate()
        .filter_map(|(j, &p)| usize::try_from(p).ok().map(|p| (p, j)))
        .collect()
}

/// Ten well-separated colours for people (and anything else indexed).
pub const PALETTE: [Rgb; 10] = [
    [255, 99, 71],   // tomato
    [60, 180, 255],  // sky blue
    [120, 220, 80],  // green
    [255, 200, 40],  // amber
    [200, 110, 255], // violet
    [255, 120, 200], // pink
    [40, 220, 200],  // teal
    [255, 150, 60],  // orange
    [170, 200, 255], // pale blue
    [210, 240, 120], // lime
];

/// The palette colour of index `i` (cycling).
pub fn palette(i: usize) -> Rgb {
    PALETTE[i % PALETTE.len()]
}

/// One camera: pose, intrinsics in pixels of a `width` × `height` image, and how to draw it.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraGlyph {
    /// The camera's optical frame (x right, y down, z forward) in the world.
    pub world_from_camera: Se3,
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
    /// Colour of the frustum and label.
    pub colour: Rgb,
    /// Drawn next to the camera in top views ("cam0"); empty for none.
    pub label: String,
    /// Depth of the drawn frustum, metres.
    pub frustum_depth_m: f64,
}

impl CameraGlyph {
    /// A camera from its `camera_from_world` pose (the crate's usual form) and one focal
    /// length, principal point at the image centre, 0.4 m frustum.
    pub fn from_camera_from_world(
        camera_from_world: &Se3,
        focal: f64,
        width: u32,
        height: u32,
        colour: Rgb,
        label: impl Into<String>,
    ) -> Self {
        Self {
            world_from_camera: camera_from_world.inverse(),
            fx: focal,
            fy: focal,
            cx: f64::from(width) / 2.0,
            cy: f64::from(height) / 2.0,
            width,
            height,
            colour,
            label: label.into(),
            frustum_depth_m: 0.4,
        }
    }

    /// The camera centre in the world.
    pub fn centre(&self) -> Vector3<f64> {
        self.world_from_camera.translation
    }

    /// The frustum's far corners in the world, clockwise from the image's top-left.
    pub fn frustum_corners(&self) -> [Vector3<f64>; 4] {
        self.frustum_corners_at(self.frustum_depth_m)
    }

    fn frustum_corners_at(&self, d: f64) -> [Vector3<f64>; 4] {
        let (w, h) = (f64::from(self.width), f64::from(self.height));
        [(0.0, 0.0), (w, 0.0), (w, h), (0.0, h)].map(|(u, v)| {
            let ray = Vector3::new((u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0);
            self.world_from_camera.act(&(ray * d))
        })
    }

    /// The frustum's segments: four edges from the centre, the far rectangle, and a small
    /// triangle over the image's top edge marking "up".
    pub fn frustum_segments(&self) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        self.frustum_segments_at(self.frustum_depth_m)
    }

    /// [`Self::frustum_segments`] for a frustum `depth_m` deep.
    pub fn frustum_segments_at(&self, depth_m: f64) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let c = self.centre();
        let k = self.frustum_corners_at(depth_m);
        let mut s: Vec<_> = (0..4).map(|i| (c, k[i])).collect();
        s.extend((0..4).map(|i| (k[i], k[(i + 1) % 4])));
        let mid = (k[0] + k[1]) / 2.0;
        let across = (k[1] - k[0]) * 0.2;
        // Image up is the optical frame's −y.
        let up = (k[0] - k[3]) * 0.25;
        let (l, r, apex) = (mid - across, mid + across, mid + up);
        s.extend([(l, apex), (apex, r), (r, l)]);
        s
    }
}

/// Joints and the bones between them.
#[derive(Debug, Clone, PartialEq)]
pub struct Skeleton {
    /// Joint positions in the world frame, metres.
    pub joints: Vec<Vector3<f64>>,
    /// (a, b) joint indices; out-of-range bones are skipped.
    pub bones: Vec<(usize, usize)>,
    /// Colour of bones and joints.
    pub colour: Rgb,
    /// Drawn beside the skeleton ("P3"); empty for none.
    pub label: String,
}

impl Skeleton {
    /// The 55 SMPL-X joints with the kinematic tree's bones.
    pub fn smplx(joints: Vec<Vector3<f64>>, colour: Rgb, label: impl Into<String>) -> Self {
        Self {
            joints,
            bones: smplx_bones(),
            colour,
            label: label.into(),
        }
    }

    /// The 17 COCO body keypoints with [`COCO17_BONES`].
    pub fn coco17(joints: Vec<Vector3<f64>>, colour: Rgb, label: impl Into<String>) -> Self {
        Self {
            joints,
            bones: COCO17_BONES.to_vec(),
            colour,
            label: label.into(),
        }
    }
}

/// A triangle mesh drawn flat-shaded in one colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Mesh {
    /// Vertex positions in the world frame, metres.
    pub vertices: Vec<Vector3<f64>>,
    /// Triangles as indices into `vertices`.
    pub faces: Vec<[u32; 3]>,
    /// Fill colour (flat-shaded).
    pub colour: Rgb,
}

/// Everything one reconstruction (or its ground truth) contributes to a picture.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SceneGlyphs {
    /// Cameras, drawn as frusta.
    pub cameras: Vec<CameraGlyph>,
    /// People as skeletons.
    pub skeletons: Vec<Skeleton>,
    /// People (or objects) as meshes.
    pub meshes: Vec<Mesh>,
    /// World point and its colour.
    pub points: Vec<([f32; 3], Rgb)>,
}

impl SceneGlyphs {
    /// The same glyphs mapped by a similarity (e.g. an estimate aligned onto the truth's
    /// frame); frusta keep their drawn size in metres.
    pub fn transformed(&self, t: &Sim3) -> SceneGlyphs {
        let map = |p: &Vector3<f64>| t.act(p);
        let rot = t.rotation;
        SceneGlyphs {
            cameras: self
                .cameras
                .iter()
                .map(|c| CameraGlyph {
                    world_from_camera: Se3::new(
                        rot.compose(&c.world_from_camera.rotation),
                        map(&c.world_from_camera.translation),
                    ),
                    ..c.clone()
                })
                .collect(),
            skeletons: self
                .skeletons
                .iter()
                .map(|s| Skeleton {
                    joints: s.joints.iter().map(map).collect(),
                    ..s.clone()
                })
                .collect(),
            meshes: self
                .meshes
                .iter()
                .map(|m| Mesh {
                    vertices: m.vertices.iter().map(map).collect(),
                    ..m.clone()
                })
                .collect(),
            points: self
                .points
                .iter()
                .map(|(p, c)| {
                    let q = map(&Vector3::new(
                        f64::from(p[0]),
                        f64::from(p[1]),
                        f64::from(p[2]),
                    ));
                    ([q.x as f32, q.y as f32, q.z as f32], *c)
                })
                .collect(),
        }
    }
}
