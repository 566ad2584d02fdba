//! Dependency-light pictures of reconstructions (the paper's Fig. 3): top and camera views of
//! frusta, skeletons, meshes and point clouds, estimate over ghosted truth, written as PNG.

mod canvas;
mod font;
mod glyphs;
mod png;
mod view;

#[cfg(test)]
mod tests;

use std::path::{Path, PathBuf};

use nalgebra::Vector3;

pub use canvas::{Canvas, Rgb, MAX_SIDE};
pub use font::{text_width, GLYPH_HEIGHT, GLYPH_WIDTH, LINE_HEIGHT};
pub use glyphs::{
    palette, smplx_bones, CameraGlyph, Mesh, SceneGlyphs, Skeleton, COCO17_BONES, PALETTE,
};
pub use png::{decode_png, encode_png, write_png, PNG_SIGNATURE};
pub use view::{CameraView, Projector, TopView, View, NEAR_M};

/// Errors of the renderer.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A file could not be written.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A canvas whose pixel buffer does not hold width × height × 3 bytes (or a side of 0).
    #[error("canvas {width} × {height} with {bytes} pixel bytes cannot be encoded (needs sides ≥ 1 and width × height × 3 bytes)")]
    BadCanvas {
        /// Canvas width, pixels.
        width: u32,
        /// Canvas height, pixels.
        height: u32,
        /// Bytes in the pixel buffer.
        bytes: usize,
    },
    /// [`RenderError::BadCanvas`], naming the file being written.
    #[error("{path}: canvas {width} × {height} with {bytes} pixel bytes cannot be encoded (needs sides ≥ 1 and width × height × 3 bytes)")]
    BadCanvasAt {
        /// The file.
        path: PathBuf,
        /// Canvas width, pixels.
        width: u32,
        /// Canvas height, pixels.
        height: u32,
        /// Bytes in the pixel buffer.
        bytes: usize,
    },
    /// PNG encoding failed.
    #[error("PNG compression failed: {message}")]
    Encode {
        /// The encoder's error.
        message: String,
    },
    /// A PNG could not be decoded.
    #[error("PNG decoding: {message}")]
    Decode {
        /// What is wrong with the data.
        message: String,
    },
}

impl RenderError {
    /// The same error naming the file it concerns.
    fn at(self, path: &Path) -> RenderError {
        match self {
            RenderError::BadCanvas {
                width,
                height,
                bytes,
            } => RenderError::BadCanvasAt {
                path: path.to_path_buf(),
                width,
                height,
                bytes,
            },
            RenderError::Encode { message } => RenderError::Io {
                path: path.to_path_buf(),
                source: std::io::Error::other(message),
            },
            e => e,
        }
    }
}

/// Colours and sizes of a panel.
#[derive(Debug, Clone, PartialEq)]
pub struct Style {
    /// Colour of the panel behind everything.
    pub background: Rgb,
    /// Panel area outside a camera view's image.
    pub letterbox: Rgb,
    /// Colour of headings, labels and notes.
    pub text: Rgb,
    /// Every truth glyph is drawn in this colour, under the estimate.
    pub truth: Rgb,
    /// Radius of cloud points, panel pixels.
    pub point_radius: f64,
    /// Width of bones and frustum edges, panel pixels.
    pub line_width: f64,
    /// Radius of joint dots, panel pixels.
    pub joint_radius: f64,
    /// Integer scale of the font (font pixels per panel pixel side).
    pub text_scale: u32,
    /// Draw a legend (people's labels, "truth") in the top-right corner.
    pub legend: bool,
    /// Also draw the truth's points (in [`Style::truth`], under the estimate's); off by
    /// default, as two clouds in one place hide each other.
    pub truth_points: bool,
    /// Smallest drawn frustum depth in top views, panel pixels (frusta of the true size are
    /// specks in a room-sized view).
    pub min_frustum_px: f64,
    /// Meshes are drawn this much nearer the viewer than they are, so the cloud's points on
    /// a body's surface do not speckle it, metres.
    pub mesh_depth_bias_m: f64,
}

impl Default for Style {
    fn default() -> Self {
        Self {
            background: [22, 24, 29],
            letterbox: [10, 11, 13],
            text: [235, 235, 235],
            truth: [150, 150, 150],
            point_radius: 1.5,
            line_width: 2.0,
            joint_radius: 2.5,
            text_scale: 2,
            legend: true,
            truth_points: false,
            min_frustum_px: 28.0,
            mesh_depth_bias_m: 0.15,
        }
    }
}

