//! PNG encoding (8-bit RGB, zlib-compressed IDAT, adaptive per-row filters) and a matching
//! decoder for exactly that subset.

use std::io::{Read, Write};
use std::path::Path;

use flate2::read::ZlibDecoder;
use flate2::write::ZlibEncoder;
use flate2::Compression;

use super::{Canvas, RenderError};

/// The eight bytes every PNG starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];
/// Largest IDAT chunk written; the zlib stream is split over as many as needed.
const IDAT_CHUNK: usize = 1 << 20;
const BPP: usize = 3;

fn chunk(out: &mut Vec<u8>, kind: &[u8; 4], data: &[u8]) {
    out.extend_from_slice(&(data.len() as u32).to_be_bytes());
    let start = out.len();
    out.extend_from_slice(kind);
    out.extend_from_slice(data);
    let crc = crc32fast::hash(&out[start..]);
    out.extend_from_slice(&crc.to_be_bytes());
}

fn paeth(a: u8, b: u8, c: u8) -> u8 {
    let (ia, ib, ic) = (i16::from(a), i16::from(b), i16::from(c));
    let p = ia + ib - ic;
    let (pa, pb, pc) = ((p - ia).abs(), (p - ib).abs(), (p - ic).abs());
    if pa <= pb && pa <= pc {
        a
    } else if pb <= pc {
        b
    } else {
        c
    }
}

/// Row `cur` filtered with `filter` against the previous row `prev` (zeros for the first).
fn filter_row(filter: u8, cur: &[u8], prev: &[u8], out: &mut Vec<u8>) {
    for i in 0..cur.len() {
        let a = if i >= BPP { cur[i - BPP] } else { 0 };
        let b = prev[i];
        let c = if i >= BPP { prev[i - BPP] } else { 0 };
        let predicted = match filter {
            0 => 0,
            1 => a,
            2 => b,
            3 => ((u16::from(a) + u16::from(b)) / 2) as u8,
            _ => paeth(a, b, c),
        };
        out.push(cur[i].wrapping_sub(predicted));
    }
}

/// The filtered scanlines: each row gets the filter with the least sum of absolute
/// (signed) residuals, the usual heuristic.
fn filtered_scanlines(canvas: &Canvas, forced: Option<u8>) -> Vec<u8> {
    let stride = canvas.width as usize * BPP;
    let zeros = vec![0u8; stride];
    let mut out = Vec::with_capacity((stride + 1) * canvas.height as usize);
    let mut trial = Vec::with_capacity(stride);
    for y in 0..canvas.height as usize {
        let cur = &canvas.rgb[y * stride..(y + 1) * stride];
        let prev = if y == 0 {
            &zeros[..]
        } else {
            &canvas.rgb[(y - 1) * stride..y * stride]
        };
        let mut best: Option<(u64, u8, Vec<u8>)> = None;
        let filters = match forced {
            Some(f) => f..=f,
            None => 0..=4,
        };
        for filter in filters {
            trial.clear();
            filter_row(filter, cur, prev, &mut trial);
            let cost: u64 = trial
                .iter()
                .map(|&v| u64::from((v as i8).unsigned_abs()))
                .sum();
            if best.as_ref().is_none_or(|(c, _, _)| cost < *c) {
                best = Some((cost, filter, trial.clone()));
            }
        }
        if let Some((_, filter, row)) = best {
            out.push(filter);
            out.extend_from_slice(&row);
        }
    }
    out
}

/// The PNG file of a canvas. Panics never; a canvas whose pixel buffer does not match its
/// size, or with a zero side, is an error.
pub fn encode_png(canvas: &Canvas) -> Result<Vec<u8>, RenderError> {
    encode_with_filter(canvas, None)
}

/// [`encode_png`] with every row's filter forced to `forced` (0–4) when given (tests).
pub(super) fn encode_with_filter(
    canvas: &Canvas,
    forced: Option<u8>,
) -> Result<Vec<u8>, RenderError> {
    check_canvas(canvas)?;
    let mut out = Vec::new();
    out.extend_from_slice(&PNG_SIGNATURE);
    let mut ihdr = Vec::with_capacity(13);
    ihdr.extend_from_slice(&canvas.width.to_be_bytes());
    ihdr.extend_from_slice(&canvas.height.to_be_bytes());
    // Bit depth 8, colour type 2 (RGB), deflate, adaptive filtering, no interlace.
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    chunk(&mut out, b"IHDR", &ihdr);
    let raw = filtered_scanlines(canvas, forced.map(|f| f.min(4)));
    let mut z = ZlibEncoder::new(Vec::new(), Compression::new(6));
    z.write_all(&raw).map_err(|e| RenderError::Encode {
        message: e.to_string(),
    })?;
    let compressed = z.finish().map_err(|e| RenderError::Encode {
        message: e.to_string(),
    })?;
    for part in compressed.chunks(IDAT_CHUNK) {
        chunk(&mut out, b"IDAT", part);
    }
    chunk(&mut out, b"IEND", &[]);
    Ok(out)
}

