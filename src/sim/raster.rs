//! Per-view rendering: depth (z along the optical axis, metres), surface ids and rgb8 colour
//! in any pixel frame (the pointmap's, or a downsampled full image for occlusion tests). The
//! scene is ray-cast through pixel centres; body meshes are rasterised over it with a z-buffer
//! (perspective-correct depth, two-sided triangles, flat Lambert shading).

use nalgebra::{Vector2, Vector3};

use super::people::PosedPerson;
use super::scene::Scene;
use crate::body::BodyModel;
use crate::geometry::{PinholeCamera, Se3};

/// Surface id of pixels that see nothing.
pub const NO_SURFACE: u32 = u32::MAX;
/// Surface id of person h is `PERSON_BASE + h` (h = index in the frame's people list);
/// smaller ids are scene primitives ([`super::scene::FLOOR`] …).
pub const PERSON_BASE: u32 = 1 << 16;
/// Triangles with a vertex closer than this to the camera plane are skipped, metres.
pub const NEAR_M: f64 = 0.05;

/// Ambient share of the Lambert shading and the light direction (towards the light, world).
const AMBIENT: f32 = 0.4;
fn light_world() -> Vector3<f64> {
    Vector3::new(0.35, 1.0, 0.25).normalize()
}

/// A view to render: pose, intrinsics in the target's pixel frame, size.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// Pose of the view: world → camera optical frame.
    pub camera_from_world: Se3,
    /// Intrinsics in the target's pixels.
    pub camera: PinholeCamera,
    /// Target width, pixels.
    pub width: u32,
    /// Target height, pixels.
    pub height: u32,
}

/// A rendered view, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Render {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// z in the camera frame (metres); +∞ where nothing was hit.
    pub depth: Vec<f32>,
    /// Surface id seen per pixel: a scene primitive, `PERSON_BASE + h`, or [`NO_SURFACE`].
    pub surface: Vec<u32>,
    /// Shaded colour; empty when not requested.
    pub colour: Vec<[u8; 3]>,
}

impl Render {
    /// The depth at a continuous pixel position, or `None` outside.
    pub fn depth_at(&self, p: &Vector2<f64>) -> Option<(f32, u32)> {
        if p.x < 0.0 || p.y < 0.0 {
            return None;
        }
        let (u, v) = (p.x as usize, p.y as usize);
        if u >= self.width as usize || v >= self.height as usize {
            return None;
        }
        let i = v * self.width as usize + u;
        Some((self.depth[i], self.surface[i]))
    }
}

fn shade(albedo: [f32; 3], normal: &Vector3<f64>) -> [u8; 3] {
    let lambert = normal.dot(&light_world()).max(0.0) as f32;
    let k = AMBIENT + (1.0 - AMBIENT) * lambert;
    albedo.map(|c| (c * k * 255.0).round().clamp(0.0, 255.0) as u8)
}

/// Ray-casts the static scene through every pixel centre.
pub fn render_scene(scene: &Scene, view: &View, with_colour: bool) -> Render {
    let (w, h) = (view.width as usize, view.height as usize);
    let world_from_camera = view.camera_from_world.inverse();
    let origin = world_from_camera.translation;
    let caster = scene.caster();
    let mut depth = vec![f32::INFINITY; w * h];
    let mut surface = vec![NO_SURFACE; w * h];
    let mut colour = if with_colour {
        vec![[0u8; 3]; w * h]
    } else {
        Vec::new()
    };
    for v in 0..h {
        for u in 0..w {
            let ray_c = view
                .camera
                .unproject(&Vector2::new(u as f64 + 0.5, v as f64 + 0.5));
            let dir = world_from_camera.rotation.act(&ray_c);
            if let Some(hit) = caster.cast(&origin, &dir) {
                let i = v * w + u;
                // The ray has z = 1 in the camera frame, so t is the depth.
                depth[i] = hit.t as f32;
                surface[i] = hit.primitive;
                if with_colour {
                    colour[i] = shade(scene.albedo(&hit), &hit.normal);
                }
            }
        }
    }
    Render {
        width: view.width,
        height: view.height,
        depth,
        surface,
        colour,
    }
}

