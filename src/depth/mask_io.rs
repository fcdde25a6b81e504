//! Reading a workspace mask: an 8- or 16-bit grayscale PNG of the depth image's size, where any
//! non-zero pixel is selected (so both 0/1 and 0/255 masks work).

use std::fs::File;
use std::io::BufReader;
use std::path::Path;

use super::map::Mask;
use super::png16::read_png_gray;
use super::read::ReadOptions;
use crate::error::{Error, Result};

/// Reads a mask PNG that must be `expected_w x expected_h` ([`Error::SizeMismatch`] otherwise,
/// checked from the header before decoding); non-zero = selected.
pub fn read_mask(path: &Path, expected_w: usize, expected_h: usize) -> Result<Mask> {
    let file = File::open(path).map_err(|e| Error::io(path, e))?;
    let meta = file.metadata().map_err(|e| Error::io(path, e))?;
    if meta.len() == 0 {
        return Err(Error::format(path, "empty file; expected a grayscale mask PNG"));
    }
    let mut head = [0u8; 8];
    let mut reader = BufReader::new(file);
    let n = super::read::read_up_to(&mut reader, &mut head).map_err(|e| Error::io(path, e))?;
    if &head[..n] != b"\x89PNG\r\n\x1a\n" {
        return Err(Error::format(path, "not a PNG file; expected a grayscale mask PNG"));
    }
    use std::io::Seek;
    reader.rewind().map_err(|e| Error::io(path, e))?;
    let values = read_png_gray(path, reader, (expected_w, expected_h), ReadOptions::default().max_pixels)?;
    Mask::new(expected_w, expected_h, values.iter().map(|&v| v != 0).collect())
}
