//! The suction estimator of the paper (section 4): flat areas from the variance of local surface
//! normals, split by a watershed, graded per pixel, checked for interference with the hand, ranked.
//!
//! Stages, one module each, all on a [`working::Cloud`] (the objects' bounding box plus a margin,
//! block-averaged to about `working_resolution` metres per pixel):
//!
//! 1. [`normals`]: least-squares plane fits over metric windows via integral images of point moments;
//! 2. [`flatness`]: normal variance `1 - |mean n|^2` via integral images; flat mask = variance below
//!    the threshold on object pixels. Two levels: stages 2 to 5 run at the strict threshold
//!    (`strict_variance_threshold`) and at the regular one; the strict level's candidates rank
//!    first, and the regular level's follow where their regions hold none of the strict level's
//!    candidates (a seam across a face, such as a hinge opened almost flat, can stay flat at the
//!    regular level, and the centroid grade would put the cup on it). The regular threshold and the
//!    seal tolerance are floored at what the frame's own depth noise gives a plane (`noise.rs`);
//! 3. [`watershed`] + `segment.rs`: connected flat areas, split at necks by a distance-transform marker
//!    watershed (small enclosed dropout holes filled first, so a hole does not split a face), specks
//!    under 2 x 2 working pixels dropped, and at the strict level regions smaller than one variance
//!    window (under noise those are where the noise happened to be low, not a face's core);
//! 4. `score.rs`: per-pixel grades A / B / C of distance to centroid, normal variance, approach angle,
//!    depth below the top of the pile, distance inside the flat area and the flat area's size,
//!    score = #A - #C;
//! 5. `interference.rs`: each region's pixels best first until the cup seals and the tool body is free;
//! 6. `rank.rs`: the regions' candidates by score, then the tie-break metric.
//!
//! Holes (NaN) are excluded from every sum and never produce a normal, a flat pixel or a grasp.

// The stages are private, except the four that tests/integration/suction_scenes.rs checks against
// naive versions (its property tests): users call `detect` with `SuctionParams`.
mod bands;
pub mod flatness;
mod integral;
mod interference;
mod noise;
pub mod normals;
mod params;
mod rank;
mod score;
mod segment;
mod terms;
pub mod watershed;
pub mod working;

use std::time::{Duration, Instant};

use rayon::prelude::*;

use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::Result;
use crate::grasp::SuctionGrasp;
use crate::params::Tunable;
use crate::stopwatch::Stopwatch;

pub use params::{SuctionParams, TieBreak};

use interference::ToolEnvelope;
use normals::Window;
use terms::PixelTerms;
use working::Cloud;

/// What [`detect`] found, with the intermediate images for debugging and overlays.
#[derive(Clone, Debug)]
pub struct SuctionDetection {
    /// Ranked grasps (rank 1 = best), at most one per flat region.
    pub grasps: Vec<SuctionGrasp>,
    /// Region label per pixel of the input image (row-major, `width x height`), 0 = none. Only object
    /// pixels with a reading carry a label; `SuctionGrasp::region` refers to these labels.
    pub regions: Vec<u32>,
    /// Input image width.
    pub width: usize,
    /// Input image height.
    pub height: usize,
    /// Debug: where the working image lies in the input and its resolution.
    pub working: WorkingFrame,
    /// Debug: flat mask of the working image (row-major `working.width x working.height`).
    pub flat: Vec<bool>,
    /// Debug: normal variance of the working image's object pixels (`NaN` = undefined, and off the
    /// object pixels, where it is not needed).
    pub variance: Vec<f32>,
    /// Debug: number of regions after the watershed and the cup-area test (some may have no grasp).
    pub region_count: usize,
    /// Debug: poses refused by the interference check over all regions.
    pub refused_poses: usize,
    /// Debug: the depth noise measured in the working image (m, standard deviation per working
    /// pixel; None when too few object pixels); see [`SuctionParams::noise_floor_share`].
    pub depth_noise: Option<f64>,
    /// Debug: the normal variance that noise alone gives a plane here (0 = off or no estimate): the
    /// regular level's threshold is not below it (the strict level's is not floored).
    pub variance_floor: f64,
    /// Debug: wall time of each stage of this call.
    pub timings: StageTimings,
}

