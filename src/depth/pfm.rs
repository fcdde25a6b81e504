//! Portable float maps (`.pfm`), grayscale only (`Pf`): a text header `Pf\n<W> <H>\n<scale>\n`,
//! then `W*H` f32 samples, little endian when the scale is negative, big endian when positive, rows
//! stored bottom-to-top (so they are flipped on reading). Samples are metres.

use std::io::BufRead;
use std::path::Path;

use super::map::DepthMap;
use super::read::{check_dimensions, ReadOptions};
use crate::error::{Error, Result};

/// Longest header token accepted: guards against reading a whole binary file as one "token".
const MAX_TOKEN: usize = 32;

/// Reads a grayscale PFM as depth.
pub(crate) fn read_pfm_depth<R: BufRead>(path: &Path, mut r: R, opts: &ReadOptions) -> Result<DepthMap> {
    let magic = next_token(path, &mut r)?;
    match magic.as_str() {
        "Pf" => {}
        "PF" => return Err(Error::format(path, "colour PFM (PF); expected a grayscale (Pf) depth PFM")),
        _ => return Err(Error::format(path, "not a PFM file")),
    }
    let width = parse_dim(path, &next_token(path, &mut r)?, "width")?;
    let height = parse_dim(path, &next_token(path, &mut r)?, "height")?;
    let scale_text = next_token(path, &mut r)?;
    let scale: f64 =
        scale_text.parse().map_err(|_| Error::format(path, format!("PFM scale {scale_text:?} is not a number")))?;
    if !scale.is_finite() || scale == 0.0 {
        return Err(Error::format(
            path,
            format!("PFM scale {scale_text} must be finite and non-zero (its sign is the byte order)"),
        ));
    }
    check_dimensions(path, width, height, opts.max_pixels)?;
    let (w, h) = (width as usize, height as usize);
    let mut bytes = vec![0u8; w * h * 4];
    r.read_exact(&mut bytes).map_err(|e| match e.kind() {
        std::io::ErrorKind::UnexpectedEof => Error::format(path, format!("truncated PFM: fewer than {w}x{h} samples")),
        _ => Error::io(path, e),
    })?;
    let little = scale < 0.0;
    let mut data = vec![0f32; w * h];
    for (file_row, chunk) in bytes.chunks_exact(w * 4).enumerate() {
        // File row 0 is the bottom image row.
        let out = &mut data[(h - 1 - file_row) * w..(h - file_row) * w];
        for (z, b) in out.iter_mut().zip(chunk.chunks_exact(4)) {
            let b = [b[0], b[1], b[2], b[3]];
            *z = if little { f32::from_le_bytes(b) } else { f32::from_be_bytes(b) };
        }
    }
    DepthMap::new(w, h, data)
}

/// Reads one whitespace-delimited header token and consumes exactly one whitespace byte after it
/// (the PFM header ends with a single newline before the binary data).
fn next_token(path: &Path, r: &mut impl BufRead) -> Result<String> {
    let mut token = Vec::new();
    let mut byte = [0u8; 1];
    loop {
        let n = r.read(&mut byte).map_err(|e| Error::io(path, e))?;
        if n == 0 {
            return Err(Error::format(path, "truncated PFM header"));
        }
        let c = byte[0];
        if c.is_ascii_whitespace() {
            if token.is_empty() {
                continue;
            }
            break;
        }
        if !c.is_ascii_graphic() || token.len() >= MAX_TOKEN {
            return Err(Error::format(path, "corrupt PFM header"));
        }
        token.push(c);
    }
    Ok(String::from_utf8(token).expect("ASCII checked"))
}

fn parse_dim(path: &Path, s: &str, what: &str) -> Result<u64> {
    s.parse().map_err(|_| Error::format(path, format!("PFM {what} {s:?} is not a positive integer")))
}
