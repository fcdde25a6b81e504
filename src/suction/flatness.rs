//! Normal variance and the flat mask (paper section 4.2).
//!
//! The variance of unit normals over a window is `1 - |mean n|^2`: 0 when they all agree, growing
//! with their spread (about the mean squared angle to the mean direction, for small spreads). With an
//! integral image of (count, nx, ny, nz) it costs four look-ups per pixel for any window. Pixels
//! without a normal add nothing; a window with fewer valid normals than half its pixels gives no
//! variance (NaN), and so does a pixel without a normal of its own. Only object pixels get one: the
//! flat mask and the grades read no other (the windows still sum every pixel's normal).

use rayon::prelude::*;

use super::bands::{self, Batch, BATCH};
use super::normals::{min_valid, Window};
use super::working::{Cloud, Rect};

/// Normal variance per object pixel of `cloud` (`NaN` where undefined, and off the objects, where
/// nothing reads it); the window is sized at each pixel's depth.
pub fn normal_variance(cloud: &Cloud, normals: &[[f32; 3]], window: Window) -> Vec<f32> {
    normal_variance_in(cloud, normals, window, (0, 0, cloud.width, cloud.height))
}

/// [`normal_variance`] for the pixels of `rect` only (working-image coordinates; `NaN` elsewhere): the
/// same values there, provided `normals` are given over `rect` grown by the windows' reach
/// ([`Window::max_half`]).
pub fn normal_variance_in(cloud: &Cloud, normals: &[[f32; 3]], window: Window, rect: Rect) -> Vec<f32> {
    let halo = window.max_half(cloud, rect);
    normal_variance_in_bands(cloud, normals, window, rect, halo, bands::band_rows(halo))
}

/// [`normal_variance_in`] with window half-sizes of at most `halo` and bands of `band_rows` rows (the
/// tests vary it).
fn normal_variance_in_bands(
    cloud: &Cloud,
    normals: &[[f32; 3]],
    window: Window,
    rect: Rect,
    halo: usize,
    band_rows: usize,
) -> Vec<f32> {
    let (w, h) = (cloud.width, cloud.height);
    let mut out = vec![f32::NAN; w * h];
    let sums = |u: usize, v: usize| {
        let n = normals[v * w + u];
        (!n[0].is_nan()).then(|| [1.0, n[0] as f64, n[1] as f64, n[2] as f64])
    };
    let (i0, _, i1, _) = rect;
    bands::for_each_band(&mut out, (w, h), rect, halo, band_rows, sums, |v, row, tile| {
        let mut batch = Batch::default();
        for u in i0..i1 {
            let i = v * w + u;
            // Only object pixels can be flat or graded: the others' variance is never read.
            if !cloud.object[i] || normals[i][0].is_nan() {
                continue;
            }
            let (s, pixels) = tile.window(u, v, window.half_at(cloud.depth[i]));
            if s[0] < min_valid(pixels) {
                continue;
            }
            if batch.push(u, s) {
                write_variances(&batch, row);
                batch.clear();
            }
        }
        write_variances(&batch, row);
    });
    out
}

/// The variance `1 - |mean n|^2` of unit normals with sums `[count, Σnx, Σny, Σnz]`.
#[inline]
pub fn variance_of(s: &[f64; 4]) -> f32 {
    let (mx, my, mz) = (s[1] / s[0], s[2] / s[0], s[3] / s[0]);
    // Clamp the rounding error of nearly identical normals.
    (1.0 - (mx * mx + my * my + mz * mz)).max(0.0) as f32
}

/// [`variance_of`] every lane of a batch (channel-major), written branch-free for packed
/// instructions; the same operations, so the same floats.
#[inline]
fn variances(s: &[[f64; BATCH]; 4]) -> [f32; BATCH] {
    let mut out = [0.0; BATCH];
    for k in 0..BATCH {
        let (mx, my, mz) = (s[1][k] / s[0][k], s[2][k] / s[0][k], s[3][k] / s[0][k]);
        out[k] = (1.0 - (mx * mx + my * my + mz * mz)).max(0.0) as f32;
    }
    out
}

/// Writes the batch's variances into `row` (by column).
fn write_variances(batch: &Batch<4>, row: &mut [f32]) {
    let var = variances(&batch.sums);
    for (k, u) in batch.lanes() {
        row[u] = var[k];
    }
}

/// Flat mask: object pixels whose normal variance is defined and below `threshold`.
pub fn flat_mask(cloud: &Cloud, variance: &[f32], threshold: f64) -> Vec<bool> {
    let t = threshold as f32;
    // `NaN < t` is false: undefined variance is never flat.
    variance.par_iter().zip(&cloud.object).map(|(&var, &obj)| obj && var < t).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::{DepthMap, Intrinsics};
    use proptest::prelude::*;

    proptest! {
        // A batch gives exactly the one-pixel variance's floats.
        #[test]
        fn batched_variances_equal_one_pixel_variances(
            lanes in proptest::collection::vec((1.0f64..50.0, -50.0f64..50.0, -50.0f64..50.0, -50.0f64..50.0), BATCH),
        ) {
            let mut s = [[0.0; BATCH]; 4];
            for (k, &(n, x, y, z)) in lanes.iter().enumerate() {
                // Sums of n unit normals have a norm of at most n.
                let scale = n / (x * x + y * y + z * z).sqrt().max(n);
                for (c, value) in [n, x * scale, y * scale, z * scale].into_iter().enumerate() {
                    s[c][k] = value;
                }
            }
            let batched = variances(&s);
            for k in 0..BATCH {
                let one = variance_of(&[s[0][k], s[1][k], s[2][k], s[3][k]]);
                prop_assert_eq!(batched[k].to_bits(), one.to_bits(), "lane {}", k);
            }
        }

        // Taller than a band, with metric windows: the band split must not change any variance (beyond
        // rounding: the prefix sums start at each band's top).
        #[test]
        fn variance_does_not_depend_on_the_band_height(
            (w, h) in (3usize..20, 3usize..60),
            seed in any::<u64>(),
            side in 0.02f64..0.2,
            band in 1usize..9,
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let mut unit = move || (next() % 20001) as f32 / 10000.0 - 1.0;
            let depth: Vec<f32> = (0..w * h).map(|_| if unit() < -0.6 { f32::NAN } else { 1.0 + unit() * 0.4 }).collect();
            let normals: Vec<[f32; 3]> = depth.iter().map(|z| {
                if z.is_nan() { return [f32::NAN; 3]; }
                let v = [unit(), unit(), unit() + 2.0];
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
                [v[0] / n, v[1] / n, v[2] / n]
            }).collect();
            let k = Intrinsics::new(w, h, 40.0, 40.0, w as f64 / 2.0, h as f64 / 2.0).unwrap();
            let cloud = Cloud::full(&DepthMap::new(w, h, depth).unwrap(), &k);
            let window = Window::Metric { side, focal: 40.0 };
            let rect = (0, 0, w, h);
            let one_band = normal_variance_in_bands(&cloud, &normals, window, rect, window.max_half(&cloud, rect), h);
            let banded = normal_variance_in_bands(&cloud, &normals, window, rect, window.max_half(&cloud, rect), band);
            for (i, (p, q)) in banded.iter().zip(&one_band).enumerate() {
                prop_assert_eq!(p.is_nan(), q.is_nan(), "pixel {}", i);
                prop_assert!(p.is_nan() || (p - q).abs() < 1e-6, "pixel {}: {} vs {}", i, p, q);
            }
        }
    }
}