/// Wall time of each stage of one [`detect`] call, for profiling (a few clock reads per call).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimings {
    /// Validation, output allocation, object bounding box, median depth (input resolution).
    pub setup: Duration,
    /// Block averaging of the crop into the working cloud.
    pub cloud: Duration,
    /// Plane-fit normals.
    pub normals: Duration,
    /// Normal variance.
    pub flatness: Duration,
    /// Flat masks, watershed split and region gathering (of both flatness levels when both ran: the
    /// sum of the two levels' times, which run side by side, so it can exceed their wall time), and
    /// before them the per-pixel areas and approach angles both levels read.
    pub segment: Duration,
    /// Grade scores and the interference walk of every region (of both levels when both ran, summed
    /// the same way).
    pub walk: Duration,
    /// Ranking and the input-resolution region labels.
    pub output: Duration,
}

impl StageTimings {
    /// The stages in pipeline order, with their names.
    pub fn named(&self) -> [(&'static str, Duration); 7] {
        [
            ("setup", self.setup),
            ("cloud", self.cloud),
            ("normals", self.normals),
            ("flatness", self.flatness),
            ("segment", self.segment),
            ("walk", self.walk),
            ("output", self.output),
        ]
    }
}

/// The working frame: the working image's placement (the two-finger estimator's is
/// [`crate::two_finger::WorkingFrame`]). Working pixel (i, j) averages the input pixels
/// `[u0 + i scale, u0 + (i + 1) scale) x [v0 + j scale, v0 + (j + 1) scale)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WorkingFrame {
    /// Block side in input pixels.
    pub scale: usize,
    /// Input column of the working image's left edge.
    pub u0: usize,
    /// Input row of the working image's top edge.
    pub v0: usize,
    /// Working image width.
    pub width: usize,
    /// Working image height.
    pub height: usize,
}

impl SuctionDetection {
    fn empty(width: usize, height: usize) -> Self {
        SuctionDetection {
            grasps: Vec::new(),
            regions: vec![0; width * height],
            width,
            height,
            working: WorkingFrame::default(),
            flat: Vec::new(),
            variance: Vec::new(),
            region_count: 0,
            refused_poses: 0,
            depth_noise: None,
            variance_floor: 0.0,
            timings: StageTimings::default(),
        }
    }
}

