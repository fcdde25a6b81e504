//! Grade scores of the pixels of a flat region (paper section 4.3).
//!
//! Each pixel gets six metrics. Four are "smaller is better": the 3D distance from its point to the
//! region's centroid (a cup at the middle holds the object balanced), its normal variance (how flat),
//! its approach angle (between the approach and the camera axis: how far the arm must tilt), and its
//! depth below the top of the pile (the nearest flat point of the frame, along the camera axis). The
//! fifth is "larger is better": the distance to the edge of the flat area (dropout holes filled, see
//! [`super::watershed`]), so that the whole cup rests on flat surface and not over a rounded border
//! or off a narrow leaf. The paper names the first three "such as"; the fourth is the suction
//! counterpart of the two-finger proximity term (in a pile, an object lower down is usually held by
//! the ones on top of it). The sixth, also "larger is better", is the area of the pixel's flat
//! region: the same for all of a region's pixels, it ranks the regions, a large face in full view
//! before a strip of a bottle lying on its side or a fragment of a face half under another object.
//! Each metric is graded A (at most the A threshold; at least, for the edge distance and the area),
//! C (beyond the C threshold) or B; the score is `#A - #C`, from -6 to 6. The order in
//! which pixels are tried is by score, then by the tie-break metric, then by pixel index (so that
//! the order is total and runs are reproducible).

use std::cmp::Ordering;

use super::params::{SuctionParams, TieBreak};
use super::segment::Region;
use super::terms::PixelTerms;
use super::working::Cloud;

/// The metrics and grade score of one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct PixelScore {
    /// Working-image index.
    pub index: u32,
    /// `#A - #C`.
    pub score: i8,
    /// Distance to the region's centroid (metres).
    pub centroid_distance: f32,
    /// Normal variance (dimensionless).
    pub normal_variance: f32,
    /// Angle between the approach and the camera axis (radians).
    pub approach_angle: f32,
    /// How far the point lies behind the top of the pile, along the camera axis (metres).
    pub depth_below_top: f32,
    /// Distance from the pixel to the edge of its (hole-filled) flat area (metres).
    pub edge_distance: f32,
}

impl PixelScore {
    /// The value of the tie-break metric.
    #[inline]
    pub(super) fn tie_metric(&self, tie: TieBreak) -> f32 {
        match tie {
            TieBreak::CentroidDistance => self.centroid_distance,
            TieBreak::NormalVariance => self.normal_variance,
            TieBreak::ApproachAngle => self.approach_angle,
        }
    }
}

/// Best first: higher score, then smaller tie-break metric, then smaller index.
#[inline]
pub(super) fn better(a: &PixelScore, b: &PixelScore, tie: TieBreak) -> Ordering {
    b.score.cmp(&a.score).then(a.tie_metric(tie).total_cmp(&b.tie_metric(tie))).then(a.index.cmp(&b.index))
}

/// +1 for grade A, -1 for grade C, 0 for B.
#[inline]
pub(super) fn grade(x: f64, a: f64, c: f64) -> i8 {
    if x <= a {
        1
    } else if x > c {
        -1
    } else {
        0
    }
}

/// The top of the pile for [`score_region`]: the smallest camera-axis coordinate over the pixels of
/// every region (flat, and large enough for the cup: a stray near reading is neither). `None` when
/// there is no region.
pub(super) fn pile_top(cloud: &Cloud, regions: &[Region]) -> Option<f32> {
    regions.iter().flat_map(|r| r.pixels.iter()).map(|&i| cloud.points[i as usize][2]).reduce(f32::min)
}

/// The approach angle (radians) of a unit approach vector: its angle to the camera's +z axis.
#[inline]
pub(super) fn approach_angle(approach: [f32; 3]) -> f64 {
    (approach[2] as f64).clamp(-1.0, 1.0).acos()
}

