//! The iceoryx2 payload layout (see [`crate::shm`]): pure encoder and decoder.

use std::mem::MaybeUninit;

use super::ShmError;
use crate::msgs::builtin_interfaces::Time;
use crate::msgs::hsfm_msgs::PairPointmap;
use crate::msgs::sensor_msgs::Image;
use crate::msgs::std_msgs::Header;
use crate::pipeline::InputMessage;

/// The first 8 bytes of every payload.
pub const MAGIC: [u8; 8] = *b"HSFMSHM1";
/// The layout version this build writes and reads.
pub const LAYOUT_VERSION: u16 = 1;
/// Bytes of the fixed header.
pub const HEADER_LEN: usize = 32;

/// What a payload carries.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ShmKind {
    /// `hsfm_msgs/msg/PairPointmap`.
    Pointmap = 1,
    /// `sensor_msgs/msg/Image`.
    Image = 2,
}

impl ShmKind {
    fn from_u16(v: u16) -> Option<ShmKind> {
        match v {
            1 => Some(ShmKind::Pointmap),
            2 => Some(ShmKind::Image),
            _ => None,
        }
    }

    /// How errors and docs name it.
    pub fn describe(self) -> &'static str {
        match self {
            ShmKind::Pointmap => "1 (pair pointmap, hsfm_msgs/msg/PairPointmap)",
            ShmKind::Image => "2 (image, sensor_msgs/msg/Image)",
        }
    }
}

/// A decoded payload.
#[derive(Debug, Clone, PartialEq)]
pub enum ShmMessage {
    /// A pair pointmap.
    Pointmap(PairPointmap),
    /// An image and the camera it belongs to (a `sensor_msgs/Image` does not name it; its DDS
    /// topic does).
    Image {
        /// The camera whose image it is.
        camera_id: String,
        /// The image.
        image: Image,
    },
}

// ---------------------------------------------------------------------------------------------
// Writing

/// Where an encoder writes: a `Vec`, or a loaned shared-memory slice.
trait Sink {
    fn put(&mut self, bytes: &[u8]);
}

impl Sink for Vec<u8> {
    fn put(&mut self, bytes: &[u8]) {
        self.extend_from_slice(bytes);
    }
}

/// Writes into uninitialised memory, counting what it wrote.
struct UninitSink<'a> {
    buf: &'a mut [MaybeUninit<u8>],
    pos: usize,
    overflow: bool,
}

impl Sink for UninitSink<'_> {
    fn put(&mut self, bytes: &[u8]) {
        let end = self.pos + bytes.len();
        let Some(dst) = self.buf.get_mut(self.pos..end) else {
            self.overflow = true;
            return;
        };
        for (d, s) in dst.iter_mut().zip(bytes) {
            d.write(*s);
        }
        self.pos = end;
    }
}

fn encode_err(message: &str, field: &str, reason: String) -> ShmError {
    ShmError::Encode {
        message: message.into(),
        field: field.into(),
        reason,
    }
}

fn check_str(message: &str, field: &str, s: &str) -> Result<usize, ShmError> {
    if s.len() > usize::from(u16::MAX) {
        return Err(encode_err(
            message,
            field,
            format!("{} bytes, at most 65535", s.len()),
        ));
    }
    Ok(2 + s.len())
}

fn pad4(n: usize) -> usize {
    (4 - n % 4) % 4
}

/// A validated plan of one payload: its length and strings.
struct Plan<'a> {
    kind: ShmKind,
    stamp: Time,
    width: u32,
    height: u32,
    strings: [&'a str; 3],
    len: usize,
}

impl Plan<'_> {
    fn strings_end(&self) -> usize {
        HEADER_LEN + self.strings.iter().map(|s| 2 + s.len()).sum::<usize>()
    }

    fn write_head(&self, out: &mut dyn Sink) {
        out.put(&MAGIC);
        out.put(&LAYOUT_VERSION.to_le_bytes());
        out.put(&(self.kind as u16).to_le_bytes());
        // The plan checked that the length fits.
        out.put(&u32::try_from(self.len).unwrap_or(u32::MAX).to_le_bytes());
        out.put(&self.stamp.sec.to_le_bytes());
        out.put(&self.stamp.nanosec.to_le_bytes());
        out.put(&self.width.to_le_bytes());
        out.put(&self.height.to_le_bytes());
        for s in self.strings {
            out.put(&u16::try_from(s.len()).unwrap_or(u16::MAX).to_le_bytes());
            out.put(s.as_bytes());
        }
        out.put(&[0u8; 3][..pad4(self.strings_end())]);
    }
}