/// Finds suction grasps in `depth` (the full map: neighbouring geometry matters for interference).
///
/// `objects` says which pixels are objects (from the workspace); None = every pixel with a reading.
/// Regions and grasps lie only on object pixels. Only the objects' bounding box plus a margin (the
/// windows and the tool's reach, at the objects' median depth) is processed.
///
/// Errors: invalid `params` (naming the key), intrinsics or mask of another size than `depth`.
///
/// The flat top of a 60 x 100 mm box, 40 mm tall, on a floor 0.8 m below the camera, is taken near
/// its middle, approached along the camera axis:
///
/// ```
/// use grasptune::depth::{DepthMap, Intrinsics, Mask};
/// use grasptune::suction::{detect, SuctionParams};
///
/// let k = Intrinsics::new(640, 480, 600.0, 600.0, 319.5, 239.5)?;
/// let mut z = vec![0.8f32; 640 * 480];
/// for v in 200..279 {
///     for u in 296..343 {
///         z[v * 640 + u] = 0.76;
///     }
/// }
/// let depth = DepthMap::new(640, 480, z)?;
/// let objects = Mask::new(640, 480, depth.data().iter().map(|&z| z < 0.795).collect())?;
/// let found = detect(&depth, &k, Some(&objects), &SuctionParams::default())?;
/// let best = &found.grasps[0];
/// assert!((best.position[2] - 0.76).abs() < 0.002, "on the top face: {best:?}");
/// assert!(best.position[0].abs() < 0.015 && best.position[1].abs() < 0.03, "near its middle");
/// assert!(best.approach[2] > 0.99, "along the camera axis");
/// # Ok::<(), grasptune::Error>(())
/// ```
pub fn detect(
    depth: &DepthMap,
    intrinsics: &Intrinsics,
    objects: Option<&Mask>,
    params: &SuctionParams,
) -> Result<SuctionDetection> {
    let mut watch = Stopwatch::start();
    params.validate()?;
    intrinsics.validate()?;
    let (w, h) = (depth.width(), depth.height());
    intrinsics.check_size(w, h)?;
    if let Some(m) = objects {
        m.check_size(w, h, "object mask vs depth image")?;
    }
    let mut out = SuctionDetection::empty(w, h);
    let Some(bbox) = working::object_bbox(depth, objects) else { return Ok(out) };
    let Some(z_ref) = working::median_object_depth(depth, objects, bbox) else { return Ok(out) };

    let scale = working::block_scale(params.working_resolution, z_ref, intrinsics);
    let margin_m = params.normal_window.max(params.variance_window)
        + params.hand.cup_radius.max(params.hand.shaft_radius)
        + params.hand.tool_length() * params.max_approach_angle_deg.to_radians().sin();
    let margin = intrinsics.metres_to_pixels(margin_m, z_ref).ceil() as usize;
    let crop = working::grow(bbox, margin, w, h);
    out.timings.setup = watch.lap();
    let cloud = Cloud::from_crop(depth, intrinsics, objects, crop, scale);
    let focal = cloud.focal();
    out.timings.cloud = watch.lap();

    // Flat pixels, regions and grasps are object pixels: the per-pixel stages run on the objects'
    // box plus their windows, not on the margin kept around it for the tool's interference.
    let objects_rect = working::object_rect(&cloud).unwrap_or((0, 0, 0, 0));
    let (normal_window, variance_window) =
        (Window::Metric { side: params.normal_window, focal }, Window::Metric { side: params.variance_window, focal });
    let normals_rect =
        working::grow(objects_rect, variance_window.max_half(&cloud, objects_rect), cloud.width, cloud.height);
    let normals = normals::estimate_in(&cloud, normal_window, normals_rect);
    out.timings.normals = watch.lap();
    let variance = flatness::normal_variance_in(&cloud, &normals, variance_window, objects_rect);
    out.timings.flatness = watch.lap();
    // The regular level's threshold and the seal tolerance lie no lower than what the frame's own
    // noise gives a plane (noise.rs).
    out.depth_noise = noise::depth_noise(&cloud, objects_rect);
    let (normal_half, variance_half) = (normal_window.half_at(z_ref as f32), variance_window.half_at(z_ref as f32));
    out.variance_floor = out.depth_noise.map_or(0.0, |sigma| {
        noise::variance_floor(sigma, z_ref / focal, normal_half, variance_half, params.noise_floor_share)
    });
    let seal_tolerance = params
        .seal_tolerance
        .max(out.depth_noise.map_or(0.0, |sigma| noise::seal_floor(sigma, params.noise_floor_share)));
    let regular = params.variance_threshold.max(out.variance_floor);
    // The strict level is not floored. At its default it sits below the simulated sensor's floor
    // already (0.002 against about 0.0043 there): a preference that ranks the cores of the
    // flattest faces first, which splits a hinge at its seam and keeps cups off plastic grooves
    // because noise breaks those first. Floored too, it cost 9 % of the plastic parts removed (and
    // gave 24 % more hinges) on the development piles (docs/measurements.md, 2026-12-22, "noise
    // floor"). Where noise hides every face from it, nothing seals there and the regular level
    // runs alone.
    let strict = params.strict_variance_threshold;
    // The strict level first; the regular level's regions follow where they hold none of the strict
    // level's candidates (in a noisy frame little is flat at the strict level, and a robot that
    // misses its first pick wants the rest of the bin's faces as fallbacks).
    // The regular level's flat pixels hold the strict level's (a lower threshold on the same
    // variances): their areas and approach angles are computed once, here, for both.
    let regular_flat = flatness::flat_mask(&cloud, &variance, regular);
    let terms = PixelTerms::of(&cloud, &normals, &regular_flat, params);
    let shared = watch.lap();
    let surface = Surface {
        cloud: &cloud,
        normals: &normals,
        variance: &variance,
        terms: &terms,
        objects_rect,
        z_ref,
        seal_tolerance,
        variance_half,
    };
    // The two levels share only read-only inputs: they run side by side (the watershed within a
    // level is sequential, so this is what overlaps the segmentation of the two).
    let (strict_level, regular_level) = rayon::join(
        || {
            (strict > 0.0 && strict < regular)
                .then(|| flat_level(&surface, flatness::flat_mask(&cloud, &variance, strict), 0, params))
        },
        || flat_level(&surface, regular_flat, 1, params),
    );
    let level = match strict_level {
        Some(strict) => strict.followed_by(regular_level),
        None => regular_level,
    };
    let FlatLevel { flat, labels, region_count, refused, candidates, segment, walk } = level;
    out.refused_poses = refused;
    out.region_count = region_count;
    (out.timings.segment, out.timings.walk) = (shared + segment, walk);
    watch.lap(); // Restart the clock: the levels timed their own stages.
    out.grasps = rank::rank(&cloud, &normals, candidates, params.tie_break, params.min_separation);
    write_input_labels(&mut out.regions, depth, objects, &cloud, &labels, crop);
    out.working =
        WorkingFrame { scale: cloud.scale, u0: cloud.u0, v0: cloud.v0, width: cloud.width, height: cloud.height };
    out.flat = flat;
    out.variance = variance;
    out.timings.output = watch.lap();
    Ok(out)
}

