//! One closing direction: rotate, find edges, check fingers, pair (paper sections 3.2-3.3).
//!
//! Every direction is independent, so [`detect`](super::detect) runs them in parallel; each worker
//! thread owns one [`AngleWorkspace`] ([`with_workspace`]) whose buffers are reused from one
//! direction to the next and from one frame to the next.

use serde::Serialize;

use super::edges::{Edge, EdgeConfig, Side};
use super::insertion::{reach, FingerFootprint};
use super::pairing::{pair_row, Pair, PairConfig, PairCounts, RowMaps, SideCandidate};
use super::params::TwoFingerParams;
use super::pool::WorkingGrid;
use super::rotate::Rotation;
use super::score::{side_linearity, RowCursors, RowEdges};
use super::window::{vertical_min, vertical_min_rows, MinScratch};
use crate::depth::{DepthMap, Intrinsics, Mask};

/// Quantities fixed for a frame, in samples of the working grid.
#[derive(Clone, Copy, Debug)]
pub(super) struct FrameGeometry {
    /// Working-grid focal length (samples per metre at 1 m).
    pub focal: f64,
    /// Finger footprint at the smallest gap (at the frame's nearest depth: conservative).
    pub footprint: FingerFootprint,
    /// Edge detection settings.
    pub edge: EdgeConfig,
    /// Most columns a finger's reach is measured over (half the widest opening plus the thickness).
    pub reach_cap: usize,
    /// How far (samples) a neighbouring row's edge may be from a contact to count for linearity.
    pub linearity_search: f32,
    /// Pairing settings.
    pub pair: PairConfig,
}

/// Per-direction counts, for overlays and for understanding a frame (paper Fig. 3).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AngleStats {
    /// The closing direction (degrees, +u toward +v).
    pub angle_deg: f64,
    /// Far -> near edges found on rows with an object sample (before any check; rows without one
    /// cannot hold a candidate and are not searched).
    pub left_edges: usize,
    /// Near -> far edges found.
    pub right_edges: usize,
    /// Left-finger insertion candidates: edges with an object on top, tall enough, with room for the finger.
    pub left_candidates: usize,
    /// Right-finger insertion candidates.
    pub right_candidates: usize,
    /// Pairs passing every geometric test before the opening is snapped.
    pub pairs_formed: usize,
    /// Pairs kept after snapping the opening (before merging) whose centre is an object pixel with
    /// a reading in the original image.
    pub pairs_kept: usize,
}

/// The original image's object pixels: the final check of a grasp centre.
///
/// Pairing checks the centre in the rotated working grid, where one sample stands for a block of
/// pixels (the nearest reading's) and the centre is rounded to a sample. Mapped back to the original
/// image, a centre at an object's ragged border can land on the pixel beside it; this check makes
/// "a grasp's centre lies on an object pixel" hold exactly where the caller looks.
#[derive(Clone, Copy)]
pub(super) struct ObjectPixels<'a> {
    /// The full depth map.
    pub depth: &'a DepthMap,
    /// Which pixels are objects (`None`: every pixel with a reading).
    pub objects: Option<&'a Mask>,
}

impl ObjectPixels<'_> {
    /// Whether the pixel nearest to (u, v) is an object pixel with a reading.
    pub(super) fn contains(&self, u: f64, v: f64) -> bool {
        let (u, v) = (u.round(), v.round());
        if !(u >= 0.0 && v >= 0.0 && u < self.depth.width() as f64 && v < self.depth.height() as f64) {
            return false;
        }
        let (u, v) = (u as usize, v as usize);
        !self.depth.at(u, v).is_nan() && self.objects.is_none_or(|m| m.at(u, v))
    }
}

/// A pair mapped back to the original image.
#[derive(Clone, Copy, Debug)]
pub(super) struct AngleGrasp {
    /// Grasp centre, original image column (sub-pixel).
    pub u: f64,
    /// Grasp centre, original image row.
    pub v: f64,
    /// Grasp centre in the camera frame at the finger-tip depth (metres).
    pub position: [f64; 3],
    /// Closing direction in the original image (radians, +u toward +v, in [0, pi)).
    pub angle: f64,
    /// The pair's measurements.
    pub pair: Pair,
}

/// Buffers reused across directions by one worker.
#[derive(Default)]
pub(super) struct AngleWorkspace {
    depth: Vec<f32>,
    obstacle: Vec<f32>,
    object: Vec<bool>,
    object_rows: Vec<bool>,
    vertical: Vec<f32>,
    /// Rows whose finger-rows minimum is read (an edge passing condition 1).
    edge_rows: Vec<usize>,
    scratch: MinScratch,
    rows: RowEdges,
    cursors: RowCursors,
    lefts: Vec<SideCandidate>,
    rights: Vec<SideCandidate>,
    pairs: Vec<Pair>,
}

thread_local! {
    /// This thread's buffers: a rotated copy of a 1280 x 1024 frame's grid is a few MB, and
    /// allocating (and first touching) them for every direction and every frame was a visible share
    /// of a call. Kept for the thread's life, which for rayon's pool is the process's.
    static WORKSPACE: std::cell::RefCell<AngleWorkspace> = std::cell::RefCell::default();
}

/// Runs `f` with this thread's [`AngleWorkspace`] (a fresh one if it is already in use: a worker
/// that runs another direction while it waits inside one).
pub(super) fn with_workspace<R>(f: impl FnOnce(&mut AngleWorkspace) -> R) -> R {
    WORKSPACE.with(|cell| match cell.try_borrow_mut() {
        Ok(mut ws) => f(&mut ws),
        Err(_) => f(&mut AngleWorkspace::default()),
    })
}

