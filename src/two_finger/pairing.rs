//! Pairing left- and right-finger candidates on one row into grasp candidates (paper section 3.3).
//!
//! In the rotated map the two fingers of a grasp lie on one row, so a left candidate pairs with the
//! right candidates to its right whose distance is a graspable object width. A pair is kept when
//! - `min_opening <= object_width` and `object_width + clearance <= max_opening` (object width = the
//!   metric distance between the contacts, at the finger-tip depth), and after the tips are lowered
//!   the width there is at most `max_object_width` (the product's width: wider is two of them);
//! - the finger tips reach both tops: `z_tip = min(min(z_top_L, z_top_R) + insertion_depth,
//!   min(z_bottom_L, z_bottom_R))` lies below `max(z_top_L, z_top_R)` (each finger was checked free
//!   down to its own `z_top + insertion_depth` only, hence the min);
//! - convex height `min(z_bottom_L, z_bottom_R) - max(z_top_L, z_top_R) >= min_convex_height`;
//! - the gripped portion is one solid at the finger-tip level: no reading between the contacts is
//!   deeper than `z_tip` (otherwise the fingers would close on two objects with a gap between them,
//!   or into a groove);
//! - the grasp centre (midway between the contacts) is an object pixel with a reading.
//!
//! Only then is the opening snapped up to the hand's nearest width (a lookup: the pairing itself is
//! done once whatever the number of widths, the paper's advantage over FGE), and the pair checked at
//! that opening: each finger's free reach must cover the gap the snapped opening leaves plus the
//! finger thickness.
//!
//! Last, the tips go deeper than the paper's `z_tip` where both fingers' footprints at that opening
//! are free (`deepen`): down to `tip_clearance` above the nearest reading under either finger, at
//! most `insertion_depth + extra_insertion_depth` below the highest reading under the palm. In
//! simulation most two-finger failures were slips off round objects (potatoes, bananas) gripped
//! above their widest point, where the surface faces up out of the friction cone.

use super::edges::{Edge, Side};
use super::params::TwoFingerParams;

/// A one-finger insertion candidate: an edge that passed the interference check.
#[derive(Clone, Copy, Debug)]
pub(super) struct SideCandidate {
    /// The edge.
    pub edge: Edge,
    /// Linearity of its contact edge over the finger width, in [0, 1].
    pub linearity: f32,
    /// Free columns outward from the edge's far column (see [`insertion::reach`](super::insertion::reach)).
    pub reach: u32,
}

/// A grasp candidate in rotated-grid coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Pair {
    /// Row of the rotated grid.
    pub row: u32,
    /// Left contact column (sub-sample).
    pub left: f32,
    /// Right contact column (sub-sample).
    pub right: f32,
    /// Top of the convex portion, `max(z_top_L, z_top_R)` (metres).
    pub z_top: f32,
    /// Finger-tip depth (metres).
    pub z_tip: f32,
    /// Convex height (metres).
    pub convex_height: f32,
    /// Distance between the contacts (metres).
    pub object_width: f64,
    /// Snapped hand opening (metres).
    pub opening: f64,
    /// Linearity of the pair, in [0, 1].
    pub linearity: f32,
}

/// Fixed quantities of the pairing for one frame.
#[derive(Clone, Copy, Debug)]
pub(super) struct PairConfig {
    /// Working-grid focal length (samples per metre at 1 m depth): `width_m = samples * z / focal`.
    pub focal: f64,
    /// Upper bound on a pair's span in samples (the widest opening at the nearest depth).
    pub max_span: f32,
}

/// Counts of one row's (or one angle's) pairing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub(super) struct PairCounts {
    /// Pairs that pass every geometric test before the opening is snapped.
    pub formed: usize,
    /// Pairs kept after snapping and the check at the snapped opening.
    pub kept: usize,
}