fn fits(message: &str, len: usize) -> Result<usize, ShmError> {
    if u32::try_from(len).is_err() {
        return Err(encode_err(
            message,
            "payload",
            format!("{len} bytes, at most 4 GiB"),
        ));
    }
    Ok(len)
}

/// The payload length of a `width` × `height` pair pointmap with empty strings (add the bytes of
/// `frame_id`, `camera_i` and `camera_j`, rounded up to 4): 56 + 32 × width × height.
pub fn pair_payload_len(width: usize, height: usize) -> usize {
    HEADER_LEN + 6 + pad4(HEADER_LEN + 6) + 16 + 32 * width * height
}

fn plan_pointmap(m: &PairPointmap) -> Result<Plan<'_>, ShmError> {
    let name = "hsfm_msgs/msg/PairPointmap";
    let n = (m.width as usize)
        .checked_mul(m.height as usize)
        .ok_or_else(|| encode_err(name, "width, height", "width × height overflows".into()))?;
    for (field, len, per) in [
        ("pts_i", m.pts_i.len(), 3),
        ("pts_j", m.pts_j.len(), 3),
        ("conf_i", m.conf_i.len(), 1),
        ("conf_j", m.conf_j.len(), 1),
    ] {
        if len != n * per {
            return Err(encode_err(
                name,
                field,
                format!(
                    "{len} floats, but width × height{} = {} × {}{} = {} (the layout implies the \
                     array lengths)",
                    if per == 3 { " × 3" } else { "" },
                    m.width,
                    m.height,
                    if per == 3 { " × 3" } else { "" },
                    n * per
                ),
            ));
        }
    }
    let mut len = HEADER_LEN;
    for (field, s) in [
        ("header.frame_id", &m.header.frame_id),
        ("camera_i", &m.camera_i),
        ("camera_j", &m.camera_j),
    ] {
        len += check_str(name, field, s)?;
    }
    len += pad4(len) + 16 + 32 * n;
    Ok(Plan {
        kind: ShmKind::Pointmap,
        stamp: m.header.stamp,
        width: m.width,
        height: m.height,
        strings: [&m.header.frame_id, &m.camera_i, &m.camera_j],
        len: fits(name, len)?,
    })
}

fn plan_image<'a>(camera_id: &'a str, m: &'a Image) -> Result<Plan<'a>, ShmError> {
    let name = "sensor_msgs/msg/Image";
    let want = (m.step as usize)
        .checked_mul(m.height as usize)
        .ok_or_else(|| encode_err(name, "step, height", "step × height overflows".into()))?;
    if m.data.len() != want {
        return Err(encode_err(
            name,
            "data",
            format!(
                "{} bytes, but step × height = {} × {} = {want} (the layout implies the length)",
                m.data.len(),
                m.step,
                m.height
            ),
        ));
    }
    let mut len = HEADER_LEN;
    for (field, s) in [
        ("header.frame_id", m.header.frame_id.as_str()),
        ("camera id", camera_id),
        ("encoding", m.encoding.as_str()),
    ] {
        len += check_str(name, field, s)?;
    }
    len += pad4(len) + 8 + want;
    Ok(Plan {
        kind: ShmKind::Image,
        stamp: m.header.stamp,
        width: m.width,
        height: m.height,
        strings: [&m.header.frame_id, camera_id, &m.encoding],
        len: fits(name, len)?,
    })
}

fn put_f32s(out: &mut dyn Sink, v: &[f32]) {
    // In blocks, so the sink sees few calls.
    let mut block = [0u8; 4096];
    for chunk in v.chunks(1024) {
        for (dst, x) in block.chunks_exact_mut(4).zip(chunk) {
            dst.copy_from_slice(&x.to_le_bytes());
        }
        out.put(&block[..chunk.len() * 4]);
    }
}

fn write_pointmap(plan: &Plan<'_>, m: &PairPointmap, out: &mut dyn Sink) {
    plan.write_head(out);
    put_f32s(out, &m.crop);
    for v in [&m.pts_i, &m.pts_j, &m.conf_i, &m.conf_j] {
        put_f32s(out, v);
    }
}

