//! The static scene: a box-shaped room (floor y = 0, four walls, a ceiling, seen from
//! inside) and solid boxes (furniture, clutter) yawed about the vertical, with materials, and
//! analytic ray casting against them.

use nalgebra::{Vector2, Vector3};
use rand::rngs::StdRng;
use serde::{Deserialize, Serialize};

use super::config::SceneConfig;
use super::random::uniform;

/// Primitive ids returned by [`Scene::cast`]: the room's faces, then the boxes. This one is
/// the floor's.
pub const FLOOR: u32 = 0;
/// Primitive id of the ceiling.
pub const CEILING: u32 = 1;
/// Walls at x = min, x = max, z = min, z = max.
pub const WALLS: [u32; 4] = [2, 3, 4, 5];
/// Box b has primitive id `FIRST_BOX + b`.
pub const FIRST_BOX: u32 = 6;

/// Surface appearance. Uniform materials are the texture-free regions.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Material {
    /// One colour, RGB in [0, 1].
    Uniform([f32; 3]),
    /// Checker of squares of `size` metres in the surface's two tangent coordinates.
    Checker {
        /// Colour of the even squares, RGB in [0, 1].
        a: [f32; 3],
        /// Colour of the odd squares, RGB in [0, 1].
        b: [f32; 3],
        /// Side of a square, metres.
        size: f64,
    },
    /// Horizontal stripes of `size` metres.
    Stripes {
        /// Colour of the even stripes, RGB in [0, 1].
        a: [f32; 3],
        /// Colour of the odd stripes, RGB in [0, 1].
        b: [f32; 3],
        /// Height of a stripe, metres.
        size: f64,
    },
}

impl Material {
    /// The colour at tangent coordinates (s, t).
    pub fn colour(&self, s: f64, t: f64) -> [f32; 3] {
        match *self {
            Material::Uniform(c) => c,
            Material::Checker { a, b, size } => {
                let k = (s / size).floor() as i64 + (t / size).floor() as i64;
                if k.rem_euclid(2) == 0 {
                    a
                } else {
                    b
                }
            }
            Material::Stripes { a, b, size } => {
                if ((t / size).floor() as i64).rem_euclid(2) == 0 {
                    a
                } else {
                    b
                }
            }
        }
    }
}

/// The room, seen from inside: x ∈ [min.x, max.x], y ∈ [0, height], z ∈ [min.y, max.y]
/// (`min`, `max` are floor-plan (x, z) corners).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Room {
    /// Floor-plan corner with the smallest (x, z), metres.
    pub min: Vector2<f64>,
    /// Floor-plan corner with the largest (x, z), metres.
    pub max: Vector2<f64>,
    /// Ceiling height above the floor (y = 0), metres.
    pub height: f64,
    /// Floor material.
    pub floor: Material,
    /// Ceiling material.
    pub ceiling: Material,
    /// Wall materials, in [`WALLS`] order (x = min, x = max, z = min, z = max).
    pub walls: [Material; 4],
}

/// A solid box standing on the floor, yawed about the vertical through its centre.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneBox {
    /// Centre of the base (y is the base height, usually 0).
    pub base_centre: Vector3<f64>,
    /// Half extents along the box's own x, y (height / 2), z.
    pub half: Vector3<f64>,
    /// Rotation about +y, radians.
    pub yaw: f64,
    /// Surface material of every face.
    pub material: Material,
}

impl SceneBox {
    fn to_local(&self, p: &Vector3<f64>) -> Vector3<f64> {
        let (s, c) = self.yaw.sin_cos();
        let d = p - self.base_centre - Vector3::new(0.0, self.half.y, 0.0);
        // Inverse of the yaw rotation R_y(yaw).
        Vector3::new(c * d.x - s * d.z, d.y, s * d.x + c * d.z)
    }

