//! Single-channel TIFF depth images via the `tiff` crate (`image` cannot read 1-channel f32 TIFF):
//! f32 / f64 samples are metres (NaN, 0 and negative = no reading), u16 samples are scaled by
//! `depth_scale` like a PNG.
//!
//! `tiff::Decoder::new` reads only the first directory (tags), so the image size is checked against
//! the pixel limit before any strip is decoded; the decoder's own buffer limit is set to the size a
//! valid image of that many pixels needs.

use std::io::{Read, Seek};
use std::path::Path;

use tiff::decoder::{Decoder, DecodingResult, Limits};
use tiff::ColorType;

use super::map::DepthMap;
use super::read::{check_dimensions, depth_from_u16, ReadOptions};
use crate::error::{Error, Result};

/// Reads a one-channel TIFF (f32, f64 or u16 samples) as depth.
pub(crate) fn read_tiff_depth<R: Read + Seek>(path: &Path, r: R, opts: &ReadOptions) -> Result<DepthMap> {
    let corrupt = |e: tiff::TiffError| Error::format(path, format!("corrupt or unsupported TIFF: {e}"));
    let mut decoder = Decoder::new(r).map_err(corrupt)?;
    let (w, h) = decoder.dimensions().map_err(corrupt)?;
    check_dimensions(path, w as u64, h as u64, opts.max_pixels)?;
    let color = decoder.colortype().map_err(corrupt)?;
    if !matches!(color, ColorType::Gray(16 | 32 | 64)) {
        return Err(Error::format(
            path,
            format!("TIFF of pixel type {color:?}; expected a single-channel f32 (metres) or u16 depth TIFF"),
        ));
    }
    let (w, h) = (w as usize, h as usize);
    let mut limits = Limits::default();
    limits.decoding_buffer_size = w * h * 8 + 1024;
    let mut decoder = decoder.with_limits(limits);
    let image = decoder.read_image().map_err(corrupt)?;
    let n = w * h;
    let wrong_len = |got: usize| Error::format(path, format!("TIFF holds {got} samples, expected {n} ({w}x{h})"));
    match image {
        DecodingResult::F32(v) if v.len() == n => DepthMap::new(w, h, v),
        DecodingResult::F64(v) if v.len() == n => DepthMap::new(w, h, v.iter().map(|&z| z as f32).collect()),
        DecodingResult::U16(v) if v.len() == n => depth_from_u16(w, h, &v, opts.depth_scale),
        DecodingResult::F32(v) => Err(wrong_len(v.len())),
        DecodingResult::F64(v) => Err(wrong_len(v.len())),
        DecodingResult::U16(v) => Err(wrong_len(v.len())),
        other => {
            Err(Error::format(path, format!("TIFF sample type {}; expected f32, f64 or u16", sample_type_name(&other))))
        }
    }
}

/// The sample type of a decoded TIFF, for error messages.
fn sample_type_name(r: &DecodingResult) -> &'static str {
    match r {
        DecodingResult::U8(_) => "u8",
        DecodingResult::U16(_) => "u16",
        DecodingResult::U32(_) => "u32",
        DecodingResult::U64(_) => "u64",
        DecodingResult::F16(_) => "f16",
        DecodingResult::F32(_) => "f32",
        DecodingResult::F64(_) => "f64",
        DecodingResult::I8(_) => "i8",
        DecodingResult::I16(_) => "i16",
        DecodingResult::I32(_) => "i32",
        DecodingResult::I64(_) => "i64",
    }
}