/// The regions of one flatness level and the candidate each yields (stages 2 to 5).
struct FlatLevel {
    /// Flat mask of the working image.
    flat: Vec<bool>,
    /// Region label per working pixel (0 = none).
    labels: Vec<u32>,
    /// Regions after the watershed and the cup-area test.
    region_count: usize,
    /// Poses refused by the interference check over all regions.
    refused: usize,
    /// The first free pose of each region that has one.
    candidates: Vec<rank::RegionCandidate>,
    /// Wall time of the flat mask, the watershed and the regions.
    segment: Duration,
    /// Wall time of the grades and the interference walk.
    walk: Duration,
}

impl FlatLevel {
    /// This (strict) level's regions and candidates, then those of the `regular` level's regions that
    /// hold none of this level's candidates (else the same face found again), relabelled after this
    /// level's labels. The flat mask is the regular level's (it holds the strict one's). With no
    /// candidate at this level, the regular level alone.
    fn followed_by(mut self, mut regular: FlatLevel) -> FlatLevel {
        if self.candidates.is_empty() {
            // Nothing sealed at the strict level: the regular level alone, labels and all.
            regular.add_costs_of(&self);
            return regular;
        }
        self.add_costs_of(&regular);
        // Labels run 1..=region_count at each level (`segment::regions` renumbers them).
        let offset = self.region_count as u32;
        let mut sealed = vec![false; self.region_count + 1];
        for c in &self.candidates {
            sealed[c.region as usize] = true;
        }
        let mut covered = vec![false; regular.region_count + 1];
        for (&r, &s) in regular.labels.iter().zip(&self.labels) {
            if r != 0 && sealed[s as usize] {
                covered[r as usize] = true;
            }
        }
        for (s, &r) in self.labels.iter_mut().zip(&regular.labels) {
            if r != 0 && !covered[r as usize] {
                *s = offset + r;
            }
        }
        self.region_count += covered[1..].iter().filter(|&&c| !c).count();
        let candidates = regular.candidates.into_iter().filter(|c| !covered[c.region as usize]);
        self.candidates.extend(candidates.map(|c| rank::RegionCandidate { region: offset + c.region, ..c }));
        self.flat = regular.flat;
        self
    }

