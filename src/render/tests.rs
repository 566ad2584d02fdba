use nalgebra::Vector3;

use super::*;
use crate::geometry::{Se3, So3};

const BLACK: Rgb = [0, 0, 0];
const WHITE: Rgb = [255, 255, 255];

fn lit(c: &Canvas, bg: Rgb) -> Vec<(i64, i64)> {
    let mut out = Vec::new();
    for y in 0..i64::from(c.height) {
        for x in 0..i64::from(c.width) {
            if c.pixel(x, y) != Some(bg) {
                out.push((x, y));
            }
        }
    }
    out
}

fn lit_count(c: &Canvas, bg: Rgb) -> usize {
    lit(c, bg).len()
}

/// A camera at the origin looking along +z (the optical frame is the world frame).
fn axis_camera() -> CameraGlyph {
    CameraGlyph {
        world_from_camera: Se3::identity(),
        fx: 100.0,
        fy: 100.0,
        cx: 80.0,
        cy: 60.0,
        width: 160,
        height: 120,
        colour: WHITE,
        label: String::new(),
        frustum_depth_m: 0.4,
    }
}

fn noisy_canvas() -> Canvas {
    let mut c = Canvas::new(37, 23, [10, 20, 30]);
    for (i, b) in c.rgb.iter_mut().enumerate() {
        *b = ((i * 7919) % 251) as u8 ^ ((i / 111) as u8);
    }
    c.line([0.0, 0.0], [36.0, 22.0], WHITE);
    c
}

#[test]
fn render_png_round_trip_and_crcs() {
    let c = noisy_canvas();
    let bytes = encode_png(&c).expect("encodes");
    assert_eq!(bytes[..8], PNG_SIGNATURE);
    // Walk the chunks by hand: lengths, CRCs over type + data, order IHDR … IDAT … IEND.
    let mut pos = 8;
    let mut kinds = Vec::new();
    while pos < bytes.len() {
        let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().expect("4")) as usize;
        let kind = &bytes[pos + 4..pos + 8];
        let crc = u32::from_be_bytes(bytes[pos + 8 + len..pos + 12 + len].try_into().expect("4"));
        assert_eq!(
            crc32fast::hash(&bytes[pos + 4..pos + 8 + len]),
            crc,
            "CRC of {kind:?}"
        );
        if kind == b"IHDR" {
            let d = &bytes[pos + 8..pos + 8 + len];
            assert_eq!(u32::from_be_bytes(d[..4].try_into().expect("4")), 37);
            assert_eq!(u32::from_be_bytes(d[4..8].try_into().expect("4")), 23);
            assert_eq!(d[8..], [8, 2, 0, 0, 0]);
        }
        kinds.push(String::from_utf8_lossy(kind).to_string());
        pos += 12 + len;
    }
    assert_eq!(pos, bytes.len());
    assert_eq!(kinds.first().map(String::as_str), Some("IHDR"));
    assert_eq!(kinds.last().map(String::as_str), Some("IEND"));
    assert!(kinds.iter().any(|k| k == "IDAT"));
    let back = decode_png(&bytes).expect("decodes");
    assert_eq!((back.width, back.height), (c.width, c.height));
    assert_eq!(back.rgb, c.rgb);

    // A flipped byte in the IHDR is caught by its CRC.
    let mut bad = bytes.clone();
    bad[16] ^= 1;
    assert!(matches!(decode_png(&bad), Err(RenderError::Decode { .. })));
}