/// One row of the rotated maps, as pairing reads it.
#[derive(Clone, Copy, Debug)]
pub(super) struct RowMaps<'a> {
    /// Depth (metres, `NaN` = no reading).
    pub depth: &'a [f32],
    /// Object mask.
    pub object: &'a [bool],
    /// Nearest obstacle over the finger's rows, column by column (the
    /// [`vertical_min`](super::window::vertical_min) of the obstacle map): what a finger lowered
    /// there would hit first.
    pub under_finger: &'a [f32],
}

/// Pairs row `y`'s candidates (each list in increasing contact column), appending to `out`.
#[allow(clippy::too_many_arguments)]
pub(super) fn pair_row(
    y: usize,
    row: RowMaps,
    lefts: &[SideCandidate],
    rights: &[SideCandidate],
    params: &TwoFingerParams,
    cfg: &PairConfig,
    out: &mut Vec<Pair>,
    counts: &mut PairCounts,
) {
    let ins = params.insertion_depth as f32;
    let tol = super::DEPTH_TOLERANCE;
    let min_convex = params.min_convex_height as f32 - tol;
    for l in lefts {
        let cl = l.edge.contact();
        let start = rights.partition_point(|r| r.edge.contact() <= cl);
        // Running max of the readings between the contacts, from the left top onward.
        let mut scanned = l.edge.near as usize;
        let mut deepest = f32::NEG_INFINITY;
        let mut highest = f32::INFINITY;
        let deepest_allowed = l.edge.z_top + ins + tol; // no z_tip of this left candidate exceeds it
        for r in &rights[start..] {
            let cr = r.edge.contact();
            if cr - cl > cfg.max_span {
                break;
            }
            let near_r = r.edge.near as usize;
            while scanned <= near_r {
                deepest = deepest.max(row.depth[scanned]); // NaN (no reading) is skipped by max
                highest = highest.min(row.under_finger[scanned]); // over the palm's rows too
                scanned += 1;
            }
            if deepest > deepest_allowed {
                break; // a gap deeper than any finger tip of this left candidate: no pair beyond
            }
            let (lt, rt) = (l.edge.z_top, r.edge.z_top);
            let z_top = lt.max(rt);
            let z_bottom = l.edge.z_bottom.min(r.edge.z_bottom);
            let z_tip = (lt.min(rt) + ins).min(z_bottom);
            let convex_height = z_bottom - z_top;
            if z_tip <= z_top || convex_height < min_convex || deepest > z_tip + tol {
                continue;
            }
            let centre = ((cl + cr) * 0.5).round() as usize;
            if !row.object[centre] || row.depth[centre].is_nan() {
                continue;
            }
            let span = (cr - cl) as f64;
            let object_width = span * z_tip as f64 / cfg.focal;
            if object_width < params.hand.min_opening || object_width + params.clearance > params.hand.max_opening {
                continue;
            }
            counts.formed += 1;
            let Some(fit) = fit_fingers(l, r, span, z_tip, params, cfg) else { continue };
            let depths = TipDepths { paper: z_tip, bottom: z_bottom, top: highest.min(lt).min(rt) };
            let fit = deepen(l, r, span, depths, fit, row.under_finger, params, cfg);
            if ((fit.z_tip - depths.top) as f64) < params.min_insertion_ratio * fit.object_width - tol as f64 {
                continue; // the tips stop above the widest part: the object squeezes out upward
            }
            if fit.object_width > params.max_object_width {
                continue; // wider than the product: most likely two of them side by side
            }
            counts.kept += 1;
            out.push(Pair {
                row: y as u32,
                left: cl,
                right: cr,
                z_top,
                z_tip: fit.z_tip,
                convex_height,
                object_width: fit.object_width,
                opening: fit.opening,
                linearity: super::score::pair_linearity(l.linearity, r.linearity),
            });
        }
    }
}

/// Where a pair's fingers end up: tip depth, the object width there and the snapped opening.
#[derive(Clone, Copy, Debug)]
struct FingerFit {
    z_tip: f32,
    object_width: f64,
    opening: f64,
    /// Columns each finger occupies from its contact outward (the gap the opening leaves, plus the
    /// finger's thickness), in samples.
    columns: u32,
}