fn shade(colour: Rgb, k: f64) -> Rgb {
    colour.map(|c| (f64::from(c) * k.clamp(0.0, 1.0)).round() as u8)
}

fn mesh_colour(proj: &Projector, tri: [&Vector3<f64>; 3], colour: Rgb) -> Option<Rgb> {
    let n = (tri[1] - tri[0]).cross(&(tri[2] - tri[0]));
    let len = n.norm();
    if !(len.is_finite() && len > 0.0) {
        return None;
    }
    let centroid = (tri[0] + tri[1] + tri[2]) / 3.0;
    let d = proj.view_direction(&centroid);
    Some(shade(colour, 0.3 + 0.7 * (n.dot(&d) / len).abs()))
}

fn draw_points(
    canvas: &mut Canvas,
    proj: &Projector,
    scene: &SceneGlyphs,
    r: f64,
    ghost: Option<Rgb>,
) {
    for (p, c) in &scene.points {
        let p = Vector3::new(f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
        if !proj.below_ceiling(&p) {
            continue;
        }
        if let Some(q) = proj.project(&p) {
            canvas.disc_z([q[0], q[1]], r, q[2], ghost.unwrap_or(*c));
        }
    }
}

fn draw_meshes(
    canvas: &mut Canvas,
    proj: &Projector,
    scene: &SceneGlyphs,
    bias: f64,
    ghost: Option<Rgb>,
) {
    let bias = if bias.is_finite() { bias } else { 0.0 };
    for m in &scene.meshes {
        let screen: Vec<Option<[f64; 3]>> = m
            .vertices
            .iter()
            .map(|v| proj.project(v).map(|q| [q[0], q[1], q[2] - bias]))
            .collect();
        for f in &m.faces {
            let idx = f.map(|i| i as usize);
            if idx.iter().any(|&i| i >= m.vertices.len()) {
                continue;
            }
            let (Some(a), Some(b), Some(c)) = (screen[idx[0]], screen[idx[1]], screen[idx[2]])
            else {
                continue;
            };
            let tri = idx.map(|i| &m.vertices[i]);
            if let Some(colour) = mesh_colour(proj, tri, ghost.unwrap_or(m.colour)) {
                canvas.triangle_z([a, b, c], colour);
            }
        }
    }
}

fn draw_segment(
    canvas: &mut Canvas,
    proj: &Projector,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    width: f64,
    colour: Rgb,
) {
    if let Some((p, q)) = proj.project_segment(a, b) {
        canvas.thick_line([p[0], p[1]], [q[0], q[1]], width, colour);
    }
}

fn draw_skeletons(
    canvas: &mut Canvas,
    proj: &Projector,
    scene: &SceneGlyphs,
    style: &Style,
    ghost: Option<Rgb>,
) {
    let width = if ghost.is_some() {
        style.line_width + 2.0
    } else {
        style.line_width
    };
    for s in &scene.skeletons {
        let colour = ghost.unwrap_or(s.colour);
        for &(a, b) in &s.bones {
            if let (Some(pa), Some(pb)) = (s.joints.get(a), s.joints.get(b)) {
                draw_segment(canvas, proj, pa, pb, width, colour);
            }
        }
        if ghost.is_none() {
            for j in &s.joints {
                if let Some(q) = proj.project(j) {
                    canvas.disc([q[0], q[1]], style.joint_radius, colour);
                }
            }
        }
    }
}

fn draw_cameras(
    canvas: &mut Canvas,
    proj: &Projector,
    scene: &SceneGlyphs,
    style: &Style,
    ghost: Option<Rgb>,
    labels: bool,
) {
    for c in &scene.cameras {
        let centre = c.centre();
        let depth = match proj {
            Projector::Top { scale, .. } => c.frustum_depth_m.max(style.min_frustum_px / scale),
            Projector::Camera {
                camera_from_world, ..
            } => {
                // A camera at (or next to) the viewer would frame the whole panel.
                let viewer = camera_from_world.camera_centre();
                if (centre - viewer).norm() < (2.0 * c.frustum_depth_m).max(0.5) {
                    continue;
                }
                c.frustum_depth_m
            }
        };
        let colour = ghost.unwrap_or(c.colour);
        let width = if ghost.is_some() {
            style.line_width + 1.0
        } else {
            style.line_width
        };
        for (a, b) in c.frustum_segments_at(depth) {
            draw_segment(canvas, proj, &a, &b, width, colour);
        }
        if labels && ghost.is_none() && !c.label.is_empty() {
            // Behind the camera, away from its frustum, centred on the viewing axis.
            let ahead = c.world_from_camera.act(&Vector3::new(0.0, 0.0, depth));
            if let (Some(q), Some(f)) = (proj.project(&centre), proj.project(&ahead)) {
                let s = style.text_scale.clamp(1, 8);
                let (dx, dy) = (f[0] - q[0], f[1] - q[1]);
                let n = dx.hypot(dy).max(1e-9);
                let (tw, th) = (
                    f64::from(text_width(&c.label, s)),
                    f64::from(GLYPH_HEIGHT * s),
                );
                // Far enough back that the label's box clears the apex in any direction.
                let back = 0.5 * (tw * (dx / n).abs() + th * (dy / n).abs()) + f64::from(3 * s);
                let (x, y) = (
                    q[0] - dx / n * back - tw / 2.0,
                    q[1] - dy / n * back - th / 2.0,
                );
                canvas.text(x.round() as i64, y.round() as i64, &c.label, colour, s);
            }
        }
    }
}

/// A panel with the default [`Style`] and no notes.
pub fn render_panel(
    scene: &SceneGlyphs,
    truth: Option<&SceneGlyphs>,
    view: &View,
    size: (u32, u32),
    title: &str,
) -> Canvas {
    render_panel_with(scene, truth, view, size, title, &[], &Style::default())
}

/// A panel: the view's content (the estimate's points and meshes and the truth's meshes
/// z-buffered, then the truth's frusta and skeletons in [`Style::truth`], then the
/// estimate's), the title top-left, the legend top-right and `notes` (one per line, e.g.
/// "W-MPJPE 0.084 m") bottom-left. In camera views, cameras next to the viewer are not
/// drawn; in top views, frusta are at least [`Style::min_frustum_px`] deep.
pub fn render_panel_with(
    scene: &SceneGlyphs,
    truth: Option<&SceneGlyphs>,
    view: &View,
    size: (u32, u32),
    title: &str,
    notes: &[String],
    style: &Style,
) -> Canvas {
    let (w, h) = (size.0.clamp(1, MAX_SIDE), size.1.clamp(1, MAX_SIDE));
    let proj = view.projector(w, h);
    let mut canvas = match &proj {
        Projector::Camera { image, .. } => {
            let mut c = Canvas::new(w, h, style.letterbox);
            let (x0, y0) = (image[0].round(), image[1].round());
            let (iw, ih) = (
                (image[2].round() - x0).max(0.0),
                (image[3].round() - y0).max(0.0),
            );
            c.fill_rect(x0 as i64, y0 as i64, iw as u32, ih as u32, style.background);
            c
        }
        Projector::Top { .. } => Canvas::new(w, h, style.background),
    };
    let truth_colour = Some(style.truth);
    // The estimate first, so that where its points coincide with the truth's it wins.
    let bias = style.mesh_depth_bias_m;
    draw_points(&mut canvas, &proj, scene, style.point_radius, None);
    draw_meshes(&mut canvas, &proj, scene, bias, None);
    if let Some(t) = truth {
        if style.truth_points {
            draw_points(&mut canvas, &proj, t, style.point_radius, truth_colour);
        }
        draw_meshes(&mut canvas, &proj, t, bias, truth_colour);
    }
    canvas.clear_depth();
    let top = matches!(proj, Projector::Top { .. });
    if let Some(t) = truth {
        draw_cameras(&mut canvas, &proj, t, style, truth_colour, top);
        draw_skeletons(&mut canvas, &proj, t, style, truth_colour);
    }
    draw_cameras(&mut canvas, &proj, scene, style, None, top);
    draw_skeletons(&mut canvas, &proj, scene, style, None);
    if let Projector::Camera { image, .. } = &proj {
        let (x0, y0) = (image[0].round(), image[1].round());
        let (iw, ih) = (
            (image[2].round() - x0).max(0.0),
            (image[3].round() - y0).max(0.0),
        );
        canvas.rect(x0 as i64, y0 as i64, iw as u32, ih as u32, [70, 70, 78]);
    }
    annotate(&mut canvas, scene, truth.is_some(), title, notes, style);
    canvas
}

fn annotate(
    canvas: &mut Canvas,
    scene: &SceneGlyphs,
    with_truth: bool,
    title: &str,
    notes: &[String],
    style: &Style,
) {
    let big = style.text_scale.clamp(1, 8);
    let backdrop = style.letterbox;
    let pad = i64::from(4 * big);
    if !title.is_empty() {
        canvas.label(pad, pad, title, style.text, backdrop, big);
    }
    if !notes.is_empty() {
        let text = notes.join("\n");
        let lines = notes.len() as u32;
        let h = (lines * LINE_HEIGHT - (LINE_HEIGHT - GLYPH_HEIGHT)) * big;
        let y = i64::from(canvas.height) - i64::from(h) - pad;
        canvas.label(pad, y, &text, style.text, backdrop, big);
    }
    if !style.legend {
        return;
    }
    let mut entries: Vec<(String, Rgb)> = scene
        .skeletons
        .iter()
        .filter(|s| !s.label.is_empty())
        .map(|s| (s.label.clone(), s.colour))
        .collect();
    if with_truth {
        entries.push(("truth".to_string(), style.truth));
    }
    if entries.is_empty() {
        return;
    }
    let line = i64::from(LINE_HEIGHT * big);
    let swatch = i64::from(10 * big);
    let widest = entries
        .iter()
        .map(|(t, _)| text_width(t, big))
        .max()
        .unwrap_or(0);
    let box_w = widest as i64 + swatch + i64::from(4 * big);
    let x = i64::from(canvas.width) - box_w - pad;
    let total_h = line * entries.len() as i64 - i64::from((LINE_HEIGHT - GLYPH_HEIGHT) * big);
    canvas.shade_rect(
        x - i64::from(2 * big),
        pad - i64::from(2 * big),
        (box_w + i64::from(4 * big)) as u32,
        (total_h + i64::from(4 * big)) as u32,
        backdrop,
        0.7,
    );
    for (k, (text, colour)) in entries.iter().enumerate() {
        let y = pad + k as i64 * line;
        let mid = y as f64 + f64::from(GLYPH_HEIGHT * big) / 2.0;
        canvas.thick_line(
            [x as f64, mid],
            [(x + swatch - i64::from(2 * big)) as f64, mid],
            f64::from(2 * big),
            *colour,
        );
        canvas.text(x + swatch + i64::from(2 * big), y, text, style.text, big);
    }
}

/// Panels tiled left to right, top to bottom in `columns` columns (at least 1), each cell the
/// size of the largest panel, 4-pixel gutters; an empty list gives a 1 × 1 canvas.
pub fn figure(panels: &[Canvas], columns: usize) -> Canvas {
    const GAP: u32 = 4;
    let background: Rgb = [0, 0, 0];
    if panels.is_empty() {
        return Canvas::new(1, 1, background);
    }
    let columns = columns.clamp(1, panels.len());
    let rows = panels.len().div_ceil(columns);
    let cw = panels
        .iter()
        .map(|p| p.width)
        .max()
        .unwrap_or(1)
        .min(MAX_SIDE);
    let ch = panels
        .iter()
        .map(|p| p.height)
        .max()
        .unwrap_or(1)
        .min(MAX_SIDE);
    let side = |n: usize, cell: u32| {
        let total = n as u64 * u64::from(cell + GAP) + u64::from(GAP);
        total.min(u64::from(MAX_SIDE)) as u32
    };
    let (w, h) = (side(columns, cw), side(rows, ch));
    let mut out = Canvas::new(w, h, background);
    for (i, p) in panels.iter().enumerate() {
        let (col, row) = ((i % columns) as i64, (i / columns) as i64);
        let (x, y) = (
            i64::from(GAP) + col * i64::from(cw + GAP),
            i64::from(GAP) + row * i64::from(ch + GAP),
        );
        if x >= i64::from(w) || y >= i64::from(h) {
            continue;
        }
        out.blit(p, x, y);
    }
    out
}

/// A figure with a heading line above it.
pub fn with_heading(figure: &Canvas, heading: &str, style: &Style) -> Canvas {
    let s = style.text_scale.clamp(1, 8);
    let band = (LINE_HEIGHT + 4) * s;
    let mut out = Canvas::new(
        figure.width.max(1),
        figure.height.saturating_add(band).min(MAX_SIDE),
        [0, 0, 0],
    );
    out.text(i64::from(3 * s), i64::from(3 * s), heading, style.text, s);
    out.blit(figure, 0, i64::from(band));
    out
}
