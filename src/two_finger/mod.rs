//! The two-finger estimator of the paper (section 3): one-finger insertion candidates, pairing,
//! merging and priority ordering, searched over rotated copies of the depth map.
//!
//! Pipeline of [`detect`]:
//! 1. **Workspace.** The objects (`objects` mask, or every pixel with a reading) give a bounding box;
//!    it is grown by the farthest a finger can reach beside an object (half the widest opening, the
//!    finger thickness and half its width, the edge search distances) and only that ROI is processed.
//!    The full depth map is used inside it: floor and background are real geometry that fingers
//!    collide with and that edges end on.
//! 2. **Working grid** (`pool.rs`). The ROI is min-pooled by the (real) factor that makes one sample
//!    `working_resolution` metres at the objects' median depth (factor 1 when a pixel is already
//!    coarser). Nearest reading per block: obstacles never vanish. The cost then follows the
//!    objects' size in metres, not the sensor's pixel count.
//! 3. **Per direction** `k * angle_step` in [0, 180), in parallel (`angle.rs`): rotate the grid (`rotate.rs`)
//!    (nearest neighbour: holes and discontinuities stay sharp) so the closing line is +x; horizontal
//!    depth differences give left-finger edges (far -> near) and right-finger edges (near -> far) with
//!    their settled top and bottom (`edges.rs`); an edge is an insertion candidate when its near side
//!    is an object, it is at least `min_convex_height` tall, and a finger lowered to
//!    `z_top + insertion_depth` beside it hits no reading (a sliding min over the finger's rows,
//!    `window.rs`, leaves a short walk along the row per edge, `insertion.rs`); its contact edge's
//!    linearity over the finger width is measured, and an edge more oblique to the closing line than
//!    `max_contact_angle_deg` is dropped (the finger would push the object out sideways) (`score.rs`);
//!    left and right candidates on one row pair up into grasps (`pairing.rs`).
//! 4. **Priority ordering.** Each candidate's normalised proximity (nearness of its top to the camera
//!    among the frame's candidates), convex height (1 from twice the insertion depth up), linearity
//!    the exposure of the surface it grips (how much of that surface's outline is not under
//!    something nearer, also across the sensor's shadows, `exposure.rs`: not the paper's, it keeps
//!    pinned objects down the list) and
//!    its centrality on that surface (near the middle: a long object gripped at one end swings out;
//!    not the paper's either) and the levelness of its top across the fingers (`levelness.rs`: a
//!    long object tilted up a wall or across another slips out; ours too) make a weighted mean, the
//!    score; candidates within `merge_radius` and `merge_angle_deg` of a better one merge into it
//!    (`merge.rs`); the rest are ranked by score.
//!
//! 5. **The whole hand** (`body.rs`): a ranked grasp whose gripper body or robot flange (the
//!    [`TwoFingerHand`](crate::hand::TwoFingerHand) behind the fingers) would meet a reading on the
//!    way down is dropped.
//! 6. **Distinct fallbacks** ([`crate::separation`]): a grasp within `min_separation` of a better one
//!    kept is dropped, so the list a robot retries from holds other spots, not the same one again.
//!
//! Output geometry (docs/contract.md, "Units and frames"): `u, v` = midway between the two contacts in the original
//! image; `position` = that pixel deprojected at the finger-tip depth `z_tip`, where the fingers
//! close: the paper's `min(min(z_top_L, z_top_R) + insertion_depth, min(z_bottom_L, z_bottom_R))`,
//! lowered where both fingers' footprints are free by up to `extra_insertion_depth` (to
//! `tip_clearance` above what lies under them; see `pairing.rs`) so that round objects are gripped
//! at their widest, not above it (pairs whose tips stay less than `min_insertion_ratio` object widths
//! below their top are dropped: a round object squeezes out upward); `z_top` =
//! `max(z_top_L, z_top_R)`, the top of the convex portion both fingers grip; `angle` = the closing
//! line in the original image from +u toward +v, in [0, pi); `object_width` = the distance between
//! the contacts at `z_tip`; `opening_width` = the hand width used (the smallest supported one >=
//! `object_width + clearance`).
//!
//! Assumes square pixels (fx close to fy): the rotation is done in pixel space.

