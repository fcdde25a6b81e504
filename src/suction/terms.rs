//! Per-pixel terms that do not depend on the flatness level or the region: each candidate pixel's
//! metric area (for the regions' areas and centroids, `segment.rs`) and its approach angle with that
//! angle's grade (`score.rs`). Both levels used to compute them for every pixel of every region, one
//! level per thread: a floor filling the frame paid two area sums and two `acos` per pixel, in
//! series within each level. Here they are computed once per frame, rows in parallel, with the same
//! operations (so the same floats) as the per-level code had.

use rayon::prelude::*;

use super::params::SuctionParams;
use super::score::{approach_angle, grade};
use super::segment::pixel_area;
use super::working::Cloud;

/// The level-independent terms of the pixels of a flat mask (the regular level's: it holds the
/// strict level's), row-major over the working image. Off the mask the entries are 0 and never read.
pub(super) struct PixelTerms {
    /// Metric area of the pixel ([`pixel_area`] with its own normal), m^2.
    pub area: Vec<f64>,
    /// Approach angle ([`approach_angle`]) rounded to f32, as `PixelScore` holds it.
    pub angle: Vec<f32>,
    /// Grade of the approach angle (computed in f64, as before the rounding) against
    /// `approach_angle_a_deg` / `approach_angle_c_deg`.
    pub angle_grade: Vec<i8>,
}

impl PixelTerms {
    /// The terms of the pixels where `mask` is set.
    pub(super) fn of(cloud: &Cloud, normals: &[[f32; 3]], mask: &[bool], params: &SuctionParams) -> PixelTerms {
        let n = cloud.width * cloud.height;
        let (a, c) = (params.approach_angle_a_deg.to_radians(), params.approach_angle_c_deg.to_radians());
        let (mut area, mut angle, mut angle_grade) = (vec![0.0; n], vec![0.0f32; n], vec![0i8; n]);
        let w = cloud.width.max(1);
        area.par_chunks_mut(w).zip(angle.par_chunks_mut(w)).zip(angle_grade.par_chunks_mut(w)).enumerate().for_each(
            |(j, ((area, angle), angle_grade))| {
                for k in 0..area.len() {
                    let i = j * w + k;
                    if !mask[i] {
                        continue;
                    }
                    area[k] = pixel_area(cloud, i, normals[i]);
                    let t = approach_angle(normals[i]);
                    angle[k] = t as f32;
                    angle_grade[k] = grade(t, a, c);
                }
            },
        );
        PixelTerms { area, angle, angle_grade }
    }
}
