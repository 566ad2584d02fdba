//! Conversions between the wire messages (`hsfm_msgs`, `sensor_msgs/Image`) and the solver's
//! [`crate::observation`] types, with validation.
//!
//! Decoding follows DESIGN §2, "degradation, not failure": a message whose overall shape is
//! wrong (a pointmap whose `pts_i` is not width×height×3 floats, an unknown keypoint format, a
//! keypoint array of the wrong length) is refused with an error naming the topic, the field and
//! the expected shape; a bad value inside an otherwise sound message is repaired to "no
//! information" and reported as an *issue* (a non-finite keypoint gets confidence 0, a
//! non-finite pointmap pixel gets confidence 1, i.e. weight log 1 = 0; a person with a non-finite
//! box or score is dropped; an unusable body initialisation is dropped). Issues are
//! [`MsgError::Invalid`] values meant for `/diagnostics`.
//!
//! The world-frame outputs have their builders here too, each with its inverse: rigid
//! transforms as `geometry_msgs/Pose` and `Transform` ([`pose_from_se3`], [`se3_from_pose`],
//! [`camera_to_world_pose`], [`camera_from_world_of`]) and SMPL-X bodies as
//! `hsfm_msgs/SmplxBody` ([`body_to_msg`], [`body_params_from_msg`]). The pipeline's outputs,
//! the simulator's ground truth and `hsfm eval` all go through them.

use nalgebra::Vector3;

use crate::body::{BodyParams, LEFT_HAND_START, NUM_BODY_JOINTS};
use crate::geometry::{Se3, So3};
use crate::observation::{BodyInit, CameraObservation, PairPointmap, PersonObservation, RgbImage};

use super::builtin_interfaces::Time;
use super::geometry_msgs::{Point, Pose, Quaternion, Transform, Vector3 as MsgVector3};
use super::hsfm_msgs;
use super::sensor_msgs::Image;
use super::std_msgs::Header;
use super::{MsgError, RosMessage};

/// A converted value and the issues repaired on the way.
#[derive(Debug, Clone, PartialEq)]
pub struct Checked<T> {
    /// The converted value.
    pub value: T,
    /// Values that were repaired or dropped, each naming its field.
    pub issues: Vec<MsgError>,
}

fn context<T: RosMessage>(topic: &str) -> String {
    format!("topic {topic} ({})", T::TYPE_NAME)
}

fn invalid(context: &str, field: impl Into<String>, problem: impl Into<String>) -> MsgError {
    MsgError::Invalid {
        context: context.to_string(),
        field: field.into(),
        problem: problem.into(),
    }
}

/// A list of indices for a message: the first few, then how many more.
fn short_list(v: &[usize]) -> String {
    const SHOWN: usize = 8;
    if v.len() <= SHOWN {
        format!("{v:?}")
    } else {
        format!("{:?} and {} more", &v[..SHOWN], v.len() - SHOWN)
    }
}

/// How a string from outside is echoed in a message: quoted, control characters escaped and
/// cut after 64 characters, so that no NUL, newline or megabyte string reaches a log or
/// `/diagnostics`.
pub fn quoted(s: &str) -> String {
    const MAX: usize = 64;
    let mut out: String = s
        .chars()
        .take(MAX)
        .collect::<String>()
        .escape_debug()
        .collect();
    if s.chars().nth(MAX).is_some() {
        out.push_str("...");
    }
    format!("`{out}`")
}

/// A header from a stamp in nanoseconds since the epoch.
pub fn header(stamp_ns: i64, frame_id: &str) -> Result<Header, MsgError> {
    let stamp = Time::from_nanos(stamp_ns).ok_or_else(|| {
        invalid(
            "std_msgs/msg/Header",
            "stamp",
            format!("{stamp_ns} ns is outside builtin_interfaces/Time's range (i32 seconds)"),
        )
    })?;
    Ok(Header {
        stamp,
        frame_id: frame_id.to_string(),
    })
}

/// Keypoint count of a `keypoint_format` value.
pub fn keypoint_count(format: &str) -> Option<usize> {
    match format {
        hsfm_msgs::PersonObservation::KEYPOINT_FORMAT_COCO_WHOLEBODY_133 => Some(133),
        hsfm_msgs::PersonObservation::KEYPOINT_FORMAT_COCO_17 => Some(17),
        _ => None,
    }
}

/// Valid ranges of the input fields (documented in `msg/*.msg`). Outside them a value is
/// repaired (named and counted) or the message refused, as each converter says.
///
/// Image coordinates (keypoints with confidence > 0, boxes) may lie this many image sizes
/// outside the image: u in [-m·width, (m+1)·width], v likewise.
pub const PIXEL_MARGIN_IMAGES: f32 = 10.0;
/// The largest norm of an axis-angle (`global_orient`, each joint of `body_pose` and
/// `hand_pose`), radians: two full turns.
pub const MAX_AXIS_ANGLE_RAD: f32 = 4.0 * std::f32::consts::PI;
/// The largest magnitude of a shape coefficient (`betas`, in standard deviations).
pub const MAX_ABS_BETA: f32 = 10.0;
/// The most shape coefficients a body initialisation may carry (SMPL-X has 300).
pub const MAX_BETAS: usize = 300;
/// The range of a crop scale (`crop` sx, sy).
pub const CROP_SCALE_RANGE: (f32, f32) = (1e-3, 1e3);
/// The largest magnitude of a crop offset (`crop` ox, oy), pointmap pixels.
pub const MAX_CROP_OFFSET: f32 = 1e6;
/// The largest pointmap side (`width`, `height`), pixels.
pub const MAX_POINTMAP_SIDE: u32 = 8192;
/// The largest magnitude of a pointmap coordinate (scene units).
pub const MAX_POINT_COORD: f32 = 1e6;
/// The largest DUSt3R confidence kept; larger ones are lowered to it.
pub const MAX_POINTMAP_CONFIDENCE: f32 = 1e4;