    /// Adds the refused poses and stage times of `other` (a level that ran but is not shown) to these.
    fn add_costs_of(&mut self, other: &FlatLevel) {
        self.refused += other.refused;
        self.segment += other.segment;
        self.walk += other.walk;
    }
}

/// What both flatness levels start from.
struct Surface<'a> {
    cloud: &'a Cloud,
    normals: &'a [[f32; 3]],
    variance: &'a [f32],
    /// The regular level's flat pixels' areas and approach angles.
    terms: &'a PixelTerms,
    /// The objects' box in the working image.
    objects_rect: working::Rect,
    /// The objects' median depth (m).
    z_ref: f64,
    /// The seal tolerance in force: the config's, or the frame's noise floor where that is larger.
    seal_tolerance: f64,
    /// The variance window's half-size at `z_ref` (working pixels).
    variance_half: usize,
}

/// Watershed regions of the `flat` mask (the flat mask at one level's threshold: its pixels lie
/// among those `surface.terms` cover), grades and the interference walk (candidates tagged with
/// flatness `level`).
fn flat_level(surface: &Surface, flat: Vec<bool>, level: u8, params: &SuctionParams) -> FlatLevel {
    let Surface { cloud, normals, variance, terms, objects_rect, z_ref, seal_tolerance, variance_half } = *surface;
    let start = Instant::now();
    let focal = cloud.focal();
    let erosion = params.erosion_depth;
    // Hole size in working pixels at the objects' median depth (a working pixel spans z / focal).
    let pixel_side = z_ref / focal;
    let max_hole = (params.hole_fill_area / (pixel_side * pixel_side)).floor() as usize;
    let split = watershed::split_within(&flat, cloud.width, cloud.height, objects_rect, max_hole, |i, d_px| {
        d_px * cloud.depth[i] as f64 / focal > erosion
    });
    let (mut labels, count) = (split.labels, split.count);
    // Metric distance to the edge of the (hole-filled) flat area, for the edge-distance grade: only
    // the graded pixels need it.
    let squared_distance = &split.squared_distance;
    let edge_distance = |i: usize| {
        let d2 = squared_distance[i];
        if d2 == 0 {
            0.0
        } else {
            ((d2 as f64).sqrt() * cloud.depth[i] as f64 / focal) as f32
        }
    };
    // The flat mask already holds only the cup-centre positions whose windows are flat: asking a
    // region to cover a whole cup's area as well counted the cup's footprint twice and dropped every
    // face 20-30 mm wide (hinge leaves, flat cables), leaving clearing episodes with no grasp on most
    // of a hinge bin. Only specks of noise (under 2 x 2 working pixels) are dropped here; whether
    // the cup fits is the pose check's call.
    let speck = 4.0 * params.working_resolution * params.working_resolution;
    let min_area = if level == 0 {
        // A strict region must also span one variance window. Neighbouring pixels' variances share
        // most of their window's depths, so a region inside one window's footprint is a single draw
        // of the noise: where it happened to be low, not the core of a face. Under a noisier sensor
        // than the threshold was set for (a D435 at 0.8 m: about 2 % of a plane's pixels stay under
        // it) such specks are all the strict level finds, each sealing and ranked before every
        // regular region, so that one face became a speck and the bin's floor outranked the box on it
        // (tests/integration/suction_scenes.rs, `a_40_by_100_mm_box_top`).
        let window_side = (2 * variance_half + 1) as f64 * pixel_side;
        speck.max(window_side * window_side)
    } else {
        speck
    };
    let regions = segment::regions(cloud, terms, &mut labels, count, min_area);
    let segmented = Instant::now();
    let hand = ToolEnvelope { seal_tolerance, ..ToolEnvelope::of(params) };
    let max_angle = params.max_approach_angle_deg.to_radians();
    let top_z = score::pile_top(cloud, &regions).unwrap_or(0.0);
    let walks: Vec<(usize, Option<rank::RegionCandidate>)> = regions
        .par_iter()
        .map(|region| {
            // The walk tries at most `max_trials` pixels, best first: only those are kept.
            let scores = score::best_of_region(
                cloud,
                variance,
                terms,
                edge_distance,
                region,
                top_z,
                params,
                max_angle,
                params.max_trials,
            );
            let walk =
                interference::first_free(cloud, normals, scores, &hand, params.tie_break, params.max_trials, max_angle);
            (walk.refused, walk.found.map(|p| rank::candidate(region, p, level)))
        })
        .collect();
    let refused = walks.iter().map(|w| w.0).sum();
    let candidates = walks.into_iter().filter_map(|w| w.1).collect();
    let (segment, walk) = (segmented - start, segmented.elapsed());
    FlatLevel { flat, labels, region_count: regions.len(), refused, candidates, segment, walk }
}