    /// Whether a world point lies inside the box grown by `margin`.
    pub fn contains(&self, p: &Vector3<f64>, margin: f64) -> bool {
        let l = self.to_local(p);
        (0..3).all(|i| l[i].abs() <= self.half[i] + margin)
    }
}

/// A box with its yaw's sine and cosine and its bounding sphere, for fast ray casting.
#[derive(Debug, Clone, Copy)]
struct PreparedBox {
    centre: Vector3<f64>,
    half: Vector3<f64>,
    sin: f64,
    cos: f64,
    radius2: f64,
}

impl PreparedBox {
    fn new(b: &SceneBox) -> Self {
        let (sin, cos) = b.yaw.sin_cos();
        PreparedBox {
            centre: b.base_centre + Vector3::new(0.0, b.half.y, 0.0),
            half: b.half,
            sin,
            cos,
            radius2: b.half.norm_squared(),
        }
    }

    fn intersect(
        &self,
        o: &Vector3<f64>,
        d: &Vector3<f64>,
        t_min: f64,
    ) -> Option<(f64, Vector3<f64>)> {
        // Bounding-sphere rejection.
        let oc = o - self.centre;
        let dd = d.norm_squared();
        let b = oc.dot(d);
        let cc = oc.norm_squared() - self.radius2;
        if cc > 0.0 && (b > 0.0 || b * b < dd * cc) {
            return None;
        }
        let (s, c) = (self.sin, self.cos);
        let lo = Vector3::new(c * oc.x - s * oc.z, oc.y, s * oc.x + c * oc.z);
        let ld = Vector3::new(c * d.x - s * d.z, d.y, s * d.x + c * d.z);
        let mut t_near = f64::NEG_INFINITY;
        let mut t_far = f64::INFINITY;
        let mut axis = 0;
        for i in 0..3 {
            if ld[i].abs() < 1e-12 {
                if lo[i].abs() > self.half[i] {
                    return None;
                }
                continue;
            }
            let inv = 1.0 / ld[i];
            let mut t0 = (-self.half[i] - lo[i]) * inv;
            let mut t1 = (self.half[i] - lo[i]) * inv;
            if t0 > t1 {
                std::mem::swap(&mut t0, &mut t1);
            }
            if t0 > t_near {
                t_near = t0;
                axis = i;
            }
            t_far = t_far.min(t1);
        }
        if t_near > t_far || t_near <= t_min {
            return None;
        }
        let mut n = Vector3::zeros();
        n[axis] = -ld[axis].signum();
        Some((
            t_near,
            Vector3::new(c * n.x + s * n.z, n.y, -s * n.x + c * n.z),
        ))
    }
}

/// A scene prepared for casting many rays.
#[derive(Debug, Clone)]
pub struct Caster<'s> {
    scene: &'s Scene,
    boxes: Vec<PreparedBox>,
}

impl Caster<'_> {
    /// See [`Scene::cast`].
    pub fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Hit> {
        self.scene.cast_with(&self.boxes, origin, dir)
    }
}

/// A ray hit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hit {
    /// Distance along the (not necessarily unit) direction: point = origin + t · direction.
    pub t: f64,
    /// The hit point in the world frame, metres.
    pub point: Vector3<f64>,
    /// Unit surface normal facing the ray.
    pub normal: Vector3<f64>,
    /// [`FLOOR`], [`CEILING`], [`WALLS`] or `FIRST_BOX + b`.
    pub primitive: u32,
}

/// The static scene.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scene {
    /// The enclosing room.
    pub room: Room,
    /// Furniture and clutter standing on the floor.
    pub boxes: Vec<SceneBox>,
    /// Centre (x, z) of the people's area, metres.
    pub action_centre: Vector2<f64>,
    /// Half extents (x, z) of the people's area, metres.
    pub action_half_extent: Vector2<f64>,
}

