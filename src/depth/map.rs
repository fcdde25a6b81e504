//! [`DepthMap`]: a dense f32 depth image in metres, and [`Mask`]: a boolean image of the same size.

use crate::error::{Error, Result};

/// A depth image: `width x height` samples of metric depth along the camera z axis, row-major.
///
/// `NaN` means "no reading". Every other value is finite and positive (construction enforces it:
/// zero, negative and infinite values become `NaN`).
#[derive(Clone, Debug, PartialEq)]
pub struct DepthMap {
    width: usize,
    height: usize,
    data: Vec<f32>,
}

impl DepthMap {
    /// Wraps row-major `data`; values that are not finite and positive become `NaN`.
    pub fn new(width: usize, height: usize, mut data: Vec<f32>) -> Result<Self> {
        if width == 0 || height == 0 {
            return Err(Error::Usage(format!("depth map of {width}x{height} pixels is empty")));
        }
        if data.len() != width * height {
            return Err(Error::SizeMismatch {
                what: "depth samples".into(),
                expected: format!("{} ({width}x{height})", width * height),
                got: data.len().to_string(),
            });
        }
        for z in &mut data {
            if !(z.is_finite() && *z > 0.0) {
                *z = f32::NAN;
            }
        }
        Ok(DepthMap { width, height, data })
    }

    /// A map where every pixel reads `z` metres (`NaN` for an empty map).
    pub fn filled(width: usize, height: usize, z: f32) -> Result<Self> {
        Self::new(width, height, vec![z; width * height])
    }

    /// Width in pixels (number of columns, u).
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels (number of rows, v).
    pub fn height(&self) -> usize {
        self.height
    }

    /// The samples, row-major.
    pub fn data(&self) -> &[f32] {
        &self.data
    }

    /// Depth at column `u`, row `v` (`NaN` = no reading). Panics when out of bounds, like slice indexing.
    #[inline]
    pub fn at(&self, u: usize, v: usize) -> f32 {
        self.data[v * self.width + u]
    }

    /// Depth at (u, v), or `None` when out of bounds or no reading.
    #[inline]
    pub fn get(&self, u: isize, v: isize) -> Option<f32> {
        if u < 0 || v < 0 || u as usize >= self.width || v as usize >= self.height {
            return None;
        }
        let z = self.data[v as usize * self.width + u as usize];
        (!z.is_nan()).then_some(z)
    }

    /// One row of samples.
    pub fn row(&self, v: usize) -> &[f32] {
        &self.data[v * self.width..(v + 1) * self.width]
    }

    /// Number of pixels with a reading.
    pub fn valid_count(&self) -> usize {
        self.data.iter().filter(|z| !z.is_nan()).count()
    }

    /// Applies `f` to every sample; results that are not finite and positive become `NaN`.
    pub fn map(&self, f: impl Fn(f32) -> f32) -> DepthMap {
        let data = self.data.iter().map(|&z| f(z)).collect();
        DepthMap::new(self.width, self.height, data).expect("same size")
    }

    /// Sets every pixel where `keep` is false to `NaN`.
    pub fn masked(&self, keep: &Mask) -> Result<DepthMap> {
        keep.check_size(self.width, self.height, "mask")?;
        let data = self.data.iter().zip(keep.data()).map(|(&z, &k)| if k { z } else { f32::NAN }).collect();
        Ok(DepthMap { width: self.width, height: self.height, data })
    }
}

/// A boolean image (true = selected), the same layout as [`DepthMap`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Mask {
    width: usize,
    height: usize,
    data: Vec<bool>,
}

impl Mask {
    /// Wraps row-major `data`.
    pub fn new(width: usize, height: usize, data: Vec<bool>) -> Result<Self> {
        if data.len() != width * height {
            return Err(Error::SizeMismatch {
                what: "mask samples".into(),
                expected: format!("{} ({width}x{height})", width * height),
                got: data.len().to_string(),
            });
        }
        Ok(Mask { width, height, data })
    }

    /// A mask with every pixel set to `value`.
    pub fn filled(width: usize, height: usize, value: bool) -> Self {
        Mask { width, height, data: vec![value; width * height] }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The flags, row-major.
    pub fn data(&self) -> &[bool] {
        &self.data
    }

    /// Mutable flags, row-major.
    pub fn data_mut(&mut self) -> &mut [bool] {
        &mut self.data
    }

    /// Flag at column `u`, row `v`. Panics when out of bounds.
    #[inline]
    pub fn at(&self, u: usize, v: usize) -> bool {
        self.data[v * self.width + u]
    }

    /// Sets the flag at (u, v).
    #[inline]
    pub fn set(&mut self, u: usize, v: usize, value: bool) {
        self.data[v * self.width + u] = value;
    }

    /// Number of selected pixels.
    pub fn count(&self) -> usize {
        self.data.iter().filter(|&&b| b).count()
    }

    /// Pixel-wise AND with `other` (same size required).
    pub fn and(&self, other: &Mask) -> Result<Mask> {
        other.check_size(self.width, self.height, "mask")?;
        let data = self.data.iter().zip(&other.data).map(|(&a, &b)| a && b).collect();
        Ok(Mask { width: self.width, height: self.height, data })
    }

    /// The smallest rectangle `(u0, v0, u1, v1)` (inclusive-exclusive) holding every selected pixel,
    /// or `None` when nothing is selected.
    pub fn bbox(&self) -> Option<(usize, usize, usize, usize)> {
        let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
        for v in 0..self.height {
            for u in 0..self.width {
                if self.data[v * self.width + u] {
                    u0 = u0.min(u);
                    v0 = v0.min(v);
                    u1 = u1.max(u + 1);
                    v1 = v1.max(v + 1);
                }
            }
        }
        (u0 != usize::MAX).then_some((u0, v0, u1, v1))
    }

    /// An error unless this mask is `width x height`.
    pub fn check_size(&self, width: usize, height: usize, what: &str) -> Result<()> {
        if self.width != width || self.height != height {
            return Err(Error::SizeMismatch {
                what: what.into(),
                expected: format!("{width}x{height}"),
                got: format!("{}x{}", self.width, self.height),
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_positive_and_infinite_depths_become_no_reading() {
        let d = DepthMap::new(2, 2, vec![0.5, 0.0, -1.0, f32::INFINITY]).unwrap();
        assert_eq!(d.at(0, 0), 0.5);
        assert_eq!(d.valid_count(), 1);
        assert_eq!(d.get(1, 0), None);
        assert_eq!(d.get(-1, 0), None);
    }

    #[test]
    fn wrong_sample_count_is_a_size_mismatch() {
        assert!(matches!(DepthMap::new(3, 2, vec![1.0; 5]), Err(Error::SizeMismatch { .. })));
        assert!(DepthMap::new(0, 2, vec![]).is_err());
    }

    #[test]
    fn mask_bbox_covers_selected_pixels() {
        let mut m = Mask::filled(5, 4, false);
        assert_eq!(m.bbox(), None);
        m.set(1, 2, true);
        m.set(3, 1, true);
        assert_eq!(m.bbox(), Some((1, 1, 4, 3)));
    }
}
