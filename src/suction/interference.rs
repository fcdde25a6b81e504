//! Interference of the suction hand with the measured points (paper section 4.3).
//!
//! A pose is a contact point `P` (the pixel's 3D point) and an approach `a` (the fitted normal, into
//! the surface). Every measured point `Q` near the pose is expressed as a height `h = (Q - P) . a`
//! (negative = toward the camera, i.e. above the surface) and a radial distance `rho` from the axis:
//!
//! - **seal**: inside the cup's footprint (`rho <= cup_radius`) every point (but a small fraction:
//!   sensor noise) must lie within `seal_tolerance` of the cup's plane, anchored at the footprint's
//!   mean height: above it the point would hold the cup off the surface (or be
//!   inside the cup), below it is a groove or an edge through which air leaks;
//! - **rim support**: the outer part of the footprint (`rho` in `[0.6 r, r]`) must hold a point on the
//!   plane in each of 8 sectors around the axis, so that a rim over a hole or off an edge is refused
//!   even where the sensor saw nothing;
//! - **tool body**: no point may lie inside the cylinder of `tool_radius` around the axis, from the
//!   cup's plane (plus the seal tolerance) back toward the camera over `tool_length`.
//!
//! The footprint is checked first, over the small box of pixels covering the cup (most refused poses
//! fail there, near edges); only then the pixels covering the projection of the whole cylinder. Holes
//! (NaN) are skipped.

use super::params::{SuctionParams, TieBreak};
use super::score::{better, PixelScore};
use super::working::Cloud;

/// Why a pose was refused.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Interference {
    /// A point inside the footprint sticks up above the cup's plane.
    SticksUp,
    /// A point inside the footprint lies too far below the cup's plane (air leak).
    Leak,
    /// Some sector of the rim has no supporting point.
    NoRimSupport,
    /// A point lies inside the tool body.
    ToolCollision,
}

/// The tool's envelope in the form the check needs (metres): cup, seal tolerance against noise, and the
/// cylinder that covers bellows and shaft.
#[derive(Clone, Copy, Debug)]
pub(super) struct ToolEnvelope {
    /// Suction cup radius.
    pub cup_radius: f64,
    /// Allowed deviation from the cup's plane.
    pub seal_tolerance: f64,
    /// Tool body radius.
    pub tool_radius: f64,
    /// Tool body length back from the cup.
    pub tool_length: f64,
    /// Fraction of the footprint's points that may break a rule (sensor noise).
    pub outlier_fraction: f64,
}

impl ToolEnvelope {
    /// The hand of `params`.
    pub(super) fn of(params: &SuctionParams) -> ToolEnvelope {
        ToolEnvelope {
            cup_radius: params.hand.cup_radius,
            seal_tolerance: params.seal_tolerance,
            tool_radius: params.hand.shaft_radius.max(params.hand.cup_radius),
            tool_length: params.hand.tool_length(),
            outlier_fraction: params.seal_outlier_fraction,
        }
    }
}

/// Fraction of the cup radius where the rim band starts.
const RIM_INNER: f64 = 0.6;

