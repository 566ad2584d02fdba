//! Views: an orthographic top view looking down a chosen up axis, fitted to content, and a
//! camera's pinhole view with near-plane clipping; both map world points to panel pixels.

use nalgebra::Vector3;

use super::glyphs::{CameraGlyph, SceneGlyphs};

/// Pixels kept free around a top view's content.
const TOP_MARGIN_PX: f64 = 24.0;
/// Smallest extent a fitted top view covers, metres.
const MIN_EXTENT_M: f64 = 1.0;
/// The fraction of points at either end of each axis a fit ignores (stray far points).
const POINT_TRIM: f64 = 0.01;
/// How far above the highest person or camera a fitted top view still draws points, metres
/// (so a ceiling does not hide the room).
const CEILING_CLEARANCE_M: f64 = 0.3;
/// Near plane of camera views, metres.
pub const NEAR_M: f64 = 0.05;

/// An orthographic view from above: screen right and screen down span the ground plane, the
/// viewer looks along −up.
#[derive(Debug, Clone, PartialEq)]
pub struct TopView {
    /// World direction that points up (unit); the viewer looks along −up.
    pub up: Vector3<f64>,
    /// World direction drawn as screen right (unit, ⟂ `up`).
    pub right: Vector3<f64>,
    /// World direction drawn as screen down (unit, ⟂ `up` and `right`).
    pub down: Vector3<f64>,
    /// Covered ground-plane rectangle: smallest (right, down) coordinates, metres.
    pub min: [f64; 2],
    /// Largest (right, down) coordinates covered, metres.
    pub max: [f64; 2],
    /// Points higher than this (along `up`) are not drawn; `None` draws all.
    pub ceiling: Option<f64>,
}

/// A pinhole view through a camera glyph's pose and intrinsics.
#[derive(Debug, Clone, PartialEq)]
pub struct CameraView {
    /// The camera looked through: pose, intrinsics and image size.
    pub camera: CameraGlyph,
    /// Points nearer than this along the optical axis are clipped, metres.
    pub near_m: f64,
}

/// How a panel sees the world.
#[derive(Debug, Clone, PartialEq)]
pub enum View {
    /// Orthographic, from above.
    Top(TopView),
    /// Through a camera.
    Camera(CameraView),
}

/// A unit vector, or `None` for zero/non-finite input.
fn unit(v: &Vector3<f64>) -> Option<Vector3<f64>> {
    let n = v.norm();
    (n.is_finite() && n > 1e-12).then(|| v / n)
}

