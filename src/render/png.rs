//! PNG files of canvases (8-bit RGB, adaptive per-row filters, zlib level 6) through the `png`
//! crate, and a decoder for the same subset (the tests and `hsfm replay`'s pictures read them
//! back).

use std::io::Cursor;
use std::path::Path;

use png::{BitDepth, ColorType, Compression, Filter};

use super::{Canvas, RenderError};

/// The eight bytes every PNG starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', 0x0d, 0x0a, 0x1a, 0x0a];

/// The PNG file of a canvas. Panics never; a canvas whose pixel buffer does not match its
/// size, or with a zero side, is an error.
pub fn encode_png(canvas: &Canvas) -> Result<Vec<u8>, RenderError> {
    encode_with_filter(canvas, None)
}

/// [`encode_png`] with every row's filter forced to `forced` (0–4: none, sub, up, average,
/// Paeth) when given (tests).
pub(super) fn encode_with_filter(
    canvas: &Canvas,
    forced: Option<u8>,
) -> Result<Vec<u8>, RenderError> {
    check_canvas(canvas)?;
    let filter = match forced {
        None => Filter::Adaptive,
        Some(0) => Filter::NoFilter,
        Some(1) => Filter::Sub,
        Some(2) => Filter::Up,
        Some(3) => Filter::Avg,
        Some(_) => Filter::Paeth,
    };
    let encode_err = |e: png::EncodingError| RenderError::Encode {
        message: e.to_string(),
    };
    let mut out = Vec::new();
    let mut encoder = png::Encoder::new(&mut out, canvas.width, canvas.height);
    encoder.set_color(ColorType::Rgb);
    encoder.set_depth(BitDepth::Eight);
    // zlib level 6, as before the switch to the `png` crate.
    encoder.set_compression(Compression::Balanced);
    encoder.set_filter(filter);
    let mut writer = encoder.write_header().map_err(encode_err)?;
    writer.write_image_data(&canvas.rgb).map_err(encode_err)?;
    writer.finish().map_err(encode_err)?;
    Ok(out)
}

fn check_canvas(canvas: &Canvas) -> Result<(), RenderError> {
    let expected = canvas.width as usize * canvas.height as usize * 3;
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

/// Decodes a PNG of the subset [`encode_png`] writes (8-bit RGB, not interlaced), checking
/// every chunk's CRC.
pub fn decode_png(bytes: &[u8]) -> Result<Canvas, RenderError> {
    if bytes.len() < 8 || bytes[..8] != PNG_SIGNATURE {
        return Err(bad("not a PNG file (bad signature)"));
    }
    let decode_err = |e: png::DecodingError| bad(e.to_string());
    let mut decoder = png::Decoder::new(Cursor::new(bytes));
    // Sizes are checked on the header alone, before anything of the image's size exists.
    let header = decoder.read_header_info().map_err(decode_err)?;
    if header.bit_depth != BitDepth::Eight
        || header.color_type != ColorType::Rgb
        || header.interlaced
    {
        return Err(bad("only 8-bit RGB non-interlaced PNGs are supported"));
    }
    let (width, height) = (header.width, header.height);
    if width == 0 || height == 0 || width > super::MAX_SIDE || height > super::MAX_SIDE {
        return Err(bad(format!("unsupported size {width} × {height}")));
    }
    let mut reader = decoder.read_info().map_err(decode_err)?;
    let mut canvas = Canvas::new(width, height, [0, 0, 0]);
    let frame = reader.next_frame(&mut canvas.rgb).map_err(decode_err)?;
    if frame.buffer_size() != canvas.rgb.len() {
        return Err(bad(
            "IDAT holds the wrong number of bytes for the image size",
        ));
    }
    // The chunks after the image data, up to IEND, are read and CRC-checked too.
    reader.finish().map_err(decode_err)?;
    Ok(canvas)
}
