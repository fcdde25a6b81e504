//! Normal variance and the flat mask (paper section 4.2).
//!
//! The variance of unit normals over a window is `1 - |mean n|^2`: 0 when they all agree, growing
//! with their spread (about the mean squared angle to the mean direction, for small spreads). With an
//! integral image of (count, nx, ny, nz) it costs four look-ups per pixel for any window. Pixels
//! without a normal add nothing; a window with fewer valid normals than half its pixels gives no
//! variance (NaN), and so does a pixel without a normal of its own.

use rayon::prelude::*;

use super::integral::Integral;
use super::normals::{min_valid, Window};
use super::working::Cloud;

/// Normal variance per pixel of `cloud` (`NaN` where undefined); the window is sized at each pixel's
/// depth.
pub fn normal_variance(cloud: &Cloud, normals: &[[f32; 3]], window: Window) -> Vec<f32> {
    let (w, h) = (cloud.width, cloud.height);
    let sums = Integral::<4>::build(w, h, |i| {
        let n = normals[i];
        (!n[0].is_nan()).then(|| [1.0, n[0] as f64, n[1] as f64, n[2] as f64])
    });
    let mut out = vec![f32::NAN; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        for (u, var) in row.iter_mut().enumerate() {
            let i = v * w + u;
            if normals[i][0].is_nan() {
                continue;
            }
            let (s, pixels) = sums.window(u, v, window.half_at(cloud.depth[i]));
            if s[0] < min_valid(pixels) {
                continue;
            }
            let (mx, my, mz) = (s[1] / s[0], s[2] / s[0], s[3] / s[0]);
            // Clamp the rounding error of nearly identical normals.
            *var = (1.0 - (mx * mx + my * my + mz * mz)).max(0.0) as f32;
        }
    });
    out
}

/// Flat mask: object pixels whose normal variance is defined and below `threshold`.
pub fn flat_mask(cloud: &Cloud, variance: &[f32], threshold: f64) -> Vec<bool> {
    let t = threshold as f32;
    // `NaN < t` is false: undefined variance is never flat.
    variance.par_iter().zip(&cloud.object).map(|(&var, &obj)| obj && var < t).collect()
}
