//! Connected-component labelling and the flat regions that survive the cup-area test.
//!
//! A region's area is the sum of its pixels' metric footprints: a pixel at depth `z` seen along a ray
//! at angle `alpha` to the optical axis, on a surface whose normal is at angle `beta` to the ray, covers
//! `z^2 cos(alpha) / (fx fy cos(beta))` square metres. Regions smaller than the cup's disc
//! (`pi r^2`) cannot seal and are dropped; the rest are renumbered 1.. keeping their order.

use super::terms::PixelTerms;
use super::working::Cloud;
use crate::depth::components::label_runs_4;

/// 4-connected components of `mask`, labelled 1.. in raster order of their first pixel (0 = off the
/// mask); returns the labels and how many there are.
pub(super) fn label_components(mask: &[bool], width: usize, height: usize) -> (Vec<u32>, u32) {
    label_runs_4(mask, width, height, true)
}

/// One flat region of the working image.
#[derive(Clone, Debug)]
pub(super) struct Region {
    /// Label (1..) in the renumbered label image.
    pub label: u32,
    /// Working-image indices of its pixels, in raster order.
    pub pixels: Vec<u32>,
    /// Metric area (square metres).
    pub area: f64,
    /// Area-weighted centroid of its points (camera frame minus the cloud's origin, metres).
    pub centroid: [f64; 3],
}

/// Metric area (m^2) seen by working pixel `index` on a surface with unit `approach`.
#[inline]
pub(super) fn pixel_area(cloud: &Cloud, index: usize, approach: [f32; 3]) -> f64 {
    let p = cloud.absolute(index);
    let range = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
    let cos_alpha = p[2] / range;
    let cos_beta = ((approach[0] as f64 * p[0] + approach[1] as f64 * p[1] + approach[2] as f64 * p[2]) / range).abs();
    // Grazing surfaces would blow up; they are never flat suction targets anyway.
    p[2] * p[2] * cos_alpha / (cloud.intrinsics.fx * cloud.intrinsics.fy * cos_beta.max(0.1))
}

/// Gathers the regions of `labels` (`count` labels) whose area is at least `min_area`, renumbers
/// `labels` in place (dropped regions become 0) and returns the regions in label order. Every
/// labelled pixel must be one `terms` were computed for (it reads their areas).
pub(super) fn regions(cloud: &Cloud, terms: &PixelTerms, labels: &mut [u32], count: u32, min_area: f64) -> Vec<Region> {
    // Sized first: a floor is one region of the whole frame, and growing its list by doubling
    // copied it over and over.
    let mut sizes = vec![0usize; count as usize + 1];
    for &l in labels.iter() {
        sizes[l as usize] += 1;
    }
    let mut all: Vec<Region> = (1..=count)
        .map(|l| Region { label: l, pixels: Vec::with_capacity(sizes[l as usize]), area: 0.0, centroid: [0.0; 3] })
        .collect();
    for (i, &l) in labels.iter().enumerate() {
        if l == 0 {
            continue;
        }
        let r = &mut all[l as usize - 1];
        let a = terms.area[i];
        let p = cloud.points[i];
        r.pixels.push(i as u32);
        r.area += a;
        for (c, x) in r.centroid.iter_mut().zip(p) {
            *c += a * x as f64;
        }
    }
    let mut renumber = vec![0u32; count as usize + 1];
    let mut kept = Vec::new();
    for mut r in all {
        if r.pixels.is_empty() || r.area < min_area {
            continue;
        }
        for k in 0..3 {
            r.centroid[k] /= r.area;
        }
        let new = kept.len() as u32 + 1;
        renumber[r.label as usize] = new;
        r.label = new;
        kept.push(r);
    }
    // Kept regions keep their relative order.
    for l in labels.iter_mut() {
        *l = renumber[*l as usize];
    }
    kept
}