/// Per-vertex clothing labels of a model (0 skin, 1 shirt, 2 trousers, 3 shoes), from its
/// rest pose: head above the neck and hands beyond the wrists are skin, feet below the ankles
/// shoes, the rest above the pelvis shirt, below it trousers.
pub fn vertex_labels(body: &BodyModel) -> Vec<u8> {
    let rest = crate::body::BodyParams::rest(body.num_shape_components().min(10));
    let Ok(out) = body.forward(&rest, true) else {
        return vec![1; body.num_vertices()];
    };
    let j = &out.joints;
    let (neck, pelvis) = (j[12].y, j[0].y);
    let ankle = 0.5 * (j[7].y + j[8].y);
    let wrist = 0.5 * (j[20].x.abs() + j[21].x.abs());
    out.vertices
        .iter()
        .map(|p| {
            if p.y > neck + 0.02 || p.x.abs() > wrist - 0.01 {
                0
            } else if p.y < ankle + 0.03 {
                3
            } else if p.y > pelvis + 0.02 {
                1
            } else {
                2
            }
        })
        .collect()
}

/// A coarser face list for occlusion buffers, by vertex clustering of the rest pose: every
/// vertex is replaced by the first vertex of its `cell_m` grid cell, faces that collapse are
/// dropped and duplicates removed. The clustered mesh follows the skinned body (its vertices are
/// body vertices) within about a cell, and has no holes the full mesh lacks.
pub fn cluster_faces(body: &BodyModel, cell_m: f64) -> Vec<[u32; 3]> {
    let rest = crate::body::BodyParams::rest(body.num_shape_components().min(10));
    let Ok(out) = body.forward(&rest, true) else {
        return body.faces().to_vec();
    };
    let mut representative = std::collections::HashMap::new();
    let map: Vec<u32> = out
        .vertices
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let key = (
                (p.x / cell_m).floor() as i64,
                (p.y / cell_m).floor() as i64,
                (p.z / cell_m).floor() as i64,
            );
            *representative.entry(key).or_insert(i as u32)
        })
        .collect();
    let mut seen = std::collections::HashSet::new();
    body.faces()
        .iter()
        .filter_map(|f| {
            let g = f.map(|v| map.get(v as usize).copied().unwrap_or(v));
            if g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
                return None;
            }
            let mut key = g;
            key.sort_unstable();
            seen.insert(key).then_some(g)
        })
        .collect()
}

/// ⌊x⌋ without a libm call (saturating for huge values).
#[inline]
fn floor_i(x: f32) -> i32 {
    let i = x as i32;
    i - i32::from(x < i as f32)
}

/// ⌈x⌉ without a libm call.
#[inline]
fn ceil_i(x: f32) -> i32 {
    -floor_i(-x)
}

