//! The frame's own depth noise, and the normal variance that noise alone gives a plane: the floor
//! under the flatness thresholds (issue 23: flat faces that survive real sensors).
//!
//! Why: the normal variance `1 - |mean n|^2` of a perfect plane is 0 only without noise. A plane fit
//! over a few working pixels turns depth noise into tilted normals, and their spread grows with the
//! noise's variance. A fixed threshold set for one sensor (the simulated Ensenso at 0.8 m) calls the
//! face of a box seen by a noisier one (a D435 has about 2.4 mm RMS there) mostly not flat. A
//! threshold below what noise alone produces cannot tell a flat face from a noisy one, so the
//! regular threshold is raised to the noise floor: the normal variance that all but `share` of a
//! plane's pixels stay under at the noise measured in this frame. Frames whose noise lies below the
//! floor keep the threshold as set; the strict level's is never raised (see `suction::detect`).
//!
//! The noise: the second difference `z[i-1] - 2 z[i] + z[i+1]` of a surface that is smooth at the
//! working pixel's scale is its noise (variance `6 sigma^2` for independent noise of `sigma` per
//! working pixel); steps at object edges are outliers, so the median of `|d|` over the object pixels,
//! along rows and columns, gives `sigma = median |d| / (0.6745 sqrt 6)`.
//!
//! The floor: the plane fit's slope at pixel `p` is a linear filter of the depths (over a full window
//! of half-size `n`, `g_x(p) = sum dx z / (h sum dx^2)`), so the spread of the slopes over a variance
//! window is a quadratic form `z^T A z` of the noise, with mean `sigma^2 tr A` and variance
//! `2 sigma^4 tr A^2`. It is matched to a scaled chi-square (Satterthwaite) and its quantile taken by
//! the Wilson-Hilferty approximation. For small tilts `1 - |mean n|^2` is the mean squared
//! difference of the slopes from their mean, over both axes.
//!
//! The same noise sets a floor under the seal tolerance of the interference check: the distance
//! from a plane that all but `share` of its measured points stay within ([`seal_floor`]).

use std::collections::BTreeMap;
use std::sync::{Mutex, PoisonError};

use super::working::{Cloud, Rect};

/// At least this many second differences make a noise estimate (a few object rows).
const MIN_SAMPLES: usize = 64;

/// The share of the second differences the noise estimate keeps (the smallest): the rest may be
/// object edges, creases and strongly curved surfaces without biasing it.
const KEPT: f64 = 0.75;

/// Largest variance-window half-size the floor is computed for exactly; wider windows use this one
/// (the spread hardly changes beyond: it converges to twice the slope variance).
const MAX_EXACT_VARIANCE_HALF: usize = 12;

/// Robust standard deviation (m) of the depth noise of `cloud`'s working pixels, from the second
/// differences over the object pixels of `rect` (working-image coordinates) along rows and columns.
/// None when fewer than [`MIN_SAMPLES`] triples of object pixels with readings exist.
pub(crate) fn depth_noise(cloud: &Cloud, rect: Rect) -> Option<f64> {
    let (i0, j0, i1, j1) = rect;
    let w = cloud.width;
    let z = |i: usize| if cloud.object[i] { cloud.depth[i] } else { f32::NAN };
    let mut d = Vec::new();
    for j in j0..j1 {
        for i in i0..i1 {
            let c = z(j * w + i);
            if c.is_nan() {
                continue;
            }
            if i > i0 && i + 1 < i1 {
                let s = z(j * w + i - 1) - 2.0 * c + z(j * w + i + 1);
                if !s.is_nan() {
                    d.push(s.abs());
                }
            }
            if j > j0 && j + 1 < j1 {
                let s = z((j - 1) * w + i) - 2.0 * c + z((j + 1) * w + i);
                if !s.is_nan() {
                    d.push(s.abs());
                }
            }
        }
    }
    if d.len() < MIN_SAMPLES {
        return None;
    }
    // The smallest KEPT of the |d|: a median alone lands on one quantisation step (depths quantised
    // to a millimetre give second differences in whole millimetres), a trimmed mean of squares
    // averages over them. For normal d, the mean of d^2 over |d| below its quantile `q` (the share
    // KEPT) is the truncated normal's variance, `6 sigma^2 (1 - 2 c phi(c) / KEPT)` with `c` the
    // normal quantile of (1 + KEPT) / 2.
    let kept = ((d.len() as f64 * KEPT) as usize).max(1);
    d.select_nth_unstable_by(kept - 1, f32::total_cmp);
    let mean_sq = d[..kept].iter().map(|&x| (x as f64).powi(2)).sum::<f64>() / kept as f64;
    let c = standard_normal_quantile((1.0 + KEPT) / 2.0);
    let phi = (-0.5 * c * c).exp() / (2.0 * std::f64::consts::PI).sqrt();
    let truncated = 1.0 - 2.0 * c * phi / KEPT;
    Some((mean_sq / (6.0 * truncated)).sqrt())
}