/// Snaps the opening for the pair's width at tip depth `z_tip` and checks that both fingers have
/// room at it: each one's free reach must cover the gap the snapped opening leaves plus the finger
/// thickness. `None` when the hand cannot open that far or a finger has no room.
fn fit_fingers(
    l: &SideCandidate,
    r: &SideCandidate,
    span: f64,
    z_tip: f32,
    params: &TwoFingerParams,
    cfg: &PairConfig,
) -> Option<FingerFit> {
    let object_width = span * z_tip as f64 / cfg.focal;
    let opening = params.snap_opening(object_width)?;
    // The gap each finger leaves at this opening plus its thickness, in samples at the nearer top.
    let gap = (opening - object_width) / 2.0;
    let columns =
        ((gap + params.hand.finger_thickness) * cfg.focal / l.edge.z_top.min(r.edge.z_top) as f64).ceil() as u32;
    (l.reach >= columns && r.reach >= columns).then_some(FingerFit { z_tip, object_width, opening, columns })
}

/// The nearest reading under a finger occupying `columns` columns from `c`'s far column outward
/// (`+inf` when it sees none: sensor shadow beside an object).
fn nearest_under(under_finger: &[f32], c: &SideCandidate, columns: u32) -> f32 {
    let far = c.edge.far as usize;
    (0..columns as usize)
        .filter_map(|n| match c.edge.side {
            Side::Left => far.checked_sub(n),
            Side::Right => Some(far + n),
        })
        .filter_map(|x| under_finger.get(x).copied())
        .fold(f32::INFINITY, f32::min)
}

/// Depths (metres) that bound where a pair's finger tips may go.
#[derive(Clone, Copy, Debug)]
struct TipDepths {
    /// The paper's tip depth: `insertion_depth` below the nearer edge top, at most the edges' bottom.
    paper: f32,
    /// The nearer of the edges' bottoms.
    bottom: f32,
    /// The highest reading under the palm between the contacts (over the fingers' rows), or the
    /// nearer edge top if higher: where the palm behind the fingers would touch first.
    top: f32,
}

/// Lowers the finger tips of a pair that fits at the paper's depth (`fit`) as far as both fingers'
/// footprints allow: `tip_clearance` above the nearest reading under either finger and above the
/// edges' bottoms, at most `insertion_depth + extra_insertion_depth` below the gripped portion's
/// highest reading (the fingers' usable length: deeper, the palm lands on the object). A round
/// object is widest near mid-height; tips above that press on a surface that faces up and out of
/// the friction cone.
///
/// The object width grows with depth (same pixels, farther away), which may need the next opening;
/// at that opening each finger covers more columns, whose nearest reading can only be nearer, so one
/// re-check settles it. The pair keeps the paper's fit whenever the deeper one does not hold.
#[allow(clippy::too_many_arguments)]
fn deepen(
    l: &SideCandidate,
    r: &SideCandidate,
    span: f64,
    depths: TipDepths,
    fit: FingerFit,
    under_finger: &[f32],
    params: &TwoFingerParams,
    cfg: &PairConfig,
) -> FingerFit {
    if params.extra_insertion_depth <= 0.0 {
        return fit;
    }
    let z_paper = depths.paper;
    let deepest = depths.top + (params.insertion_depth + params.extra_insertion_depth) as f32;
    let lowest_tip = |columns: u32| {
        let under =
            nearest_under(under_finger, l, columns).min(nearest_under(under_finger, r, columns)).min(depths.bottom);
        (under - params.tip_clearance as f32).min(deepest)
    };
    let z_tip = lowest_tip(fit.columns);
    if z_tip <= z_paper {
        return fit;
    }
    let Some(deeper) = fit_fingers(l, r, span, z_tip, params, cfg) else { return fit };
    if deeper.columns <= fit.columns {
        return deeper;
    }
    // The wider opening's footprint: its nearest reading bounds the tip again.
    let z_tip = lowest_tip(deeper.columns).min(z_tip);
    if z_tip <= z_paper {
        return fit;
    }
    match fit_fingers(l, r, span, z_tip, params, cfg) {
        Some(again) if again.columns <= deeper.columns => again,
        _ => fit,
    }
}

