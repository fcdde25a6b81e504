//! 16-bit grayscale PNG depth images (the common RealSense / Kinect / ARC format).
//!
//! The 33-byte signature + IHDR chunk is parsed by hand first, so that the size limit and the pixel
//! type are checked before the decoder (image's `PngDecoder`) sees the stream: a crafted header that
//! announces 100000 x 100000 pixels is refused without reading further, and an 8-bit or colour PNG
//! gets a message saying what it is and what was expected.

use std::io::{BufRead, Read, Seek, SeekFrom};
use std::path::Path;

use image::codecs::png::PngDecoder;
use image::{ImageDecoder, Limits};

use super::map::DepthMap;
use super::read::{check_dimensions, depth_from_u16, read_up_to, ReadOptions};
use crate::error::{Error, Result};

/// What the IHDR chunk of a PNG announces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PngHeader {
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bits per sample (1, 2, 4, 8, 16).
    pub bit_depth: u8,
    /// PNG colour type: 0 gray, 2 RGB, 3 palette, 4 gray + alpha, 6 RGBA.
    pub color_type: u8,
}

impl PngHeader {
    /// A human name for the pixel type, e.g. "8-bit RGB".
    pub fn describe(&self) -> String {
        let kind = match self.color_type {
            0 => "grayscale",
            2 => "RGB",
            3 => "palette",
            4 => "grayscale+alpha",
            6 => "RGBA",
            _ => "unknown colour type",
        };
        format!("{}-bit {kind}", self.bit_depth)
    }
}

/// Parses the PNG signature and IHDR chunk from the start of `r` (leaves `r` after the IHDR data).
pub fn read_png_header(path: &Path, r: &mut impl Read) -> Result<PngHeader> {
    let mut b = [0u8; 26];
    let n = read_up_to(r, &mut b).map_err(|e| Error::io(path, e))?;
    if n < b.len() {
        return Err(Error::format(path, "truncated PNG: the file ends inside the header"));
    }
    if &b[..8] != b"\x89PNG\r\n\x1a\n" {
        return Err(Error::format(path, "not a PNG file (bad signature)"));
    }
    if &b[12..16] != b"IHDR" || u32::from_be_bytes([b[8], b[9], b[10], b[11]]) != 13 {
        return Err(Error::format(path, "corrupt PNG: the first chunk is not a 13-byte IHDR"));
    }
    Ok(PngHeader {
        width: u32::from_be_bytes([b[16], b[17], b[18], b[19]]),
        height: u32::from_be_bytes([b[20], b[21], b[22], b[23]]),
        bit_depth: b[24],
        color_type: b[25],
    })
}

/// Decodes a PNG whose header was already checked into native-endian samples (u8 or u16 per
/// sample, as `image` delivers them). `max_bytes` bounds the decoder's allocations.
fn decode_png_bytes<R: BufRead + Seek>(path: &Path, mut r: R, max_bytes: u64) -> Result<Vec<u8>> {
    r.seek(SeekFrom::Start(0)).map_err(|e| Error::io(path, e))?;
    let mut limits = Limits::default();
    limits.max_alloc = Some(max_bytes.saturating_add(1 << 20));
    let decoder = PngDecoder::with_limits(r, limits).map_err(|e| Error::format(path, format!("corrupt PNG: {e}")))?;
    let total = decoder.total_bytes();
    if total > max_bytes {
        return Err(Error::format(path, format!("PNG decodes to {total} bytes, more than the {max_bytes} expected")));
    }
    let mut buf = vec![0u8; total as usize];
    decoder.read_image(&mut buf).map_err(|e| Error::format(path, format!("corrupt or truncated PNG: {e}")))?;
    Ok(buf)
}

/// Reads a 16-bit single-channel PNG as depth: `raw * depth_scale` metres, 0 = no reading.
pub(crate) fn read_png_depth<R: BufRead + Seek>(path: &Path, mut r: R, opts: &ReadOptions) -> Result<DepthMap> {
    let h = read_png_header(path, &mut r)?;
    check_dimensions(path, h.width as u64, h.height as u64, opts.max_pixels)?;
    if !(h.color_type == 0 && h.bit_depth == 16) {
        return Err(Error::format(path, format!("{} PNG; expected a 16-bit single-channel depth PNG", h.describe())));
    }
    let (w, ht) = (h.width as usize, h.height as usize);
    let bytes = decode_png_bytes(path, r, (w * ht * 2) as u64)?;
    let raw: Vec<u16> = bytes.chunks_exact(2).map(|c| u16::from_ne_bytes([c[0], c[1]])).collect();
    depth_from_u16(w, ht, &raw, opts.depth_scale)
}

/// Reads an 8- or 16-bit grayscale PNG (any bit depth of colour type 0) as one number per pixel
/// (0..=255 or 0..=65535), checking its size is `expected` first.
pub(crate) fn read_png_gray<R: BufRead + Seek>(
    path: &Path,
    mut r: R,
    expected: (usize, usize),
    max_pixels: u64,
) -> Result<Vec<u16>> {
    let h = read_png_header(path, &mut r)?;
    if (h.width as u64).saturating_mul(h.height as u64) > max_pixels {
        return Err(Error::TooLarge {
            path: path.into(),
            width: h.width as u64,
            height: h.height as u64,
            limit: max_pixels,
        });
    }
    if (h.width as usize, h.height as usize) != expected {
        return Err(Error::SizeMismatch {
            what: format!("mask {} vs depth image", path.display()),
            expected: format!("{}x{}", expected.0, expected.1),
            got: format!("{}x{}", h.width, h.height),
        });
    }
    if h.color_type != 0 {
        return Err(Error::format(path, format!("{} PNG; expected a grayscale (8- or 16-bit) mask PNG", h.describe())));
    }
    let n = expected.0 * expected.1;
    let sixteen = h.bit_depth == 16;
    let bytes = decode_png_bytes(path, r, (n * if sixteen { 2 } else { 1 }) as u64)?;
    Ok(if sixteen {
        bytes.chunks_exact(2).map(|c| u16::from_ne_bytes([c[0], c[1]])).collect()
    } else {
        bytes.iter().map(|&b| b as u16).collect()
    })
}