/// Checks the pose at working pixel `index` with unit `approach` against the points of `cloud`.
///
/// The cup's plane is anchored at the mean height of the points inside the footprint, not at the
/// pixel's own point: a single noisy reading must not tilt or shift the plane every other point is
/// measured against. Up to `outlier_fraction` of the footprint's points may break each rule (sensor
/// noise of a millimetre at 0.8 m puts a few percent of the points of a perfectly flat face beyond a
/// 1.5 mm tolerance); a real groove, edge or obstacle under a cup covers far more than that.
pub(super) fn check_pose(
    cloud: &Cloud,
    index: usize,
    approach: [f32; 3],
    hand: &ToolEnvelope,
) -> Result<(), Interference> {
    let p = cloud.points[index];
    let (px, py, pz) = (p[0] as f64, p[1] as f64, p[2] as f64);
    let a = [approach[0] as f64, approach[1] as f64, approach[2] as f64];
    let r = hand.cup_radius;
    let t = hand.seal_tolerance;
    let reach = r.max(hand.tool_radius);
    let (r2, reach2) = (r * r, reach * reach);
    let rim2 = (RIM_INNER * r).powi(2);
    // In-plane basis for the rim sectors.
    let helper = if a[0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
    let e1 = normalize(cross(a, helper));
    let e2 = cross(a, e1);
    // Height along the approach (negative = toward the camera) and squared distance from the axis.
    let offset = |q: &[f32; 3]| {
        let d = [q[0] as f64 - px, q[1] as f64 - py, q[2] as f64 - pz];
        let h = d[0] * a[0] + d[1] * a[1] + d[2] * a[2];
        (d, h, d[0] * d[0] + d[1] * d[1] + d[2] * d[2] - h * h)
    };

    // Pass 1, over the cup's small box only (where most poses fail, near edges): the plane's anchor,
    // then the seal and the rim against it.
    let cup_box = footprint_box(cloud, index, a, r, 0.0);
    let cup_points = || {
        let (i0, j0, i1, j1) = cup_box;
        (j0..j1).flat_map(move |j| cloud.points[j * cloud.width + i0..j * cloud.width + i1].iter())
    };
    let (mut inside, mut sum_h) = (0usize, 0.0);
    for q in cup_points().filter(|q| !q[0].is_nan()) {
        let (_, h, rho2) = offset(q);
        if rho2 <= r2 {
            inside += 1;
            sum_h += h;
        }
    }
    if inside == 0 {
        return Err(Interference::NoRimSupport);
    }
    let h0 = sum_h / inside as f64;
    let allowed = (hand.outlier_fraction * inside as f64).floor() as usize;
    let (mut up, mut down, mut sectors) = (0usize, 0usize, 0u8);
    for q in cup_points().filter(|q| !q[0].is_nan()) {
        let (d, h, rho2) = offset(q);
        if rho2 > r2 {
            continue;
        }
        let h = h - h0;
        if h < -t {
            up += 1;
        } else if h > t {
            down += 1;
        } else if rho2 >= rim2 {
            let x = d[0] * e1[0] + d[1] * e1[1] + d[2] * e1[2];
            let y = d[0] * e2[0] + d[1] * e2[1] + d[2] * e2[2];
            sectors |= 1 << octant(x, y);
        }
    }
    if up > allowed {
        return Err(Interference::SticksUp);
    }
    if down > allowed {
        return Err(Interference::Leak);
    }
    if sectors != 0xFF {
        return Err(Interference::NoRimSupport);
    }
    // Pass 2, over the projection of the whole cylinder: nothing above the cup's plane inside the cup
    // or the tool body, up to the tool's length (the same allowance for noise as the seal).
    let (i0, j0, i1, j1) = footprint_box(cloud, index, a, reach, hand.tool_length);
    let (mut in_cup, mut in_tool) = (0usize, 0usize);
    for j in j0..j1 {
        for q in &cloud.points[j * cloud.width + i0..j * cloud.width + i1] {
            if q[0].is_nan() {
                continue;
            }
            let (_, h, rho2) = offset(q);
            let h = h - h0;
            if h >= -t || h < -hand.tool_length || rho2 > reach2 {
                continue;
            }
            if rho2 <= r2 {
                in_cup += 1;
            } else if rho2 <= hand.tool_radius * hand.tool_radius {
                in_tool += 1;
            }
        }
    }
    if in_cup > allowed {
        return Err(Interference::SticksUp);
    }
    if in_cup + in_tool > allowed {
        return Err(Interference::ToolCollision);
    }
    Ok(())
}

/// Outcome of the walk over one region's pixels.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Walk {
    /// The first interference-free pixel, if any within the trial budget.
    pub found: Option<PixelScore>,
    /// Poses refused before it (or in all, when none was found).
    pub refused: usize,
}

/// Tries the pixels of `scores` best first (see [`better`]), at most `max_trials` of them, skipping
/// approaches steeper than `max_angle` (radians); the first free pose is the region's candidate.
///
/// Only the best `max_trials` pixels are needed, so they are selected in linear time and only they
/// are sorted.
pub(super) fn first_free(
    cloud: &Cloud,
    normals: &[[f32; 3]],
    mut scores: Vec<PixelScore>,
    hand: &ToolEnvelope,
    tie: TieBreak,
    max_trials: usize,
    max_angle: f64,
) -> Walk {
    scores.retain(|s| (s.approach_angle as f64) <= max_angle);
    if scores.len() > max_trials {
        scores.select_nth_unstable_by(max_trials - 1, |a, b| better(a, b, tie));
        scores.truncate(max_trials);
    }
    scores.sort_unstable_by(|a, b| better(a, b, tie));
    let mut walk = Walk::default();
    for s in scores {
        let i = s.index as usize;
        match check_pose(cloud, i, normals[i], hand) {
            Ok(()) => {
                walk.found = Some(s);
                break;
            }
            Err(_) => walk.refused += 1,
        }
    }
    walk
}

/// The working-pixel box `(i0, j0, i1, j1)` (exclusive ends, clipped) covering the projection of the
/// cylinder of radius `reach` from the contact back along `-a` over `length`.
fn footprint_box(cloud: &Cloud, index: usize, a: [f64; 3], reach: f64, length: f64) -> (usize, usize, usize, usize) {
    let k = &cloud.intrinsics;
    let p = cloud.absolute(index);
    let far = [p[0] - length * a[0], p[1] - length * a[1], (p[2] - length * a[2]).max(0.05)];
    let (mut u0, mut v0, mut u1, mut v1) = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
    for end in [p, far] {
        let [u, v] = k.project(end);
        // Nearest depth a point within `reach` of the axis end can have: conservative pixel radius.
        let z = (end[2] - reach).max(0.05);
        let ru = reach * k.fx / z;
        let rv = reach * k.fy / z;
        u0 = u0.min(u - ru);
        u1 = u1.max(u + ru);
        v0 = v0.min(v - rv);
        v1 = v1.max(v + rv);
    }
    let clip = |x: f64, n: usize| x.clamp(0.0, n as f64) as usize;
    (
        clip(u0.floor(), cloud.width),
        clip(v0.floor(), cloud.height),
        clip(u1.ceil() + 1.0, cloud.width),
        clip(v1.ceil() + 1.0, cloud.height),
    )
}