#[cfg(test)]
mod tests {
    use super::super::edges::Side;
    use super::*;
    use crate::hand::TwoFingerHand;

    fn cand(side: Side, far: u32, near: u32, z_top: f32, z_bottom: f32) -> SideCandidate {
        SideCandidate { edge: Edge { side, far, near, z_top, z_bottom }, linearity: 1.0, reach: 100 }
    }

    /// A row with two 20-sample boxes (2 mm samples at 0.76 m: focal 380) 10 samples apart.
    fn two_boxes() -> (Vec<f32>, Vec<bool>, Vec<SideCandidate>, Vec<SideCandidate>) {
        let mut depth = vec![0.8f32; 80];
        depth[10..30].fill(0.76);
        depth[40..60].fill(0.76);
        let object: Vec<bool> = depth.iter().map(|&z| z < 0.795).collect();
        let lefts = vec![cand(Side::Left, 9, 10, 0.76, 0.8), cand(Side::Left, 39, 40, 0.76, 0.8)];
        let rights = vec![cand(Side::Right, 30, 29, 0.76, 0.8), cand(Side::Right, 60, 59, 0.76, 0.8)];
        (depth, object, lefts, rights)
    }

    /// The row's maps, with the depth itself as what a finger would hit.
    fn maps<'a>(depth: &'a [f32], object: &'a [bool]) -> RowMaps<'a> {
        RowMaps { depth, object, under_finger: depth }
    }

