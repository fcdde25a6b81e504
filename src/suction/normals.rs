//! Surface normals by least-squares plane fits over local windows (paper section 4.2).
//!
//! For each pixel with a reading, the plane `z = a x + b y + c` is fitted to the metric 3D points of
//! the valid pixels in a square window around it. The fit needs only the window's point moments
//! (count, Σx, Σy, Σz, Σxx, Σxy, Σyy, Σxz, Σyz); with an integral image of them each window costs four
//! look-ups, so the cost per pixel does not depend on the window size. Holes (NaN) add nothing to any
//! sum; a window with fewer valid points than half its pixels (at least 3), or whose points are
//! (nearly) collinear, gives no normal. A pixel without a reading never gets a normal.
//!
//! Sign convention: the stored vector is the **approach**, the unit vector along which a tool moves
//! into the surface: `normalize(-a, -b, 1)`, i.e. the plane's normal `normalize(a, b, -1)` (which points
//! toward the camera) negated. For a surface facing the camera it is about (0, 0, 1).

use super::bands::{self, Batch, BATCH};
use super::working::{Cloud, Rect};

/// Side of a square window, in pixels or in metres (converted at each pixel's own depth).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Window {
    /// A fixed half-size: the window is `(2 h + 1)^2` pixels.
    Pixels(usize),
    /// A metric side: at depth `z` the window spans about `side` metres, i.e. `side * focal / z`
    /// pixels (odd, at least 3).
    Metric {
        /// Window side (metres).
        side: f64,
        /// Focal length of the image the window is applied to (pixels).
        focal: f64,
    },
}

impl Window {
    /// Half-size in pixels at depth `z` (metres).
    #[inline]
    pub fn half_at(&self, z: f32) -> usize {
        match *self {
            Window::Pixels(h) => h,
            Window::Metric { side, focal } => {
                let pixels = side * focal / z as f64;
                // Capped so that a nonsense depth cannot make a window of the whole image. Rounding
                // a value in [1, 64] is truncating it plus one half (no libm call per pixel).
                (((pixels - 1.0) / 2.0).clamp(1.0, 64.0) + 0.5) as usize
            }
        }
    }
}

impl Window {
    /// The largest half-size any pixel of `rect` (working-image coordinates) gets: the one at the
    /// rect's nearest reading (0 when it has none).
    pub fn max_half(&self, cloud: &Cloud, rect: Rect) -> usize {
        let (i0, j0, i1, j1) = rect;
        let mut nearest = f32::INFINITY;
        for j in j0..j1.max(j0) {
            if i0 >= i1 {
                break;
            }
            for &z in &cloud.depth[j * cloud.width + i0..j * cloud.width + i1] {
                // NaN compares false: holes are skipped.
                if z < nearest {
                    nearest = z;
                }
            }
        }
        if nearest.is_finite() {
            self.half_at(nearest)
        } else {
            0
        }
    }
}

/// The minimum number of valid pixels a window must hold: half of the (clipped) window, at least 3.
#[inline]
pub fn min_valid(window_pixels: usize) -> f64 {
    (window_pixels.div_ceil(2)).max(3) as f64
}

/// Approach vectors (unit, into the surface; `[NaN; 3]` where there is none) for every pixel of `cloud`.
pub fn estimate(cloud: &Cloud, window: Window) -> Vec<[f32; 3]> {
    estimate_in(cloud, window, (0, 0, cloud.width, cloud.height))
}

/// [`estimate`] for the pixels of `rect` only (working-image coordinates; `[NaN; 3]` elsewhere): the
/// same values there, at the cost of `rect` plus the windows' reach instead of the whole cloud.
pub fn estimate_in(cloud: &Cloud, window: Window, rect: Rect) -> Vec<[f32; 3]> {
    let halo = window.max_half(cloud, rect);
    estimate_in_bands(cloud, window, rect, halo, bands::band_rows(halo))
}

