//! Writing depth maps: 16-bit PNG (quantised by a depth scale, 0 = no reading), NPY (f32 metres,
//! NaN kept) and grayscale PFM (f32 metres, little endian). Every file is written atomically through
//! [`crate::fsutil::write_atomic_with`], so a failure never leaves a partial file.

use std::io::{BufWriter, Write};
use std::path::Path;

use image::codecs::png::PngEncoder;
use image::{ExtendedColorType, ImageEncoder};
use ndarray::Array2;
use ndarray_npy::WriteNpyExt;

use super::map::DepthMap;
use crate::error::{Error, Result};
use crate::fsutil::write_atomic_with;

/// Quantises `depth` to uint16 units of `depth_scale` metres: NaN -> 0, others rounded to nearest.
/// A reading that would round to 0 (it would turn into "no reading") or above 65535 is an error.
pub fn quantise_u16(depth: &DepthMap, depth_scale: f64) -> Result<Vec<u16>> {
    if !(depth_scale.is_finite() && depth_scale > 0.0) {
        return Err(Error::param("depth_scale", format!("must be finite and > 0, got {depth_scale}")));
    }
    depth
        .data()
        .iter()
        .map(|&z| {
            if z.is_nan() {
                return Ok(0);
            }
            let q = (z as f64 / depth_scale).round();
            if (1.0..=u16::MAX as f64).contains(&q) {
                Ok(q as u16)
            } else {
                Err(Error::param(
                    "depth_scale",
                    format!("depth {z} m is {q} units of {depth_scale} m, outside the 16-bit PNG range 1..=65535"),
                ))
            }
        })
        .collect()
}

/// Writes `depth` as a 16-bit grayscale PNG in units of `depth_scale` metres (0 = no reading).
pub fn write_depth_png16(path: &Path, depth: &DepthMap, depth_scale: f64) -> Result<()> {
    let raw = quantise_u16(depth, depth_scale)?;
    // image's encoder takes native-endian samples and writes them big endian as PNG requires.
    let bytes: Vec<u8> = raw.iter().flat_map(|v| v.to_ne_bytes()).collect();
    let (w, h) = (depth.width() as u32, depth.height() as u32);
    write_atomic_with(path, |f| {
        PngEncoder::new(BufWriter::new(f))
            .write_image(&bytes, w, h, ExtendedColorType::L16)
            .map_err(std::io::Error::other)
    })
}

/// Writes `depth` as an `(H, W)` float32 `.npy` in metres, NaN where there is no reading.
pub fn write_depth_npy(path: &Path, depth: &DepthMap) -> Result<()> {
    let a = Array2::from_shape_vec((depth.height(), depth.width()), depth.data().to_vec())
        .map_err(|e| Error::Usage(format!("depth map shape: {e}")))?;
    write_atomic_with(path, |f| {
        let mut out = BufWriter::new(f);
        a.write_npy(&mut out).map_err(std::io::Error::other)?;
        out.flush()
    })
}

/// Writes `depth` as a grayscale little-endian PFM in metres (rows bottom-to-top, as the format
/// requires), NaN where there is no reading.
pub fn write_depth_pfm(path: &Path, depth: &DepthMap) -> Result<()> {
    let (w, h) = (depth.width(), depth.height());
    write_atomic_with(path, |f| {
        let mut out = BufWriter::new(f);
        write!(out, "Pf\n{w} {h}\n-1.0\n")?;
        for v in (0..h).rev() {
            for z in depth.row(v) {
                out.write_all(&z.to_le_bytes())?;
            }
        }
        out.flush()
    })
}