    fn pairs(params: &TwoFingerParams) -> (Vec<Pair>, PairCounts) {
        let (depth, object, lefts, rights) = two_boxes();
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, maps(&depth, &object), &lefts, &rights, params, &cfg, &mut out, &mut counts);
        (out, counts)
    }

    #[test]
    fn each_box_pairs_with_itself_and_never_across_the_gap() {
        let p = TwoFingerParams {
            hand: TwoFingerHand { max_opening: 0.3, opening_widths: vec![], ..TwoFingerHand::default() },
            extra_insertion_depth: 0.0,
            ..Default::default()
        };
        let (out, counts) = pairs(&p);
        assert_eq!(out.len(), 2, "{out:?}");
        assert_eq!(counts, PairCounts { formed: 2, kept: 2 });
        let first = out[0];
        assert_eq!((first.left, first.right), (9.5, 29.5));
        // 20 samples at the finger-tip depth 0.775 m with focal 380: 40.8 mm.
        assert!((first.object_width - 20.0 * 0.775f32 as f64 / 380.0).abs() < 1e-6);
        assert!((first.convex_height - 0.04).abs() < 1e-6);
        assert!((first.z_tip - 0.775).abs() < 1e-6);
    }

    #[test]
    fn opening_width_list_changes_only_the_snapped_opening() {
        // At the paper's fixed depth (the deeper tips read the footprint, which depends on the opening).
        let fixed = TwoFingerParams { extra_insertion_depth: 0.0, ..Default::default() };
        let one = TwoFingerParams {
            hand: TwoFingerHand { opening_widths: vec![0.085], ..fixed.hand.clone() },
            ..fixed.clone()
        };
        let many: Vec<f64> = (0..20).map(|i| 0.01 + 0.075 * (i as f64 + 1.0) / 20.0).collect();
        let twenty = TwoFingerParams { hand: TwoFingerHand { opening_widths: many, ..fixed.hand.clone() }, ..fixed };
        let (a, ca) = pairs(&one);
        let (b, cb) = pairs(&twenty);
        assert_eq!(ca, cb);
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(&b) {
            assert_eq!(Pair { opening: 0.0, ..*x }, Pair { opening: 0.0, ..*y });
            assert!(x.opening >= y.opening);
        }
    }

    #[test]
    fn too_little_room_at_the_snapped_opening_drops_the_pair() {
        let (depth, object, lefts, mut rights) = two_boxes();
        rights[0].reach = 3; // an obstacle 6 mm beyond the right contact of the first box
        let p = TwoFingerParams::default();
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, maps(&depth, &object), &lefts, &rights, &p, &cfg, &mut out, &mut counts);
        assert_eq!(counts, PairCounts { formed: 2, kept: 1 });
        assert_eq!(out[0].left, 39.5);
    }

    #[test]
    fn pairs_wider_than_the_object_width_limit_are_refused_after_the_tips_go_down() {
        // Each box is 20 samples at the deepened tip depth 0.795 m: 41.8 mm.
        let wide = TwoFingerParams {
            hand: TwoFingerHand { max_opening: 0.3, opening_widths: vec![], ..TwoFingerHand::default() },
            ..Default::default()
        };
        let width = 20.0 * 0.795f32 as f64 / 380.0;
        let (out, _) = pairs(&TwoFingerParams { max_object_width: width + 1e-6, ..wide.clone() });
        assert_eq!(out.len(), 2, "at the limit: kept");
        // Just under it: refused, although at the paper's depth (0.775 m: 40.8 mm) it would pass.
        let (out, counts) = pairs(&TwoFingerParams { max_object_width: width - 1e-4, ..wide });
        assert!(out.is_empty(), "{out:?}");
        assert_eq!(counts, PairCounts { formed: 2, kept: 0 });
    }

    #[test]
    fn low_convex_portion_and_unequal_tops_are_refused() {
        let depth = vec![0.7f32; 40]; // a solid interior, so that only the tested rule can refuse
        let object = vec![true; 40];
        let p = TwoFingerParams::default();
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        // 5 mm edges: below the 8 mm minimum convex height.
        let l = [cand(Side::Left, 5, 6, 0.795, 0.8)];
        let r = [cand(Side::Right, 25, 24, 0.795, 0.8)];
        pair_row(0, maps(&depth, &object), &l, &r, &p, &cfg, &mut out, &mut counts);
        // Tops 20 mm apart: the fingers (15 mm insertion) cannot reach the lower one.
        let l = [cand(Side::Left, 5, 6, 0.74, 0.8)];
        let r = [cand(Side::Right, 25, 24, 0.76, 0.8)];
        pair_row(0, maps(&depth, &object), &l, &r, &p, &cfg, &mut out, &mut counts);
        assert!(out.is_empty());
    }

    #[test]
    fn tips_go_down_to_the_clearance_above_the_floor_within_the_extra_depth() {
        // Boxes 40 mm tall on a floor at 0.8 m: the tips may go 15 + 20 mm below the 0.76 top, and the
        // floor (4 mm clearance) allows 0.796: 0.795 wins.
        let (out, _) = pairs(&TwoFingerParams {
            hand: TwoFingerHand { max_opening: 0.3, opening_widths: vec![], ..TwoFingerHand::default() },
            ..Default::default()
        });
        assert_eq!(out.len(), 2);
        assert!(out.iter().all(|p| (p.z_tip - 0.795).abs() < 1e-6), "{out:?}");
        // The width is measured where the fingers close: 20 samples at 0.795 m.
        assert!((out[0].object_width - 20.0 * 0.795f32 as f64 / 380.0).abs() < 1e-6);
        // A larger allowance: the floor stops the tips 4 mm above it.
        let p = TwoFingerParams {
            extra_insertion_depth: 0.04,
            hand: TwoFingerHand { max_opening: 0.3, opening_widths: vec![], ..TwoFingerHand::default() },
            ..Default::default()
        };
        let (out, _) = pairs(&p);
        assert!(out.iter().all(|p| (p.z_tip - 0.796).abs() < 1e-6), "{out:?}");
    }

    #[test]
    fn a_reading_under_one_finger_stops_both_tips_above_it() {
        // A ledge 25 mm below the first box's top under its left finger (columns 4..=8).
        let (mut depth, object, lefts, rights) = two_boxes();
        depth[4..9].fill(0.785);
        let p = TwoFingerParams {
            hand: TwoFingerHand { max_opening: 0.3, opening_widths: vec![], ..TwoFingerHand::default() },
            ..Default::default()
        };
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, maps(&depth, &object), &lefts, &rights, &p, &cfg, &mut out, &mut counts);
        assert_eq!(out.len(), 2);
        assert!((out[0].z_tip - 0.781).abs() < 1e-6, "{:?}", out[0]);
        assert!((out[1].z_tip - 0.795).abs() < 1e-6, "{:?}", out[1]);
    }

    #[test]
    fn a_ledge_above_the_paper_depth_keeps_the_paper_depth() {
        // A ledge 16 mm below the top (closer than 15 mm + 4 mm clearance): no deeper than 0.775.
        let (mut depth, object, lefts, rights) = two_boxes();
        depth[4..9].fill(0.776);
        let p = TwoFingerParams::default();
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, maps(&depth, &object), &lefts, &rights, &p, &cfg, &mut out, &mut counts);
        assert!((out[0].z_tip - 0.775).abs() < 1e-6, "{:?}", out[0]);
    }

    #[test]
    fn a_deeper_tip_that_needs_a_wider_opening_than_the_hand_has_keeps_the_paper_fit() {
        // 38 samples of 2 mm-ish at 0.775 m is 77.5 mm: with 10 mm clearance it needs 87.5 mm > 85 mm
        // at 0.775 already, so use a box that just fits at the paper depth and not deeper.
        let mut depth = vec![0.8f32; 80];
        depth[10..46].fill(0.76);
        let object: Vec<bool> = depth.iter().map(|&z| z < 0.795).collect();
        let l = [cand(Side::Left, 9, 10, 0.76, 0.8)];
        let r = [cand(Side::Right, 46, 45, 0.76, 0.8)];
        // 36 samples: 73.4 mm at 0.775 (opening 0.085 continuous max fits 83.4), 75.3 mm at 0.795.
        // (15 mm down a 73 mm wide box is less than the default insertion ratio: not tested here.)
        let p = TwoFingerParams {
            hand: TwoFingerHand { opening_widths: vec![], max_opening: 0.084, ..TwoFingerHand::default() },
            clearance: 0.01,
            min_insertion_ratio: 0.0,
            ..Default::default()
        };
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, maps(&depth, &object), &l, &r, &p, &cfg, &mut out, &mut counts);
        assert_eq!(out.len(), 1);
        assert!((out[0].z_tip - 0.775).abs() < 1e-6, "{:?}", out[0]);
    }

    #[test]
    fn tips_stopped_above_the_insertion_ratio_drop_the_pair() {
        // The ledge stops the first box's tips 15 mm below its top; the box is 20 samples at 0.775 m
        // (40.8 mm) wide: 0.37 widths down. The second box's tips reach 35 mm down.
        let (mut depth, object, lefts, rights) = two_boxes();
        depth[4..9].fill(0.776);
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let run = |ratio: f64| {
            let p = TwoFingerParams { min_insertion_ratio: ratio, ..Default::default() };
            let (mut out, mut counts) = (vec![], PairCounts::default());
            pair_row(0, maps(&depth, &object), &lefts, &rights, &p, &cfg, &mut out, &mut counts);
            out.iter().map(|p| p.left).collect::<Vec<_>>()
        };
        let (first, second) = (lefts[0].edge.contact(), lefts[1].edge.contact());
        assert_eq!(run(0.36), vec![first, second]);
        assert_eq!(run(0.38), vec![second], "15 mm down is 0.37 widths");
        assert!(run(0.9).is_empty(), "35 mm down is 0.86 widths");
    }
}