// The stages are private: the crate's users call `detect` with `TwoFingerParams` (re-exported
// below with the stage types a detection holds).
mod angle;
mod body;
mod edges;
mod exposure;
mod insertion;
mod levelness;
mod merge;
mod pairing;
mod params;
mod pool;
mod rotate;
mod score;
mod window;

pub use angle::AngleStats;
pub use params::TwoFingerParams;

use std::time::Duration;

use rayon::prelude::*;
use serde::Serialize;

use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::Result;
use crate::grasp::{ScoreParts, TwoFingerGrasp};
use crate::params::Tunable;
use crate::stopwatch::Stopwatch;
use angle::{process_angle, AngleGrasp, FrameGeometry, ObjectPixels};
use body::BodyEnvelope;
use edges::EdgeConfig;
use exposure::Exposure;
use insertion::{samples, FingerFootprint};
use pairing::PairConfig;
use pool::WorkingGrid;
use score::{weighted_score, Normaliser};

/// Slack (metres) on the depth thresholds. Sensors quantise depth (1 mm, 0.1 mm) and thresholds are
/// round numbers, so a step of exactly the threshold is common; whether it passes must not depend
/// on how the units were converted (a 1 mm PNG read with an f32 or an f64 scale differ by an ulp,
/// about 6e-8 m at 0.8 m, and that flipped edges). 1 micrometre is far below any sensor's resolution.
pub(crate) const DEPTH_TOLERANCE: f32 = 1e-6;

/// What [`detect`] found in one depth map.
#[derive(Clone, Debug, Default, Serialize)]
pub struct TwoFingerDetection {
    /// All kept grasps, merged and ranked (rank 1 = best); the caller truncates to its `--top`.
    pub grasps: Vec<TwoFingerGrasp>,
    /// For each grasp (same order), how many raw candidates (rows, neighbouring angles) merged into
    /// it, itself included: a grasp found on many rows and angles is a robust one.
    pub support: Vec<usize>,
    /// Counts per searched direction: edges, insertion candidates per finger, pairs (paper Fig. 3).
    pub per_angle: Vec<AngleStats>,
    /// Number of grasp candidates before merging.
    pub candidates_before_merge: usize,
    /// The region and resolution actually processed (`None` when there was no object pixel).
    pub working: Option<WorkingFrame>,
    /// Debug: wall time of each stage of this call (not serialised: it varies run to run).
    #[serde(skip)]
    pub timings: StageTimings,
}

/// Wall time of each stage of one [`detect`] call, for profiling (a few clock reads per call; the
/// suction estimator's are [`crate::suction::StageTimings`]).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StageTimings {
    /// Validation, the objects' depths and box, the pooled working grid.
    pub setup: Duration,
    /// The search over closing directions: rotation, edges, finger room, pairing (all angles,
    /// side by side), and beside it the surfaces for the exposure and centrality parts.
    pub angles: Duration,
    /// Each candidate's score.
    pub score: Duration,
    /// Sorting and merging near-duplicate candidates.
    pub merge: Duration,
    /// The whole hand's fit (straight down, else tilted) for the merged candidates, in rank order.
    pub hand: Duration,
}

impl StageTimings {
    /// The stages in pipeline order, with their names.
    pub fn named(&self) -> [(&'static str, Duration); 5] {
        [
            ("setup", self.setup),
            ("angles", self.angles),
            ("score", self.score),
            ("merge", self.merge),
            ("hand", self.hand),
        ]
    }
}

/// The working frame: the processed region and its resolution (the suction estimator's is
/// [`crate::suction::WorkingFrame`], the same idea for its block-averaged image).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct WorkingFrame {
    /// ROI in original pixels, `[u0, v0, u1, v1]` (inclusive-exclusive).
    pub roi: [usize; 4],
    /// Pooling factor: original pixels per working sample along each axis (real, >= 1).
    pub scale: f64,
    /// Size of one working sample (metres) at the objects' median depth.
    pub metres_per_sample: f64,
    /// Finger footprint at the smallest gap, in samples: columns along the closing line.
    pub finger_span: usize,
    /// Finger footprint in samples: rows on each side of the contact row.
    pub finger_half_width: usize,
}

