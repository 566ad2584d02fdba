//! An RGB raster with clipped 2D primitives: lines, discs, triangles (optionally z-buffered),
//! rectangles, text and blits. Coordinates are continuous pixels: pixel (i, j) covers
//! [i, i + 1) × [j, j + 1), x right, y down. Non-finite input draws nothing.
//!
//! Our own: the pictures need triangles and text under one z-buffer (meshes, skeletons and
//! labels in the camera views) in a few hundred lines; the PNG encoding is the `png`
//! crate's.

use super::font::{self, GLYPH_ADVANCE, GLYPH_HEIGHT, GLYPH_WIDTH, LINE_HEIGHT};

/// An 8-bit RGB colour.
pub type Rgb = [u8; 3];

/// Largest canvas side accepted by [`Canvas::new`] (larger requests are clamped).
pub const MAX_SIDE: u32 = 16_384;

/// An RGB image, row-major, 3 bytes per pixel, with an optional depth buffer. Drawing on a
/// canvas whose `rgb` does not hold width × height × 3 bytes draws nothing.
#[derive(Debug, Clone)]
pub struct Canvas {
    /// Width, pixels ([`Canvas::new`] clamps it to [`MAX_SIDE`]).
    pub width: u32,
    /// Height, pixels ([`Canvas::new`] clamps it to [`MAX_SIDE`]).
    pub height: u32,
    /// width × height × 3 bytes, rows top to bottom.
    pub rgb: Vec<u8>,
    /// Per-pixel depth of the z-buffered primitives (smaller is nearer); allocated on first
    /// use.
    depth: Option<Vec<f32>>,
}

fn finite2(p: [f64; 2]) -> bool {
    p[0].is_finite() && p[1].is_finite()
}

/// Canvases are equal when their sizes and pixels are (the depth buffer is scratch).
impl PartialEq for Canvas {
    fn eq(&self, other: &Self) -> bool {
        self.width == other.width && self.height == other.height && self.rgb == other.rgb
    }
}

impl Canvas {
    /// Whether `rgb` holds exactly width × height × 3 bytes.
    pub fn is_consistent(&self) -> bool {
        self.rgb.len() == self.width as usize * self.height as usize * 3
    }

    /// A canvas filled with `background`; sides are clamped to [`MAX_SIDE`].
    pub fn new(width: u32, height: u32, background: Rgb) -> Self {
        let (width, height) = (width.min(MAX_SIDE), height.min(MAX_SIDE));
        let n = width as usize * height as usize;
        let mut rgb = Vec::with_capacity(n * 3);
        for _ in 0..n {
            rgb.extend_from_slice(&background);
        }
        Self {
            width,
            height,
            rgb,
            depth: None,
        }
    }

    fn index(&self, x: i64, y: i64) -> Option<usize> {
        if x < 0
            || y < 0
            || x >= i64::from(self.width)
            || y >= i64::from(self.height)
            || !self.is_consistent()
        {
            None
        } else {
            Some(y as usize * self.width as usize + x as usize)
        }
    }

    /// The colour of pixel (x, y), if inside.
    pub fn pixel(&self, x: i64, y: i64) -> Option<Rgb> {
        self.index(x, y)
            .map(|i| [self.rgb[3 * i], self.rgb[3 * i + 1], self.rgb[3 * i + 2]])
    }

    /// Sets pixel (x, y); outside pixels are ignored.
    pub fn set(&mut self, x: i64, y: i64, colour: Rgb) {
        if let Some(i) = self.index(x, y) {
            self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
        }
    }

    /// Mixes `colour` into pixel (x, y) with opacity `alpha` ∈ [0, 1].
    pub fn blend(&mut self, x: i64, y: i64, colour: Rgb, alpha: f32) {
        if let Some(i) = self.index(x, y) {
            let a = if alpha.is_finite() {
                alpha.clamp(0.0, 1.0)
            } else {
                return;
            };
            for (k, &c) in colour.iter().enumerate() {
                let old = f32::from(self.rgb[3 * i + k]);
                self.rgb[3 * i + k] = (old + a * (f32::from(c) - old)).round() as u8;
            }
        }
    }

    /// Sets pixel (x, y) if `z` is nearer than what the depth buffer holds there.
    fn set_depth(&mut self, x: i64, y: i64, z: f32, colour: Rgb) {
        let Some(i) = self.index(x, y) else {
            return;
        };
        let n = self.width as usize * self.height as usize;
        let depth = self.depth.get_or_insert_with(|| vec![f32::INFINITY; n]);
        if z < depth[i] {
            depth[i] = z;
            self.rgb[3 * i..3 * i + 3].copy_from_slice(&colour);
        }
    }