fn write_image(plan: &Plan<'_>, m: &Image, out: &mut dyn Sink) {
    plan.write_head(out);
    out.put(&[m.is_bigendian, 0, 0, 0]);
    out.put(&m.step.to_le_bytes());
    out.put(&m.data);
}

/// Encodes a pair pointmap.
pub fn encode_pointmap(m: &PairPointmap) -> Result<Vec<u8>, ShmError> {
    let plan = plan_pointmap(m)?;
    let mut out = Vec::with_capacity(plan.len);
    write_pointmap(&plan, m, &mut out);
    Ok(out)
}

/// Encodes camera `camera_id`'s image.
pub fn encode_image(camera_id: &str, m: &Image) -> Result<Vec<u8>, ShmError> {
    let plan = plan_image(camera_id, m)?;
    let mut out = Vec::with_capacity(plan.len);
    write_image(&plan, m, &mut out);
    Ok(out)
}

/// A message to encode in place.
pub(crate) enum Encodable<'a> {
    Pointmap(&'a PairPointmap),
    Image(&'a str, &'a Image),
}

impl Encodable<'_> {
    /// The payload length, after checking that the layout can carry the message.
    pub(crate) fn len(&self) -> Result<usize, ShmError> {
        Ok(match self {
            Encodable::Pointmap(m) => plan_pointmap(m)?.len,
            Encodable::Image(c, m) => plan_image(c, m)?.len,
        })
    }

    /// Writes the payload into `buf` (of [`Self::len`] bytes); `true` when every byte of `buf`
    /// was written.
    pub(crate) fn write_uninit(&self, buf: &mut [MaybeUninit<u8>]) -> Result<bool, ShmError> {
        let mut sink = UninitSink {
            buf,
            pos: 0,
            overflow: false,
        };
        let want = match self {
            Encodable::Pointmap(m) => {
                let plan = plan_pointmap(m)?;
                write_pointmap(&plan, m, &mut sink);
                plan.len
            }
            Encodable::Image(c, m) => {
                let plan = plan_image(c, m)?;
                write_image(&plan, m, &mut sink);
                plan.len
            }
        };
        Ok(!sink.overflow && sink.pos == want && sink.buf.len() == want)
    }
}