/// Finds two-finger grasps in `depth` (metres, `NaN` = no reading; the full map).
///
/// `objects` marks the pixels that are objects (from the workspace: background subtraction, floor
/// removal, ROI); `None` = every pixel with a reading. A grasp's centre lies on an object pixel and
/// both contacts are on edges whose near side is an object pixel. Errors: invalid `params` (naming
/// the key), invalid intrinsics, or sizes that do not match the depth map.
///
/// A 40 x 100 mm box, 40 mm tall, on a floor 0.8 m below the camera, is gripped across its narrow side:
///
/// ```
/// use grasptune::depth::{DepthMap, Intrinsics, Mask};
/// use grasptune::two_finger::{detect, TwoFingerParams};
///
/// let k = Intrinsics::new(640, 480, 600.0, 600.0, 319.5, 239.5)?;
/// // At 0.76 m one pixel is 1.27 mm: the box top is 32 x 79 pixels around the image centre.
/// let mut z = vec![0.8f32; 640 * 480];
/// for v in 200..279 {
///     for u in 304..336 {
///         z[v * 640 + u] = 0.76;
///     }
/// }
/// let depth = DepthMap::new(640, 480, z)?;
/// let objects = Mask::new(640, 480, depth.data().iter().map(|&z| z < 0.795).collect())?;
/// let found = detect(&depth, &k, Some(&objects), &TwoFingerParams::default())?;
/// let best = &found.grasps[0];
/// assert!((best.object_width - 0.04).abs() < 0.008, "{best:?}");
/// assert!(best.angle.sin().abs() < 0.3, "closes along u, across the 40 mm side");
/// assert!(best.position[2] > 0.76 && best.position[2] < 0.8, "the tips go below the top");
/// # Ok::<(), grasptune::Error>(())
/// ```
pub fn detect(
    depth: &DepthMap,
    intrinsics: &Intrinsics,
    objects: Option<&Mask>,
    params: &TwoFingerParams,
) -> Result<TwoFingerDetection> {
    let mut watch = Stopwatch::start();
    let mut timings = StageTimings::default();
    params.validate()?;
    intrinsics.validate()?;
    intrinsics.check_size(depth.width(), depth.height())?;
    if let Some(m) = objects {
        m.check_size(depth.width(), depth.height(), "object mask vs depth image")?;
    }
    let Some(frame) = FrameDepths::measure(depth, objects) else {
        return Ok(TwoFingerDetection::default());
    };

    // Working resolution and ROI.
    let focal = 0.5 * (intrinsics.fx + intrinsics.fy);
    // Pixels per working sample: a real factor, so that the grid is the same number of metres per
    // sample whatever the sensor (an integer one left 640 x 480 at full resolution, see `pool`).
    let scale =
        if params.working_resolution > 0.0 { (params.working_resolution * focal / frame.median).max(1.0) } else { 1.0 };
    let reach_m = params.hand.max_opening / 2.0 + params.hand.finger_thickness;
    let body = BodyEnvelope::of(&params.hand);
    let margin_m = (reach_m + params.hand.finger_width / 2.0 + params.edge_settle + params.max_hole).max(body.reach());
    let margin = samples((margin_m * focal / frame.nearest).ceil()) + samples(scale.ceil());
    let (u0, v0, u1, v1) = frame.bbox;
    let roi = (
        u0.saturating_sub(margin),
        v0.saturating_sub(margin),
        u1.saturating_add(margin).min(depth.width()),
        v1.saturating_add(margin).min(depth.height()),
    );
    let grid = WorkingGrid::pool(depth, objects, roi, scale);

    // Sizes in working samples. The finger footprint is taken at the near end of the objects' depths
    // (more samples per metre: a larger, conservative footprint); the pair check at the snapped
    // opening recomputes it at each pair's own depth.
    let wfocal = focal / scale;
    let at = |metres: f64, z: f64| metres * wfocal / z;
    let footprint = FingerFootprint::new(
        params.hand.finger_width,
        params.clearance,
        params.hand.finger_thickness,
        frame.near / wfocal,
    );
    let geom = FrameGeometry {
        focal: wfocal,
        footprint,
        edge: EdgeConfig {
            strong: params.edge_threshold as f32 - DEPTH_TOLERANCE,
            weak: 0.5 * params.edge_threshold as f32 - DEPTH_TOLERANCE,
            settle: samples(at(params.edge_settle, frame.median).round()),
            max_gap: samples(at(params.max_hole, frame.median).floor()),
        },
        reach_cap: samples(at(reach_m, frame.nearest).ceil()).max(footprint.span),
        linearity_search: footprint.half_width as f32 + 1.0,
        pair: PairConfig { focal: wfocal, max_span: at(params.hand.max_opening, frame.nearest) as f32 + 1.0 },
    };

    let original = ObjectPixels { depth, objects };
    timings.setup = watch.lap();
    // The surfaces (for the exposure and centrality parts) label the whole grid, a few ms at
    // 1280x1024 on one thread: labelled beside the search over directions, which the other workers
    // share out direction by direction meanwhile. Only read when a candidate is found (a frame of
    // one flat floor or lid has none).
    let angles = params.angles();
    let wants_surfaces = params.weight_exposure > 0.0 || params.weight_centrality > 0.0;
    let (results, surfaces): (Vec<(Vec<AngleGrasp>, AngleStats)>, Exposure) = rayon::join(
        || {
            angles
                .par_iter()
                .map(|&theta| {
                    angle::with_workspace(|ws| process_angle(theta, &grid, original, intrinsics, &geom, params, ws))
                })
                .collect()
        },
        || {
            if wants_surfaces {
                Exposure::measure(&grid.depth, grid.width, grid.height, params.edge_threshold as f32, geom.edge.max_gap)
            } else {
                Exposure::default()
            }
        },
    );
    let per_angle: Vec<AngleStats> = results.iter().map(|r| r.1).collect();
    let raw: Vec<AngleGrasp> = results.into_iter().flat_map(|r| r.0).collect();
    timings.angles = watch.lap();

    // Priority ordering: normalise, score, merge, rank.
    // A convex portion twice the insertion depth grips the whole finger depth with as much again to spare.
    let norm = Normaliser::new(raw.iter().map(|g| g.pair.z_top as f64), 2.0 * params.insertion_depth);
    let weights = [
        params.weight_proximity,
        params.weight_height,
        params.weight_linearity,
        params.weight_exposure,
        params.weight_centrality,
        params.weight_levelness,
    ];
    let scored: Vec<(f64, ScoreParts)> = raw
        .iter()
        .map(|g| {
            let (i, j) = grid.from_original(g.u, g.v);
            let parts = ScoreParts {
                proximity: norm.proximity(g.pair.z_top as f64),
                height: norm.height(g.pair.convex_height as f64),
                linearity: g.pair.linearity as f64,
                exposure: surfaces.at(i, j) as f64, // 1 everywhere when not measured
                centrality: surfaces.centrality(i, j) as f64,
                levelness: if params.weight_levelness > 0.0 {
                    levelness::levelness(&grid, (i, j), g.angle, params.hand.finger_width / 2.0, wfocal)
                } else {
                    1.0 // not measured
                },
            };
            let values =
                [parts.proximity, parts.height, parts.linearity, parts.exposure, parts.centrality, parts.levelness];
            (weighted_score(values, weights), parts)
        })
        .collect();
    timings.score = watch.lap();
    let mut order: Vec<usize> = (0..raw.len()).collect();
    // Stable: ties keep the (deterministic) angle-then-row order.
    order.sort_by(|&a, &b| scored[b].0.total_cmp(&scored[a].0));
    let candidates: Vec<([f64; 3], f64)> = order.iter().map(|&i| (raw[i].position, raw[i].angle)).collect();
    let kept = merge::merge(&candidates, params.merge_radius, params.merge_angle_deg.to_radians());

    timings.merge = watch.lap();
    let mut grasps = Vec::with_capacity(kept.len().min(params.max_candidates));
    let mut support = Vec::with_capacity(grasps.capacity());
    let nearest = body::nearest_reading(&grid).unwrap_or(frame.nearest as f32);
    let tilts = params.approach_tilts();
    for (k, count) in kept {
        let i = order[k];
        let (g, (score, parts)) = (&raw[i], scored[i]);
        // Distinct fallbacks: a better grasp already kept this close closes on the same spot. Checked
        // before the hand's fit, the costly part, which it does not depend on.
        if crate::separation::too_close(&grasps, |k: &TwoFingerGrasp| k.position, g.position, params.min_separation) {
            continue;
        }
        // The whole hand must fit, not only the fingers: a body landing on a taller neighbour or a
        // bin wall refuses the grasp (the merged-away candidates are not revisited: a neighbour
        // that blocks the best of a cluster blocks its near copies too).
        // Where the body cannot come straight down (a bin wall beside the object, a taller
        // neighbour), the hand tilts about the closing line, the smallest tilt that fits first.
        let tilt = match body::body_blocker(&grid, intrinsics, &body, g.position, g.angle, nearest) {
            None => 0.0,
            Some(blocker) => {
                // What blocked one tilt is tried first at the next (a wall blocks most of them).
                let mut witnesses = vec![blocker];
                let fits = |t: &&f64| {
                    let hand = body::TiltedHand::new(&body, intrinsics, g.position, g.angle, g.pair.opening, **t);
                    match hand.blocker(&grid, intrinsics, nearest, &witnesses) {
                        None => true,
                        Some(i) => {
                            witnesses.push(i);
                            false
                        }
                    }
                };
                match tilts.iter().find(fits) {
                    Some(&t) => t,
                    None => continue,
                }
            }
        };
        let grasp = TwoFingerGrasp {
            rank: grasps.len() + 1,
            u: g.u,
            v: g.v,
            position: g.position,
            score,
            angle: g.angle,
            opening_width: g.pair.opening,
            convex_height: g.pair.convex_height as f64,
            linearity: g.pair.linearity as f64,
            object_width: g.pair.object_width,
            z_top: g.pair.z_top as f64,
            score_parts: parts,
            approach: Some(body::tilted_approach(g.angle, tilt, intrinsics)),
            closing: Some(crate::grasp::image_direction(g.angle, intrinsics.fx, intrinsics.fy)),
            position_world: None,
            approach_world: None,
            closing_world: None,
        };
        // Every field comes from readings that exist, but extreme (valid) intrinsics can overflow
        // a position or a width to infinity (examples/fuzz_inputs found such intrinsics files): such
        // a grasp is dropped, never returned.
        if !all_finite(&grasp) {
            continue;
        }
        grasps.push(grasp);
        support.push(count);
        if grasps.len() >= params.max_candidates {
            break;
        }
    }
    let (grasps, support) = straight_first(grasps, support);
    timings.hand = watch.lap();
    Ok(TwoFingerDetection {
        grasps,
        support,
        per_angle,
        candidates_before_merge: raw.len(),
        working: Some(WorkingFrame {
            roi: [roi.0, roi.1, roi.2, roi.3],
            scale,
            metres_per_sample: frame.median / wfocal,
            finger_span: footprint.span,
            finger_half_width: footprint.half_width,
        }),
        timings,
    })
}