/// The normal variance `1 - |mean n|^2` that all but `share` of a plane's pixels stay under when
/// its depth carries independent noise of `sigma` (m) per working pixel of side `pixel` (m), for
/// plane-fit windows of half-size `normal_half` and variance windows of half-size `variance_half`
/// (pixels, full windows). 0 when `sigma` or `share` is 0.
pub(crate) fn variance_floor(sigma: f64, pixel: f64, normal_half: usize, variance_half: usize, share: f64) -> f64 {
    if !(sigma > 0.0 && pixel > 0.0 && share > 0.0 && share < 1.0) {
        return 0.0;
    }
    let (mean, var) = slope_spread_moments(normal_half.max(1), variance_half.min(MAX_EXACT_VARIANCE_HALF));
    // Per unit of (sigma / pixel)^2: the slopes are depth over pixel pitch.
    let unit = (sigma / pixel).powi(2);
    let (mean, var) = (mean * unit, var * unit * unit);
    if var <= 0.0 {
        return mean;
    }
    // Satterthwaite: Q ~ c chi^2(nu) with the same mean and variance; Wilson-Hilferty's quantile.
    let (c, nu) = (var / (2.0 * mean), 2.0 * mean * mean / var);
    let z = standard_normal_quantile(1.0 - share);
    let a = 2.0 / (9.0 * nu);
    c * nu * (1.0 - a + z * a.sqrt()).max(0.0).powi(3)
}

/// The distance from a plane that all but `share` of its points stay within when their depth
/// carries normal noise of `sigma` (m): the least seal tolerance that can tell a flat face from a
/// noisy one (the interference check allows `seal_outlier_fraction` beyond it). 0 when `share` is 0.
pub(crate) fn seal_floor(sigma: f64, share: f64) -> f64 {
    if !(sigma > 0.0 && share > 0.0 && share < 1.0) {
        return 0.0;
    }
    sigma * standard_normal_quantile(1.0 - share / 2.0)
}

/// Mean and variance of the slope spread `(1/M) sum_p |g(p) - mean g|^2` (both axes) for unit
/// depth noise on a unit pixel grid: `tr A` and `2 tr A^2` of its quadratic form.
///
/// They depend on the two half-sizes only and cost up to tens of milliseconds for wide windows, so
/// each pair is computed once per process (a tuning run tries a few dozen pairs at most).
pub(crate) fn slope_spread_moments(normal_half: usize, variance_half: usize) -> (f64, f64) {
    static KNOWN: Mutex<BTreeMap<(usize, usize), (f64, f64)>> = Mutex::new(BTreeMap::new());
    let key = (normal_half, variance_half);
    if let Some(&moments) = KNOWN.lock().unwrap_or_else(PoisonError::into_inner).get(&key) {
        return moments;
    }
    let moments = spread_moments_exact(normal_half, variance_half);
    KNOWN.lock().unwrap_or_else(PoisonError::into_inner).insert(key, moments);
    moments
}