fn check_canvas(canvas: &Canvas) -> Result<(), RenderError> {
    let expected = canvas.width as usize * canvas.height as usize * BPP;
    if canvas.width == 0 || canvas.height == 0 || canvas.rgb.len() != expected {
        return Err(RenderError::BadCanvas {
            width: canvas.width,
            height: canvas.height,
            bytes: canvas.rgb.len(),
        });
    }
    Ok(())
}

/// Writes `canvas` as a PNG file at `path` (creating missing parent directories).
pub fn write_png(path: impl AsRef<Path>, canvas: &Canvas) -> Result<(), RenderError> {
    let path = path.as_ref();
    let bytes = encode_png(canvas).map_err(|e| e.at(path))?;
    let io = |source| RenderError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(io)?;
    }
    std::fs::write(path, bytes).map_err(io)
}

fn bad(message: impl Into<String>) -> RenderError {
    RenderError::Decode {
        message: message.into(),
    }
}

fn be32(b: &[u8]) -> u32 {
    u32::from_be_bytes([b[0], b[1], b[2], b[3]])
}

/// Decodes a PNG of the subset [`encode_png`] writes (8-bit RGB, not interlaced), checking
/// every chunk's CRC.
pub fn decode_png(bytes: &[u8]) -> Result<Canvas, RenderError> {
    if bytes.len() < 8 || bytes[..8] != PNG_SIGNATURE {
        return Err(bad("not a PNG file (bad signature)"));
    }
    let mut pos = 8;
    let mut size: Option<(u32, u32)> = None;
    let mut idat = Vec::new();
    let mut ended = false;
    while pos + 12 <= bytes.len() {
        let len = be32(&bytes[pos..]) as usize;
        let end = pos
            .checked_add(12)
            .and_then(|p| p.checked_add(len))
            .filter(|&e| e <= bytes.len())
            .ok_or_else(|| bad("chunk runs past the end of the file"))?;
        let kind = &bytes[pos + 4..pos + 8];
        let data = &bytes[pos + 8..pos + 8 + len];
        let crc = be32(&bytes[pos + 8 + len..]);
        if crc32fast::hash(&bytes[pos + 4..pos + 8 + len]) != crc {
            return Err(bad(format!(
                "CRC mismatch in chunk {}",
                String::from_utf8_lossy(kind)
            )));
        }
        match kind {
            b"IHDR" => {
                if len != 13 {
                    return Err(bad("IHDR is not 13 bytes"));
                }
                if data[8..13] != [8, 2, 0, 0, 0] {
                    return Err(bad("only 8-bit RGB non-interlaced PNGs are supported"));
                }
                size = Some((be32(data), be32(&data[4..])));
            }
            b"IDAT" => idat.extend_from_slice(data),
            b"IEND" => {
                ended = true;
                break;
            }
            _ => {}
        }
        pos = end;
    }
    let (width, height) = size.ok_or_else(|| bad("no IHDR chunk"))?;
    if !ended {
        return Err(bad("no IEND chunk"));
    }
    if width == 0 || height == 0 || width > super::MAX_SIDE || height > super::MAX_SIDE {
        return Err(bad(format!("unsupported size {width} × {height}")));
    }
    let stride = width as usize * BPP;
    let mut raw = Vec::new();
    ZlibDecoder::new(&idat[..])
        .read_to_end(&mut raw)
        .map_err(|e| bad(format!("IDAT: {e}")))?;
    if raw.len() != (stride + 1) * height as usize {
        return Err(bad(
            "IDAT holds the wrong number of bytes for the image size",
        ));
    }
    let mut rgb = vec![0u8; stride * height as usize];
    for y in 0..height as usize {
        let filter = raw[y * (stride + 1)];
        let src = &raw[y * (stride + 1) + 1..(y + 1) * (stride + 1)];
        let (done, rest) = rgb.split_at_mut(y * stride);
        let prev = if y == 0 {
            None
        } else {
            Some(&done[(y - 1) * stride..])
        };
        let cur = &mut rest[..stride];
        for i in 0..stride {
            let a = if i >= BPP { cur[i - BPP] } else { 0 };
            let b = prev.map_or(0, |p| p[i]);
            let c = if i >= BPP {
                prev.map_or(0, |p| p[i - BPP])
            } else {
                0
            };
            let predicted = match filter {
                0 => 0,
                1 => a,
                2 => b,
                3 => ((u16::from(a) + u16::from(b)) / 2) as u8,
                4 => paeth(a, b, c),
                f => return Err(bad(format!("unknown filter type {f} on row {y}"))),
            };
            cur[i] = src[i].wrapping_add(predicted);
        }
    }
    let mut canvas = Canvas::new(width, height, [0, 0, 0]);
    canvas.rgb = rgb;
    Ok(canvas)
}