/// The ranking a cell wants: every grasp the hand takes straight down first, the tilted ones after
/// them, each group best first, ranks renumbered. A tilt is the fallback for what the straight hand
/// cannot reach (objects along a bin wall): a tilted pick moves the arm more and leaves less margin
/// against what the camera does not see, so it never displaces a straight grasp from the top.
fn straight_first(grasps: Vec<TwoFingerGrasp>, support: Vec<usize>) -> (Vec<TwoFingerGrasp>, Vec<usize>) {
    let tilted = |g: &TwoFingerGrasp| g.approach_dir()[2] < 1.0;
    let (mut straight, mut leaning): (Vec<_>, Vec<_>) = grasps.into_iter().zip(support).partition(|(g, _)| !tilted(g));
    straight.append(&mut leaning);
    straight.into_iter().enumerate().map(|(i, (g, n))| (TwoFingerGrasp { rank: i + 1, ..g }, n)).unzip()
}

fn all_finite(g: &TwoFingerGrasp) -> bool {
    let p = &g.score_parts;
    [g.u, g.v, g.score, g.angle, g.opening_width, g.convex_height, g.linearity, g.object_width, g.z_top]
        .iter()
        .chain(&g.position)
        .chain(&[p.proximity, p.height, p.linearity, p.exposure, p.centrality, p.levelness])
        .chain(g.approach.iter().flatten())
        .chain(g.closing.iter().flatten())
        .all(|x| x.is_finite())
}