/// [`slope_spread_moments`] computed.
///
/// With `b_p` the centred kernel of pixel `p` (its plane-fit slope filter minus the window's mean
/// filter), `A = (1/M) sum_p b_p b_p^T` over both axes, `tr A = (1/M) sum_p |b_p|^2` and
/// `tr A^2 = (1/M^2) sum_{p,p'} (b_p . b_p')^2`: both from the Gram matrices of the kernels (x with
/// x, y with y, x with y), whose entries are the kernels' cross-correlations at the offset
/// `p - p'`, centred by their row and column means.
fn spread_moments_exact(normal_half: usize, variance_half: usize) -> (f64, f64) {
    let n = normal_half as i64;
    let m = variance_half as i64;
    // Kernel of the x slope at offset (dx, dy) inside the window: dx / sum dx^2 (and y: dy / ...).
    let sxx: f64 = (2 * n + 1) as f64 * (-n..=n).map(|d| (d * d) as f64).sum::<f64>();
    // Cross-correlation sum_d k_a(d) k_b(d + delta) of the axis kernels (a, b in {x, y}).
    let corr = |delta: (i64, i64), a: usize, b: usize| -> f64 {
        let mut s = 0.0;
        for dy in -n..=n {
            for dx in -n..=n {
                let (ex, ey) = (dx + delta.0, dy + delta.1);
                if ex.abs() > n || ey.abs() > n {
                    continue;
                }
                let ka = if a == 0 { dx } else { dy } as f64;
                let kb = if b == 0 { ex } else { ey } as f64;
                s += ka * kb;
            }
        }
        s / (sxx * sxx)
    };
    let side = 2 * m + 1;
    let span = 4 * m + 1;
    // The kernel pairs: x with x, y with y, x with y.
    const PAIRS: [(usize, usize); 3] = [(0, 0), (1, 1), (0, 1)];
    // R_ab(delta) for every offset between two pixels of the variance window.
    let table: Vec<[f64; 3]> = (0..span * span)
        .map(|k| {
            let delta = (k % span - 2 * m, k / span - 2 * m);
            PAIRS.map(|(a, b)| corr(delta, a, b))
        })
        .collect();
    let pixels: Vec<(i64, i64)> = (0..side * side).map(|k| (k % side - m, k / side - m)).collect();
    let count = pixels.len() as f64;
    // Raw Gram entry a_p . a_q of kernel pair `c` (the kernel of p is the window kernel shifted to p).
    let gram =
        |p: (i64, i64), q: (i64, i64), c: usize| table[((q.1 - p.1 + 2 * m) * span + q.0 - p.0 + 2 * m) as usize][c];
    // Trace and sum of squares of pair `c`'s Gram matrix, centred: b_p . b_q = a_p . a_q - (row
    // mean at p) - (column mean at q) + (mean of all).
    let centred = |c: usize| -> (f64, f64) {
        let row: Vec<f64> =
            pixels.iter().map(|&p| pixels.iter().map(|&q| gram(p, q, c)).sum::<f64>() / count).collect();
        let col: Vec<f64> =
            pixels.iter().map(|&q| pixels.iter().map(|&p| gram(p, q, c)).sum::<f64>() / count).collect();
        let all = row.iter().sum::<f64>() / count;
        let (mut trace, mut squares) = (0.0, 0.0);
        for (i, &p) in pixels.iter().enumerate() {
            for (j, &q) in pixels.iter().enumerate() {
                let g = gram(p, q, c) - row[i] - col[j] + all;
                squares += g * g;
                if i == j {
                    trace += g;
                }
            }
        }
        (trace, squares)
    };
    let [(trace_x, squares_x), (trace_y, squares_y), (_, squares_xy)] = [0, 1, 2].map(centred);
    let trace = (trace_x + trace_y) / count;
    let trace_sq = (squares_x + squares_y + 2.0 * squares_xy) / (count * count);
    (trace, 2.0 * trace_sq)
}