/// Metrics and grade scores of every pixel of `region`; `top_z` is the camera-axis coordinate (in the
/// cloud's frame) of the top of the pile, the nearest flat point of the frame. The estimator walks
/// [`best_of_region`] instead; this whole-region grading is the reference the tests hold it to.
#[cfg(test)]
pub(super) fn score_region(
    cloud: &Cloud,
    normals: &[[f32; 3]],
    variance: &[f32],
    edge_distance: &[f32],
    region: &Region,
    top_z: f32,
    params: &SuctionParams,
) -> Vec<PixelScore> {
    let _ = normals; // The reference computes the approach angle itself.
    region
        .pixels
        .iter()
        .map(|&index| {
            let i = index as usize;
            let p = cloud.points[i];
            let c = region.centroid;
            let (dx, dy, dz) = (p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]);
            let dist = (dx * dx + dy * dy + dz * dz).sqrt();
            let var = variance[i] as f64;
            let angle = approach_angle(normals[i]);
            let below = (p[2] - top_z).max(0.0);
            let edge = edge_distance[i];
            let (angle_a, angle_c) =
                (params.approach_angle_a_deg.to_radians(), params.approach_angle_c_deg.to_radians());
            let score = grade(dist, params.centroid_distance_a, params.centroid_distance_c)
                + grade(var, params.variance_a, params.variance_c)
                + grade(angle, angle_a, angle_c)
                + grade(below as f64, params.depth_below_top_a, params.depth_below_top_c)
                + grade(-edge as f64, -params.edge_distance_a, -params.edge_distance_c)
                + grade(-region.area, -params.region_area_a, -params.region_area_c);
            PixelScore {
                index,
                score,
                centroid_distance: dist as f32,
                normal_variance: var as f32,
                approach_angle: angle as f32,
                depth_below_top: below,
                edge_distance: edge,
            }
        })
        .collect()
}

/// The largest `s` with `sqrt(s) <= a` (minus infinity when there is none): `sqrt` is correctly
/// rounded, hence monotone, so `sqrt(s) <= a` exactly when `s <= sqrt_bound(a)`, and `sqrt(s) > a`
/// exactly when `s > sqrt_bound(a)`. The grades of a distance are then read off its square, with
/// no root per pixel, and come out as those of the root.
fn sqrt_bound(a: f64) -> f64 {
    if a.is_nan() || a < 0.0 {
        return f64::NEG_INFINITY;
    }
    if a == f64::INFINITY {
        return f64::INFINITY;
    }
    // Neighbouring non-negative finite floats are neighbouring bit patterns (f64::next_up is newer
    // than the crate's MSRV).
    let (down, up) = (|x: f64| f64::from_bits(x.to_bits() - 1), |x: f64| f64::from_bits(x.to_bits() + 1));
    let mut s = a * a;
    while s > 0.0 && s.sqrt() > a {
        s = down(s);
    }
    while s < f64::MAX && up(s).sqrt() <= a {
        s = up(s);
    }
    s
}

/// What [`score_region`] computes per pixel, for one region (the angle terms read from
/// [`PixelTerms`]).
struct Grader<'a> {
    cloud: &'a Cloud,
    variance: &'a [f32],
    terms: &'a PixelTerms,
    centroid: [f64; 3],
    top_z: f32,
    params: &'a SuctionParams,
    area_grade: i8,
    /// The centroid-distance thresholds A and C on the squared distance ([`sqrt_bound`]).
    squared_centroid: (f64, f64),
}

impl<'a> Grader<'a> {
    fn new(
        cloud: &'a Cloud,
        variance: &'a [f32],
        terms: &'a PixelTerms,
        region: &Region,
        top_z: f32,
        params: &'a SuctionParams,
    ) -> Self {
        // Larger is better: the negated area against the negated thresholds.
        let area_grade = grade(-region.area, -params.region_area_a, -params.region_area_c);
        let squared_centroid = (sqrt_bound(params.centroid_distance_a), sqrt_bound(params.centroid_distance_c));
        Grader { cloud, variance, terms, centroid: region.centroid, top_z, params, area_grade, squared_centroid }
    }

    /// The squared distance of pixel `i`'s point to the centroid (the same float whose root
    /// [`Grader::score`] reports).
    #[inline]
    fn squared_centroid_distance(&self, i: usize) -> f64 {
        let p = self.cloud.points[i];
        let c = self.centroid;
        let (dx, dy, dz) = (p[0] as f64 - c[0], p[1] as f64 - c[1], p[2] as f64 - c[2]);
        dx * dx + dy * dy + dz * dz
    }