/// Spreads the working labels to the input pixels of their blocks that are objects with a reading.
fn write_input_labels(
    regions: &mut [u32],
    depth: &DepthMap,
    objects: Option<&Mask>,
    cloud: &Cloud,
    labels: &[u32],
    crop: working::Rect,
) {
    let (u0, v0, u1, v1) = crop;
    let w = depth.width();
    let s = cloud.scale;
    regions[v0 * w..v1 * w].par_chunks_mut(w).enumerate().for_each(|(dv, row)| {
        let v = v0 + dv;
        let j = dv / s;
        let src = depth.row(v);
        let mask = objects.map(|m| &m.data()[v * w..(v + 1) * w]);
        let labels_row = &labels[j * cloud.width..(j + 1) * cloud.width];
        // Per working pixel, so that the (many) unlabelled blocks cost one test each.
        for (i, &l) in labels_row.iter().enumerate() {
            if l == 0 {
                continue;
            }
            for u in u0 + i * s..(u0 + (i + 1) * s).min(u1) {
                if !src[u].is_nan() && mask.is_none_or(|m| m[u]) {
                    row[u] = l;
                }
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn input_labels_match_a_per_input_pixel_lookup(
            (w, h) in (1usize..60, 1usize..20),
            seed in any::<u64>(),
            scale in 1usize..5,
            crop in (0usize..60, 0usize..20, 0usize..60, 0usize..20),
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let depth: Vec<f32> = (0..w * h).map(|_| if next() % 4 == 0 { f32::NAN } else { 1.0 }).collect();
            let depth = DepthMap::new(w, h, depth).unwrap();
            let mask = Mask::new(w, h, (0..w * h).map(|_| next() % 3 != 0).collect()).unwrap();
            let (a, b, c, d) = crop;
            let crop = ((a % w).min(c % w), (b % h).min(d % h), (a % w).max(c % w) + 1, (b % h).max(d % h) + 1);
            let k = Intrinsics::new(w, h, 50.0, 50.0, w as f64 / 2.0, h as f64 / 2.0).unwrap();
            let cloud = Cloud::from_crop(&depth, &k, Some(&mask), crop, scale);
            let labels: Vec<u32> = (0..cloud.width * cloud.height).map(|_| (next() % 3) as u32).collect();
            let mut fast = vec![0u32; w * h];
            write_input_labels(&mut fast, &depth, Some(&mask), &cloud, &labels, crop);
            let (u0, v0, u1, v1) = crop;
            for v in 0..h {
                for u in 0..w {
                    let inside = (u0..u1).contains(&u) && (v0..v1).contains(&v);
                    let l = if inside { labels[(v - v0) / scale * cloud.width + (u - u0) / scale] } else { 0 };
                    let expected = if l != 0 && !depth.at(u, v).is_nan() && mask.at(u, v) { l } else { 0 };
                    prop_assert_eq!(fast[v * w + u], expected, "pixel ({}, {})", u, v);
                }
            }
        }
    }
}