// ---------------------------------------------------------------------------------------------
// Reading

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
    /// The length the header declares (the reader never reads past it).
    end: usize,
    service: &'a str,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8], ShmError> {
        let end = self.pos.saturating_add(n);
        if end > self.end {
            return Err(ShmError::Truncated {
                service: self.service.into(),
                field: field.into(),
                need: end,
                have: self.end,
            });
        }
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, field: &str) -> Result<[u8; N], ShmError> {
        let s = self.take(N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    fn u16(&mut self, field: &str) -> Result<u16, ShmError> {
        Ok(u16::from_le_bytes(self.array(field)?))
    }

    fn u32(&mut self, field: &str) -> Result<u32, ShmError> {
        Ok(u32::from_le_bytes(self.array(field)?))
    }

    fn string(&mut self, field: &str) -> Result<String, ShmError> {
        let n = self.u16(field)?;
        let b = self.take(usize::from(n), field)?;
        String::from_utf8(b.to_vec()).map_err(|_| ShmError::Utf8 {
            service: self.service.into(),
            field: field.into(),
        })
    }

    fn f32s(&mut self, n: usize, field: &str) -> Result<Vec<f32>, ShmError> {
        let b = self.take(n * 4, field)?;
        Ok(b.chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect())
    }
}

/// Decodes a payload received on iceoryx2 service `service` (named in the errors).
pub fn decode(bytes: &[u8], service: &str) -> Result<ShmMessage, ShmError> {
    let truncated = |field: &str, need: usize| ShmError::Truncated {
        service: service.into(),
        field: field.into(),
        need,
        have: bytes.len(),
    };
    if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
        if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) {
            return Err(truncated("magic", MAGIC.len()));
        }
        return Err(ShmError::BadMagic {
            service: service.into(),
            found: bytes.iter().take(8).copied().collect(),
        });
    }
    if bytes.len() < HEADER_LEN {
        return Err(truncated("the 32-byte header", HEADER_LEN));
    }
    let mut r = Reader {
        bytes,
        pos: MAGIC.len(),
        end: HEADER_LEN,
        service,
    };
    let version = r.u16("version")?;
    if version != LAYOUT_VERSION {
        return Err(ShmError::Version {
            service: service.into(),
            found: version,
            supported: LAYOUT_VERSION,
        });
    }
    let kind_raw = r.u16("kind")?;
    let kind = ShmKind::from_u16(kind_raw).ok_or_else(|| ShmError::Kind {
        service: service.into(),
        found: kind_raw.to_string(),
        expected: format!(
            "{} or {}",
            ShmKind::Pointmap.describe(),
            ShmKind::Image.describe()
        ),
    })?;
    let declared = r.u32("length")? as usize;
    if declared > bytes.len() {
        return Err(truncated("the declared payload length", declared));
    }
    if declared < bytes.len() {
        return Err(ShmError::Shape {
            service: service.into(),
            field: "payload length".into(),
            expected: format!("{declared} bytes as the header declares"),
            found: format!("{} bytes", bytes.len()),
        });
    }
    let sec = i32::from_le_bytes(r.array("stamp.sec")?);
    let nanosec = r.u32("stamp.nanosec")?;
    let width = r.u32("width")?;
    let height = r.u32("height")?;
    r.end = declared;
    let names = match kind {
        ShmKind::Pointmap => ["header.frame_id", "camera_i", "camera_j"],
        ShmKind::Image => ["header.frame_id", "camera id", "encoding"],
    };
    let frame_id = r.string(names[0])?;
    let s1 = r.string(names[1])?;
    let s2 = r.string(names[2])?;
    let pad = pad4(r.pos);
    r.take(pad, "padding")?;
    let rest = declared - r.pos;
    let header = Header {
        stamp: Time { sec, nanosec },
        frame_id,
    };
    let shape = |field: &str, expected: String, found: String| ShmError::Shape {
        service: service.into(),
        field: field.into(),
        expected,
        found,
    };
    match kind {
        ShmKind::Pointmap => {
            let n = (width as usize).saturating_mul(height as usize);
            let want = n.saturating_mul(32).saturating_add(16);
            if rest != want {
                return Err(shape(
                    "pts_i, pts_j, conf_i, conf_j",
                    format!(
                        "width × height = {width} × {height} = {n} pixels: crop (16 bytes) + \
                         2 × H×W×3 + 2 × H×W floats = {want} bytes"
                    ),
                    format!("{rest} bytes after the strings"),
                ));
            }
            let c = r.f32s(4, "crop")?;
            let crop = [c[0], c[1], c[2], c[3]];
            Ok(ShmMessage::Pointmap(PairPointmap {
                header,
                camera_i: s1,
                camera_j: s2,
                width,
                height,
                crop,
                pts_i: r.f32s(n * 3, "pts_i")?,
                pts_j: r.f32s(n * 3, "pts_j")?,
                conf_i: r.f32s(n, "conf_i")?,
                conf_j: r.f32s(n, "conf_j")?,
            }))
        }
        ShmKind::Image => {
            let flags = r.array::<4>("is_bigendian")?;
            let step = r.u32("step")?;
            let want = (step as usize).saturating_mul(height as usize);
            if rest != want.saturating_add(8) {
                return Err(shape(
                    "data",
                    format!("step × height = {step} × {height} = {want} bytes"),
                    format!("{} bytes", rest.saturating_sub(8)),
                ));
            }
            let data = r.take(want, "data")?.to_vec();
            Ok(ShmMessage::Image {
                camera_id: s1,
                image: Image {
                    header,
                    height,
                    width,
                    encoding: s2,
                    is_bigendian: flags[0],
                    step,
                    data,
                },
            })
        }
    }
}