    /// The grades of every metric but the edge distance: the cheap ones (no root, no division).
    #[inline]
    fn grades_but_edge(&self, i: usize) -> i8 {
        let params = self.params;
        let d2 = self.squared_centroid_distance(i);
        let centroid = if d2 <= self.squared_centroid.0 {
            1
        } else if d2 > self.squared_centroid.1 {
            -1
        } else {
            0
        };
        let below = (self.cloud.points[i][2] - self.top_z).max(0.0);
        centroid
            + grade(self.variance[i] as f64, params.variance_a, params.variance_c)
            + self.terms.angle_grade[i]
            + grade(below as f64, params.depth_below_top_a, params.depth_below_top_c)
            + self.area_grade
    }

    /// Whether pixel `i`'s tie-break metric is no smaller than `bound`'s (whose squared centroid
    /// distance is `bound_d2`), without computing its root: then, at the bound's score, `i` is not
    /// better than it. The centroid distance compares by its square (the root and the rounding to
    /// f32 are monotone); the other two metrics are the stored floats themselves.
    #[inline]
    fn tie_no_smaller(&self, i: usize, bound: &PixelScore, bound_d2: f64) -> bool {
        match self.params.tie_break {
            TieBreak::CentroidDistance => self.squared_centroid_distance(i) >= bound_d2,
            TieBreak::NormalVariance => self.variance[i].total_cmp(&bound.normal_variance) != Ordering::Less,
            TieBreak::ApproachAngle => self.terms.angle[i].total_cmp(&bound.approach_angle) != Ordering::Less,
        }
    }

    /// The grade of an edge distance (larger is better: the negated distance against the negated
    /// thresholds).
    #[inline]
    fn edge_grade(&self, edge: f32) -> i8 {
        grade(-edge as f64, -self.params.edge_distance_a, -self.params.edge_distance_c)
    }

    #[inline]
    fn score(&self, index: u32, edge: f32) -> PixelScore {
        let i = index as usize;
        let p = self.cloud.points[i];
        let dist = self.squared_centroid_distance(i).sqrt();
        let below = (p[2] - self.top_z).max(0.0);
        PixelScore {
            index,
            score: self.grades_but_edge(i) + self.edge_grade(edge),
            centroid_distance: dist as f32,
            normal_variance: self.variance[i],
            approach_angle: self.terms.angle[i],
            depth_below_top: below,
            edge_distance: edge,
        }
    }
}

