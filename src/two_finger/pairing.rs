//! Pairing left- and right-finger candidates on one row into grasp candidates (paper section 3.3).
//!
//! In the rotated map the two fingers of a grasp lie on one row, so a left candidate pairs with the
//! right candidates to its right whose distance is a graspable object width. A pair is kept when
//! - `min_opening <= object_width` and `object_width + clearance <= max_opening` (object width = the
//!   metric distance between the contacts, at the finger-tip depth);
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

use super::edges::Edge;
use super::params::TwoFingerParams;

/// A one-finger insertion candidate: an edge that passed the interference check.
#[derive(Clone, Copy, Debug)]
pub struct SideCandidate {
    /// The edge.
    pub edge: Edge,
    /// Linearity of its contact edge over the finger width, in [0, 1].
    pub linearity: f32,
    /// Free columns outward from the edge's far column (see [`insertion::reach`](super::insertion::reach)).
    pub reach: u32,
}

/// A grasp candidate in rotated-grid coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pair {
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
pub struct PairConfig {
    /// Working-grid focal length (samples per metre at 1 m depth): `width_m = samples * z / focal`.
    pub focal: f64,
    /// Upper bound on a pair's span in samples (the widest opening at the nearest depth).
    pub max_span: f32,
}

/// Counts of one row's (or one angle's) pairing.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PairCounts {
    /// Pairs that pass every geometric test before the opening is snapped.
    pub formed: usize,
    /// Pairs kept after snapping and the check at the snapped opening.
    pub kept: usize,
}

/// Pairs row `y`'s candidates (each list in increasing contact column), appending to `out`.
/// `depth` and `object` are the row of the rotated map.
#[allow(clippy::too_many_arguments)]
pub fn pair_row(
    y: usize,
    depth: &[f32],
    object: &[bool],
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
        let deepest_allowed = l.edge.z_top + ins + tol; // no z_tip of this left candidate exceeds it
        for r in &rights[start..] {
            let cr = r.edge.contact();
            if cr - cl > cfg.max_span {
                break;
            }
            let near_r = r.edge.near as usize;
            while scanned <= near_r {
                deepest = deepest.max(depth[scanned]); // NaN (no reading) is skipped by max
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
            let object_width = (cr - cl) as f64 * z_tip as f64 / cfg.focal;
            if object_width < params.min_opening || object_width + params.clearance > params.max_opening {
                continue;
            }
            let centre = ((cl + cr) * 0.5).round() as usize;
            if !object[centre] || depth[centre].is_nan() {
                continue;
            }
            counts.formed += 1;
            let Some(opening) = params.snap_opening(object_width) else { continue };
            // The gap each finger leaves at this opening plus its thickness, in samples at the nearer top.
            let gap = (opening - object_width) / 2.0;
            let samples = ((gap + params.finger_thickness) * cfg.focal / lt.min(rt) as f64).ceil() as u32;
            if l.reach < samples || r.reach < samples {
                continue;
            }
            counts.kept += 1;
            out.push(Pair {
                row: y as u32,
                left: cl,
                right: cr,
                z_top,
                z_tip,
                convex_height,
                object_width,
                opening,
                linearity: super::score::pair_linearity(l.linearity, r.linearity),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::edges::Side;
    use super::*;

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

    fn pairs(params: &TwoFingerParams) -> (Vec<Pair>, PairCounts) {
        let (depth, object, lefts, rights) = two_boxes();
        let cfg = PairConfig { focal: 380.0, max_span: 200.0 };
        let (mut out, mut counts) = (vec![], PairCounts::default());
        pair_row(0, &depth, &object, &lefts, &rights, params, &cfg, &mut out, &mut counts);
        (out, counts)
    }

    #[test]
    fn each_box_pairs_with_itself_and_never_across_the_gap() {
        let p = TwoFingerParams { max_opening: 0.3, opening_widths: vec![], ..Default::default() };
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
        let one = TwoFingerParams { opening_widths: vec![0.085], ..Default::default() };
        let many: Vec<f64> = (0..20).map(|i| 0.01 + 0.075 * (i as f64 + 1.0) / 20.0).collect();
        let twenty = TwoFingerParams { opening_widths: many, ..Default::default() };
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
        pair_row(0, &depth, &object, &lefts, &rights, &p, &cfg, &mut out, &mut counts);
        assert_eq!(counts, PairCounts { formed: 2, kept: 1 });
        assert_eq!(out[0].left, 39.5);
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
        pair_row(0, &depth, &object, &l, &r, &p, &cfg, &mut out, &mut counts);
        // Tops 20 mm apart: the fingers (15 mm insertion) cannot reach the lower one.
        let l = [cand(Side::Left, 5, 6, 0.74, 0.8)];
        let r = [cand(Side::Right, 25, 24, 0.76, 0.8)];
        pair_row(0, &depth, &object, &l, &r, &p, &cfg, &mut out, &mut counts);
        assert!(out.is_empty());
    }
}