/// The smallest value, the 1st percentile and the median of `sample` (not empty, no NaN; reordered).
///
/// The median is selected first: that leaves every smaller value before it, so the percentile is
/// selected among those and the smallest among the values before that, the same order statistics
/// in half the work of three selections over the whole (a frame of one floor samples 330 000
/// depths at 1280x1024).
fn nearest_near_median(sample: &mut [f32]) -> (f64, f64, f64) {
    let index = |q: f64| ((sample.len() - 1) as f64 * q).round() as usize;
    let (at_median, at_near) = (index(0.5), index(0.01));
    let median = *sample.select_nth_unstable_by(at_median, f32::total_cmp).1;
    let near = *sample[..=at_median].select_nth_unstable_by(at_near, f32::total_cmp).1;
    let nearest = sample[..=at_near].iter().copied().fold(f32::INFINITY, f32::min);
    (nearest as f64, near as f64, median as f64)
}

/// Mask bytes scanned at a time by [`first_object`] and [`last_object`]: a block's `any` has no
/// branch and is vectorised, so a row without objects (most of a frame's margin) costs a few
/// instructions per block.
const MASK_BLOCK: usize = 32;

/// The first column of `row` that is an object (`mask`) with a reading.
fn first_object(row: &[f32], mask: &[bool]) -> Option<usize> {
    let mut base = 0;
    for block in mask.chunks(MASK_BLOCK) {
        if block.iter().fold(false, |any, &o| any | o) {
            if let Some(i) = block.iter().zip(&row[base..]).position(|(&o, z)| o && !z.is_nan()) {
                return Some(base + i);
            }
        }
        base += block.len();
    }
    None
}