/// The screen axes of a top view down `up`: right is world x (or z) made horizontal, and
/// down = −up × right, so the picture is not mirrored.
fn top_axes(up: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let up = unit(up).unwrap_or_else(Vector3::y);
    let flat = |a: Vector3<f64>| unit(&(a - up * up.dot(&a)));
    let right = flat(Vector3::x())
        .or_else(|| flat(Vector3::z()))
        .unwrap_or_else(Vector3::x);
    let down = (-up).cross(&right);
    (up, right, down)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    let i = ((sorted.len() - 1) as f64 * q).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

impl View {
    /// A top view down `up` covering the world box [lo, hi] (e.g. the simulator's room; the
    /// simulator's world is y-up, floor y = 0, so `up` = `Vector3::y()`).
    pub fn top(up: Vector3<f64>, lo: Vector3<f64>, hi: Vector3<f64>) -> View {
        let (up, right, down) = top_axes(&up);
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        for k in 0..8 {
            let c = Vector3::new(
                if k & 1 == 0 { lo.x } else { hi.x },
                if k & 2 == 0 { lo.y } else { hi.y },
                if k & 4 == 0 { lo.z } else { hi.z },
            );
            for (i, axis) in [right, down].iter().enumerate() {
                let v = axis.dot(&c);
                if v.is_finite() {
                    min[i] = min[i].min(v);
                    max[i] = max[i].max(v);
                }
            }
        }
        View::Top(fix_extent(TopView {
            up,
            right,
            down,
            min,
            max,
            ceiling: None,
        }))
    }

    /// A top view down `up` fitted to the glyphs of `scenes` (every camera, joint and
    /// vertex; points without the outer 1 % on each axis), 5 % margin, and a ceiling just
    /// above the highest person or camera.
    pub fn top_fit(up: Vector3<f64>, scenes: &[&SceneGlyphs]) -> View {
        let (up, right, down) = top_axes(&up);
        let mut min = [f64::INFINITY; 2];
        let mut max = [f64::NEG_INFINITY; 2];
        let mut include = |p: &Vector3<f64>| {
            let (a, b) = (right.dot(p), down.dot(p));
            if a.is_finite() && b.is_finite() {
                min = [min[0].min(a), min[1].min(b)];
                max = [max[0].max(a), max[1].max(b)];
            }
        };
        let mut highest = f64::NEG_INFINITY;
        let mut coords: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
        for s in scenes {
            for c in &s.cameras {
                let centre = c.centre();
                if centre.iter().all(|v| v.is_finite()) {
                    include(&centre);
                    highest = highest.max(up.dot(&centre));
                }
            }
            for p in s.skeletons.iter().flat_map(|k| &k.joints) {
                if p.iter().all(|v| v.is_finite()) {
                    include(p);
                    highest = highest.max(up.dot(p));
                }
            }
            for p in s.meshes.iter().flat_map(|m| &m.vertices) {
                if p.iter().all(|v| v.is_finite()) {
                    include(p);
                }
            }
            for (p, _) in &s.points {
                let p = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
                let (a, b) = (right.dot(&p), down.dot(&p));
                if a.is_finite() && b.is_finite() {
                    coords[0].push(a);
                    coords[1].push(b);
                }
            }
        }
        for (i, c) in coords.iter_mut().enumerate() {
            if c.is_empty() {
                continue;
            }
            c.sort_by(f64::total_cmp);
            min[i] = min[i].min(quantile(c, POINT_TRIM));
            max[i] = max[i].max(quantile(c, 1.0 - POINT_TRIM));
        }
        let mut view = fix_extent(TopView {
            up,
            right,
            down,
            min,
            max,
            ceiling: highest.is_finite().then_some(highest + CEILING_CLEARANCE_M),
        });
        for i in 0..2 {
            let pad = 0.05 * (view.max[i] - view.min[i]);
            view.min[i] -= pad;
            view.max[i] += pad;
        }
        View::Top(view)
    }

    /// The view through a camera glyph.
    pub fn camera(camera: &CameraGlyph) -> View {
        View::Camera(CameraView {
            camera: camera.clone(),
            near_m: NEAR_M,
        })
    }

    /// The mapping of this view onto a `width` × `height` panel.
    pub fn projector(&self, width: u32, height: u32) -> Projector {
        let (w, h) = (f64::from(width), f64::from(height));
        match self {
            View::Top(t) => {
                let (bw, bh) = (t.max[0] - t.min[0], t.max[1] - t.min[1]);
                let (aw, ah) = (
                    (w - 2.0 * TOP_MARGIN_PX).max(1.0),
                    (h - 2.0 * TOP_MARGIN_PX).max(1.0),
                );
                let scale = (aw / bw).min(ah / bh);
                let offset = [
                    (w - scale * bw) / 2.0 - scale * t.min[0],
                    (h - scale * bh) / 2.0 - scale * t.min[1],
                ];
                Projector::Top {
                    view: t.clone(),
                    scale,
                    offset,
                }
            }
            View::Camera(c) => {
                let cam = &c.camera;
                let (iw, ih) = (f64::from(cam.width.max(1)), f64::from(cam.height.max(1)));
                let scale = (w / iw).min(h / ih);
                let offset = [(w - scale * iw) / 2.0, (h - scale * ih) / 2.0];
                Projector::Camera {
                    camera_from_world: cam.world_from_camera.inverse(),
                    fx: cam.fx,
                    fy: cam.fy,
                    cx: cam.cx,
                    cy: cam.cy,
                    near: if c.near_m.is_finite() && c.near_m > 0.0 {
                        c.near_m
                    } else {
                        NEAR_M
                    },
                    scale,
                    offset,
                    image: [
                        offset[0],
                        offset[1],
                        offset[0] + scale * iw,
                        offset[1] + scale * ih,
                    ],
                }
            }
        }
    }

    /// Where world point `p` lands on a `width` × `height` panel: (x, y, depth), with depth
    /// growing away from the viewer; `None` when clipped or not finite.
    pub fn project(&self, p: &Vector3<f64>, width: u32, height: u32) -> Option<[f64; 3]> {
        self.projector(width, height).project(p)
    }
}

fn fix_extent(mut t: TopView) -> TopView {
    for i in 0..2 {
        if !(t.min[i].is_finite() && t.max[i].is_finite()) {
            t.min[i] = -MIN_EXTENT_M / 2.0;
            t.max[i] = MIN_EXTENT_M / 2.0;
        }
        let extent = t.max[i] - t.min[i];
        if extent < MIN_EXTENT_M {
            let mid = (t.min[i] + t.max[i]) / 2.0;
            t.min[i] = mid - MIN_EXTENT_M / 2.0;
            t.max[i] = mid + MIN_EXTENT_M / 2.0;
        }
    }
    t
}

/// A view bound to a panel size.
#[derive(Debug, Clone, PartialEq)]
pub enum Projector {
    /// A top view on a panel.
    Top {
        /// The view.
        view: TopView,
        /// Panel pixels per metre.
        scale: f64,
        /// Panel pixel of ground-plane coordinates (0, 0): panel = `offset` + `scale` · (right, down).
        offset: [f64; 2],
    },
    /// A camera view on a panel, the image letterboxed to fit.
    Camera {
        /// The camera's pose: world → camera optical frame.
        camera_from_world: crate::geometry::Se3,
        /// Focal length along x, image pixels.
        fx: f64,
        /// Focal length along y, image pixels.
        fy: f64,
        /// Principal point x, image pixels.
        cx: f64,
        /// Principal point y, image pixels.
        cy: f64,
        /// Points nearer than this along the optical axis are clipped, metres.
        near: f64,
        /// Panel pixels per image pixel.
        scale: f64,
        /// Panel pixel of image pixel (0, 0).
        offset: [f64; 2],
        /// The image's rectangle on the panel (x0, y0, x1, y1).
        image: [f64; 4],
    },
}

impl Projector {
    /// (x, y, depth) on the panel, or `None` when clipped or not finite.
    pub fn project(&self, p: &Vector3<f64>) -> Option<[f64; 3]> {
        let out = match self {
            Projector::Top {
                view,
                scale,
                offset,
            } => [
                offset[0] + scale * view.right.dot(p),
                offset[1] + scale * view.down.dot(p),
                -view.up.dot(p),
            ],
            Projector::Camera {
                camera_from_world,
                near,
                ..
            } => {
                let q = camera_from_world.act(p);
                if q.z.is_nan() || q.z < *near {
                    return None;
                }
                self.camera_pixel(&q)
            }
        };
        out.iter().all(|v| v.is_finite()).then_some(out)
    }

    fn camera_pixel(&self, q: &Vector3<f64>) -> [f64; 3] {
        match self {
            Projector::Camera {
                fx,
                fy,
                cx,
                cy,
                scale,
                offset,
                ..
            } => [
                offset[0] + scale * (fx * q.x / q.z + cx),
                offset[1] + scale * (fy * q.y / q.z + cy),
                q.z,
            ],
            Projector::Top { .. } => [f64::NAN; 3],
        }
    }

    /// A world segment on the panel, clipped to the near plane in camera views.
    pub fn project_segment(
        &self,
        a: &Vector3<f64>,
        b: &Vector3<f64>,
    ) -> Option<([f64; 3], [f64; 3])> {
        match self {
            Projector::Top { .. } => Some((self.project(a)?, self.project(b)?)),
            Projector::Camera {
                camera_from_world,
                near,
                ..
            } => {
                let (mut qa, mut qb) = (camera_from_world.act(a), camera_from_world.act(b));
                if !(qa.iter().chain(qb.iter()).all(|v| v.is_finite())) {
                    return None;
                }
                if qa.z < *near && qb.z < *near {
                    return None;
                }
                if qa.z < *near {
                    let t = (near - qa.z) / (qb.z - qa.z);
                    qa += (qb - qa) * t;
                    qa.z = *near;
                } else if qb.z < *near {
                    let t = (near - qb.z) / (qa.z - qb.z);
                    qb += (qa - qb) * t;
                    qb.z = *near;
                }
                let (pa, pb) = (self.camera_pixel(&qa), self.camera_pixel(&qb));
                (pa.iter().chain(pb.iter()).all(|v| v.is_finite())).then_some((pa, pb))
            }
        }
    }

    /// The direction the viewer looks along at world point `p` (unit, world frame).
    pub fn view_direction(&self, p: &Vector3<f64>) -> Vector3<f64> {
        match self {
            Projector::Top { view, .. } => -view.up,
            Projector::Camera {
                camera_from_world, ..
            } => {
                let centre = camera_from_world.camera_centre();
                unit(&(p - centre)).unwrap_or_else(Vector3::z)
            }
        }
    }

    /// Whether a point is allowed in this view (the top view's ceiling).
    pub fn below_ceiling(&self, p: &Vector3<f64>) -> bool {
        match self {
            Projector::Top { view, .. } => view.ceiling.is_none_or(|c| view.up.dot(p) <= c),
            Projector::Camera { .. } => true,
        }
    }

    /// Panel pixels per metre at world point `p` (for sizing things in metres).
    pub fn pixels_per_metre(&self, p: &Vector3<f64>) -> f64 {
        match self {
            Projector::Top { scale, .. } => *scale,
            Projector::Camera {
                camera_from_world,
                fx,
                scale,
                ..
            } => {
                let z = camera_from_world.act(p).z;
                if z > 0.0 {
                    scale * fx / z
                } else {
                    0.0
                }
            }
        }
    }
}