/// The pixels the interference walk would try, without grading a whole large region into memory:
/// the same list as [`score_region`] followed by keeping the pixels whose approach angle is at most
/// `max_angle`, the best `keep` of them by [`better`] (a total order, so they are unique), best first.
/// `edge(i)` is the edge distance of working pixel `i` (as in `score_region`'s slice).
///
/// A flat floor is one region of a whole frame: this keeps at most `2 keep` scores at a time (a
/// selection when the buffer fills), and skips a pixel no better than the worst kept one.
///
/// Once the bound exists, a pixel is first graded on the cheap metrics alone (the centroid distance
/// by its square, see [`sqrt_bound`]; the approach angle read from `terms`): when even an A on the
/// edge distance would leave its score below the bound's, it cannot be among the best, and neither
/// its edge distance nor its metrics' values are computed. On a floor filling the frame nearly every
/// pixel is settled so.
#[allow(clippy::too_many_arguments)] // the inputs of `score_region` and the walk's two limits
pub(super) fn best_of_region(
    cloud: &Cloud,
    variance: &[f32],
    terms: &PixelTerms,
    edge: impl Fn(usize) -> f32,
    region: &Region,
    top_z: f32,
    params: &SuctionParams,
    max_angle: f64,
    keep: usize,
) -> Vec<PixelScore> {
    if keep == 0 {
        return Vec::new();
    }
    let tie = params.tie_break;
    let grader = Grader::new(cloud, variance, terms, region, top_z, params);
    let mut kept: Vec<PixelScore> = Vec::with_capacity((2 * keep).min(region.pixels.len()));
    // The worst of the best `keep` seen so far (once there were that many): a pixel not better than
    // it can never be among the best.
    let mut bound: Option<PixelScore> = None;
    // The bound's squared centroid distance, for `Grader::tie_no_smaller`.
    let mut bound_d2 = 0.0;
    debug_assert!(region.pixels.windows(2).all(|p| p[0] < p[1]), "a region's pixels in raster order");
    for &index in &region.pixels {
        let i = index as usize;
        if (terms.angle[i] as f64) > max_angle {
            continue;
        }
        let e = match bound {
            Some(b) => {
                // A lower score is worse whatever the tie-break: settled without the metrics. At
                // the bound's score, so is a tie-break metric no smaller than the bound's: the
                // pixels come in raster order, so `i` comes after the bound's pixel and loses a full
                // tie on the index.
                let partial = grader.grades_but_edge(i);
                if partial + 1 < b.score {
                    continue;
                }
                let no_better_tie = grader.tie_no_smaller(i, &b, bound_d2);
                if partial + 1 == b.score && no_better_tie {
                    continue;
                }
                let e = edge(i);
                let score = partial + grader.edge_grade(e);
                if score < b.score || (score == b.score && no_better_tie) {
                    continue;
                }
                e
            }
            None => edge(i),
        };
        let s = grader.score(index, e);
        if bound.is_some_and(|b| better(&s, &b, tie) != Ordering::Less) {
            continue;
        }
        kept.push(s);
        if kept.len() == 2 * keep {
            kept.select_nth_unstable_by(keep - 1, |a, b| better(a, b, tie));
            kept.truncate(keep);
            bound = Some(kept[keep - 1]);
            bound_d2 = grader.squared_centroid_distance(kept[keep - 1].index as usize);
        }
    }
    if kept.len() > keep {
        kept.select_nth_unstable_by(keep - 1, |a, b| better(a, b, tie));
        kept.truncate(keep);
    }
    kept.sort_unstable_by(|a, b| better(a, b, tie));
    kept
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn the_best_of_a_region_are_those_of_the_full_grading(
            (w, h) in (1usize..30, 1usize..20),
            seed in any::<u64>(),
            keep in 1usize..40,
            max_angle in 0.0f64..1.0,
            tie in 0usize..3,
        ) {
            use crate::depth::{DepthMap, Intrinsics};
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let mut unit = move || (next() % 1000) as f32 / 1000.0;
            let n = w * h;
            // Coarse values, so that scores and tie-break metrics tie often and the index decides.
            let depth: Vec<f32> = (0..n).map(|_| 0.7 + (unit() * 4.0).floor() * 0.01).collect();
            let k = Intrinsics::new(w, h, 570.0, 570.0, w as f64 / 2.0, h as f64 / 2.0).unwrap();
            let cloud = Cloud::full(&DepthMap::new(w, h, depth).unwrap(), &k);
            let normals: Vec<[f32; 3]> = (0..n)
                .map(|_| {
                    let t = (unit() * 5.0).floor() * 0.15;
                    [t.sin(), 0.0, t.cos()]
                })
                .collect();
            let variance: Vec<f32> = (0..n).map(|_| (unit() * 3.0).floor() * 0.002).collect();
            let edge: Vec<f32> = (0..n).map(|_| (unit() * 4.0).floor() * 0.004).collect();
            let pixels: Vec<u32> = (0..n as u32).filter(|_| next() % 4 != 0).collect();
            let region = Region { label: 1, pixels, area: 0.002, centroid: [0.0, 0.0, 0.72] };
            let tie_break = [TieBreak::CentroidDistance, TieBreak::NormalVariance, TieBreak::ApproachAngle][tie];
            let params = SuctionParams { tie_break, ..Default::default() };
            let top = 0.7;
            // The slow obvious way: grade everything, filter, sort, take the first `keep`.
            let mut slow = score_region(&cloud, &normals, &variance, &edge, &region, top, &params);
            slow.retain(|s| (s.approach_angle as f64) <= max_angle);
            slow.sort_by(|a, b| better(a, b, tie_break));
            slow.truncate(keep);
            let terms = PixelTerms::of(&cloud, &normals, &vec![true; n], &params);
            let fast =
                best_of_region(&cloud, &variance, &terms, |i| edge[i], &region, top, &params, max_angle, keep);
            prop_assert_eq!(fast, slow);
        }
    }

    proptest! {
        // The grades read off the square are those of the root, also at the thresholds' own squares
        // and their neighbouring floats.
        #[test]
        fn squares_against_the_sqrt_bound_compare_as_their_roots(a in 0.0f64..0.2, s in 0.0f64..0.05, ulps in -3i64..4) {
            let near = f64::from_bits(((a * a).to_bits() as i64 + ulps).max(0) as u64);
            for s in [s, near, a * a] {
                prop_assert_eq!(s.sqrt() <= a, s <= sqrt_bound(a), "s {} a {}", s, a);
                prop_assert_eq!(s.sqrt() > a, s > sqrt_bound(a), "s {} a {}", s, a);
            }
        }
    }

    #[test]
    fn the_sqrt_bound_of_edge_values() {
        assert_eq!(sqrt_bound(-1.0), f64::NEG_INFINITY);
        assert_eq!(sqrt_bound(0.0), 0.0);
        assert_eq!(sqrt_bound(f64::INFINITY), f64::INFINITY);
        let b = sqrt_bound(0.01);
        assert!(b.sqrt() <= 0.01 && f64::from_bits(b.to_bits() + 1).sqrt() > 0.01);
    }

    #[test]
    fn grades_count_a_minus_c_and_order_breaks_ties_by_the_chosen_metric() {
        assert_eq!(grade(0.5, 1.0, 2.0), 1);
        assert_eq!(grade(1.0, 1.0, 2.0), 1);
        assert_eq!(grade(1.5, 1.0, 2.0), 0);
        assert_eq!(grade(2.5, 1.0, 2.0), -1);
        let a = PixelScore {
            index: 0,
            score: 2,
            centroid_distance: 0.02,
            normal_variance: 1e-4,
            approach_angle: 0.1,
            depth_below_top: 0.0,
            edge_distance: 0.01,
        };
        let b = PixelScore { index: 1, centroid_distance: 0.01, normal_variance: 1e-3, approach_angle: 0.2, ..a };
        let c = PixelScore { index: 2, score: 3, ..b };
        assert_eq!(better(&c, &a, TieBreak::NormalVariance), Ordering::Less, "higher score first");
        assert_eq!(better(&a, &b, TieBreak::CentroidDistance), Ordering::Greater);
        assert_eq!(better(&a, &b, TieBreak::NormalVariance), Ordering::Less);
        assert_eq!(better(&a, &b, TieBreak::ApproachAngle), Ordering::Less);
    }

    #[test]
    fn the_region_area_grade_counts_once_for_every_pixel_of_the_region() {
        use crate::depth::{DepthMap, Intrinsics};
        // A plane facing the camera at 0.8 m: every other metric is grade A at the region's centre.
        let k = Intrinsics::new(9, 9, 570.0, 570.0, 4.0, 4.0).unwrap();
        let cloud = Cloud::full(&DepthMap::new(9, 9, vec![0.8; 81]).unwrap(), &k);
        let normals = vec![[0.0f32, 0.0, 1.0]; 81];
        let (variance, edge) = (vec![0.0f32; 81], vec![1.0f32; 81]);
        let centre = 4 * 9 + 4;
        let p = cloud.points[centre];
        let params = SuctionParams::default();
        let score_with_area = |area: f64| {
            let region = Region {
                label: 1,
                pixels: vec![centre as u32],
                area,
                centroid: [p[0] as f64, p[1] as f64, p[2] as f64],
            };
            score_region(&cloud, &normals, &variance, &edge, &region, p[2], &params)[0].score
        };
        assert_eq!(score_with_area(params.region_area_a), 6, "at least the A area: grade A");
        assert_eq!(score_with_area(params.region_area_c), 5, "between the thresholds: grade B");
        assert_eq!(score_with_area(params.region_area_c * 0.99), 4, "below the C area: grade C");
    }
}