/// Sector 0..8 of the in-plane direction (x, y), 45 degrees each.
#[inline]
fn octant(x: f64, y: f64) -> u8 {
    let (ax, ay) = (x.abs(), y.abs());
    let base = match (x >= 0.0, y >= 0.0) {
        (true, true) => 0,
        (false, true) => 2,
        (false, false) => 4,
        (true, false) => 6,
    };
    // Within a quadrant, the first half is the one nearer the quadrant's starting axis.
    let first = if base % 4 == 0 { ax >= ay } else { ay >= ax };
    base + (!first) as u8
}

fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

fn normalize(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::{DepthMap, Intrinsics};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A 160 x 160 view (f = 570 px, 0.8 m: 1.4 mm pixels) of a plane facing the camera, with
    /// Gaussian noise of `sigma` and 1 mm quantisation as a structured-light sensor gives, and a groove
    /// `groove_depth` deep and 3 mm wide along v through the middle when non-zero.
    fn noisy_plane(sigma: f64, groove_depth: f32, seed: u64) -> Cloud {
        let k = Intrinsics::new(160, 160, 570.0, 570.0, 79.5, 79.5).unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let noise = Normal::new(0.0, sigma).unwrap();
        let data = (0..160 * 160)
            .map(|i| {
                let x = ((i % 160) as f64 - 79.5) * 0.8 / 570.0;
                let groove = if x.abs() < 0.0015 { groove_depth } else { 0.0 };
                let z = 0.8 + groove as f64 + noise.sample(&mut rng);
                ((z * 1000.0).round() / 1000.0) as f32
            })
            .collect();
        let depth = DepthMap::new(160, 160, data).unwrap();
        Cloud::from_crop(&depth, &k, None, (0, 0, 160, 160), 1)
    }

    fn hand(outlier_fraction: f64) -> ToolEnvelope {
        ToolEnvelope {
            cup_radius: 0.010,
            seal_tolerance: 0.0015,
            tool_radius: 0.015,
            tool_length: 0.10,
            outlier_fraction,
        }
    }

    /// Fraction of the poses at the cloud's central pixels (approach along the camera axis) that pass.
    fn pass_rate(cloud: &Cloud, hand: &ToolEnvelope, columns: std::ops::Range<usize>) -> f64 {
        let poses: Vec<usize> = (60..100).flat_map(|j| columns.clone().map(move |i| j * 160 + i)).collect();
        let free = poses.iter().filter(|&&i| check_pose(cloud, i, [0.0, 0.0, 1.0], hand).is_ok()).count();
        free as f64 / poses.len() as f64
    }

    #[test]
    fn a_noisy_flat_face_seals_and_a_groove_under_the_cup_leaks() {
        // 0.64 mm noise: what the default sensor model gives at 0.8 m (1 mm at 1 m, growing with z^2).
        let flat = noisy_plane(0.00064, 0.0, 1);
        let rate = pass_rate(&flat, &hand(0.08), 70..90);
        assert!(rate > 0.95, "flat face passes only {rate}");
        // Every rule applied to every point: noise alone refuses most poses.
        let strict = pass_rate(&flat, &hand(0.0), 70..90);
        assert!(strict < 0.5, "no allowance: {strict}");
        // A 2 mm deep groove through the middle of every footprint: always a leak.
        let grooved = noisy_plane(0.00064, 0.002, 1);
        for i in 75..85 {
            assert_eq!(check_pose(&grooved, 80 * 160 + i, [0.0, 0.0, 1.0], &hand(0.08)), Err(Interference::Leak));
        }
        // Noise-free, the strict rule and the allowance agree.
        let clean = noisy_plane(1e-9, 0.0, 1);
        assert_eq!(pass_rate(&clean, &hand(0.0), 70..90), 1.0);
    }

    #[test]
    fn octants_cover_the_circle_in_order() {
        let sectors: Vec<u8> = (0..8)
            .map(|k| {
                let angle = (k as f64 + 0.5) * std::f64::consts::FRAC_PI_4;
                octant(angle.cos(), angle.sin())
            })
            .collect();
        assert_eq!(sectors, vec![0, 1, 2, 3, 4, 5, 6, 7]);
    }
}