/// Rasterises the people's meshes over `render` (z-buffer). `people_colours[h]` holds
/// (shirt, trousers, skin) of person h; `labels` comes from [`vertex_labels`]. Returns each
/// person's projected mesh box (x0, y0, x1, y1) in the view's pixel frame, unclipped, over the
/// vertices in front of the camera (`None` when none is). With `vertices`, only those vertices
/// are projected (the ones `faces` uses; the box is over them too).
pub fn draw_people(
    render: &mut Render,
    view: &View,
    people: &[PosedPerson],
    people_colours: &[[[f32; 3]; 3]],
    faces: &[[u32; 3]],
    labels: &[u8],
    vertices: Option<&[u32]>,
) -> Vec<Option<[f64; 4]>> {
    let mut boxes = Vec::with_capacity(people.len());
    let with_colour = !render.colour.is_empty();
    let (w, h) = (render.width as i32, render.height as i32);
    let f = view.camera.focal;
    let (cx, cy) = (view.camera.principal_point.x, view.camera.principal_point.y);
    let light_c = view.camera_from_world.rotation.act(&light_world());
    let mut cam: Vec<Vector3<f64>> = Vec::new();
    // Screen x, y (pixels) and 1/z per vertex, f32; 1/z < 0 marks vertices too near.
    let mut screen: Vec<[f32; 3]> = Vec::new();
    for (hidx, person) in people.iter().enumerate() {
        let nv = person.vertices.len();
        cam.clear();
        screen.clear();
        if with_colour {
            cam.resize(nv, Vector3::repeat(f64::NAN));
        }
        screen.resize(nv, [0.0, 0.0, -1.0]);
        let mut bbox = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        let mut project = |v: usize| {
            let Some(x) = person.vertices.get(v) else {
                return;
            };
            let p = view.camera_from_world.act(x);
            if with_colour {
                cam[v] = p;
            }
            if p.z > NEAR_M {
                let (x, y) = (f * p.x / p.z + cx, f * p.y / p.z + cy);
                bbox = [
                    bbox[0].min(x),
                    bbox[1].min(y),
                    bbox[2].max(x),
                    bbox[3].max(y),
                ];
                screen[v] = [x as f32, y as f32, (1.0 / p.z) as f32];
            }
        };
        match vertices {
            Some(list) => list.iter().for_each(|&v| project(v as usize)),
            None => (0..nv).for_each(&mut project),
        }
        boxes.push((bbox[2] >= bbox[0]).then_some(bbox));
        let id = PERSON_BASE + hidx as u32;
        let palette = people_colours.get(hidx).copied().unwrap_or([[0.7; 3]; 3]);
        let n = screen.len();
        for tri in faces {
            let [a, b, c] = tri.map(|i| i as usize);
            if a >= n || b >= n || c >= n {
                continue;
            }
            let (sa, sb, sc) = (screen[a], screen[b], screen[c]);
            if sa[2] <= 0.0 || sb[2] <= 0.0 || sc[2] <= 0.0 {
                continue;
            }
            // Pixel centres (u + ½) inside the bounding box: u ∈ [ceil(min − ½), floor(max − ½)].
            let u0 = ceil_i(sa[0].min(sb[0]).min(sc[0]) - 0.5).max(0);
            let u1 = floor_i(sa[0].max(sb[0]).max(sc[0]) - 0.5).min(w - 1);
            if u0 > u1 {
                continue;
            }
            let v0 = ceil_i(sa[1].min(sb[1]).min(sc[1]) - 0.5).max(0);
            let v1 = floor_i(sa[1].max(sb[1]).max(sc[1]) - 0.5).min(h - 1);
            if v0 > v1 {
                continue;
            }
            let area = (sb[0] - sa[0]) * (sc[1] - sa[1]) - (sb[1] - sa[1]) * (sc[0] - sa[0]);
            if area.abs() < 1e-9 {
                continue;
            }
            let inv_area = 1.0 / area;
            // Flat Lambert colour, computed at the triangle's first visible pixel.
            let mut colour: Option<[u8; 3]> = None;
            let shade_triangle = || {
                let n = (cam[b] - cam[a]).cross(&(cam[c] - cam[a]));
                let mut n = n.normalize();
                if n.dot(&cam[a]) > 0.0 {
                    n = -n;
                }
                let albedo = match labels.get(a).copied().unwrap_or(1) {
                    0 => palette[2],
                    1 => palette[0],
                    2 => palette[1],
                    _ => [0.15, 0.15, 0.17],
                };
                let lambert = n.dot(&light_c).max(0.0) as f32;
                let k = AMBIENT + (1.0 - AMBIENT) * lambert;
                albedo.map(|x| (x * k * 255.0).round().clamp(0.0, 255.0) as u8)
            };
            for v in v0..=v1 {
                let py = v as f32 + 0.5;
                for u in u0..=u1 {
                    let px = u as f32 + 0.5;
                    let w0 = ((sb[0] - px) * (sc[1] - py) - (sb[1] - py) * (sc[0] - px)) * inv_area;
                    let w1 = ((sc[0] - px) * (sa[1] - py) - (sc[1] - py) * (sa[0] - px)) * inv_area;
                    let w2 = 1.0 - w0 - w1;
                    if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                        continue;
                    }
                    let z = 1.0 / (w0 * sa[2] + w1 * sb[2] + w2 * sc[2]);
                    let i = (v * w + u) as usize;
                    if z < render.depth[i] {
                        render.depth[i] = z;
                        render.surface[i] = id;
                        if with_colour {
                            render.colour[i] = *colour.get_or_insert_with(shade_triangle);
                        }
                    }
                }
            }
        }
    }
    boxes
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::So3;
    use crate::sim::scene::{Scene, FLOOR};

    #[test]
    fn a_triangle_is_drawn_at_its_perspective_correct_depth() {
        let view = View {
            camera_from_world: Se3::identity(),
            camera: PinholeCamera::new(100.0, 50.0, 50.0),
            width: 100,
            height: 100,
        };
        let mut render = Render {
            width: 100,
            height: 100,
            depth: vec![f32::INFINITY; 10_000],
            surface: vec![NO_SURFACE; 10_000],
            colour: Vec::new(),
        };
        // A slanted triangle: the plane z = 2 + x.
        let verts = vec![
            Vector3::new(-1.0, -1.0, 1.0),
            Vector3::new(1.0, -1.0, 3.0),
            Vector3::new(0.0, 1.0, 2.0),
        ];
        let person = PosedPerson {
            person_id: 0,
            params: crate::body::BodyParams::rest(0),
            joints: Vec::new(),
            vertices: verts,
            keypoints: Vec::new(),
            keypoint_available: Vec::new(),
            jumping: false,
            lowest_vertex_y: 0.0,
        };
        let boxes = draw_people(
            &mut render,
            &view,
            &[person],
            &[[[1.0; 3]; 3]],
            &[[0, 1, 2]],
            &[1, 1, 1],
            None,
        );
        let b = boxes[0].unwrap();
        // Unclipped: (−1, −1, 1) projects to (−50, −50), (1, −1, 3) to (83.3, 16.7).
        let expect = [-50.0, -50.0, 100.0 / 3.0 + 50.0, 100.0];
        assert!(
            b.iter().zip(expect).all(|(x, e)| (x - e).abs() < 1e-9),
            "{b:?}"
        );
        let mut drawn = 0;
        for v in 0..100 {
            for u in 0..100 {
                let i = v * 100 + u;
                if render.surface[i] == PERSON_BASE {
                    drawn += 1;
                    let ray = view
                        .camera
                        .unproject(&Vector2::new(u as f64 + 0.5, v as f64 + 0.5));
                    // On the plane z = 2 + x: z = 2 + z·rx → z = 2 / (1 − rx).
                    let expect = 2.0 / (1.0 - ray.x);
                    assert!((f64::from(render.depth[i]) - expect).abs() < 1e-4);
                }
            }
        }
        assert!(drawn > 100);
    }

    #[test]
    fn clustered_faces_are_fewer_and_cover_the_same_silhouette() {
        let body = BodyModel::open_body().unwrap();
        let coarse = cluster_faces(&body, 0.03);
        assert!(
            coarse.len() * 3 < body.faces().len(),
            "{} faces",
            coarse.len()
        );
        let mut params = crate::body::BodyParams::rest(10);
        params.transl = Vector3::new(0.0, 0.0, 3.0);
        let out = body.forward(&params, true).unwrap();
        let person = PosedPerson {
            person_id: 0,
            params,
            joints: out.joints,
            vertices: out.vertices,
            keypoints: Vec::new(),
            keypoint_available: Vec::new(),
            jumping: false,
            lowest_vertex_y: 0.0,
        };
        let view = View {
            camera_from_world: Se3::identity(),
            camera: PinholeCamera::new(150.0, 80.0, 60.0),
            width: 160,
            height: 120,
        };
        let blank = Render {
            width: 160,
            height: 120,
            depth: vec![f32::INFINITY; 160 * 120],
            surface: vec![NO_SURFACE; 160 * 120],
            colour: Vec::new(),
        };
        let draw = |faces: &[[u32; 3]]| {
            let mut r = blank.clone();
            draw_people(
                &mut r,
                &view,
                std::slice::from_ref(&person),
                &[[[1.0; 3]; 3]],
                faces,
                &[],
                None,
            );
            r
        };
        let (fine, rough) = (draw(body.faces()), draw(&coarse));
        let covered = fine.surface.iter().filter(|&&s| s == PERSON_BASE).count();
        let mut differ = 0;
        for i in 0..fine.depth.len() {
            let (a, b) = (fine.depth[i], rough.depth[i]);
            if a.is_finite() != b.is_finite() {
                differ += 1;
            } else if a.is_finite() {
                assert!((a - b).abs() < 0.06, "depth {a} vs {b}");
            }
        }
        assert!(covered > 500);
        assert!(differ * 10 < covered, "{differ} of {covered} pixels differ");
    }

    #[test]
    fn scene_depth_is_the_optical_z_of_the_hit() {
        let scene = Scene::empty_room(10.0, 10.0, 3.0);
        // Camera 2 m up looking straight down.
        let r = So3::exp(&Vector3::new(-std::f64::consts::FRAC_PI_2, 0.0, 0.0));
        let centre = Vector3::new(0.5, 2.0, 0.0);
        let pose = Se3::new(r, -r.act(&centre));
        assert!((pose.rotation.act(&Vector3::new(0.0, -1.0, 0.0)) - Vector3::z()).norm() < 1e-12);
        let view = View {
            camera_from_world: pose,
            camera: PinholeCamera::new(40.0, 32.0, 24.0),
            width: 64,
            height: 48,
        };
        let render = render_scene(&scene, &view, true);
        assert!(render.surface.iter().all(|&s| s == FLOOR));
        assert!(render.depth.iter().all(|&d| (d - 2.0).abs() < 1e-5));
        // The checker shows two shades.
        let first = render.colour[0];
        assert!(render.colour.iter().any(|c| *c != first));
    }
}