impl Scene {
    /// An empty room of the given extents (x, z centred on the origin) with default materials.
    pub fn empty_room(width: f64, depth: f64, height: f64) -> Scene {
        Scene {
            room: Room {
                min: Vector2::new(-width / 2.0, -depth / 2.0),
                max: Vector2::new(width / 2.0, depth / 2.0),
                height,
                floor: Material::Checker {
                    a: [0.75, 0.72, 0.66],
                    b: [0.35, 0.33, 0.3],
                    size: 0.5,
                },
                ceiling: Material::Uniform([0.9, 0.9, 0.88]),
                walls: [
                    Material::Uniform([0.7, 0.45, 0.35]),
                    Material::Stripes {
                        a: [0.4, 0.55, 0.7],
                        b: [0.3, 0.42, 0.55],
                        size: 0.4,
                    },
                    Material::Uniform([0.55, 0.65, 0.45]),
                    Material::Checker {
                        a: [0.8, 0.78, 0.6],
                        b: [0.6, 0.58, 0.4],
                        size: 0.6,
                    },
                ],
            },
            boxes: Vec::new(),
            action_centre: Vector2::zeros(),
            action_half_extent: Vector2::new(width / 4.0, depth / 4.0),
        }
    }

    /// A random room with furniture near the walls and low clutter outside `keep_out` (the
    /// people's discs (x, z, radius)) and `ring_clear` (the camera ring's inner/outer radius
    /// band is kept free of tall boxes).
    pub(crate) fn generate(
        config: &SceneConfig,
        keep_out: &[(Vector2<f64>, f64)],
        rng: &mut StdRng,
    ) -> Scene {
        let w = uniform(rng, config.width_m.0, config.width_m.1);
        let d = uniform(rng, config.depth_m.0, config.depth_m.1);
        let h = uniform(rng, config.height_m.0, config.height_m.1);
        let mut scene = Scene::empty_room(w, d, h);
        if let Material::Checker { size, .. } = &mut scene.room.floor {
            *size = config.checker_m;
        }
        scene.action_half_extent =
            Vector2::new(config.action_half_extent_m.0, config.action_half_extent_m.1);
        let palette = [
            [0.8, 0.2, 0.2],
            [0.2, 0.5, 0.8],
            [0.9, 0.75, 0.2],
            [0.3, 0.7, 0.35],
            [0.6, 0.4, 0.25],
            [0.85, 0.85, 0.85],
            [0.25, 0.25, 0.3],
        ];
        let material = |rng: &mut StdRng| {
            let a =
                palette[(uniform(rng, 0.0, palette.len() as f64) as usize).min(palette.len() - 1)];
            let b = a.map(|c| c * 0.6);
            match (uniform(rng, 0.0, 3.0)) as u32 {
                0 => Material::Uniform(a),
                1 => Material::Checker {
                    a,
                    b,
                    size: uniform(rng, 0.1, 0.3),
                },
                _ => Material::Stripes {
                    a,
                    b,
                    size: uniform(rng, 0.05, 0.2),
                },
            }
        };
        // Furniture: against a random wall, yaw aligned with it up to ±10°.
        for _ in 0..config.furniture {
            for _try in 0..20 {
                let half = Vector3::new(
                    uniform(rng, 0.25, 1.0),
                    uniform(rng, 0.2, 1.1),
                    uniform(rng, 0.2, 0.5),
                );
                let wall = (uniform(rng, 0.0, 4.0) as usize).min(3);
                let gap = half.z + 0.05;
                let (x, z, yaw) = match wall {
                    0 => (
                        scene.room.min.x + gap,
                        uniform(rng, -d / 2.0 + 1.0, d / 2.0 - 1.0),
                        std::f64::consts::FRAC_PI_2,
                    ),
                    1 => (
                        scene.room.max.x - gap,
                        uniform(rng, -d / 2.0 + 1.0, d / 2.0 - 1.0),
                        std::f64::consts::FRAC_PI_2,
                    ),
                    2 => (
                        uniform(rng, -w / 2.0 + 1.0, w / 2.0 - 1.0),
                        scene.room.min.y + gap,
                        0.0,
                    ),
                    _ => (
                        uniform(rng, -w / 2.0 + 1.0, w / 2.0 - 1.0),
                        scene.room.max.y - gap,
                        0.0,
                    ),
                };
                let b = SceneBox {
                    base_centre: Vector3::new(x, 0.0, z),
                    half,
                    yaw: yaw + uniform(rng, -0.17, 0.17),
                    material: material(rng),
                };
                if scene.fits(&b, keep_out) {
                    scene.boxes.push(b);
                    break;
                }
            }
        }
        // Clutter: low boxes anywhere inside the room.
        for _ in 0..config.clutter {
            for _try in 0..20 {
                let half = Vector3::new(
                    uniform(rng, 0.1, 0.35),
                    uniform(rng, 0.05, 0.3),
                    uniform(rng, 0.1, 0.35),
                );
                let b = SceneBox {
                    base_centre: Vector3::new(
                        uniform(rng, -w / 2.0 + 0.5, w / 2.0 - 0.5),
                        0.0,
                        uniform(rng, -d / 2.0 + 0.5, d / 2.0 - 0.5),
                    ),
                    half,
                    yaw: uniform(rng, -std::f64::consts::PI, std::f64::consts::PI),
                    material: material(rng),
                };
                if scene.fits(&b, keep_out) {
                    scene.boxes.push(b);
                    break;
                }
            }
        }
        scene
    }