/// [`estimate_in`] with window half-sizes of at most `halo` and bands of `band_rows` rows (the
/// tests vary it).
fn estimate_in_bands(cloud: &Cloud, window: Window, rect: Rect, halo: usize, band_rows: usize) -> Vec<[f32; 3]> {
    let (w, h) = (cloud.width, cloud.height);
    let mut out = vec![[f32::NAN; 3]; w * h];
    let moments = |u: usize, v: usize| {
        let p = cloud.points[v * w + u];
        if p[0].is_nan() {
            return None;
        }
        let (x, y, z) = (p[0] as f64, p[1] as f64, p[2] as f64);
        Some([1.0, x, y, z, x * x, x * y, y * y, x * z, y * z])
    };
    let (i0, _, i1, _) = rect;
    bands::for_each_band(&mut out, (w, h), rect, halo, band_rows, moments, |v, row, tile| {
        let mut batch = Batch::default();
        for u in i0..i1 {
            let z = cloud.depth[v * w + u];
            if z.is_nan() {
                continue;
            }
            let (m, pixels) = tile.window(u, v, window.half_at(z));
            if m[0] < min_valid(pixels) {
                continue;
            }
            if batch.push(u, m) {
                write_planes(&batch, row);
                batch.clear();
            }
        }
        write_planes(&batch, row);
    });
    out
}

/// Solves the batch's plane fits and writes the approaches that exist into `row` (by column).
fn write_planes(batch: &Batch<9>, row: &mut [[f32; 3]]) {
    let (approach, ok) = plane_approaches(&batch.sums);
    for (k, u) in batch.lanes() {
        if ok[k] {
            row[u] = [approach[0][k], approach[1][k], approach[2][k]];
        }
    }
}

/// [`plane_approach`] of every lane of a batch of moments (channel-major), branch-free so that it
/// runs on packed instructions: the approaches (component-major) and whether each exists. The same
/// operations in the same order as [`plane_approach`], so the same floats.
#[inline]
fn plane_approaches(m: &[[f64; BATCH]; 9]) -> ([[f32; BATCH]; 3], [bool; BATCH]) {
    let mut approach = [[0.0f32; BATCH]; 3];
    let mut ok = [false; BATCH];
    for k in 0..BATCH {
        let inv_n = 1.0 / m[0][k];
        let (mx, my, mz) = (m[1][k] * inv_n, m[2][k] * inv_n, m[3][k] * inv_n);
        let cxx = m[4][k] - m[1][k] * mx;
        let cxy = m[5][k] - m[1][k] * my;
        let cyy = m[6][k] - m[2][k] * my;
        let cxz = m[7][k] - m[1][k] * mz;
        let cyz = m[8][k] - m[2][k] * mz;
        let det = cxx * cyy - cxy * cxy;
        // `&`, not `&&`: no branch per lane.
        ok[k] = (cxx > 0.0) & (cyy > 0.0) & (det > 1e-9 * cxx * cyy);
        let inv_det = 1.0 / det;
        let a = (cxz * cyy - cyz * cxy) * inv_det;
        let b = (cyz * cxx - cxz * cxy) * inv_det;
        let inv_norm = 1.0 / (a * a + b * b + 1.0).sqrt();
        approach[0][k] = (-a * inv_norm) as f32;
        approach[1][k] = (-b * inv_norm) as f32;
        approach[2][k] = inv_norm as f32;
    }
    (approach, ok)
}