/// The standard normal quantile `z` with `P(N(0, 1) <= z) = p`, by bisection on the CDF (a few dozen
/// steps, once per frame).
fn standard_normal_quantile(p: f64) -> f64 {
    let cdf = |z: f64| 0.5 * libm::erfc(-z / std::f64::consts::SQRT_2);
    let (mut lo, mut hi) = (-12.0, 12.0);
    for _ in 0..80 {
        let mid = 0.5 * (lo + hi);
        if cdf(mid) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::{DepthMap, Intrinsics};
    use crate::suction::flatness::normal_variance;
    use crate::suction::normals::{estimate, Window};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A 200 x 160 image, fx = fy = 400: at 0.8 m a pixel spans 2 mm.
    fn intrinsics() -> Intrinsics {
        Intrinsics::new(200, 160, 400.0, 400.0, 99.5, 79.5).unwrap()
    }

    /// Depth of a plane through (0, 0, 0.8) tilted by `slope` along x (dz/dx), plus noise `sigma`.
    fn noisy_plane(slope: f64, sigma: f64, seed: u64) -> DepthMap {
        let k = intrinsics();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma.max(1e-30)).unwrap();
        let data = (0..k.height)
            .flat_map(|v| (0..k.width).map(move |u| (u, v)))
            .map(|(u, _)| {
                // The ray through column u meets z = 0.8 + slope x, x = (u - cx) z / fx.
                let t = (u as f64 - k.cx) / k.fx;
                let z = 0.8 / (1.0 - slope * t);
                (z + if sigma > 0.0 { noise.sample(&mut rng) } else { 0.0 }) as f32
            })
            .collect();
        DepthMap::new(k.width, k.height, data).unwrap()
    }

    fn whole(cloud: &Cloud) -> Rect {
        (0, 0, cloud.width, cloud.height)
    }

    #[test]
    fn the_noise_of_a_plane_is_found_within_five_percent_whatever_its_tilt() {
        for (slope, sigma) in [(0.0, 0.0005), (0.5, 0.001), (-1.0, 0.0002)] {
            let depth = noisy_plane(slope, sigma, 7);
            let cloud = Cloud::full(&depth, &intrinsics());
            let found = depth_noise(&cloud, whole(&cloud)).unwrap();
            assert!((found / sigma - 1.0).abs() < 0.05, "slope {slope}: sigma {sigma} found as {found}");
        }
        // Quantised to whole millimetres (a PNG of mm): 1 mm noise plus the rounding's 1/sqrt(12).
        let depth = noisy_plane(0.0, 0.001, 8);
        let rounded = depth.data().iter().map(|z| (z * 1000.0).round() / 1000.0).collect();
        let depth = DepthMap::new(depth.width(), depth.height(), rounded).unwrap();
        let cloud = Cloud::full(&depth, &intrinsics());
        let found = depth_noise(&cloud, whole(&cloud)).unwrap();
        let sigma = (1e-6f64 + 1e-6 / 12.0).sqrt();
        assert!((found / sigma - 1.0).abs() < 0.05, "quantised: sigma {sigma} found as {found}");
    }

    #[test]
    fn a_smooth_curved_surface_without_noise_has_almost_none_and_steps_do_not_count() {
        // A sphere of radius 40 mm seen from 0.8 m, on a floor 60 mm below its top: curvature and the
        // step at its outline, no noise.
        let k = intrinsics();
        let data = (0..k.height)
            .flat_map(|v| (0..k.width).map(move |u| (u, v)))
            .map(|(u, v)| {
                let (x, y) = ((u as f64 - k.cx) * 0.002, (v as f64 - k.cy) * 0.002);
                let r2 = x * x + y * y;
                (if r2 < 0.04 * 0.04 { 0.8 - (0.04f64.powi(2) - r2).sqrt() + 0.04 } else { 0.86 }) as f32
            })
            .collect();
        let depth = DepthMap::new(k.width, k.height, data).unwrap();
        let cloud = Cloud::full(&depth, &k);
        let found = depth_noise(&cloud, whole(&cloud)).unwrap();
        assert!(found < 2e-5, "noise of a noise-free sphere and floor: {found}");
    }

    #[test]
    fn too_few_object_pixels_give_no_estimate() {
        let depth = DepthMap::new(5, 5, vec![0.8; 25]).unwrap();
        let cloud = Cloud::full(&depth, &Intrinsics::new(5, 5, 400.0, 400.0, 2.0, 2.0).unwrap());
        assert_eq!(depth_noise(&cloud, whole(&cloud)), None);
    }

    /// The slope spread over the variance window by direct least-squares fits (the slow reference):
    /// each pixel's plane fitted to its window's depths on a unit grid.
    fn direct_spread(z: &[f64], side: usize, n: i64, m: i64) -> f64 {
        let c = (side / 2) as i64;
        let at = |x: i64, y: i64| z[(y * side as i64 + x) as usize];
        let mut slopes = Vec::new();
        for py in c - m..=c + m {
            for px in c - m..=c + m {
                let (mut sxz, mut syz, mut sxx) = (0.0, 0.0, 0.0);
                for dy in -n..=n {
                    for dx in -n..=n {
                        sxz += dx as f64 * at(px + dx, py + dy);
                        syz += dy as f64 * at(px + dx, py + dy);
                        sxx += (dx * dx) as f64;
                    }
                }
                slopes.push((sxz / sxx, syz / sxx));
            }
        }
        let k = slopes.len() as f64;
        let (mx, my) = (slopes.iter().map(|s| s.0).sum::<f64>() / k, slopes.iter().map(|s| s.1).sum::<f64>() / k);
        slopes.iter().map(|s| (s.0 - mx).powi(2) + (s.1 - my).powi(2)).sum::<f64>() / k
    }

    #[test]
    fn the_spread_moments_match_direct_plane_fits_on_random_noise() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let unit = Normal::new(0.0, 1.0).unwrap();
        for (n, m) in [(1, 1), (2, 2), (1, 3), (3, 1)] {
            let side = (2 * (n + m) + 1) as usize;
            let trials = 4000;
            let spreads: Vec<f64> = (0..trials)
                .map(|_| {
                    let z: Vec<f64> = (0..side * side).map(|_| unit.sample(&mut rng)).collect();
                    direct_spread(&z, side, n, m)
                })
                .collect();
            let mean = spreads.iter().sum::<f64>() / trials as f64;
            let var = spreads.iter().map(|s| (s - mean).powi(2)).sum::<f64>() / (trials - 1) as f64;
            let (e, v) = slope_spread_moments(n as usize, m as usize);
            assert!((mean / e - 1.0).abs() < 0.03, "n {n}, m {m}: mean {mean} vs {e}");
            assert!((var / v - 1.0).abs() < 0.12, "n {n}, m {m}: variance {var} vs {v}");
        }
    }

    #[test]
    fn one_pixel_has_no_spread_and_a_wide_window_twice_the_slope_variance() {
        assert_eq!(slope_spread_moments(2, 0).0, 0.0);
        // Slope variance per axis on a unit grid: 1 / sum dx^2 = 1 / 50 for a 5 x 5 window.
        let (wide, _) = slope_spread_moments(2, MAX_EXACT_VARIANCE_HALF);
        assert!((wide / (2.0 / 50.0) - 1.0).abs() < 0.2, "{wide}");
    }

    #[test]
    fn the_seal_floor_holds_all_but_its_share_of_normal_noise() {
        assert!((seal_floor(0.001, 0.05) - 0.001_959_964).abs() < 1e-8);
        assert_eq!(seal_floor(0.001, 0.0), 0.0);
        assert_eq!(seal_floor(0.0, 0.05), 0.0);
    }

    #[test]
    fn the_normal_quantile_matches_tables() {
        for (p, z) in [(0.5, 0.0), (0.95, 1.644_854), (0.99, 2.326_348), (0.025, -1.959_964)] {
            assert!((standard_normal_quantile(p) - z).abs() < 1e-5, "{p}");
        }
    }

    #[test]
    fn on_a_noisy_plane_the_floor_is_exceeded_by_about_its_share_of_pixels() {
        // The estimator's own normals and variance at 2 mm pixels with 10 mm windows (half-size 2),
        // 0.5 mm noise: the share of pixels above the floor is close to the share asked for.
        let k = intrinsics();
        for (share, seed) in [(0.05, 1), (0.2, 2)] {
            let depth = noisy_plane(0.2, 0.0005, seed);
            let cloud = Cloud::full(&depth, &k);
            let window = Window::Metric { side: 0.010, focal: cloud.focal() };
            let normals = estimate(&cloud, window);
            let variance = normal_variance(&cloud, &normals, window);
            let sigma = depth_noise(&cloud, whole(&cloud)).unwrap();
            let half = window.half_at(0.8);
            assert_eq!(half, 2);
            let floor = variance_floor(sigma, 0.8 / cloud.focal(), half, half, share);
            // Pixels whose windows lie inside the image (the floor is for full windows).
            let (mut above, mut count) = (0, 0);
            for v in 6..k.height - 6 {
                for u in 6..k.width - 6 {
                    let x = variance[v * k.width + u];
                    count += 1;
                    above += (x as f64 > floor) as usize;
                }
            }
            let found = above as f64 / count as f64;
            assert!((found / share - 1.0).abs() < 0.35, "share {share}: {found} of the pixels above {floor}");
        }
    }
}