    /// Whether a box stays clear of other boxes (by its bounding circle) and of the discs.
    fn fits(&self, b: &SceneBox, keep_out: &[(Vector2<f64>, f64)]) -> bool {
        let c = Vector2::new(b.base_centre.x, b.base_centre.z);
        let r = Vector2::new(b.half.x, b.half.z).norm();
        keep_out.iter().all(|(p, pr)| (c - p).norm() > r + pr)
            && self.boxes.iter().all(|o| {
                let oc = Vector2::new(o.base_centre.x, o.base_centre.z);
                (c - oc).norm() > r + Vector2::new(o.half.x, o.half.z).norm()
            })
    }

    /// Whether a point is inside the room and clear of every box by `margin`.
    pub fn is_free(&self, p: &Vector3<f64>, margin: f64) -> bool {
        let r = &self.room;
        p.x > r.min.x + margin
            && p.x < r.max.x - margin
            && p.z > r.min.y + margin
            && p.z < r.max.y - margin
            && p.y > margin
            && p.y < r.height - margin
            && self.boxes.iter().all(|b| !b.contains(p, margin))
    }

    /// The first surface along origin + t · dir, t > 0. From inside the room every ray hits
    /// something (the room's faces close it).
    pub fn cast(&self, origin: &Vector3<f64>, dir: &Vector3<f64>) -> Option<Hit> {
        self.caster().cast(origin, dir)
    }

