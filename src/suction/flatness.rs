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
use super::working::{self, Cloud, Rect};

/// Normal variance per pixel of `cloud` (`NaN` where undefined); the window is sized at each pixel's
/// depth.
pub fn normal_variance(cloud: &Cloud, normals: &[[f32; 3]], window: Window) -> Vec<f32> {
    normal_variance_in(cloud, normals, window, (0, 0, cloud.width, cloud.height))
}

/// [`normal_variance`] for the pixels of `rect` only (working-image coordinates; `NaN` elsewhere): the
/// same values there, provided `normals` are given over `rect` grown by the windows' reach
/// ([`Window::max_half`]).
pub fn normal_variance_in(cloud: &Cloud, normals: &[[f32; 3]], window: Window, rect: Rect) -> Vec<f32> {
    let (w, h) = (cloud.width, cloud.height);
    let mut out = vec![f32::NAN; w * h];
    let (i0, j0, i1, j1) = rect;
    if i0 >= i1 || j0 >= j1 {
        return out;
    }
    let (t0, s0, t1, s1) = working::grow(rect, window.max_half(cloud, rect), w, h);
    let sums = Integral::<4>::build(t1 - t0, s1 - s0, |u, v| {
        let n = normals[(s0 + v) * w + t0 + u];
        (!n[0].is_nan()).then(|| [1.0, n[0] as f64, n[1] as f64, n[2] as f64])
    });
    out[j0 * w..j1 * w].par_chunks_mut(w).enumerate().for_each(|(dj, row)| {
        let v = j0 + dj;
        for (u, var) in row.iter_mut().enumerate().take(i1).skip(i0) {
            let i = v * w + u;
            if normals[i][0].is_nan() {
                continue;
            }
            let (s, pixels) = sums.window(u - t0, v - s0, window.half_at(cloud.depth[i]));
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
