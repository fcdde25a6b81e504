//! Priority ordering of the regions' candidates (paper section 4.4) and their output form.
//!
//! Candidates are ranked by flatness level (the strict level's first, see [`crate::suction`]), then by
//! grade score, then by the configured tie-break metric (smaller first), then by region label, so that
//! the order is total and reproducible.

use std::cmp::Ordering;

use super::params::TieBreak;
use super::score::PixelScore;
use super::segment::Region;
use super::working::Cloud;
use crate::grasp::SuctionGrasp;

/// One region's candidate: its best interference-free pixel.
#[derive(Clone, Copy, Debug)]
pub(super) struct RegionCandidate {
    /// The pixel and its metrics.
    pub pixel: PixelScore,
    /// The region's label.
    pub region: u32,
    /// The region's area (m^2).
    pub area: f64,
    /// The flatness level the region was found at: 0 = strict, 1 = regular.
    pub level: u8,
}

/// Best first: the strict level's, then higher score, then smaller tie-break metric, then smaller
/// region label.
pub(super) fn order(a: &RegionCandidate, b: &RegionCandidate, tie: TieBreak) -> Ordering {
    a.level
        .cmp(&b.level)
        .then(b.pixel.score.cmp(&a.pixel.score))
        .then(a.pixel.tie_metric(tie).total_cmp(&b.pixel.tie_metric(tie)))
        .then(a.region.cmp(&b.region))
}

/// Sorts `candidates` best first, drops each within `min_separation` of a better one
/// ([`crate::separation`]) and converts the rest to output grasps (input-image pixels, camera-frame
/// metres, rank 1 = best).
pub(super) fn rank(
    cloud: &Cloud,
    normals: &[[f32; 3]],
    mut candidates: Vec<RegionCandidate>,
    tie: TieBreak,
    min_separation: f64,
) -> Vec<SuctionGrasp> {
    candidates.sort_by(|a, b| order(a, b, tie));
    let kept =
        crate::separation::keep_separated(candidates, |c| cloud.absolute(c.pixel.index as usize), min_separation);
    kept.iter()
        .enumerate()
        .map(|(k, c)| {
            let i = c.pixel.index as usize;
            let (u, v) = cloud.input_pixel(i);
            let n = normals[i];
            SuctionGrasp {
                rank: k + 1,
                u,
                v,
                position: cloud.absolute(i),
                score: c.pixel.score as f64,
                approach: [n[0] as f64, n[1] as f64, n[2] as f64],
                region: c.region,
                area: c.area,
                centroid_distance: c.pixel.centroid_distance as f64,
                normal_variance: c.pixel.normal_variance as f64,
                approach_angle: c.pixel.approach_angle as f64,
                depth_below_top: c.pixel.depth_below_top as f64,
                edge_distance: c.pixel.edge_distance as f64,
                position_world: None,
                approach_world: None,
            }
        })
        .collect()
}

/// The candidate of `region` (found at flatness `level`) from its walk's pixel.
pub(super) fn candidate(region: &Region, pixel: PixelScore, level: u8) -> RegionCandidate {
    RegionCandidate { pixel, region: region.label, area: region.area, level }
}
