//! Reading a depth image from disk: [`read_depth`] recognises the format by the file's first bytes
//! (its magic number), never by the extension alone, and hands the open file to the matching decoder
//! (16-bit PNG, f32 / u16 TIFF, NPY, PFM).
//!
//! Every decoder checks the header's `width x height` against [`ReadOptions::max_pixels`] before it
//! allocates or decodes any pixel, so a crafted header announcing 10^10 pixels costs nothing; and every
//! malformed input (truncated, empty, text, too small, wrong pixel type) is an [`Error`] naming the
//! file, never a panic.

use std::fs::File;
use std::io::{BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use super::map::DepthMap;
use crate::error::{Error, Result};

/// The smallest image side accepted as a depth map: anything smaller cannot hold a grasp and is
/// almost certainly a wrong file (a thumbnail, a 1x1 placeholder).
pub const MIN_SIDE: usize = 8;

/// How raw depth files are turned into metres, and how large they may be.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReadOptions {
    /// Metres per unit of a uint16 depth image (PNG, u16 TIFF, u16 NPY). 0.001 = millimetres; the
    /// ARC frames use 0.0001. Float formats are metres and ignore it.
    pub depth_scale: f64,
    /// Largest accepted `width * height`; checked from the header before decoding.
    pub max_pixels: u64,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { depth_scale: 0.001, max_pixels: 64_000_000 }
    }
}

impl ReadOptions {
    /// Checks that the scale is finite and positive and the pixel limit non-zero.
    pub fn validate(&self) -> Result<()> {
        if !(self.depth_scale.is_finite() && self.depth_scale > 0.0) {
            return Err(Error::param("read.depth_scale", format!("must be finite and > 0, got {}", self.depth_scale)));
        }
        if self.max_pixels == 0 {
            return Err(Error::param("read.max_pixels", "must be > 0"));
        }
        Ok(())
    }
}

/// The file formats [`read_depth`] recognises.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthFormat {
    /// PNG (`\x89PNG`): must be 16-bit single-channel.
    Png,
    /// TIFF / BigTIFF (`II*\0`, `MM\0*`, `II+\0`, `MM\0+`).
    Tiff,
    /// NumPy `.npy` (`\x93NUMPY`).
    Npy,
    /// Portable float map (`Pf` grayscale; `PF` colour is recognised only to be refused).
    Pfm,
}

/// Recognises a format from the first bytes of a file (at least 8 are looked at when present).
pub fn sniff_format(head: &[u8]) -> Option<DepthFormat> {
    if head.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some(DepthFormat::Png)
    } else if head.starts_with(b"II*\0")
        || head.starts_with(b"MM\0*")
        || head.starts_with(b"II+\0")
        || head.starts_with(b"MM\0+")
    {
        Some(DepthFormat::Tiff)
    } else if head.starts_with(b"\x93NUMPY") {
        Some(DepthFormat::Npy)
    } else if head.len() >= 3 && (head.starts_with(b"Pf") || head.starts_with(b"PF")) && head[2].is_ascii_whitespace() {
        Some(DepthFormat::Pfm)
    } else {
        None
    }
}

/// Reads a depth image in metres (`NaN` = no reading) from `path`, whatever its supported format.
///
/// uint16 data (PNG, TIFF, NPY) is multiplied by `opts.depth_scale`, with 0 meaning no reading;
/// float data (TIFF, NPY, PFM) is metres, with 0, negative, infinite and NaN meaning no reading.
pub fn read_depth(path: &Path, opts: &ReadOptions) -> Result<DepthMap> {
    opts.validate()?;
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let mut reader = BufReader::new(file);
    let mut head = [0u8; 8];
    let n = read_up_to(&mut reader, &mut head).map_err(|e| Error::io(path, e))?;
    reader.seek(SeekFrom::Start(0)).map_err(|e| Error::io(path, e))?;
    match sniff_format(&head[..n]) {
        Some(DepthFormat::Png) => super::png16::read_png_depth(path, reader, opts),
        Some(DepthFormat::Tiff) => super::tiff_f32::read_tiff_depth(path, reader, opts),
        Some(DepthFormat::Npy) => super::npy::read_npy_depth(path, reader, opts),
        Some(DepthFormat::Pfm) => super::pfm::read_pfm_depth(path, reader, opts),
        None => Err(Error::format(path, unknown_format_reason(&head[..n]))),
    }
}

/// Why an unrecognised file was refused, in words a user can act on.
fn unknown_format_reason(head: &[u8]) -> String {
    const SUPPORTED: &str = "expected a 16-bit PNG, f32/u16 TIFF, NPY or PFM depth image";
    if head.is_empty() {
        format!("empty file; {SUPPORTED}")
    } else if head.iter().all(|b| b.is_ascii_graphic() || b.is_ascii_whitespace()) {
        format!("looks like a text file, not a depth image; {SUPPORTED}")
    } else {
        format!("unrecognised file format (first bytes {head:02x?}); {SUPPORTED}")
    }
}

/// Reads as many bytes as fit in `buf` (fewer at end of file); returns how many.
pub(crate) fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..]) {
            Ok(0) => break,
            Ok(k) => n += k,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(n)
}

/// The header checks every decoder runs before touching pixels: not above the pixel limit, not
/// below [`MIN_SIDE`] on either side.
pub(crate) fn check_dimensions(path: &Path, width: u64, height: u64, max_pixels: u64) -> Result<()> {
    if width.saturating_mul(height) > max_pixels {
        return Err(Error::TooLarge { path: path.into(), width, height, limit: max_pixels });
    }
    if width < MIN_SIDE as u64 || height < MIN_SIDE as u64 {
        return Err(Error::format(
            path,
            format!("image of {width}x{height} pixels is too small for a depth map (at least {MIN_SIDE}x{MIN_SIDE})"),
        ));
    }
    Ok(())
}

/// A depth map from uint16 samples: `raw * scale` metres, 0 = no reading.
pub(crate) fn depth_from_u16(width: usize, height: usize, raw: &[u16], scale: f64) -> Result<DepthMap> {
    let data = raw.iter().map(|&r| if r == 0 { f32::NAN } else { (r as f64 * scale) as f32 }).collect();
    DepthMap::new(width, height, data)
}