#[test]
fn render_png_round_trip_uses_every_filter() {
    // Gradients and flat runs make the heuristic pick different filters on different rows.
    let mut c = Canvas::new(64, 40, BLACK);
    for y in 0..40i64 {
        for x in 0..64i64 {
            let colour = match y / 8 {
                0 => [x as u8 * 4, 0, 0],
                1 => [y as u8 * 6, y as u8 * 6, 9],
                2 => [(x * y) as u8, (x + y) as u8, 200],
                3 => [((x * 37 + y * 11) % 256) as u8, 5, (x * 3) as u8],
                _ => [(x as u8).wrapping_mul(9) ^ (y as u8), 77, 0],
            };
            c.set(x, y, colour);
        }
    }
    let bytes = encode_png(&c).expect("encodes");
    let back = decode_png(&bytes).expect("decodes");
    assert_eq!(back.rgb, c.rgb);
    // Inflate the IDAT stream independently and see which filters the rows use.
    let mut pos = 8;
    let mut idat = Vec::new();
    while pos < bytes.len() {
        let len = u32::from_be_bytes(bytes[pos..pos + 4].try_into().expect("4")) as usize;
        if &bytes[pos + 4..pos + 8] == b"IDAT" {
            idat.extend_from_slice(&bytes[pos + 8..pos + 8 + len]);
        }
        pos += 12 + len;
    }
    let mut raw = Vec::new();
    std::io::Read::read_to_end(&mut flate2::read::ZlibDecoder::new(&idat[..]), &mut raw)
        .expect("inflates");
    let stride = 64 * 3 + 1;
    assert_eq!(raw.len(), stride * 40);
    let mut used: Vec<u8> = (0..40).map(|y| raw[y * stride]).collect();
    used.sort_unstable();
    used.dedup();
    assert!(used.len() >= 3, "adaptive filtering picked only {used:?}");
    // Each filter on its own decodes to the same pixels.
    for f in 0..5 {
        let bytes = super::png::encode_with_filter(&c, Some(f)).expect("encodes");
        assert_eq!(
            decode_png(&bytes).expect("decodes").rgb,
            c.rgb,
            "filter {f}"
        );
    }
}