/// The approach of the least-squares plane `z = a x + b y + c` through points with moments
/// `[n, Σx, Σy, Σz, Σxx, Σxy, Σyy, Σxz, Σyz]`, or None when the points are (nearly) collinear.
#[inline]
pub fn plane_approach(m: &[f64; 9]) -> Option<[f32; 3]> {
    // One division per reciprocal instead of one per use: this runs for every pixel.
    let inv_n = 1.0 / m[0];
    let (mx, my, mz) = (m[1] * inv_n, m[2] * inv_n, m[3] * inv_n);
    // Central moments: the fit is done about the window's mean, which removes the offset c.
    let cxx = m[4] - m[1] * mx;
    let cxy = m[5] - m[1] * my;
    let cyy = m[6] - m[2] * my;
    let cxz = m[7] - m[1] * mz;
    let cyz = m[8] - m[2] * mz;
    let det = cxx * cyy - cxy * cxy;
    // Relative test: det / (cxx cyy) = 1 - corr(x, y)^2 vanishes for collinear points.
    if !(cxx > 0.0 && cyy > 0.0 && det > 1e-9 * cxx * cyy) {
        return None;
    }
    let inv_det = 1.0 / det;
    let a = (cxz * cyy - cyz * cxy) * inv_det;
    let b = (cyz * cxx - cxz * cxy) * inv_det;
    let inv_norm = 1.0 / (a * a + b * b + 1.0).sqrt();
    Some([(-a * inv_norm) as f32, (-b * inv_norm) as f32, inv_norm as f32])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::{DepthMap, Intrinsics};
    use proptest::prelude::*;

    proptest! {
        // Random moments, many near-collinear or degenerate: a batch gives exactly the one-pixel
        // solve's floats, and the same verdict on whether a plane exists.
        #[test]
        fn batched_plane_solves_equal_one_pixel_solves(
            points in proptest::collection::vec(proptest::collection::vec((-1.0f64..1.0, -1.0f64..1.0, -1.0f64..1.0), 1..12), BATCH),
            collinear in proptest::collection::vec(any::<bool>(), BATCH),
        ) {
            let mut m = [[0.0; BATCH]; 9];
            let mut single = Vec::new();
            for (k, lane) in points.iter().enumerate() {
                let mut s = [0.0f64; 9];
                for &(x, y, z) in lane {
                    // Collinear lanes put every point on the line y = 2x.
                    let y = if collinear[k] { 2.0 * x } else { y };
                    for (c, value) in [1.0, x, y, z, x * x, x * y, y * y, x * z, y * z].into_iter().enumerate() {
                        s[c] += value;
                    }
                }
                for c in 0..9 {
                    m[c][k] = s[c];
                }
                single.push(plane_approach(&s));
            }
            let (approach, ok) = plane_approaches(&m);
            for (k, one) in single.iter().enumerate() {
                let batched = ok[k].then(|| [approach[0][k], approach[1][k], approach[2][k]]);
                prop_assert_eq!(batched.map(|a| a.map(f32::to_bits)), one.map(|a| a.map(f32::to_bits)), "lane {}", k);
            }
        }

        // Taller than a band, with metric windows: the band split must not change any normal (beyond
        // rounding: the prefix sums start at each band's top).
        #[test]
        fn normals_do_not_depend_on_the_band_height(
            (w, h) in (3usize..20, 3usize..60),
            seed in any::<u64>(),
            side in 0.02f64..0.2,
            band in 1usize..9,
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let depth: Vec<f32> = (0..w * h).map(|_| if next() % 5 == 0 { f32::NAN } else { 0.5 + (next() % 1000) as f32 / 1000.0 }).collect();
            let k = Intrinsics::new(w, h, 40.0, 40.0, w as f64 / 2.0, h as f64 / 2.0).unwrap();
            let cloud = Cloud::full(&DepthMap::new(w, h, depth).unwrap(), &k);
            let window = Window::Metric { side, focal: 40.0 };
            let rect = (0, 0, w, h);
            let one_band = estimate_in_bands(&cloud, window, rect, window.max_half(&cloud, rect), h);
            let banded = estimate_in_bands(&cloud, window, rect, window.max_half(&cloud, rect), band);
            for (i, (p, q)) in banded.iter().zip(&one_band).enumerate() {
                prop_assert_eq!(p[0].is_nan(), q[0].is_nan(), "pixel {}", i);
                for c in 0..3 {
                    prop_assert!(p[c].is_nan() || (p[c] - q[c]).abs() < 1e-5, "pixel {}: {:?} vs {:?}", i, p, q);
                }
            }
        }
    }
}