/// Whether (u, v) lies within [`PIXEL_MARGIN_IMAGES`] image sizes of a `w` x `h` image.
fn near_image(u: f32, v: f32, w: u32, h: u32) -> bool {
    let (w, h) = (w as f32, h as f32);
    let m = PIXEL_MARGIN_IMAGES;
    (-m * w..=(m + 1.0) * w).contains(&u) && (-m * h..=(m + 1.0) * h).contains(&v)
}

/// Length of SMPL-X's body pose (21 joints × 3).
pub const BODY_POSE_LEN: usize = 63;
/// Length of SMPL-X's hand pose (30 joints × 3), when present.
pub const HAND_POSE_LEN: usize = 90;

/// Converts one camera's `HumanObservations` into the solver's [`CameraObservation`] (without
/// an image). `topic` names the source in errors.
///
/// Refused (error): an empty `camera_id`, a zero image size, an unknown `keypoint_format` or a
/// `keypoints` array that is not K×3 for it. Repaired (issue): non-finite keypoints
/// (confidence 0), keypoints with a confidence outside [0, 1] or (when confident) a position
/// more than [`PIXEL_MARGIN_IMAGES`] image sizes outside the image (confidence 0), people with
/// a non-finite, inverted or far-outside box or a non-finite score (dropped), a score outside
/// [0, 1] (clamped), repeated `person_id`s (later ones dropped), body initialisations of the
/// wrong lengths, with non-finite values, an axis-angle longer than [`MAX_AXIS_ANGLE_RAD`] or
/// a shape coefficient beyond ±[`MAX_ABS_BETA`] (dropped).
pub fn camera_from_msg(
    msg: &hsfm_msgs::HumanObservations,
    topic: &str,
) -> Result<Checked<CameraObservation>, MsgError> {
    let ctx = context::<hsfm_msgs::HumanObservations>(topic);
    if msg.camera_id.is_empty() {
        return Err(invalid(&ctx, "camera_id", "is empty"));
    }
    if msg.width == 0 || msg.height == 0 {
        return Err(invalid(
            &ctx,
            "width, height",
            format!("image size {}x{} must be positive", msg.width, msg.height),
        ));
    }
    let mut issues = Vec::new();
    let mut people: Vec<PersonObservation> = Vec::with_capacity(msg.people.len());
    for (i, p) in msg.people.iter().enumerate() {
        let at = |f: &str| format!("people[{i}].{f}");
        let k = keypoint_count(&p.keypoint_format).ok_or_else(|| {
            invalid(
                &ctx,
                at("keypoint_format"),
                format!(
                    "{} is not `coco_wholebody_133` or `coco_17`",
                    quoted(&p.keypoint_format)
                ),
            )
        })?;
        if p.keypoints.len() != k * 3 {
            return Err(invalid(
                &ctx,
                at("keypoints"),
                format!(
                    "{} floats, expected {k}x3 = {} for {}",
                    p.keypoints.len(),
                    k * 3,
                    p.keypoint_format
                ),
            ));
        }
        let [x1, y1, x2, y2] = p.bbox;
        if p.bbox.iter().all(|v| v.is_finite())
            && x1 <= x2
            && y1 <= y2
            && !(near_image(x1, y1, msg.width, msg.height)
                && near_image(x2, y2, msg.width, msg.height))
        {
            issues.push(invalid(
                &ctx,
                at("bbox"),
                format!(
                    "{:?} lies more than {PIXEL_MARGIN_IMAGES} image sizes outside the {}x{} \
                     image; person {} dropped",
                    p.bbox, msg.width, msg.height, p.person_id
                ),
            ));
            continue;
        }
        if !p.bbox.iter().all(|v| v.is_finite()) || x1 > x2 || y1 > y2 {
            issues.push(invalid(
                &ctx,
                at("bbox"),
                format!(
                    "{:?} is not a finite (x1, y1, x2, y2) box; person {} dropped",
                    p.bbox, p.person_id
                ),
            ));
            continue;
        }
        if !p.score.is_finite() {
            issues.push(invalid(
                &ctx,
                at("score"),
                format!("{} is not finite; person {} dropped", p.score, p.person_id),
            ));
            continue;
        }
        let mut score = p.score;
        if !(0.0..=1.0).contains(&score) {
            score = score.clamp(0.0, 1.0);
            issues.push(invalid(
                &ctx,
                at("score"),
                format!(
                    "{} is outside [0, 1]; clamped to {score} (person {})",
                    p.score, p.person_id
                ),
            ));
        }
        if people.iter().any(|q| q.person_id == p.person_id) {
            issues.push(invalid(
                &ctx,
                at("person_id"),
                format!(
                    "{} appears twice in this message; the later one dropped",
                    p.person_id
                ),
            ));
            continue;
        }
        let mut bad = Vec::new();
        let (mut bad_conf, mut far) = (Vec::new(), Vec::new());
        let keypoints: Vec<[f32; 3]> = p
            .keypoints
            .chunks_exact(3)
            .enumerate()
            .map(|(j, c)| {
                if !c.iter().all(|v| v.is_finite()) {
                    bad.push(j);
                    [0.0, 0.0, 0.0]
                } else if !(0.0..=1.0).contains(&c[2]) {
                    bad_conf.push(j);
                    [c[0], c[1], 0.0]
                } else if c[2] > 0.0 && !near_image(c[0], c[1], msg.width, msg.height) {
                    far.push(j);
                    [c[0], c[1], 0.0]
                } else {
                    [c[0], c[1], c[2]]
                }
            })
            .collect();
        if !bad_conf.is_empty() {
            issues.push(invalid(
                &ctx,
                at("keypoints"),
                format!(
                    "the confidences of keypoints {} of person {} are outside [0, 1]; set to 0",
                    short_list(&bad_conf),
                    p.person_id
                ),
            ));
        }
        if !far.is_empty() {
            issues.push(invalid(
                &ctx,
                at("keypoints"),
                format!(
                    "keypoints {} of person {} lie more than {PIXEL_MARGIN_IMAGES} image sizes \
                     outside the {}x{} image; their confidence set to 0",
                    short_list(&far),
                    p.person_id,
                    msg.width,
                    msg.height
                ),
            ));
        }
        if !bad.is_empty() {
            issues.push(invalid(
                &ctx,
                at("keypoints"),
                format!(
                    "keypoints {} of person {} are not finite; their confidence set to 0",
                    short_list(&bad),
                    p.person_id
                ),
            ));
        }
        let body_init = if p.has_body_init {
            match body_init(p) {
                Ok(b) => Some(b),
                Err((field, problem)) => {
                    issues.push(invalid(
                        &ctx,
                        at(field),
                        format!(
                            "{problem}; body initialisation of person {} dropped",
                            p.person_id
                        ),
                    ));
                    None
                }
            }
        } else {
            None
        };
        people.push(PersonObservation {
            person_id: p.person_id,
            bbox: p.bbox,
            score,
            keypoints,
            body_init,
        });
    }
    Ok(Checked {
        value: CameraObservation {
            camera_id: msg.camera_id.clone(),
            width: msg.width,
            height: msg.height,
            people,
            image: None,
        },
        issues,
    })
}