/// The last column of `row` that is an object (`mask`) with a reading.
fn last_object(row: &[f32], mask: &[bool]) -> Option<usize> {
    let mut end = mask.len();
    for block in mask.rchunks(MASK_BLOCK) {
        let base = end - block.len();
        if block.iter().fold(false, |any, &o| any | o) {
            if let Some(i) = block.iter().zip(&row[base..end]).rposition(|(&o, z)| o && !z.is_nan()) {
                return Some(base + i);
            }
        }
        end = base;
    }
    None
}

/// Where the objects are and how far: the bounding box of object pixels with a reading and robust
/// statistics of their depth (from a regular subsample).
struct FrameDepths {
    bbox: (usize, usize, usize, usize),
    /// Nearest sampled object depth: bounds on search spans (cost only, never safety).
    nearest: f64,
    /// 1st percentile of object depth: the conservative depth for the finger footprint (robust to
    /// a stray near reading, which would otherwise inflate the footprint and refuse every grasp).
    near: f64,
    /// Median object depth: sets the working resolution.
    median: f64,
}

impl FrameDepths {
    fn measure(depth: &DepthMap, objects: Option<&Mask>) -> Option<Self> {
        const STRIDE: usize = 4;
        let w = depth.width();
        // Per row: the first and last object pixel with a reading (scanning in from each end, so an
        // object row costs little), and the depths of the sampled pixels `(u + v) % STRIDE == 0`.
        let rows: Vec<(usize, usize, Vec<f32>)> = (0..depth.height())
            .into_par_iter()
            .map(|v| {
                let row = depth.row(v);
                let mrow = objects.map(|m| &m.data()[v * w..(v + 1) * w]);
                let is_object = |u: usize| !row[u].is_nan() && mrow.is_none_or(|m| m[u]);
                let found = match mrow {
                    // The mask alone rules out most pixels: look for set mask bytes first.
                    Some(m) => first_object(row, m).map(|lo| (lo, last_object(row, m).unwrap_or(lo))),
                    None => row.iter().position(|z| !z.is_nan()).zip(row.iter().rposition(|z| !z.is_nan())),
                };
                let Some((lo, last)) = found else { return (usize::MAX, 0, Vec::new()) };
                let first = lo + (STRIDE - (lo + v) % STRIDE) % STRIDE;
                let sample = (first..=last).step_by(STRIDE).filter(|&u| is_object(u)).map(|u| row[u]).collect();
                (lo, last + 1, sample)
            })
            .collect();
        let (mut u0, mut v0, mut u1, mut v1) = (usize::MAX, usize::MAX, 0, 0);
        let mut sample = Vec::new();
        for (v, (lo, hi, s)) in rows.into_iter().enumerate() {
            if lo == usize::MAX {
                continue;
            }
            u0 = u0.min(lo);
            u1 = u1.max(hi);
            v0 = v0.min(v);
            v1 = v + 1;
            sample.extend(s);
        }
        if u0 == usize::MAX {
            return None;
        }
        if sample.is_empty() {
            // Fewer object pixels than the stride: take them all.
            for v in v0..v1 {
                for u in u0..u1.min(w) {
                    let z = depth.at(u, v);
                    if !z.is_nan() && objects.is_none_or(|m| m.at(u, v)) {
                        sample.push(z);
                    }
                }
            }
        }
        let (nearest, near, median) = nearest_near_median(&mut sample);
        Some(FrameDepths { bbox: (u0, v0, u1, v1), nearest, near, median })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::strategy::Strategy;

    proptest::proptest! {
        /// The nested selections give the order statistics of the whole sample, as three
        /// independent selections (the way they were taken before) do.
        #[test]
        fn nested_selections_give_the_order_statistics(
            mut sample in proptest::collection::vec((0u16..500).prop_map(|d| 0.5 + d as f32 / 1000.0), 1..400),
        ) {
            let mut sorted = sample.clone();
            sorted.sort_by(f32::total_cmp);
            let at = |q: f64| sorted[((sorted.len() - 1) as f64 * q).round() as usize] as f64;
            proptest::prop_assert_eq!(nearest_near_median(&mut sample), (at(0.0), at(0.01), at(0.5)));
        }

        /// The block scans find what a plain scan from each end finds.
        #[test]
        fn block_scans_find_the_first_and_last_object_pixel(
            pixels in proptest::collection::vec((proptest::bool::ANY, 0u8..4), 0..200),
        ) {
            let mask: Vec<bool> = pixels.iter().map(|p| p.0).collect();
            let row: Vec<f32> = pixels.iter().map(|p| if p.1 == 0 { f32::NAN } else { 0.8 }).collect();
            let hit = |u: &usize| mask[*u] && !row[*u].is_nan();
            proptest::prop_assert_eq!(first_object(&row, &mask), (0..row.len()).find(hit));
            proptest::prop_assert_eq!(last_object(&row, &mask), (0..row.len()).rev().find(hit));
        }
    }
}