#[test]
fn render_write_png_names_the_path() {
    let dir = std::env::temp_dir().join(format!("hsfm-render-{}", std::process::id()));
    let path = dir.join("sub").join("a.png");
    let c = noisy_canvas();
    write_png(&path, &c).expect("writes");
    let back = decode_png(&std::fs::read(&path).expect("reads")).expect("decodes");
    assert_eq!(back.rgb, c.rgb);
    let empty = Canvas::new(0, 5, BLACK);
    let err = write_png(&path, &empty).expect_err("empty canvas");
    assert!(err.to_string().contains("a.png"), "{err}");
    // A directory where the file should be.
    let err = write_png(&dir, &c).expect_err("a directory");
    assert!(err.to_string().contains("hsfm-render"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn render_line_is_bresenham() {
    let mut c = Canvas::new(8, 4, BLACK);
    c.line([0.5, 0.5], [6.5, 2.5], WHITE);
    let expected = vec![(0, 0), (1, 0), (2, 1), (3, 1), (4, 1), (5, 2), (6, 2)];
    let mut got = lit(&c, BLACK);
    got.sort_by_key(|&(x, y)| (x, y));
    assert_eq!(got, expected);
    // Steep and reversed: the same pixels either way round.
    let mut d = Canvas::new(4, 8, BLACK);
    d.line([2.5, 6.5], [0.5, 0.5], WHITE);
    let mut got = lit(&d, BLACK);
    got.sort_by_key(|&(x, y)| (y, x));
    assert_eq!(
        got,
        vec![(0, 0), (0, 1), (1, 2), (1, 3), (1, 4), (2, 5), (2, 6)]
    );
}

#[test]
fn render_lines_far_outside_are_clipped_cheaply() {
    let c = Canvas::new(20, 10, BLACK);
    // Crosses the canvas from a billion pixels away: only the visible part is walked.
    let px = c.line_pixels([-1e9, 5.5], [1e9, 5.5]);
    assert_eq!(px.len(), 20);
    assert!(px.iter().all(|&(_, y)| y == 5));
    // Entirely outside.
    assert!(c.line_pixels([-1e12, -1e12], [1e12, -5.0]).is_empty());
    assert!(c.line_pixels([1e300, 1e300], [-1e300, 1e300]).is_empty());
    // Non-finite ends draw nothing.
    assert!(c.line_pixels([f64::NAN, 0.0], [5.0, 5.0]).is_empty());
    assert!(c.line_pixels([f64::INFINITY, 0.0], [5.0, 5.0]).is_empty());
    let mut c = c;
    c.thick_line([-1e9, -1e9], [1e9, 1e9], 5.0, WHITE);
    c.disc([1e9, 3.0], 2.0, WHITE);
    c.disc([5.0, 5.0], f64::NAN, WHITE);
    c.triangle([[-1e9, -1e9], [1e9, -1e9], [0.0, 1e9]], [9, 9, 9]);
    assert!(c.pixel(10, 5) == Some([9, 9, 9]) || c.pixel(10, 5) == Some(WHITE));
    c.triangle([[f64::NAN, 0.0], [3.0, 0.0], [0.0, 3.0]], WHITE);
}

#[test]
fn render_triangle_z_buffer_keeps_the_nearer() {
    let mut c = Canvas::new(10, 10, BLACK);
    c.triangle_z(
        [[0.0, 0.0, 2.0], [10.0, 0.0, 2.0], [0.0, 10.0, 2.0]],
        [1, 1, 1],
    );
    c.triangle_z(
        [[0.0, 0.0, 1.0], [10.0, 0.0, 1.0], [0.0, 10.0, 1.0]],
        [2, 2, 2],
    );
    c.triangle_z(
        [[0.0, 0.0, 3.0], [10.0, 0.0, 3.0], [0.0, 10.0, 3.0]],
        [3, 3, 3],
    );
    assert_eq!(c.pixel(2, 2), Some([2, 2, 2]));
    assert_eq!(c.pixel(9, 9), Some(BLACK));
}

#[test]
fn render_top_view_lands_known_points() {
    // World y up: screen right = +x, screen down = +z. A 10 m × 10 m box on a 248 × 248
    // panel with 24 px margins: 20 px per metre, origin at the centre.
    let view = View::top(
        Vector3::y(),
        Vector3::new(-5.0, 0.0, -5.0),
        Vector3::new(5.0, 3.0, 5.0),
    );
    let at = |x: f64, y: f64, z: f64| {
        view.project(&Vector3::new(x, y, z), 248, 248)
            .expect("projects")
    };
    let o = at(0.0, 0.0, 0.0);
    assert!((o[0] - 124.0).abs() < 1e-9 && (o[1] - 124.0).abs() < 1e-9);
    let p = at(2.0, 1.7, -3.0);
    assert!((p[0] - 164.0).abs() < 1e-9, "{p:?}");
    assert!((p[1] - 64.0).abs() < 1e-9, "{p:?}");
    // Higher is nearer the viewer.
    assert!(p[2] < o[2]);
    let corner = at(-5.0, 0.0, -5.0);
    assert!((corner[0] - 24.0).abs() < 1e-9 && (corner[1] - 24.0).abs() < 1e-9);
    assert!(view
        .project(&Vector3::new(f64::NAN, 0.0, 0.0), 248, 248)
        .is_none());

    // Equal aspect on a wide panel: the box is centred, metres are square.
    let q = view
        .project(&Vector3::new(5.0, 0.0, 5.0), 448, 248)
        .expect("projects");
    assert!(
        (q[0] - 324.0).abs() < 1e-9 && (q[1] - 224.0).abs() < 1e-9,
        "{q:?}"
    );

    // A z-up world gives the same picture of the same ground plane.
    let z_up = View::top(
        Vector3::z(),
        Vector3::new(-5.0, -5.0, 0.0),
        Vector3::new(5.0, 5.0, 3.0),
    );
    let r = z_up
        .project(&Vector3::new(2.0, 3.0, 1.7), 248, 248)
        .expect("projects");
    // Right = +x, down = −z × x = −y.
    assert!(
        (r[0] - 164.0).abs() < 1e-9 && (r[1] - 64.0).abs() < 1e-9,
        "{r:?}"
    );
}

#[test]
fn render_camera_view_axis_point_lands_on_the_principal_point() {
    let cam = axis_camera();
    let view = View::camera(&cam);
    // Panel twice the image size: (cx, cy) scaled by 2.
    let p = view
        .project(&Vector3::new(0.0, 0.0, 3.0), 320, 240)
        .expect("projects");
    assert!(
        (p[0] - 160.0).abs() < 1e-9 && (p[1] - 120.0).abs() < 1e-9,
        "{p:?}"
    );
    assert!((p[2] - 3.0).abs() < 1e-12);
    // A wider panel letterboxes: scale 2, 40 px bars left and right.
    let p = view
        .project(&Vector3::new(0.0, 0.0, 3.0), 400, 240)
        .expect("projects");
    assert!(
        (p[0] - 200.0).abs() < 1e-9 && (p[1] - 120.0).abs() < 1e-9,
        "{p:?}"
    );
    // Off-axis: x/z = 0.3 → u = cx + 30.
    let p = view
        .project(&Vector3::new(0.9, 0.0, 3.0), 160, 120)
        .expect("projects");
    assert!((p[0] - 110.0).abs() < 1e-9, "{p:?}");

    // A moved camera: centre (1, 2, 3), looking along world −x.
    let r = So3::from_matrix(&nalgebra::Matrix3::new(
        0.0, 0.0, -1.0, //
        0.0, 1.0, 0.0, //
        1.0, 0.0, 0.0,
    ));
    let moved = CameraGlyph {
        world_from_camera: Se3::new(r, Vector3::new(1.0, 2.0, 3.0)),
        ..axis_camera()
    };
    let p = View::camera(&moved)
        .project(&Vector3::new(-4.0, 2.0, 3.0), 160, 120)
        .expect("projects");
    assert!(
        (p[0] - 80.0).abs() < 1e-9 && (p[1] - 60.0).abs() < 1e-9,
        "{p:?}"
    );
    assert!((p[2] - 5.0).abs() < 1e-9);
}

#[test]
fn render_point_behind_the_camera_is_not_drawn() {
    let cam = axis_camera();
    let view = View::camera(&cam);
    assert!(view
        .project(&Vector3::new(0.0, 0.0, -2.0), 160, 120)
        .is_none());
    assert!(view
        .project(&Vector3::new(0.0, 0.0, 0.01), 160, 120)
        .is_none());
    let scene = SceneGlyphs {
        points: vec![([0.0, 0.0, -2.0], WHITE), ([0.1, 0.0, -0.5], WHITE)],
        ..Default::default()
    };
    let style = Style {
        legend: false,
        ..Style::default()
    };
    let empty = render_panel_with(
        &SceneGlyphs::default(),
        None,
        &view,
        (160, 120),
        "",
        &[],
        &style,
    );
    let c = render_panel_with(&scene, None, &view, (160, 120), "", &[], &style);
    assert_eq!(c.rgb, empty.rgb);
    // The same point in front is drawn.
    let front = SceneGlyphs {
        points: vec![([0.0, 0.0, 2.0], WHITE)],
        ..Default::default()
    };
    let c = render_panel_with(&front, None, &view, (160, 120), "", &[], &style);
    assert_eq!(c.pixel(80, 60), Some(WHITE));

    // A bone from behind to in front is clipped at the near plane, not dropped or wrapped.
    let proj = view.projector(160, 120);
    let (a, b) = proj
        .project_segment(&Vector3::new(0.0, 0.0, -1.0), &Vector3::new(0.0, 0.5, 2.0))
        .expect("partly visible");
    assert!(a[2] >= NEAR_M - 1e-12 && b[2] > 1.0);
    assert!(proj
        .project_segment(&Vector3::new(0.0, 0.0, -1.0), &Vector3::new(0.0, 0.5, -2.0))
        .is_none());
}

#[test]
fn render_skips_nan_and_survives_empty_input() {
    let style = Style {
        legend: false,
        ..Style::default()
    };
    let nan = f64::NAN;
    let scene = SceneGlyphs {
        cameras: vec![CameraGlyph {
            world_from_camera: Se3::new(So3::identity(), Vector3::new(nan, 0.0, 0.0)),
            ..axis_camera()
        }],
        skeletons: vec![Skeleton {
            joints: vec![
                Vector3::new(nan, 1.0, 2.0),
                Vector3::new(f64::INFINITY, 0.0, 1.0),
            ],
            bones: vec![(0, 1), (1, 7)],
            colour: WHITE,
            label: String::new(),
        }],
        meshes: vec![Mesh {
            vertices: vec![Vector3::new(nan, 0.0, 1.0); 3],
            faces: vec![[0, 1, 2], [0, 1, 99]],
            colour: WHITE,
        }],
        points: vec![
            ([f32::NAN, 0.0, 1.0], WHITE),
            ([0.0, f32::INFINITY, 2.0], WHITE),
        ],
    };
    let empty = SceneGlyphs::default();
    for view in [
        View::top_fit(Vector3::y(), &[&scene]),
        View::top_fit(Vector3::new(nan, nan, nan), &[&empty]),
        View::camera(&axis_camera()),
    ] {
        let blank = render_panel_with(&empty, None, &view, (64, 48), "", &[], &style);
        let c = render_panel_with(&scene, Some(&scene), &view, (64, 48), "", &[], &style);
        assert_eq!(c.rgb, blank.rgb);
    }
    // Degenerate sizes and camera intrinsics do not panic.
    let bad_cam = CameraGlyph {
        fx: 0.0,
        fy: nan,
        width: 0,
        height: 0,
        ..axis_camera()
    };
    let bad_view = View::camera(&bad_cam);
    // A zero size is clamped to one pixel.
    let tiny = render_panel(&scene, None, &bad_view, (0, 0), "x");
    assert_eq!((tiny.width, tiny.height, tiny.rgb.len()), (1, 1, 3));
    // Through degenerate intrinsics the non-finite scene still draws nothing: the panel is
    // the empty scene's, title and all.
    let c = render_panel(&scene, None, &bad_view, (64, 48), "x");
    let blank = render_panel(&empty, None, &bad_view, (64, 48), "x");
    assert_eq!((c.width, c.height), (64, 48));
    assert_eq!(c.rgb, blank.rgb);
    assert_eq!(figure(&[], 3).width, 1);
    // A canvas whose pixel buffer lies about its size draws and blits nothing.
    let mut liar = Canvas::new(4, 4, BLACK);
    liar.width = 1000;
    liar.line([0.0, 0.0], [999.0, 3.0], WHITE);
    liar.text(0, 0, "x", WHITE, 1);
    assert!(liar.rgb.iter().all(|&b| b == 0));
    let mut c = Canvas::new(4, 4, WHITE);
    c.blit(&liar, 0, 0);
    assert!(
        c.rgb.iter().all(|&b| b == 255),
        "the liar's black was blitted"
    );
    assert!(encode_png(&liar).is_err());
    // Tiled: cells of the largest claimed size (1000 × 4) with 4-pixel gutters; the liar's
    // cell stays background and the white panel fills exactly its 4 × 4 at (1008, 4).
    let fig = figure(&[liar.clone(), c], 1000);
    assert_eq!((fig.width, fig.height), (2 * 1004 + 4, 4 + 4 + 4));
    let white: Vec<(i64, i64)> = (4..8)
        .flat_map(|y| (1008..1012).map(move |x| (x, y)))
        .collect();
    assert_eq!(lit(&fig, BLACK), white);
    assert!(white.iter().all(|&(x, y)| fig.pixel(x, y) == Some(WHITE)));
    // The heading band above it: the claimed width, the band's height added, and the "h" drawn
    // in the band alone (the liar itself blits nothing).
    let style = Style::default();
    let band = (LINE_HEIGHT + 4) * style.text_scale;
    let headed = with_heading(&liar, "h", &style);
    assert_eq!((headed.width, headed.height), (1000, 4 + band));
    let heading = lit(&headed, BLACK);
    assert!(heading.len() > 4, "{} heading pixels", heading.len());
    assert!(heading.iter().all(|&(_, y)| y < i64::from(band)));
    assert!(heading
        .iter()
        .all(|&(x, y)| headed.pixel(x, y) == Some(style.text)));
}

#[test]
fn render_text_draws_glyph_pixels() {
    let mut c = Canvas::new(120, 20, BLACK);
    let w = c.text(1, 1, "W-MPJPE 0.084 m", WHITE, 1);
    assert_eq!(w, text_width("W-MPJPE 0.084 m", 1));
    let n = lit_count(&c, BLACK);
    assert!(n > 60, "{n} pixels");
    // Every lit pixel is inside the text's box.
    assert!(lit(&c, BLACK)
        .iter()
        .all(|&(x, y)| x >= 1 && x < 1 + i64::from(w) && (1..8).contains(&y)));
    // 'I' at scale 2: the stem is 2 px wide.
    let mut d = Canvas::new(12, 16, BLACK);
    d.text(0, 0, "I", WHITE, 2);
    assert_eq!(d.pixel(4, 6), Some(WHITE));
    assert_eq!(d.pixel(5, 6), Some(WHITE));
    assert_eq!(d.pixel(3, 6), Some(BLACK));
    // Letters differ from one another, and lower case is not upper case.
    let draw = |s: &str| {
        let mut e = Canvas::new(8, 8, BLACK);
        e.text(0, 0, s, WHITE, 1);
        e.rgb
    };
    let all: Vec<Vec<u8>> = (0x21u8..0x7f)
        .map(|b| draw(&(b as char).to_string()))
        .collect();
    for i in 0..all.len() {
        for j in i + 1..all.len() {
            assert_ne!(
                all[i],
                all[j],
                "{:?} = {:?}",
                (0x21 + i) as u8 as char,
                (0x21 + j) as u8 as char
            );
        }
    }
    // Unknown characters draw a box rather than nothing.
    assert_ne!(draw("\u{2603}"), draw(" "));
}

#[test]
fn render_panel_draws_skeletons_frusta_truth_and_legend() {
    let people: Vec<Skeleton> = (0..2)
        .map(|i| {
            let base = Vector3::new(i as f64 * 1.5 - 0.75, 0.0, 3.0);
            let joints = (0..17)
                .map(|k| base + Vector3::new(0.02 * k as f64, 1.7 * k as f64 / 16.0, 0.0))
                .collect();
            Skeleton::coco17(joints, palette(i), format!("P{i}"))
        })
        .collect();
    let scene = SceneGlyphs {
        cameras: vec![CameraGlyph::from_camera_from_world(
            &crate::sim::look_at(&Vector3::new(0.0, 1.5, -2.0), &Vector3::new(0.0, 1.0, 3.0)),
            300.0,
            320,
            240,
            [255, 255, 0],
            "cam0",
        )],
        skeletons: people,
        meshes: vec![],
        points: (0..400)
            .map(|k| {
                (
                    [(k % 20) as f32 * 0.5 - 5.0, 0.0, (k / 20) as f32 * 0.5],
                    [90, 90, 90],
                )
            })
            .collect(),
    };
    let truth = scene.transformed(&crate::geometry::Sim3::new(
        1.0,
        So3::identity(),
        Vector3::new(0.2, 0.0, 0.0),
    ));
    let top = View::top_fit(Vector3::y(), &[&scene, &truth]);
    let c = render_panel_with(
        &scene,
        Some(&truth),
        &top,
        (300, 200),
        "after",
        &["W-MPJPE 0.084 m".to_string()],
        &Style::default(),
    );
    let count = |c: &Canvas, colour: Rgb| {
        (0..c.rgb.len() / 3)
            .filter(|&i| c.rgb[3 * i..3 * i + 3] == colour)
            .count()
    };
    assert!(count(&c, palette(0)) > 20);
    assert!(count(&c, palette(1)) > 20);
    assert!(count(&c, [255, 255, 0]) > 10, "the frustum");
    assert!(count(&c, Style::default().truth) > 10, "the truth");
    assert!(
        count(&c, Style::default().text) > 50,
        "title, legend, notes"
    );
    let cam = View::camera(&scene.cameras[0]);
    let c = render_panel(&scene, Some(&truth), &cam, (320, 240), "cam0");
    assert!(count(&c, palette(0)) > 20 && count(&c, palette(1)) > 20);

    let fig = figure(&[c.clone(), c.clone(), c], 2);
    assert_eq!((fig.width, fig.height), (2 * 324 + 4, 2 * 244 + 4));
}

#[test]
fn render_bones_match_the_body_model() {
    let bones = smplx_bones();
    assert_eq!(bones.len(), crate::body::NUM_JOINTS - 1);
    assert!(bones.iter().all(|&(p, c)| p < c));
    assert!(COCO17_BONES.iter().all(|&(a, b)| a < 17 && b < 17));
}

#[test]
fn render_top_fit_covers_the_content_and_transforms_are_consistent() {
    let joints: Vec<Vector3<f64>> = (0..17)
        .map(|k| {
            Vector3::new(
                3.0 + 0.3 * (k % 4) as f64,
                0.1 * k as f64,
                -2.0 - 0.2 * k as f64,
            )
        })
        .collect();
    let scene = SceneGlyphs {
        cameras: vec![axis_camera()],
        skeletons: vec![Skeleton::coco17(joints, WHITE, "P0")],
        ..Default::default()
    };
    let view = View::top_fit(Vector3::y(), &[&scene]);
    let (w, h) = (300, 200);
    for p in scene.skeletons[0]
        .joints
        .iter()
        .chain([&scene.cameras[0].centre()])
    {
        let q = view.project(p, w, h).expect("projects");
        assert!(q[0] >= 20.0 && q[0] <= f64::from(w) - 20.0, "{q:?}");
        assert!(q[1] >= 20.0 && q[1] <= f64::from(h) - 20.0, "{q:?}");
    }
    let View::Top(top) = &view else {
        panic!("a top view")
    };
    // Ceiling just above the highest joint (1.6 m) and camera (0 m).
    assert!(top.ceiling.is_some_and(|c| (c - 1.9).abs() < 1e-9));

    // Moving everything (camera included) rigidly leaves the camera's picture unchanged.
    let t = crate::geometry::Sim3::new(
        1.0,
        So3::exp(&Vector3::new(0.3, -0.2, 0.5)),
        Vector3::new(1.0, -2.0, 0.5),
    );
    let moved = scene.transformed(&t);
    let p = Vector3::new(0.2, -0.1, 2.5);
    let a = View::camera(&scene.cameras[0])
        .project(&p, 160, 120)
        .expect("projects");
    let b = View::camera(&moved.cameras[0])
        .project(&t.act(&p), 160, 120)
        .expect("projects");
    assert!((a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9);
    assert!((moved.cameras[0].centre() - t.act(&scene.cameras[0].centre())).norm() < 1e-12);
}