fn body_init(p: &hsfm_msgs::PersonObservation) -> Result<BodyInit, (&'static str, String)> {
    if p.body_pose.len() != BODY_POSE_LEN {
        return Err((
            "body_pose",
            format!(
                "{} floats, expected 21x3 = {BODY_POSE_LEN}",
                p.body_pose.len()
            ),
        ));
    }
    if !(p.hand_pose.is_empty() || p.hand_pose.len() == HAND_POSE_LEN) {
        return Err((
            "hand_pose",
            format!(
                "{} floats, expected 0 or 30x3 = {HAND_POSE_LEN}",
                p.hand_pose.len()
            ),
        ));
    }
    if p.betas.is_empty() || p.betas.len() > MAX_BETAS {
        return Err((
            "betas",
            format!("{} coefficients, expected 1..={MAX_BETAS}", p.betas.len()),
        ));
    }
    for (name, values) in [
        ("global_orient", &p.global_orient[..]),
        ("body_pose", &p.body_pose[..]),
        ("hand_pose", &p.hand_pose[..]),
        ("betas", &p.betas[..]),
    ] {
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            return Err((name, format!("element {j} is {}", values[j])));
        }
        if name == "betas" {
            if let Some(j) = values.iter().position(|v| v.abs() > MAX_ABS_BETA) {
                return Err((
                    name,
                    format!(
                        "element {j} is {}, outside [-{MAX_ABS_BETA}, {MAX_ABS_BETA}]",
                        values[j]
                    ),
                ));
            }
        } else if let Some((j, c)) = values
            .chunks_exact(3)
            .enumerate()
            .find(|(_, c)| (c[0] * c[0] + c[1] * c[1] + c[2] * c[2]).sqrt() > MAX_AXIS_ANGLE_RAD)
        {
            return Err((
                name,
                format!(
                    "axis-angle {j} is {c:?}, longer than {MAX_AXIS_ANGLE_RAD:.2} rad (two \
                     turns)"
                ),
            ));
        }
    }
    Ok(BodyInit {
        global_orient: p.global_orient,
        body_pose: p.body_pose.clone(),
        hand_pose: p.hand_pose.clone(),
        betas: p.betas.clone(),
    })
}

