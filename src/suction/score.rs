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
use super::working::Cloud;

/// The metrics and grade score of one pixel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PixelScore {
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
    pub fn tie_metric(&self, tie: TieBreak) -> f32 {
        match tie {
            TieBreak::CentroidDistance => self.centroid_distance,
            TieBreak::NormalVariance => self.normal_variance,
            TieBreak::ApproachAngle => self.approach_angle,
        }
    }
}

/// Best first: higher score, then smaller tie-break metric, then smaller index.
#[inline]
pub fn better(a: &PixelScore, b: &PixelScore, tie: TieBreak) -> Ordering {
    b.score.cmp(&a.score).then(a.tie_metric(tie).total_cmp(&b.tie_metric(tie))).then(a.index.cmp(&b.index))
}

/// +1 for grade A, -1 for grade C, 0 for B.
#[inline]
fn grade(x: f64, a: f64, c: f64) -> i8 {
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
pub fn pile_top(cloud: &Cloud, regions: &[Region]) -> Option<f32> {
    regions.iter().flat_map(|r| r.pixels.iter()).map(|&i| cloud.points[i as usize][2]).reduce(f32::min)
}

/// The approach angle (radians) of a unit approach vector: its angle to the camera's +z axis.
#[inline]
pub fn approach_angle(approach: [f32; 3]) -> f64 {
    (approach[2] as f64).clamp(-1.0, 1.0).acos()
}

/// Metrics and grade scores of every pixel of `region`; `top_z` is the camera-axis coordinate (in the
/// cloud's frame) of the top of the pile, the nearest flat point of the frame.
pub fn score_region(
    cloud: &Cloud,
    normals: &[[f32; 3]],
    variance: &[f32],
    edge_distance: &[f32],
    region: &Region,
    top_z: f32,
    params: &SuctionParams,
) -> Vec<PixelScore> {
    let (a_ang, c_ang) = (params.approach_angle_a_deg.to_radians(), params.approach_angle_c_deg.to_radians());
    // Larger is better: the negated area against the negated thresholds.
    let area_grade = grade(-region.area, -params.region_area_a, -params.region_area_c);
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
            let score = grade(dist, params.centroid_distance_a, params.centroid_distance_c)
                + grade(var, params.variance_a, params.variance_c)
                + grade(angle, a_ang, c_ang)
                + grade(below as f64, params.depth_below_top_a, params.depth_below_top_c)
                // Larger is better: the negated distance against the negated thresholds.
                + grade(-edge as f64, -params.edge_distance_a, -params.edge_distance_c)
                + area_grade;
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

#[cfg(test)]
mod tests {
    use super::*;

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