/// Decodes a payload of service `service`, which carries `kind` for camera `camera`, into the
/// input message the DDS topic would have delivered.
pub fn decode_input(
    bytes: &[u8],
    service: &str,
    kind: ShmKind,
    camera: &str,
) -> Result<InputMessage, ShmError> {
    match (decode(bytes, service)?, kind) {
        (ShmMessage::Pointmap(m), ShmKind::Pointmap) => Ok(InputMessage::Pointmap(m)),
        (ShmMessage::Image { camera_id, image }, ShmKind::Image) => {
            if camera_id != camera {
                return Err(ShmError::Camera {
                    service: service.into(),
                    expected: camera.into(),
                    found: camera_id,
                });
            }
            Ok(InputMessage::Image(image))
        }
        (m, _) => Err(ShmError::Kind {
            service: service.into(),
            found: match m {
                ShmMessage::Pointmap(_) => ShmKind::Pointmap.describe().into(),
                ShmMessage::Image { .. } => ShmKind::Image.describe().into(),
            },
            expected: kind.describe().into(),
        }),
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) fn pair(w: u32, h: u32) -> PairPointmap {
        let n = (w * h) as usize;
        PairPointmap {
            header: Header {
                stamp: Time {
                    sec: 1_700_000_000,
                    nanosec: 123_456_789,
                },
                frame_id: "cam0_optical".into(),
            },
            camera_i: "cam0".into(),
            camera_j: "cam1".into(),
            width: w,
            height: h,
            crop: [0.5, 0.25, 1.5, -2.0],
            pts_i: (0..n * 3).map(|i| i as f32 * 0.1 - 3.0).collect(),
            pts_j: (0..n * 3).map(|i| -(i as f32) * 0.01).collect(),
            conf_i: (0..n).map(|i| 1.0 + i as f32).collect(),
            conf_j: (0..n)
                .map(|i| f32::from_bits(0x3f80_0000 + i as u32))
                .collect(),
        }
    }

    fn image() -> Image {
        Image {
            header: Header {
                stamp: Time { sec: 5, nanosec: 7 },
                frame_id: "cam2_optical".into(),
            },
            height: 3,
            width: 2,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 7,
            data: (0..21).collect(),
        }
    }

    #[test]
    fn a_pair_round_trips_exactly() {
        let m = pair(5, 3);
        let bytes = encode_pointmap(&m).unwrap();
        assert_eq!(&bytes[..8], b"HSFMSHM1");
        assert_eq!(bytes.len() % 4, 0);
        assert_eq!(
            decode(&bytes, "svc").unwrap(),
            ShmMessage::Pointmap(m.clone())
        );
        match decode_input(&bytes, "svc", ShmKind::Pointmap, "cam0").unwrap() {
            InputMessage::Pointmap(back) => assert_eq!(back, m),
            other => panic!("{other:?}"),
        }
        // With empty strings the length is the documented formula.
        let mut e = pair(512, 288);
        e.header.frame_id.clear();
        e.camera_i.clear();
        e.camera_j.clear();
        let bytes = encode_pointmap(&e).unwrap();
        assert_eq!(bytes.len(), pair_payload_len(512, 288));
        assert_eq!(pair_payload_len(512, 288), 56 + 512 * 288 * (3 * 2 + 2) * 4);
    }

    #[test]
    fn an_image_round_trips_exactly() {
        let m = image();
        let bytes = encode_image("cam2", &m).unwrap();
        assert_eq!(
            decode(&bytes, "svc").unwrap(),
            ShmMessage::Image {
                camera_id: "cam2".into(),
                image: m.clone()
            }
        );
        match decode_input(&bytes, "svc", ShmKind::Image, "cam2").unwrap() {
            InputMessage::Image(back) => assert_eq!(back, m),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn in_place_encoding_equals_the_vec_encoding() {
        let m = pair(4, 2);
        let e = Encodable::Pointmap(&m);
        let n = e.len().unwrap();
        let mut buf = vec![MaybeUninit::<u8>::uninit(); n];
        assert!(e.write_uninit(&mut buf).unwrap());
        // SAFETY: write_uninit returned true: every byte was written.
        let bytes: Vec<u8> = buf.iter().map(|b| unsafe { b.assume_init() }).collect();
        assert_eq!(bytes, encode_pointmap(&m).unwrap());
        let mut short = vec![MaybeUninit::<u8>::uninit(); n - 1];
        assert!(!e.write_uninit(&mut short).unwrap());
    }

    #[test]
    fn truncated_payloads_are_refused_naming_the_field() {
        let bytes = encode_pointmap(&pair(3, 2)).unwrap();
        for cut in [0usize, 4, 20, 31, 40, bytes.len() - 1] {
            let e = decode(&bytes[..cut], "hsfm/cam0/pointmaps").unwrap_err();
            let text = e.to_string();
            assert!(matches!(e, ShmError::Truncated { .. }), "cut {cut}: {text}");
            assert!(text.contains("hsfm/cam0/pointmaps"), "{text}");
            assert!(text.contains("truncated"), "{text}");
        }
        // A payload whose declared length is cut short inside the strings.
        let mut b = bytes.clone();
        b.truncate(36);
        b[12..16].copy_from_slice(&36u32.to_le_bytes());
        let e = decode(&b, "s").unwrap_err();
        assert!(
            matches!(e, ShmError::Truncated { ref field, .. } if field == "camera_i" || field == "header.frame_id"),
            "{e}"
        );
    }

    #[test]
    fn bad_magic_version_and_kind_are_refused() {
        let mut b = encode_pointmap(&pair(2, 2)).unwrap();
        b[0] = b'X';
        let e = decode(&b, "svc").unwrap_err();
        assert!(matches!(e, ShmError::BadMagic { .. }), "{e}");
        assert!(e.to_string().contains("HSFMSHM1"), "{e}");

        let mut b = encode_pointmap(&pair(2, 2)).unwrap();
        b[8..10].copy_from_slice(&2u16.to_le_bytes());
        let e = decode(&b, "svc").unwrap_err();
        assert_eq!(
            e,
            ShmError::Version {
                service: "svc".into(),
                found: 2,
                supported: 1
            }
        );
        assert!(e.to_string().contains("version 2"), "{e}");

        let mut b = encode_pointmap(&pair(2, 2)).unwrap();
        b[10..12].copy_from_slice(&9u16.to_le_bytes());
        assert!(matches!(
            decode(&b, "svc").unwrap_err(),
            ShmError::Kind { .. }
        ));

        // A pointmap on an image service, an image of another camera.
        let b = encode_pointmap(&pair(2, 2)).unwrap();
        let e = decode_input(&b, "hsfm/cam0/image", ShmKind::Image, "cam0").unwrap_err();
        assert!(e.to_string().contains("expected 2 (image"), "{e}");
        let b = encode_image("cam1", &image()).unwrap();
        let e = decode_input(&b, "hsfm/cam0/image", ShmKind::Image, "cam0").unwrap_err();
        assert!(matches!(e, ShmError::Camera { .. }), "{e}");
    }

    #[test]
    fn width_and_height_must_match_the_arrays() {
        // Decoding: the header says 4 × 2 but the arrays hold 3 × 2 pixels.
        let mut b = encode_pointmap(&pair(3, 2)).unwrap();
        b[24..28].copy_from_slice(&4u32.to_le_bytes());
        let e = decode(&b, "hsfm/cam0/pointmaps").unwrap_err();
        let text = e.to_string();
        assert!(matches!(e, ShmError::Shape { .. }), "{text}");
        assert!(text.contains("4 × 2"), "{text}");
        assert!(text.contains("hsfm/cam0/pointmaps"), "{text}");
        // Trailing bytes beyond the declared length.
        let mut b = encode_pointmap(&pair(3, 2)).unwrap();
        b.extend_from_slice(&[0; 4]);
        assert!(matches!(
            decode(&b, "s").unwrap_err(),
            ShmError::Shape { .. }
        ));
        // An image whose data is not step × height.
        let mut b = encode_image("cam2", &image()).unwrap();
        let step_at = b.len() - 21 - 4;
        b[step_at..step_at + 4].copy_from_slice(&8u32.to_le_bytes());
        let e = decode(&b, "s").unwrap_err();
        assert!(e.to_string().contains("8 × 3 = 24"), "{e}");
        // Encoding: a DDS message whose arrays do not match cannot be carried.
        let mut m = pair(3, 2);
        m.conf_j.pop();
        let e = encode_pointmap(&m).unwrap_err();
        assert!(e.to_string().contains("conf_j"), "{e}");
        let mut img = image();
        img.data.push(0);
        assert!(encode_image("cam2", &img)
            .unwrap_err()
            .to_string()
            .contains("step × height"));
    }

    #[test]
    fn non_utf8_strings_are_refused() {
        let mut b = encode_pointmap(&pair(1, 1)).unwrap();
        // The first byte of camera_i ("cam0"), after frame_id's length and bytes.
        let at = HEADER_LEN + 2 + "cam0_optical".len() + 2;
        b[at] = 0xff;
        let e = decode(&b, "s").unwrap_err();
        assert_eq!(
            e,
            ShmError::Utf8 {
                service: "s".into(),
                field: "camera_i".into()
            }
        );
    }
}