/// The `HumanObservations` message of one camera's observations (the image is not part of it).
/// `frame_id` is the camera's optical frame.
pub fn camera_to_msg(
    cam: &CameraObservation,
    stamp_ns: i64,
    frame_id: &str,
) -> Result<hsfm_msgs::HumanObservations, MsgError> {
    let ctx = format!("camera {} (hsfm_msgs/msg/HumanObservations)", cam.camera_id);
    let people = cam
        .people
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let format = match p.keypoints.len() {
                133 => hsfm_msgs::PersonObservation::KEYPOINT_FORMAT_COCO_WHOLEBODY_133,
                17 => hsfm_msgs::PersonObservation::KEYPOINT_FORMAT_COCO_17,
                n => {
                    return Err(invalid(
                        &ctx,
                        format!("people[{i}].keypoints"),
                        format!("{n} keypoints, expected 133 or 17"),
                    ))
                }
            };
            let b = p.body_init.as_ref();
            Ok(hsfm_msgs::PersonObservation {
                person_id: p.person_id,
                bbox: p.bbox,
                score: p.score,
                keypoint_format: format.to_string(),
                keypoints: p.keypoints.iter().flatten().copied().collect(),
                has_body_init: b.is_some(),
                global_orient: b.map_or([0.0; 3], |b| b.global_orient),
                body_pose: b.map_or_else(Vec::new, |b| b.body_pose.clone()),
                hand_pose: b.map_or_else(Vec::new, |b| b.hand_pose.clone()),
                betas: b.map_or_else(Vec::new, |b| b.betas.clone()),
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(hsfm_msgs::HumanObservations {
        header: header(stamp_ns, frame_id)?,
        camera_id: cam.camera_id.clone(),
        width: cam.width,
        height: cam.height,
        people,
    })
}

/// Converts a `PairPointmap` message into the solver's [`PairPointmap`].
///
/// Refused (error): empty or equal camera ids, a size of zero or over [`MAX_POINTMAP_SIDE`],
/// `pts_i`/`pts_j` not width×height×3 floats, `conf_i`/`conf_j` not width×height, a crop that
/// is not finite or whose scales are outside [`CROP_SCALE_RANGE`] or offsets beyond
/// ±[`MAX_CROP_OFFSET`], a `pts_i` laid out as height×width (width and height swapped).
/// Repaired (issue): pixels with non-finite points or confidences, or a coordinate beyond
/// ±[`MAX_POINT_COORD`], get confidence 1 (weight 0) and points 0; confidences below 1 are
/// raised to 1, above [`MAX_POINTMAP_CONFIDENCE`] lowered to it.
pub fn pointmap_from_msg(
    msg: &hsfm_msgs::PairPointmap,
    topic: &str,
) -> Result<Checked<PairPointmap>, MsgError> {
    let ctx = context::<hsfm_msgs::PairPointmap>(topic);
    if msg.camera_i.is_empty() || msg.camera_j.is_empty() {
        return Err(invalid(
            &ctx,
            "camera_i, camera_j",
            "camera ids must not be empty",
        ));
    }
    if msg.camera_i == msg.camera_j {
        return Err(invalid(
            &ctx,
            "camera_i, camera_j",
            format!(
                "both are {}; a pair needs two cameras",
                quoted(&msg.camera_i)
            ),
        ));
    }
    let (w, h) = (msg.width as usize, msg.height as usize);
    if w == 0 || h == 0 || msg.width > MAX_POINTMAP_SIDE || msg.height > MAX_POINTMAP_SIDE {
        return Err(invalid(
            &ctx,
            "width, height",
            format!("pointmap size {w}x{h}: each side must be 1..={MAX_POINTMAP_SIDE}"),
        ));
    }
    let n = w * h;
    for (name, len, want, shape) in [
        ("pts_i", msg.pts_i.len(), n * 3, "height x width x 3"),
        ("pts_j", msg.pts_j.len(), n * 3, "height x width x 3"),
        ("conf_i", msg.conf_i.len(), n, "height x width"),
        ("conf_j", msg.conf_j.len(), n, "height x width"),
    ] {
        if len != want {
            return Err(invalid(
                &ctx,
                name,
                format!(
                    "{len} floats, expected {shape} = {h}x{w}{} = {want}",
                    if want == n { "" } else { "x3" }
                ),
            ));
        }
    }
    let [sx, sy, ox, oy] = msg.crop;
    let (smin, smax) = CROP_SCALE_RANGE;
    let scale_ok = |s: f32| (smin..=smax).contains(&s);
    let offset_ok = |o: f32| o.abs() <= MAX_CROP_OFFSET;
    if !(scale_ok(sx) && scale_ok(sy) && offset_ok(ox) && offset_ok(oy)) {
        return Err(invalid(
            &ctx,
            "crop",
            format!(
                "{:?} must be (sx, sy, ox, oy) with sx, sy in [{smin}, {smax}] and ox, oy in \
                 [-{MAX_CROP_OFFSET}, {MAX_CROP_OFFSET}] pointmap pixels",
                msg.crop
            ),
        ));
    }
    if let Some(why) = swapped_layout(&msg.pts_i, w, h) {
        return Err(invalid(&ctx, "width, height", why));
    }
    let mut issues = Vec::new();
    let mut out = PairPointmap {
        camera_i: msg.camera_i.clone(),
        camera_j: msg.camera_j.clone(),
        width: msg.width,
        height: msg.height,
        crop: msg.crop,
        pts_i: msg.pts_i.clone(),
        pts_j: msg.pts_j.clone(),
        conf_i: msg.conf_i.clone(),
        conf_j: msg.conf_j.clone(),
    };
    for (view, pts, conf) in [
        ("i", &mut out.pts_i, &mut out.conf_i),
        ("j", &mut out.pts_j, &mut out.conf_j),
    ] {
        let (mut nonfinite, mut low, mut far, mut high) = (0usize, 0usize, 0usize, 0usize);
        for (p, c) in pts.chunks_exact_mut(3).zip(conf.iter_mut()) {
            if !(p.iter().all(|v| v.is_finite()) && c.is_finite()) {
                nonfinite += 1;
                p.fill(0.0);
                *c = 1.0;
            } else if p.iter().any(|v| v.abs() > MAX_POINT_COORD) {
                far += 1;
                p.fill(0.0);
                *c = 1.0;
            } else if *c < 1.0 {
                low += 1;
                *c = 1.0;
            } else if *c > MAX_POINTMAP_CONFIDENCE {
                high += 1;
                *c = MAX_POINTMAP_CONFIDENCE;
            }
        }
        if far > 0 {
            issues.push(invalid(
                &ctx,
                format!("pts_{view}"),
                format!(
                    "{far} of {n} pixels have a coordinate beyond ±{MAX_POINT_COORD}; given \
                     confidence 1 (weight 0)"
                ),
            ));
        }
        if high > 0 {
            issues.push(invalid(
                &ctx,
                format!("conf_{view}"),
                format!(
                    "{high} of {n} confidences are above {MAX_POINTMAP_CONFIDENCE}; lowered to it"
                ),
            ));
        }
        if nonfinite > 0 {
            issues.push(invalid(
                &ctx,
                format!("pts_{view}, conf_{view}"),
                format!("{nonfinite} of {n} pixels are not finite; given confidence 1 (weight 0)"),
            ));
        }
        if low > 0 {
            issues.push(invalid(
                &ctx,
                format!("conf_{view}"),
                format!("{low} of {n} confidences are below 1; raised to 1"),
            ));
        }
    }
    Ok(Checked { value: out, issues })
}

/// Why `pts_i` (view i in its own camera frame) looks laid out as `h` rows of `w` with width
/// and height swapped: in camera i's own frame x/z grows along a row (with the pixel column),
/// so it correlates with the column index of the declared layout; when it correlates far
/// better with the column of the swapped one, the sizes are swapped. `None` when the layout
/// fits, or the points say nothing (too few with z > 0, a square pointmap).
fn swapped_layout(pts_i: &[f32], w: usize, h: usize) -> Option<String> {
    if w == h || w < 2 || h < 2 {
        return None;
    }
    // Correlation of x/z with the column index for rows of `width`.
    let corr = |width: usize| -> Option<f64> {
        let (mut n, mut su, mut sr, mut suu, mut srr, mut sur) = (0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, p) in pts_i.chunks_exact(3).enumerate() {
            let z = f64::from(p[2]);
            if z.is_nan() || z <= 0.0 || !p.iter().all(|v| v.is_finite()) {
                continue;
            }
            let r = f64::from(p[0]) / z;
            let u = (k % width) as f64;
            n += 1.0;
            su += u;
            sr += r;
            suu += u * u;
            srr += r * r;
            sur += u * r;
        }
        if n < 16.0 {
            return None;
        }
        let cov = sur / n - (su / n) * (sr / n);
        let vu = suu / n - (su / n).powi(2);
        let vr = srr / n - (sr / n).powi(2);
        (vu > 0.0 && vr > 0.0).then(|| cov / (vu * vr).sqrt())
    };
    let (declared, swapped) = (corr(w)?, corr(h)?);
    (declared < 0.5 && swapped > 0.9).then(|| {
        format!(
            "pts_i does not fit a {w}x{h} (width x height) layout: its x/z follows the column \
             of a {h}x{w} one (correlation {swapped:.2} against {declared:.2}); width and \
             height look swapped"
        )
    })
}

/// The `PairPointmap` message of a pointmap pair; `frame_id` is camera i's optical frame.
pub fn pointmap_to_msg(
    p: &PairPointmap,
    stamp_ns: i64,
    frame_id: &str,
) -> Result<hsfm_msgs::PairPointmap, MsgError> {
    let n = p.pixels();
    let ctx = format!(
        "pair {} -> {} (hsfm_msgs/msg/PairPointmap)",
        p.camera_i, p.camera_j
    );
    for (name, len, want) in [
        ("pts_i", p.pts_i.len(), n * 3),
        ("pts_j", p.pts_j.len(), n * 3),
        ("conf_i", p.conf_i.len(), n),
        ("conf_j", p.conf_j.len(), n),
    ] {
        if len != want {
            return Err(invalid(
                &ctx,
                name,
                format!("{len} floats, expected {want} for {}x{}", p.width, p.height),
            ));
        }
    }
    Ok(hsfm_msgs::PairPointmap {
        header: header(stamp_ns, frame_id)?,
        camera_i: p.camera_i.clone(),
        camera_j: p.camera_j.clone(),
        width: p.width,
        height: p.height,
        crop: p.crop,
        pts_i: p.pts_i.clone(),
        pts_j: p.pts_j.clone(),
        conf_i: p.conf_i.clone(),
        conf_j: p.conf_j.clone(),
    })
}

/// Image encodings [`image_from_msg`] accepts.
pub const IMAGE_ENCODINGS: &[&str] = &["rgb8", "bgr8", "rgba8", "bgra8", "mono8"];

/// Converts a `sensor_msgs/Image` to an [`RgbImage`] (rgb8, bgr8, rgba8, bgra8 or mono8; rows
/// may be padded, `step` ≥ width × channels).
pub fn image_from_msg(img: &Image, topic: &str) -> Result<RgbImage, MsgError> {
    let ctx = context::<Image>(topic);
    let channels = match img.encoding.as_str() {
        "rgb8" | "bgr8" => 3,
        "rgba8" | "bgra8" => 4,
        "mono8" => 1,
        other => {
            return Err(invalid(
                &ctx,
                "encoding",
                format!("{} is not one of {IMAGE_ENCODINGS:?}", quoted(other)),
            ))
        }
    };
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if w == 0 || h == 0 {
        return Err(invalid(
            &ctx,
            "width, height",
            format!("size {w}x{h} must be positive"),
        ));
    }
    if step < w * channels {
        return Err(invalid(
            &ctx,
            "step",
            format!(
                "{step} bytes per row, expected at least width x {channels} = {}",
                w * channels
            ),
        ));
    }
    if img.data.len() < step * h {
        return Err(invalid(
            &ctx,
            "data",
            format!(
                "{} bytes, expected step x height = {}",
                img.data.len(),
                step * h
            ),
        ));
    }
    let mut data = Vec::with_capacity(w * h * 3);
    for row in img.data.chunks_exact(step).take(h) {
        for px in row[..w * channels].chunks_exact(channels) {
            match img.encoding.as_str() {
                "rgb8" | "rgba8" => data.extend_from_slice(&px[..3]),
                "bgr8" | "bgra8" => data.extend_from_slice(&[px[2], px[1], px[0]]),
                _ => data.extend_from_slice(&[px[0], px[0], px[0]]),
            }
        }
    }
    Ok(RgbImage {
        width: img.width,
        height: img.height,
        data,
    })
}

/// The `sensor_msgs/Image` (rgb8, unpadded) of an [`RgbImage`].
pub fn image_to_msg(img: &RgbImage, stamp_ns: i64, frame_id: &str) -> Result<Image, MsgError> {
    let want = img.width as usize * img.height as usize * 3;
    if img.data.len() != want {
        return Err(invalid(
            "RgbImage (sensor_msgs/msg/Image)",
            "data",
            format!(
                "{} bytes, expected {}x{}x3 = {want}",
                img.data.len(),
                img.width,
                img.height
            ),
        ));
    }
    Ok(Image {
        header: header(stamp_ns, frame_id)?,
        height: img.height,
        width: img.width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: img.width * 3,
        data: img.data.clone(),
    })
}

/// The `geometry_msgs/Pose` of a rigid transform `parent_from_child`: the child frame's origin
/// and orientation in the parent frame.
pub fn pose_from_se3(parent_from_child: &Se3) -> Pose {
    let [x, y, z, w] = parent_from_child.rotation.to_quaternion_xyzw();
    let t = parent_from_child.translation;
    Pose {
        position: Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: Quaternion { x, y, z, w },
    }
}

/// The `geometry_msgs/Transform` of `parent_from_child` (as `/tf` carries it).
pub fn transform_from_se3(parent_from_child: &Se3) -> Transform {
    let p = pose_from_se3(parent_from_child);
    Transform {
        translation: MsgVector3 {
            x: p.position.x,
            y: p.position.y,
            z: p.position.z,
        },
        rotation: p.orientation,
    }
}

/// Why a `geometry_msgs/Pose` is not a rigid transform.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PoseError {
    /// A coordinate of the position is NaN or infinite.
    #[error("position [{}, {}, {}] is not finite", .0[0], .0[1], .0[2])]
    NonFinitePosition([f64; 3]),
    /// The orientation quaternion is not a rotation (zero, or not finite).
    #[error("orientation: {0}")]
    Orientation(#[source] crate::geometry::GeometryError),
}

/// The rigid transform of a `geometry_msgs/Pose` (inverse of [`pose_from_se3`]); the error
/// says what is wrong (a non-finite position, a quaternion that is not a rotation).
pub fn se3_from_pose(pose: &Pose) -> Result<Se3, PoseError> {
    let p = &pose.position;
    let position = Vector3::new(p.x, p.y, p.z);
    if !position.iter().all(|v| v.is_finite()) {
        return Err(PoseError::NonFinitePosition([p.x, p.y, p.z]));
    }
    let q = &pose.orientation;
    let rotation =
        So3::from_quaternion_xyzw([q.x, q.y, q.z, q.w]).map_err(PoseError::Orientation)?;
    Ok(Se3::new(rotation, position))
}

/// A camera's `camera_to_world` pose (its centre and the rotation from its optical frame to
/// the world) from its `camera_from_world` transform.
pub fn camera_to_world_pose(camera_from_world: &Se3) -> Pose {
    pose_from_se3(&camera_from_world.inverse())
}

/// A camera estimate's `camera_from_world`, from its `camera_to_world` pose (inverse of
/// [`camera_to_world_pose`]); the error says what is wrong with it.
pub fn camera_from_world_of(est: &hsfm_msgs::CameraEstimate) -> Result<Se3, PoseError> {
    Ok(se3_from_pose(&est.camera_to_world)?.inverse())
}

fn f32x3(v: &Vector3<f64>) -> [f32; 3] {
    [v.x as f32, v.y as f32, v.z as f32]
}

fn flat_f32(v: &[Vector3<f64>]) -> Vec<f32> {
    v.iter().flat_map(f32x3).collect()
}

/// The `SmplxBody` of one person: SMPL-X parameters (body pose = joints 1..22, hand pose =
/// joints 25..55, left hand first; jaw, eyes and expression are not carried), the posed joints
/// and the standing height.
pub fn body_to_msg(
    person_id: u32,
    params: &BodyParams,
    joints: &[Vector3<f64>],
    height_m: f64,
) -> hsfm_msgs::SmplxBody {
    hsfm_msgs::SmplxBody {
        person_id,
        betas: params.betas.iter().map(|&b| b as f32).collect(),
        global_orient: f32x3(&params.pose[0]),
        body_pose: flat_f32(&params.pose[1..1 + NUM_BODY_JOINTS]),
        hand_pose: flat_f32(&params.pose[LEFT_HAND_START..]),
        transl: f32x3(&params.transl),
        joints: flat_f32(joints),
        height_m: height_m as f32,
    }
}

/// The body parameters of a `SmplxBody` (inverse of [`body_to_msg`]): body pose 21×3, hand
/// pose empty or 30×3, all finite; jaw, eyes and expression are zero. The error says what is
/// wrong.
pub fn body_params_from_msg(b: &hsfm_msgs::SmplxBody) -> Result<BodyParams, String> {
    if b.body_pose.len() != BODY_POSE_LEN {
        return Err(format!(
            "body_pose has {} floats, expected 21x3 = {BODY_POSE_LEN}",
            b.body_pose.len()
        ));
    }
    if !(b.hand_pose.is_empty() || b.hand_pose.len() == HAND_POSE_LEN) {
        return Err(format!(
            "hand_pose has {} floats, expected 0 or 30x3 = {HAND_POSE_LEN}",
            b.hand_pose.len()
        ));
    }
    for (name, v) in [
        ("betas", &b.betas[..]),
        ("global_orient", &b.global_orient[..]),
        ("body_pose", &b.body_pose[..]),
        ("hand_pose", &b.hand_pose[..]),
        ("transl", &b.transl[..]),
    ] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(format!("{name}[{i}] is {}", v[i]));
        }
    }
    let v3 = |c: &[f32]| Vector3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2]));
    let mut params = BodyParams::rest(0);
    params.betas = b.betas.iter().map(|&x| f64::from(x)).collect();
    params.pose[0] = v3(&b.global_orient);
    for (j, c) in b.body_pose.chunks_exact(3).enumerate() {
        params.pose[1 + j] = v3(c);
    }
    for (j, c) in b.hand_pose.chunks_exact(3).enumerate() {
        params.pose[LEFT_HAND_START + j] = v3(c);
    }
    params.transl = v3(&b.transl);
    Ok(params)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pose_and_transform_round_trip_a_rigid_transform() {
        let pose = Se3::new(
            So3::exp(&Vector3::new(0.2, -1.0, 0.4)),
            Vector3::new(1.0, 2.0, -3.0),
        );
        let m = pose_from_se3(&pose);
        assert_eq!([m.position.x, m.position.y, m.position.z], [1.0, 2.0, -3.0]);
        let back = se3_from_pose(&m).unwrap();
        assert!(back.rotation.angle_to(&pose.rotation) < 1e-12);
        assert!((back.translation - pose.translation).norm() < 1e-15);
        let t = transform_from_se3(&pose);
        assert_eq!(t.rotation, m.orientation);
        assert_eq!(
            [t.translation.x, t.translation.y, t.translation.z],
            [1.0, 2.0, -3.0]
        );
        // camera_to_world is the inverse transform, and comes back.
        let est = hsfm_msgs::CameraEstimate {
            camera_to_world: camera_to_world_pose(&pose),
            ..Default::default()
        };
        let c = est.camera_to_world.position;
        let centre = pose.inverse().translation;
        assert!((Vector3::new(c.x, c.y, c.z) - centre).norm() < 1e-12);
        let cfw = camera_from_world_of(&est).unwrap();
        assert!((cfw.translation - pose.translation).norm() < 1e-12);
        let mut bad = m;
        bad.position.y = f64::NAN;
        let e = se3_from_pose(&bad).unwrap_err();
        assert!(e.to_string().contains("not finite"), "{e}");
        assert!(std::error::Error::source(&e).is_none());
        bad = m;
        bad.orientation = Quaternion::default();
        bad.orientation.w = 0.0;
        let e = se3_from_pose(&bad).unwrap_err();
        assert!(matches!(e, PoseError::Orientation(_)), "{e:?}");
        // The geometry error stays the source.
        let source = std::error::Error::source(&e).expect("a source");
        assert!(source
            .downcast_ref::<crate::geometry::GeometryError>()
            .is_some());
    }

    #[test]
    fn bodies_round_trip_through_smplx_body() {
        let mut p = BodyParams::rest(10);
        for (j, v) in p.pose.iter_mut().enumerate() {
            // Jaw and eyes (22..25) are not carried; values exact in f32.
            if !(22..25).contains(&j) {
                *v = Vector3::new(0.125 * j as f64, -0.5, 0.25);
            }
        }
        p.betas = (0..10).map(|b| b as f64 * 0.25).collect();
        p.transl = Vector3::new(1.0, -2.0, 3.5);
        let joints = vec![Vector3::new(0.5, 1.0, 2.0); 55];
        let m = body_to_msg(7, &p, &joints, 1.75);
        assert_eq!(
            (m.person_id, m.body_pose.len(), m.hand_pose.len()),
            (7, 63, 90)
        );
        assert_eq!((m.joints.len(), m.height_m), (165, 1.75));
        assert_eq!(body_params_from_msg(&m).unwrap(), p);
        let mut bad = m.clone();
        bad.hand_pose.pop();
        assert!(body_params_from_msg(&bad)
            .unwrap_err()
            .contains("hand_pose"));
        let mut bad = m;
        bad.transl[1] = f32::INFINITY;
        assert_eq!(body_params_from_msg(&bad).unwrap_err(), "transl[1] is inf");
    }

    fn person(id: u32, k: usize) -> PersonObservation {
        PersonObservation {
            person_id: id,
            bbox: [1.0, 2.0, 30.0, 80.0],
            score: 0.9,
            keypoints: (0..k).map(|j| [j as f32, 2.0 * j as f32, 0.8]).collect(),
            body_init: Some(BodyInit {
                global_orient: [0.1, 0.2, 0.3],
                body_pose: vec![0.01; 63],
                hand_pose: vec![],
                betas: vec![0.5; 10],
            }),
        }
    }

    fn camera() -> CameraObservation {
        CameraObservation {
            camera_id: "cam0".into(),
            width: 640,
            height: 360,
            people: vec![person(3, 133), person(5, 17)],
            image: None,
        }
    }

    fn pointmap() -> PairPointmap {
        let (w, h) = (4u32, 3u32);
        let n = (w * h) as usize;
        PairPointmap {
            camera_i: "cam0".into(),
            camera_j: "cam1".into(),
            width: w,
            height: h,
            crop: [0.8, 0.8, 0.0, 4.0],
            pts_i: (0..n * 3).map(|v| v as f32 * 0.1).collect(),
            pts_j: (0..n * 3).map(|v| v as f32 * -0.1).collect(),
            conf_i: vec![1.5; n],
            conf_j: vec![2.5; n],
        }
    }

    #[test]
    fn camera_round_trip() {
        let cam = camera();
        let msg = camera_to_msg(&cam, 1_700_000_000_123_456_789, "cam0_optical").unwrap();
        assert_eq!(msg.header.stamp.as_nanos(), 1_700_000_000_123_456_789);
        assert_eq!(msg.people[0].keypoint_format, "coco_wholebody_133");
        assert_eq!(msg.people[1].keypoints.len(), 51);
        let back = camera_from_msg(&msg, "/cam0/keypoints").unwrap();
        assert!(back.issues.is_empty());
        assert_eq!(back.value, cam);
    }

    #[test]
    fn nan_keypoints_are_zeroed_and_reported() {
        let mut msg = camera_to_msg(&camera(), 0, "f").unwrap();
        msg.people[1].keypoints[3 * 4 + 1] = f32::NAN;
        let got = camera_from_msg(&msg, "/cam0/keypoints").unwrap();
        assert_eq!(got.value.people.len(), 2);
        assert_eq!(got.value.people[1].keypoints[4], [0.0, 0.0, 0.0]);
        assert_eq!(got.issues.len(), 1);
        let text = got.issues[0].to_string();
        assert!(
            text.contains("/cam0/keypoints")
                && text.contains("people[1].keypoints")
                && text.contains("[4]"),
            "{text}"
        );
    }

    #[test]
    fn wrong_keypoint_counts_are_refused() {
        let mut msg = camera_to_msg(&camera(), 0, "f").unwrap();
        msg.people[0].keypoints.pop();
        let e = camera_from_msg(&msg, "/cam0/keypoints")
            .unwrap_err()
            .to_string();
        assert!(e.contains("398 floats, expected 133x3 = 399"), "{e}");
        let mut msg = camera_to_msg(&camera(), 0, "f").unwrap();
        msg.people[1].keypoint_format = "openpose_25".into();
        let e = camera_from_msg(&msg, "/cam0/keypoints")
            .unwrap_err()
            .to_string();
        assert!(e.contains("people[1].keypoint_format"), "{e}");
        let mut cam = camera();
        cam.people[0].keypoints.truncate(20);
        assert!(camera_to_msg(&cam, 0, "f").is_err());
    }

    #[test]
    fn bad_people_and_body_inits_are_dropped() {
        let mut msg = camera_to_msg(&camera(), 0, "f").unwrap();
        msg.people[0].bbox[2] = f32::INFINITY;
        msg.people[1].body_pose.pop();
        let got = camera_from_msg(&msg, "/c").unwrap();
        assert_eq!(got.value.people.len(), 1);
        assert_eq!(got.value.people[0].person_id, 5);
        assert!(got.value.people[0].body_init.is_none());
        assert_eq!(got.issues.len(), 2, "{:?}", got.issues);
        let mut msg = camera_to_msg(&camera(), 0, "f").unwrap();
        msg.people[1].person_id = 3;
        let got = camera_from_msg(&msg, "/c").unwrap();
        assert_eq!(got.value.people.len(), 1);
        assert!(got.issues[0].to_string().contains("appears twice"));
    }

    #[test]
    fn pointmap_round_trip_and_shape_errors() {
        let p = pointmap();
        let msg = pointmap_to_msg(&p, 5, "cam0_optical").unwrap();
        let back = pointmap_from_msg(&msg, "/cam0/pointmaps").unwrap();
        assert!(back.issues.is_empty());
        assert_eq!(back.value, p);

        let mut bad = msg.clone();
        bad.pts_i.pop();
        let e = pointmap_from_msg(&bad, "/cam0/pointmaps")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/cam0/pointmaps")
                && e.contains("pts_i")
                && e.contains("35 floats, expected height x width x 3 = 3x4x3 = 36"),
            "{e}"
        );
        let mut bad = msg.clone();
        bad.conf_j.push(1.0);
        let e = pointmap_from_msg(&bad, "/t").unwrap_err().to_string();
        assert!(e.contains("conf_j") && e.contains("= 12"), "{e}");
        let mut bad = msg.clone();
        bad.camera_j = "cam0".into();
        assert!(pointmap_from_msg(&bad, "/t").is_err());
        let mut bad = msg;
        bad.crop[0] = 0.0;
        assert!(pointmap_from_msg(&bad, "/t").is_err());
    }

    #[test]
    fn pointmap_bad_pixels_are_neutralised() {
        let mut msg = pointmap_to_msg(&pointmap(), 5, "f").unwrap();
        msg.pts_j[7] = f32::NAN;
        msg.conf_i[0] = 0.5;
        let got = pointmap_from_msg(&msg, "/t").unwrap();
        assert_eq!(got.value.conf_j[2], 1.0);
        assert_eq!(&got.value.pts_j[6..9], &[0.0; 3]);
        assert_eq!(got.value.conf_i[0], 1.0);
        assert_eq!(got.issues.len(), 2, "{:?}", got.issues);
    }

    #[test]
    fn images() {
        let rgb = RgbImage {
            width: 2,
            height: 2,
            data: (0..12).collect(),
        };
        let msg = image_to_msg(&rgb, 0, "f").unwrap();
        assert_eq!(image_from_msg(&msg, "/i").unwrap(), rgb);
        // bgra8 with a padded row.
        let img = Image {
            width: 1,
            height: 2,
            step: 6,
            encoding: "bgra8".into(),
            data: vec![1, 2, 3, 4, 0, 0, 5, 6, 7, 8, 0, 0],
            ..Default::default()
        };
        assert_eq!(
            image_from_msg(&img, "/i").unwrap().data,
            vec![3, 2, 1, 7, 6, 5]
        );
        let mut short = img.clone();
        short.data.pop();
        let e = image_from_msg(&short, "/cam0/image")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("/cam0/image") && e.contains("11 bytes, expected step x height = 12"),
            "{e}"
        );
        let mut enc = img;
        enc.encoding = "16UC1".into();
        assert!(image_from_msg(&enc, "/i")
            .unwrap_err()
            .to_string()
            .contains("16UC1"));
    }

    #[test]
    fn time_range() {
        assert!(header(i64::MAX, "f").is_err());
        let t = Time::from_nanos(-1).unwrap();
        assert_eq!((t.sec, t.nanosec), (-1, 999_999_999));
        assert_eq!(t.as_nanos(), -1);
    }
}
