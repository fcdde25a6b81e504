//! Floor-plane removal: the dominant plane of the scene, found by RANSAC on camera-frame 3D points,
//! refined by least squares on its inliers.
//!
//! Algorithm:
//! 1. Subsample the candidate pixels on a regular grid to about [`SCORING_POINTS`] 3D points
//!    (hypothesis scoring is then independent of the image size).
//! 2. `iterations` times, with a seeded ChaCha8 generator: take 3 random points, build the plane
//!    through them, and score it on the subsample as `inliers - behind`, where inliers lie within
//!    `threshold` of the plane and "behind" points lie farther than `threshold` beyond it (on the
//!    side away from the camera).
//! 3. Refine the best plane by total least squares (smallest eigenvector of the inliers'
//!    covariance), re-selecting inliers and refitting a few times.
//! 4. Classify every pixel once: object iff its point is more than `threshold` in front of the plane.
//!
//! Why `inliers - behind` rather than inliers alone: the floor of a bin is the surface nothing lies
//! behind. When objects cover most of the floor, the top face of a large flat object (a box, a
//! pile of flat packets) may hold more points than the visible floor; by inlier count alone it would
//! be called the floor and every object would be deleted. The floor still visible around the objects
//! lies *behind* such a plane and counts against it, while behind the true floor there is only
//! noise. When no floor is visible at all, the result is the farthest large plane, which is the best
//! guess a single frame allows; restrict the ROI or use a background frame in that case.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::intrinsics::Intrinsics;
use super::map::{DepthMap, Mask};
use crate::error::{Error, Result};

/// Target size of the point subsample used to score RANSAC hypotheses.
pub const SCORING_POINTS: usize = 4096;

/// Least-squares refinement rounds after RANSAC.
const REFINE_ROUNDS: usize = 3;

/// Settings of floor removal (`--remove-floor M` / `remove_floor=` set the threshold).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorRemoval {
    /// Distance from the plane (metres) within which a point is floor; points behind the plane are
    /// always background.
    pub threshold: f32,
    /// RANSAC hypotheses to try.
    pub iterations: usize,
    /// Seed of the hypothesis sampler: the same seed gives the same plane.
    pub seed: u64,
}

impl FloorRemoval {
    /// Floor removal at `threshold` metres with 200 hypotheses and seed 0.
    pub fn new(threshold: f32) -> Self {
        FloorRemoval { threshold, iterations: 200, seed: 0 }
    }

    /// Checks the threshold (finite, > 0) and the iteration count (1..=100000).
    pub fn validate(&self) -> Result<()> {
        if !(self.threshold.is_finite() && self.threshold > 0.0) {
            return Err(Error::param("floor.threshold", format!("must be finite and > 0 m, got {}", self.threshold)));
        }
        if !(1..=100_000).contains(&self.iterations) {
            return Err(Error::param("floor.iterations", format!("must be in 1..=100000, got {}", self.iterations)));
        }
        Ok(())
    }
}

/// A plane `normal . p + offset = 0` in the camera frame, `|normal| = 1`, oriented so that the
/// camera centre is on the positive side (`offset >= 0`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal, pointing toward the camera side.
    pub normal: [f64; 3],
    /// Signed distance of the camera centre from the plane (metres, >= 0).
    pub offset: f64,
}