    /// Forgets every depth written so far.
    pub fn clear_depth(&mut self) {
        self.depth = None;
    }

    /// Fills the axis-aligned rectangle with corner (x, y) and size w × h.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: u32, h: u32, colour: Rgb) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = (x + i64::from(w)).min(i64::from(self.width));
        let y1 = (y + i64::from(h)).min(i64::from(self.height));
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.set(xx, yy, colour);
            }
        }
    }

    /// Blends `colour` over the rectangle with opacity `alpha` (panel backdrops for text).
    pub fn shade_rect(&mut self, x: i64, y: i64, w: u32, h: u32, colour: Rgb, alpha: f32) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = (x + i64::from(w)).min(i64::from(self.width));
        let y1 = (y + i64::from(h)).min(i64::from(self.height));
        for yy in y0..y1 {
            for xx in x0..x1 {
                self.blend(xx, yy, colour, alpha);
            }
        }
    }

    /// The 1-pixel outline of a rectangle.
    pub fn rect(&mut self, x: i64, y: i64, w: u32, h: u32, colour: Rgb) {
        if w == 0 || h == 0 {
            return;
        }
        self.fill_rect(x, y, w, 1, colour);
        self.fill_rect(x, y + i64::from(h) - 1, w, 1, colour);
        self.fill_rect(x, y, 1, h, colour);
        self.fill_rect(x + i64::from(w) - 1, y, 1, h, colour);
    }

    /// Clips segment a–b to the canvas (grown by `pad` pixels) by Liang–Barsky; `None` when
    /// nothing of it is inside or an end is not finite.
    fn clip(&self, a: [f64; 2], b: [f64; 2], pad: f64) -> Option<([f64; 2], [f64; 2])> {
        if !finite2(a) || !finite2(b) {
            return None;
        }
        let (xmin, ymin) = (-pad, -pad);
        let (xmax, ymax) = (
            f64::from(self.width) + pad - 1e-9,
            f64::from(self.height) + pad - 1e-9,
        );
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let (mut t0, mut t1) = (0.0f64, 1.0f64);
        for (p, q) in [
            (-dx, a[0] - xmin),
            (dx, xmax - a[0]),
            (-dy, a[1] - ymin),
            (dy, ymax - a[1]),
        ] {
            if p == 0.0 {
                if q < 0.0 {
                    return None;
                }
            } else {
                let r = q / p;
                if !r.is_finite() {
                    return None;
                }
                if p < 0.0 {
                    t0 = t0.max(r);
                } else {
                    t1 = t1.min(r);
                }
                if t0 > t1 {
                    return None;
                }
            }
        }
        Some((
            [a[0] + t0 * dx, a[1] + t0 * dy],
            [a[0] + t1 * dx, a[1] + t1 * dy],
        ))
    }

    /// The pixels of segment a–b by Bresenham, after clipping (at most width + height + 2).
    pub fn line_pixels(&self, a: [f64; 2], b: [f64; 2]) -> Vec<(i64, i64)> {
        let mut out = Vec::new();
        self.for_line(a, b, 0.0, |x, y| out.push((x, y)));
        out
    }

    fn for_line(&self, a: [f64; 2], b: [f64; 2], pad: f64, mut plot: impl FnMut(i64, i64)) {
        let Some((a, b)) = self.clip(a, b, pad) else {
            return;
        };
        // Rounding in the clip can land a hair outside: keep the ends in the padded box.
        let p = pad.ceil() as i64;
        let (xmax, ymax) = (
            i64::from(self.width) - 1 + p,
            i64::from(self.height) - 1 + p,
        );
        let px = |v: f64| (v.floor() as i64).clamp(-p, xmax);
        let py = |v: f64| (v.floor() as i64).clamp(-p, ymax);
        let (mut x0, mut y0) = (px(a[0]), py(a[1]));
        let (x1, y1) = (px(b[0]), py(b[1]));
        let dx = (x1 - x0).abs();
        let dy = -(y1 - y0).abs();
        let sx = if x0 < x1 { 1 } else { -1 };
        let sy = if y0 < y1 { 1 } else { -1 };
        let mut err = dx + dy;
        loop {
            plot(x0, y0);
            if x0 == x1 && y0 == y1 {
                break;
            }
            let e2 = 2 * err;
            if e2 >= dy {
                err += dy;
                x0 += sx;
            }
            if e2 <= dx {
                err += dx;
                y0 += sy;
            }
        }
    }

    /// A 1-pixel line from a to b.
    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], colour: Rgb) {
        let mut pixels = Vec::new();
        self.for_line(a, b, 0.0, |x, y| pixels.push((x, y)));
        for (x, y) in pixels {
            self.set(x, y, colour);
        }
    }

    /// A line `width` pixels wide (a square pen stamped along the Bresenham path).
    pub fn thick_line(&mut self, a: [f64; 2], b: [f64; 2], width: f64, colour: Rgb) {
        if width.is_nan() || width <= 1.5 {
            self.line(a, b, colour);
            return;
        }
        let w = width.min(64.0);
        let lo = -((w - 1.0) / 2.0).floor() as i64;
        let hi = lo + w.round() as i64 - 1;
        let mut pixels = Vec::new();
        self.for_line(a, b, w, |x, y| pixels.push((x, y)));
        for (x, y) in pixels {
            for oy in lo..=hi {
                for ox in lo..=hi {
                    if ox * ox + oy * oy <= hi * hi + 1 {
                        self.set(x + ox, y + oy, colour);
                    }
                }
            }
        }
    }

    fn disc_box(&self, c: [f64; 2], r: f64) -> Option<(i64, i64, i64, i64)> {
        if !finite2(c) || !r.is_finite() || r < 0.0 {
            return None;
        }
        let r = r.min(f64::from(self.width.max(self.height)));
        let x0 = (c[0] - r).floor().max(0.0);
        let y0 = (c[1] - r).floor().max(0.0);
        let x1 = (c[0] + r).ceil().min(f64::from(self.width) - 1.0);
        let y1 = (c[1] + r).ceil().min(f64::from(self.height) - 1.0);
        if x0 > x1 || y0 > y1 {
            return None;
        }
        Some((x0 as i64, y0 as i64, x1 as i64, y1 as i64))
    }

    fn for_disc(&self, c: [f64; 2], r: f64, mut plot: impl FnMut(i64, i64)) {
        let Some((x0, y0, x1, y1)) = self.disc_box(c, r) else {
            return;
        };
        // Always at least the centre pixel, so tiny discs still show.
        let r2 = (r * r).max(0.25);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let (dx, dy) = (x as f64 + 0.5 - c[0], y as f64 + 0.5 - c[1]);
                if dx * dx + dy * dy <= r2 {
                    plot(x, y);
                }
            }
        }
    }

    /// A filled disc of radius `r` pixels centred at `c`.
    pub fn disc(&mut self, c: [f64; 2], r: f64, colour: Rgb) {
        let mut pixels = Vec::new();
        self.for_disc(c, r, |x, y| pixels.push((x, y)));
        for (x, y) in pixels {
            self.set(x, y, colour);
        }
    }

    /// A filled disc at depth `z`, depth-tested against the z-buffer.
    pub fn disc_z(&mut self, c: [f64; 2], r: f64, z: f64, colour: Rgb) {
        if !z.is_finite() {
            return;
        }
        let mut pixels = Vec::new();
        self.for_disc(c, r, |x, y| pixels.push((x, y)));
        for (x, y) in pixels {
            self.set_depth(x, y, z as f32, colour);
        }
    }

    /// A filled triangle (pixel centres inside or on an edge).
    pub fn triangle(&mut self, p: [[f64; 2]; 3], colour: Rgb) {
        self.raster_triangle([p[0], p[1], p[2]], [0.0; 3], colour, false);
    }

    /// A filled triangle with per-vertex depth (x, y, z), depth-tested against the z-buffer.
    pub fn triangle_z(&mut self, p: [[f64; 3]; 3], colour: Rgb) {
        let xy = p.map(|v| [v[0], v[1]]);
        self.raster_triangle(xy, p.map(|v| v[2]), colour, true);
    }

    fn raster_triangle(&mut self, p: [[f64; 2]; 3], z: [f64; 3], colour: Rgb, depth: bool) {
        if !p.iter().all(|&q| finite2(q)) || !z.iter().all(|v| v.is_finite()) {
            return;
        }
        let area =
            (p[1][0] - p[0][0]) * (p[2][1] - p[0][1]) - (p[2][0] - p[0][0]) * (p[1][1] - p[0][1]);
        if area == 0.0 || !area.is_finite() {
            return;
        }
        let xs = p.map(|q| q[0]);
        let ys = p.map(|q| q[1]);
        let fmin = |v: [f64; 3]| v[0].min(v[1]).min(v[2]);
        let fmax = |v: [f64; 3]| v[0].max(v[1]).max(v[2]);
        let x0 = fmin(xs).floor().max(0.0);
        let y0 = fmin(ys).floor().max(0.0);
        let x1 = fmax(xs).ceil().min(f64::from(self.width) - 1.0);
        let y1 = fmax(ys).ceil().min(f64::from(self.height) - 1.0);
        if x0 > x1 || y0 > y1 {
            return;
        }
        let edge = |a: [f64; 2], b: [f64; 2], x: f64, y: f64| {
            (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0])
        };
        for y in y0 as i64..=y1 as i64 {
            for x in x0 as i64..=x1 as i64 {
                let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
                let w0 = edge(p[1], p[2], px, py) / area;
                let w1 = edge(p[2], p[0], px, py) / area;
                let w2 = edge(p[0], p[1], px, py) / area;
                if w0 < 0.0 || w1 < 0.0 || w2 < 0.0 {
                    continue;
                }
                if depth {
                    let zz = w0 * z[0] + w1 * z[1] + w2 * z[2];
                    self.set_depth(x, y, zz as f32, colour);
                } else {
                    self.set(x, y, colour);
                }
            }
        }
    }

    /// Copies `src` with its top-left corner at (x, y), clipped.
    pub fn blit(&mut self, src: &Canvas, x: i64, y: i64) {
        if !self.is_consistent() || !src.is_consistent() {
            return;
        }
        for sy in 0..i64::from(src.height) {
            let ty = y + sy;
            if ty < 0 || ty >= i64::from(self.height) {
                continue;
            }
            let sx0 = (-x).max(0);
            let sx1 = i64::from(src.width).min(i64::from(self.width) - x);
            if sx0 >= sx1 {
                return;
            }
            let s = (sy as usize * src.width as usize + sx0 as usize) * 3;
            let e = (sy as usize * src.width as usize + sx1 as usize) * 3;
            let t = (ty as usize * self.width as usize + (x + sx0) as usize) * 3;
            self.rgb[t..t + (e - s)].copy_from_slice(&src.rgb[s..e]);
        }
    }

    /// Draws `text` with its top-left corner at (x, y), at integer `scale` (font pixels are
    /// scale × scale squares); '\n' starts a new line. Returns the width of the widest line.
    pub fn text(&mut self, x: i64, y: i64, text: &str, colour: Rgb, scale: u32) -> u32 {
        let s = i64::from(scale.clamp(1, 64));
        let mut widest = 0;
        for (row, line) in text.split('\n').enumerate() {
            let top = y + row as i64 * i64::from(LINE_HEIGHT) * s;
            for (k, c) in line.chars().enumerate() {
                let left = x + k as i64 * i64::from(GLYPH_ADVANCE) * s;
                if left >= i64::from(self.width) {
                    break;
                }
                let g = font::glyph(c);
                for (gy, bits) in g.iter().enumerate().take(GLYPH_HEIGHT as usize) {
                    for gx in 0..GLYPH_WIDTH {
                        if bits & (0x10 >> gx) != 0 {
                            self.fill_rect(
                                left + i64::from(gx) * s,
                                top + gy as i64 * s,
                                s as u32,
                                s as u32,
                                colour,
                            );
                        }
                    }
                }
            }
            widest = widest.max(font::text_width(line, s as u32));
        }
        widest
    }

    /// Text on a translucent backdrop (legible over a point cloud).
    pub fn label(&mut self, x: i64, y: i64, text: &str, colour: Rgb, backdrop: Rgb, scale: u32) {
        let s = scale.clamp(1, 64);
        let lines = text.split('\n').count() as u32;
        let w = text
            .split('\n')
            .map(|l| font::text_width(l, s))
            .max()
            .unwrap_or(0);
        let h = (lines * LINE_HEIGHT - (LINE_HEIGHT - GLYPH_HEIGHT)) * s;
        let pad = i64::from(2 * s);
        self.shade_rect(x - pad, y - pad, w + 4 * s, h + 4 * s, backdrop, 0.7);
        self.text(x, y, text, colour, s);
    }
}