/// Runs direction `theta` (radians) on `grid`.
pub(super) fn process_angle(
    theta: f64,
    grid: &WorkingGrid,
    original: ObjectPixels,
    intrinsics: &Intrinsics,
    geom: &FrameGeometry,
    params: &TwoFingerParams,
    ws: &mut AngleWorkspace,
) -> (Vec<AngleGrasp>, AngleStats) {
    let mut stats = AngleStats { angle_deg: theta.to_degrees(), ..Default::default() };
    let rot = Rotation::new(theta, grid.width, grid.height);
    let (w, h) = (rot.width, rot.height);
    rot.fill(grid, &mut ws.depth, &mut ws.obstacle, &mut ws.object);
    let hw = geom.footprint.half_width;

    // Only rows with an object sample can hold a candidate (its near side must be an object), and
    // only rows within a finger's half width of one are read for linearity: the others get no edges.
    ws.object_rows.clear();
    ws.object_rows.extend(ws.object.chunks_exact(w).map(|r| r.contains(&true)));
    ws.rows.clear();
    for (y, row) in ws.depth.chunks_exact(w).enumerate() {
        let near_object = ws.object_rows[y.saturating_sub(hw)..(y + hw + 1).min(h)].contains(&true);
        if near_object {
            ws.rows.push_row(row, &geom.edge);
        } else {
            ws.rows.push_empty_row();
        }
    }

    let ins = params.insertion_depth as f32;
    let min_convex = params.min_convex_height as f32 - super::DEPTH_TOLERANCE;
    // The finger-rows minimum is read only on rows with an edge that passes condition 1 (below):
    // on a frame with few edges (a floor, a lid) only those rows are computed. Both ways give the
    // same values on the rows read.
    // (`!(a < b)`, not `a >= b`: the same test as the loop's, whatever a NaN height does.)
    #[allow(clippy::neg_cmp_op_on_partial_ord)]
    let passes = |y: usize, e: &Edge| ws.object[y * w + e.near as usize] && !(e.height() < min_convex);
    ws.edge_rows.clear();
    ws.edge_rows.extend((0..h).filter(|&y| ws.object_rows[y] && ws.rows.row(y).iter().any(|e| passes(y, e))));
    // The whole-map transform costs about three row passes per row, a listed row 2 hw + 1.
    if ws.edge_rows.len() * (2 * hw + 1) < 3 * h {
        vertical_min_rows(&ws.obstacle, w, h, hw, hw, &ws.edge_rows, &mut ws.vertical);
    } else {
        vertical_min(&ws.obstacle, w, h, hw, hw, &mut ws.vertical, &mut ws.scratch);
    }
    let tolerance = params.linearity_tolerance as f32;
    let max_obliqueness = params.max_contact_angle_deg.to_radians() as f32;
    let mut counts = PairCounts::default();
    ws.pairs.clear();
    for y in (0..h).filter(|&y| ws.object_rows[y]) {
        ws.lefts.clear();
        ws.rights.clear();
        for e in ws.rows.row(y) {
            let left = e.side == Side::Left;
            if left {
                stats.left_edges += 1;
            } else {
                stats.right_edges += 1;
            }
            // Condition 1 (an edge tall enough, topped by an object), then 2 (room for the finger).
            if !ws.object[y * w + e.near as usize] || e.height() < min_convex {
                continue;
            }
            let metres_per_sample = (e.z_top as f64 / geom.focal) as f32;
            let fit = side_linearity(
                &ws.rows,
                y,
                e,
                geom.footprint.half_width,
                geom.linearity_search,
                metres_per_sample,
                tolerance,
                &mut ws.cursors,
            );
            // A finger pushing on a surface this oblique slides along it (out of the friction cone).
            if fit.obliqueness > max_obliqueness {
                continue;
            }
            // The finger spans several rows and touches the object where it sticks out farthest over
            // them: its free space (and the contact used for the width) starts there.
            let e = &Edge { far: fit.outermost, ..*e };
            let reach = reach(&ws.vertical, w, y, e, e.z_top + ins + super::DEPTH_TOLERANCE, geom.reach_cap);
            if !geom.footprint.is_free(reach) {
                continue;
            }
            let c = SideCandidate { edge: *e, linearity: fit.linearity, reach: reach as u32 };
            if left {
                stats.left_candidates += 1;
                ws.lefts.push(c);
            } else {
                stats.right_candidates += 1;
                ws.rights.push(c);
            }
        }
        if ws.lefts.is_empty() || ws.rights.is_empty() {
            continue;
        }
        let range = y * w..(y + 1) * w;
        let row = RowMaps {
            depth: &ws.depth[range.clone()],
            object: &ws.object[range.clone()],
            under_finger: &ws.vertical[range],
        };
        pair_row(y, row, &ws.lefts, &ws.rights, params, &geom.pair, &mut ws.pairs, &mut counts);
    }
    stats.pairs_formed = counts.formed;

    let grasps: Vec<AngleGrasp> = ws
        .pairs
        .iter()
        .filter_map(|p| {
            let (i, j) = rot.to_source(0.5 * (p.left + p.right) as f64, p.row as f64);
            let (u, v) = grid.to_original(i, j);
            let grasp =
                AngleGrasp { u, v, position: intrinsics.deproject(u, v, p.z_tip as f64), angle: theta, pair: *p };
            original.contains(u, v).then_some(grasp)
        })
        .collect();
    stats.pairs_kept = grasps.len();
    (grasps, stats)
}