impl Plane {
    /// Signed distance of `p` (metres): positive toward the camera, negative behind the plane.
    #[inline]
    pub fn signed_distance(&self, p: [f64; 3]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] + self.offset
    }

    /// The plane with unit normal `n` through point `p`, oriented toward the camera; `None` when `n`
    /// is (near) zero.
    fn from_normal_and_point(n: Vector3<f64>, p: Vector3<f64>) -> Option<Plane> {
        let len = n.norm();
        if len.is_nan() || len <= 1e-12 {
            return None;
        }
        let mut n = n / len;
        let mut d = -n.dot(&p);
        if d < 0.0 {
            n = -n;
            d = -d;
        }
        Some(Plane { normal: [n.x, n.y, n.z], offset: d })
    }

    /// The plane through three points, or `None` when they are (nearly) collinear.
    pub fn through(a: [f32; 3], b: [f32; 3], c: [f32; 3]) -> Option<Plane> {
        let (a, b, c) = (v3(a), v3(b), v3(c));
        let n = (b - a).cross(&(c - a));
        // Reject slivers: the normal's length is twice the triangle's area.
        if n.norm() < 1e-9 * (b - a).norm_squared().max((c - a).norm_squared()).max(1e-12) {
            return None;
        }
        Plane::from_normal_and_point(n, a)
    }

    /// The total-least-squares plane of `points` (at least 3, not collinear).
    pub fn fit(points: impl Iterator<Item = [f32; 3]> + Clone) -> Option<Plane> {
        let mut n = 0usize;
        let mut sum = Vector3::zeros();
        for p in points.clone() {
            sum += v3(p);
            n += 1;
        }
        if n < 3 {
            return None;
        }
        let c = sum / n as f64;
        let mut cov = Matrix3::zeros();
        for p in points {
            let d = v3(p) - c;
            cov += d * d.transpose();
        }
        let eig = SymmetricEigen::new(cov);
        let i = eig.eigenvalues.imin();
        Plane::from_normal_and_point(eig.eigenvectors.column(i).into_owned(), c)
    }
}

fn v3(p: [f32; 3]) -> Vector3<f64> {
    Vector3::new(p[0] as f64, p[1] as f64, p[2] as f64)
}

/// A RANSAC result: the plane and how much of the scored subsample supports it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// The refined plane.
    pub plane: Plane,
    /// Fraction of the scored points within the threshold of the plane.
    pub inlier_fraction: f64,
    /// Fraction of the scored points behind the plane (beyond the threshold).
    pub behind_fraction: f64,
}

/// (inliers, behind) counts of `plane` on `points`.
fn score(plane: &Plane, points: &[[f32; 3]], t: f64) -> (usize, usize) {
    let (mut inl, mut behind) = (0, 0);
    for &p in points {
        let s = plane.signed_distance([p[0] as f64, p[1] as f64, p[2] as f64]);
        if s.abs() <= t {
            inl += 1;
        } else if s < -t {
            behind += 1;
        }
    }
    (inl, behind)
}

/// The dominant plane of `points` (camera frame, metres) by seeded RANSAC + least-squares refinement
/// (see the module docs for the scoring). `None` with fewer than 3 points or no non-degenerate sample.
/// More than [`SCORING_POINTS`] points are randomly subsampled for scoring.
pub fn ransac_plane(points: &[[f32; 3]], params: &FloorRemoval) -> Option<PlaneFit> {
    if points.len() < 3 {
        return None;
    }
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let subsample: Vec<[f32; 3]>;
    let scoring: &[[f32; 3]] = if points.len() > SCORING_POINTS {
        subsample = (0..SCORING_POINTS).map(|_| points[rng.random_range(0..points.len())]).collect();
        &subsample
    } else {
        points
    };
    let t = params.threshold as f64;
    let n = scoring.len();
    let mut best: Option<(Plane, i64)> = None;
    for _ in 0..params.iterations {
        let i = rng.random_range(0..n);
        let j = rng.random_range(0..n);
        let k = rng.random_range(0..n);
        if i == j || j == k || i == k {
            continue;
        }
        let Some(plane) = Plane::through(scoring[i], scoring[j], scoring[k]) else { continue };
        let (inl, behind) = score(&plane, scoring, t);
        let s = inl as i64 - behind as i64;
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((plane, s));
        }
    }
    let (mut plane, _) = best?;
    for _ in 0..REFINE_ROUNDS {
        let inliers = points.iter().copied().filter(|&p| plane.signed_distance(p.map(|x| x as f64)).abs() <= t);
        match Plane::fit(inliers) {
            Some(p) => plane = p,
            None => break,
        }
    }
    let (inl, behind) = score(&plane, scoring, t);
    Some(PlaneFit { plane, inlier_fraction: inl as f64 / n as f64, behind_fraction: behind as f64 / n as f64 })
}