    /// The scene prepared for casting many rays.
    pub fn caster(&self) -> Caster<'_> {
        Caster {
            scene: self,
            boxes: self.boxes.iter().map(PreparedBox::new).collect(),
        }
    }

    fn cast_with(
        &self,
        boxes: &[PreparedBox],
        origin: &Vector3<f64>,
        dir: &Vector3<f64>,
    ) -> Option<Hit> {
        let r = &self.room;
        // Exit from the room box.
        let mut best: Option<(f64, Vector3<f64>, u32)> = None;
        let mut consider = |t: f64, n: Vector3<f64>, id: u32| {
            if t > 1e-9 && best.is_none_or(|(bt, _, _)| t < bt) {
                best = Some((t, n, id));
            }
        };
        if dir.y < 0.0 {
            consider(-origin.y / dir.y, Vector3::y(), FLOOR);
        } else if dir.y > 0.0 {
            consider((r.height - origin.y) / dir.y, -Vector3::y(), CEILING);
        }
        if dir.x < 0.0 {
            consider((r.min.x - origin.x) / dir.x, Vector3::x(), WALLS[0]);
        } else if dir.x > 0.0 {
            consider((r.max.x - origin.x) / dir.x, -Vector3::x(), WALLS[1]);
        }
        if dir.z < 0.0 {
            consider((r.min.y - origin.z) / dir.z, Vector3::z(), WALLS[2]);
        } else if dir.z > 0.0 {
            consider((r.max.y - origin.z) / dir.z, -Vector3::z(), WALLS[3]);
        }
        for (b, sb) in boxes.iter().enumerate() {
            if let Some((t, n)) = sb.intersect(origin, dir, 1e-9) {
                consider(t, n, FIRST_BOX + b as u32);
            }
        }
        best.map(|(t, normal, primitive)| Hit {
            t,
            point: origin + t * dir,
            normal,
            primitive,
        })
    }

    /// The unshaded colour of a hit.
    pub fn albedo(&self, hit: &Hit) -> [f32; 3] {
        let p = &hit.point;
        let r = &self.room;
        match hit.primitive {
            FLOOR => r.floor.colour(p.x, p.z),
            CEILING => r.ceiling.colour(p.x, p.z),
            id if id < FIRST_BOX => {
                let w = (id - WALLS[0]) as usize;
                let s = if w < 2 { p.z } else { p.x };
                r.walls[w].colour(s, p.y)
            }
            id => match self.boxes.get((id - FIRST_BOX) as usize) {
                Some(b) => {
                    let l = b.to_local(p);
                    let s = if hit.normal.y.abs() > 0.5 {
                        l.z
                    } else {
                        l.x + l.z
                    };
                    b.material.colour(s, l.y)
                }
                None => [0.5; 3],
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rays_hit_floor_walls_and_boxes() {
        let mut scene = Scene::empty_room(10.0, 8.0, 3.0);
        let o = Vector3::new(0.0, 1.5, 0.0);
        let hit = scene.cast(&o, &Vector3::new(0.0, -1.0, 1.0)).unwrap();
        assert_eq!(hit.primitive, FLOOR);
        assert!((hit.point - Vector3::new(0.0, 0.0, 1.5)).norm() < 1e-12);
        let hit = scene.cast(&o, &Vector3::new(1.0, 0.0, 0.0)).unwrap();
        assert_eq!(hit.primitive, WALLS[1]);
        assert!((hit.t - 5.0).abs() < 1e-12);
        assert_eq!(hit.normal, -Vector3::x());
        // A yawed box 2 m ahead along +z.
        scene.boxes.push(SceneBox {
            base_centre: Vector3::new(0.0, 0.0, 2.5),
            half: Vector3::new(0.5, 1.0, 0.5),
            yaw: std::f64::consts::FRAC_PI_4,
            material: Material::Uniform([1.0, 0.0, 0.0]),
        });
        let hit = scene.cast(&o, &Vector3::new(0.0, 0.0, 1.0)).unwrap();
        assert_eq!(hit.primitive, FIRST_BOX);
        // The corner of a 45°-yawed unit square faces the ray: at z = 2.5 − √0.5.
        assert!(
            (hit.point.z - (2.5 - 0.5f64.sqrt())).abs() < 1e-9,
            "{:?}",
            hit.point
        );
        assert!(hit.normal.dot(&Vector3::z()) < 0.0);
        // Above the box the ray reaches the wall.
        let hit = scene
            .cast(&Vector3::new(0.0, 2.5, 0.0), &Vector3::z())
            .unwrap();
        assert_eq!(hit.primitive, WALLS[3]);
        assert!(!scene.is_free(&Vector3::new(0.0, 0.5, 2.5), 0.0));
        assert!(scene.is_free(&Vector3::new(0.0, 0.5, -2.5), 0.1));
    }
}