/// Fits the floor to the pixels of `depth` selected by `select` (which must be the map's size),
/// using about [`SCORING_POINTS`] of them on a regular grid.
pub fn fit_floor(depth: &DepthMap, k: &Intrinsics, select: &Mask, params: &FloorRemoval) -> Result<Option<PlaneFit>> {
    params.validate()?;
    let (w, h) = (depth.width(), depth.height());
    select.check_size(w, h, "floor selection mask")?;
    let candidates = depth.data().iter().zip(select.data()).filter(|(z, &s)| s && !z.is_nan()).count();
    // Grid step giving about 4 x SCORING_POINTS points, so the random scoring subsample is drawn
    // from a set that still covers the image evenly.
    let step = ((candidates as f64 / (4 * SCORING_POINTS) as f64).sqrt().floor() as usize).max(1);
    let mut points = Vec::with_capacity(candidates / (step * step) + 1);
    for v in (0..h).step_by(step) {
        for u in (0..w).step_by(step) {
            let z = depth.at(u, v);
            if select.at(u, v) && !z.is_nan() {
                let p = k.deproject(u as f64, v as f64, z as f64);
                points.push([p[0] as f32, p[1] as f32, p[2] as f32]);
            }
        }
    }
    Ok(ransac_plane(&points, params))
}

/// Pixels whose point lies more than `threshold` metres in front of `plane` (toward the camera);
/// pixels without a reading are false. Rows are classified in parallel.
pub(super) fn in_front_of_plane(depth: &DepthMap, k: &Intrinsics, plane: &Plane, threshold: f32) -> Mask {
    let (w, h) = (depth.width(), depth.height());
    let mut out = Mask::filled(w, h, false);
    let t = threshold as f64;
    let (nx, ny, nz) = (plane.normal[0], plane.normal[1], plane.normal[2]);
    out.data_mut().par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        // s(u) = z * (nx (u - cx)/fx + ny (v - cy)/fy + nz) + d: the bracket is linear in u.
        let row_term = ny * (v as f64 - k.cy) / k.fy + nz;
        for (u, (o, &z)) in row.iter_mut().zip(depth.row(v)).enumerate() {
            if !z.is_nan() {
                let s = z as f64 * (nx * (u as f64 - k.cx) / k.fx + row_term) + plane.offset;
                *o = s > t;
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plane_through_points_faces_the_camera() {
        let p = Plane::through([0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]).unwrap();
        assert!((p.normal[2] + 1.0).abs() < 1e-12 && (p.offset - 1.0).abs() < 1e-12, "{p:?}");
        assert!(p.signed_distance([0.0, 0.0, 0.5]) > 0.0, "camera side is positive");
        assert!(Plane::through([0.0; 3], [1.0, 1.0, 1.0], [2.0, 2.0, 2.0]).is_none(), "collinear");
    }

    #[test]
    fn big_object_top_does_not_beat_a_visible_floor() {
        // 60% of the points on a box top 5 cm above the floor, 40% on the floor around it: inliers
        // alone would choose the box top; inliers - behind chooses the floor.
        let mut pts = Vec::new();
        for i in 0..100 {
            for j in 0..100 {
                let (x, y) = (i as f32 * 0.01 - 0.5, j as f32 * 0.01 - 0.5);
                let z = if i < 60 { 0.75 } else { 0.8 };
                pts.push([x, y, z]);
            }
        }
        let fit = ransac_plane(&pts, &FloorRemoval::new(0.005)).unwrap();
        assert!((fit.plane.offset - 0.8).abs() < 1e-6, "{fit:?}");
        assert!(fit.behind_fraction < 1e-9);
    }

    #[test]
    fn classification_matches_pointwise_signed_distance() {
        let k = Intrinsics::new(20, 10, 15.0, 16.0, 9.5, 4.5).unwrap();
        let depth = DepthMap::new(20, 10, (0..200).map(|i| 0.5 + (i % 7) as f32 * 0.05).collect()).unwrap();
        let plane = Plane { normal: [0.1, -0.2, -0.97467943], offset: 0.7 };
        let m = in_front_of_plane(&depth, &k, &plane, 0.01);
        for v in 0..10 {
            for u in 0..20 {
                let p = k.deproject(u as f64, v as f64, depth.at(u, v) as f64);
                assert_eq!(m.at(u, v), plane.signed_distance(p) > 0.01, "({u},{v})");
            }
        }
    }
}
