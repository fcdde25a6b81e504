//! Depth edges along the rows of a rotated map: where a finger could take hold (paper section 3.2).
//!
//! The horizontal difference filter of the paper: walking a row in +x, a step that goes far -> near
//! (depth decreases by at least the threshold) is the left side of something the left finger can grip;
//! a step near -> far is the right side, for the right finger.
//!
//! Real edges are smeared over a few samples and bordered by holes, so:
//! - consecutive steps in the same direction of at least half the threshold form one edge, accepted
//!   when one of them reaches the threshold (hysteresis);
//! - a step may jump over up to `max_gap` missing samples (the sensor's shadow at an object border);
//!   a longer hole ends the row segment, and nothing is measured across it;
//! - the edge's top is the nearest reading within `settle` samples on its near side (the object
//!   surface next to the edge), its bottom the farthest reading within `settle` samples on its far side
//!   (the floor or the lower object beyond it).
//!
//! The contact (where the finger's inner face meets the object) is put half a sample beyond the last
//! far-side reading: when the edge crosses a hole, the object may extend into it, and assuming the
//! widest object keeps the opening safe.

/// Which finger an edge is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Side {
    /// Far -> near along +x: the object is to the right, the left finger goes on the left.
    Left,
    /// Near -> far along +x: the object is to the left, the right finger goes on the right.
    Right,
}

/// One edge on a row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Edge {
    /// Which finger it is for.
    pub side: Side,
    /// Column of the last reading on the far (low) side, next to the edge.
    pub far: u32,
    /// Column of the first reading on the near (high) side, next to the edge.
    pub near: u32,
    /// Depth of the edge's top (metres): the object surface by the edge.
    pub z_top: f32,
    /// Depth of the edge's bottom (metres): what lies beyond it.
    pub z_bottom: f32,
}

impl Edge {
    /// Sub-sample column of the contact: half a sample from the far-side reading toward the edge.
    #[inline]
    pub(super) fn contact(&self) -> f32 {
        match self.side {
            Side::Left => self.far as f32 + 0.5,
            Side::Right => self.far as f32 - 0.5,
        }
    }

    /// Height of the edge (metres).
    #[inline]
    pub(super) fn height(&self) -> f32 {
        self.z_bottom - self.z_top
    }
}

/// Edge detection settings, in samples of the working grid.
#[derive(Clone, Copy, Debug)]
pub(super) struct EdgeConfig {
    /// Depth jump (metres) one step of an edge must reach.
    pub strong: f32,
    /// Depth jump (metres) a step needs to extend an edge (half of `strong`).
    pub weak: f32,
    /// How many samples to search on each side for the edge's top and bottom.
    pub settle: usize,
    /// Longest run of missing samples a step may jump.
    pub max_gap: usize,
}

/// A run of same-direction steps under construction: from column `start` to column `end`.
#[derive(Clone, Copy)]
struct Run {
    falling: bool,
    start: usize,
    end: usize,
    strong: bool,
}

/// Appends the edges of `row` (depths in metres, `NaN` = no reading) to `out`, in increasing x.
pub(super) fn row_edges(row: &[f32], cfg: &EdgeConfig, out: &mut Vec<Edge>) {
    let mut prev: Option<usize> = None;
    let mut run: Option<Run> = None;
    let mut x = 0;
    while x < row.len() {
        // Most of a row is surface: readings whose step from the one before is below `weak`. With
        // no run open such a step starts, extends and ends nothing, so the whole stretch is skipped
        // in one scan that only moves `prev` (most of the per-sample work below is branching).
        if run.is_none() && x > 0 && prev == Some(x - 1) {
            let end = gentle_run_end(row, x, cfg.weak);
            if end > x {
                prev = Some(end - 1);
                x = end;
                continue;
            }
        }
        let z = row[x];
        if !z.is_nan() {
            if let Some(p) = prev {
                step(row, (p, x), cfg, &mut run, out);
            }
            prev = Some(x);
        }
        x += 1;
    }
    if let Some(r) = run {
        finish(row, r, cfg, out);
    }
}

/// One step from the reading at `p` to the reading at `x` (`p < x`, holes between): extends the
/// open run, or finishes it and maybe opens the next.
fn step(row: &[f32], (p, x): (usize, usize), cfg: &EdgeConfig, run: &mut Option<Run>, out: &mut Vec<Edge>) {
    if x - p - 1 > cfg.max_gap {
        if let Some(r) = run.take() {
            finish(row, r, cfg, out);
        }
        return;
    }
    let d = row[x] - row[p];
    let dir = if d <= -cfg.weak {
        Some(true)
    } else if d >= cfg.weak {
        Some(false)
    } else {
        None
    };
    let strong = d.abs() >= cfg.strong;
    match (run.as_mut(), dir) {
        (Some(r), Some(falling)) if r.falling == falling => {
            r.end = x;
            r.strong |= strong;
        }
        _ => {
            if let Some(r) = run.take() {
                finish(row, r, cfg, out);
            }
            *run = dir.map(|falling| Run { falling, start: p, end: x, strong });
        }
    }
}

/// The first index `j >= from` (`from >= 1`, `row[from - 1]` a reading) whose step from the sample
/// before is not gentle: `row[j]` has no reading or `|row[j] - row[j - 1]| >= weak` (`row.len()`
/// when there is none). A gentle step is one [`step`] gives no direction. Checked eight steps at a
/// time without branching, which the compiler vectorises, then the exact index inside the block.
// `!(|d| < weak)`, not `|d| >= weak`: a step to a missing reading (NaN) ends the stretch too.
#[allow(clippy::neg_cmp_op_on_partial_ord)]
fn gentle_run_end(row: &[f32], from: usize, weak: f32) -> usize {
    let mut j = from;
    while j + 8 <= row.len() {
        let block = &row[j - 1..j + 8];
        let mut ends = false;
        for k in 0..8 {
            ends |= !((block[k + 1] - block[k]).abs() < weak);
        }
        if ends {
            break;
        }
        j += 8;
    }
    while j < row.len() && (row[j] - row[j - 1]).abs() < weak {
        j += 1;
    }
    j
}

/// Turns a finished run into an edge (if it has a strong step) with its settled top and bottom.
fn finish(row: &[f32], r: Run, cfg: &EdgeConfig, out: &mut Vec<Edge>) {
    if !r.strong {
        return;
    }
    let n = row.len();
    // Falling depth along +x = far -> near = a left edge.
    let (side, far, near) = if r.falling { (Side::Left, r.start, r.end) } else { (Side::Right, r.end, r.start) };
    let (top_range, bottom_range) = match side {
        Side::Left => (near..(near + cfg.settle + 1).min(n), far.saturating_sub(cfg.settle)..far + 1),
        Side::Right => (near.saturating_sub(cfg.settle)..near + 1, far..(far + cfg.settle + 1).min(n)),
    };
    // `f32::min` / `max` skip NaN; the range always holds the (valid) near / far reading itself.
    let z_top = row[top_range].iter().fold(f32::INFINITY, |a, &b| a.min(b));
    let z_bottom = row[bottom_range].iter().fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    out.push(Edge { side, far: far as u32, near: near as u32, z_top, z_bottom });
}

#[cfg(test)]
mod tests {
    use super::*;

    const CFG: EdgeConfig = EdgeConfig { strong: 0.004, weak: 0.002, settle: 2, max_gap: 2 };

    /// The straightforward per-sample walk that `row_edges` must equal (it was `row_edges` until
    /// the gentle stretches were skipped in one scan).
    fn row_edges_reference(row: &[f32], cfg: &EdgeConfig) -> Vec<Edge> {
        let (mut out, mut prev, mut run) = (vec![], None, None);
        for (x, &z) in row.iter().enumerate() {
            if z.is_nan() {
                continue;
            }
            if let Some(p) = prev {
                step(row, (p, x), cfg, &mut run, &mut out);
            }
            prev = Some(x);
        }
        if let Some(r) = run {
            finish(row, r, cfg, &mut out);
        }
        out
    }

    proptest::proptest! {
        /// Rows of plateaus, ramps, noise and holes, at thresholds down to zero and below.
        #[test]
        fn skipping_gentle_stretches_finds_the_same_edges(
            pieces in proptest::collection::vec((0u8..4, 1usize..40, 0.5f32..1.0, -0.01f32..0.01), 0..12),
            weak_mm in -1i32..10,
            strong_extra_mm in 0i32..10,
            quantised in proptest::bool::ANY,
            settle in 0usize..4,
            max_gap in 0usize..4,
        ) {
            let mut row = vec![];
            for (kind, len, z, slope) in pieces {
                for i in 0..len {
                    row.push(match kind {
                        0 => z,                                   // plateau
                        1 => z + slope * i as f32,                // ramp
                        2 => z + slope * ((i * 7919) % 13) as f32 / 13.0, // noise
                        _ => f32::NAN,                            // hole
                    });
                }
            }
            if quantised {
                // Millimetre depths against millimetre thresholds: steps of exactly the threshold.
                row.iter_mut().for_each(|z| *z = (*z * 1000.0).round() / 1000.0);
            }
            let (weak, strong) = (weak_mm as f32 / 1000.0, (weak_mm + strong_extra_mm) as f32 / 1000.0);
            let cfg = EdgeConfig { strong, weak, settle, max_gap };
            let mut fast = vec![];
            row_edges(&row, &cfg, &mut fast);
            proptest::prop_assert_eq!(fast, row_edges_reference(&row, &cfg));
        }
    }

    fn edges(row: &[f32]) -> Vec<Edge> {
        let mut out = vec![];
        row_edges(row, &CFG, &mut out);
        out
    }

    #[test]
    fn a_box_profile_has_a_left_then_a_right_edge() {
        let row = [0.8, 0.8, 0.8, 0.76, 0.76, 0.76, 0.76, 0.8, 0.8];
        let e = edges(&row);
        assert_eq!(e.len(), 2);
        assert_eq!((e[0].side, e[0].far, e[0].near), (Side::Left, 2, 3));
        assert_eq!((e[1].side, e[1].far, e[1].near), (Side::Right, 7, 6));
        assert_eq!((e[0].z_top, e[0].z_bottom), (0.76, 0.8));
        assert_eq!(e[0].contact(), 2.5);
        assert_eq!(e[1].contact(), 6.5);
    }

    #[test]
    fn a_smeared_edge_is_one_edge_and_a_gentle_slope_none() {
        let smeared = [0.8, 0.8, 0.797, 0.792, 0.787, 0.78, 0.78];
        let e = edges(&smeared);
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].far, e[0].near), (1, 5));
        let gentle: Vec<f32> = (0..10).map(|i| 0.8 - 0.003 * i as f32).collect();
        assert!(edges(&gentle).is_empty(), "no step reaches the threshold");
    }

    #[test]
    fn short_holes_are_bridged_and_long_holes_break_the_row() {
        let nan = f32::NAN;
        let short = [0.8, 0.8, nan, nan, 0.76, 0.76];
        let e = edges(&short);
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].far, e[0].near), (1, 4));
        assert_eq!(e[0].contact(), 1.5, "the object may fill the hole: widest assumption");
        let long = [0.8, 0.8, nan, nan, nan, 0.76, 0.76];
        assert!(edges(&long).is_empty());
        assert!(edges(&[nan; 5]).is_empty());
    }

    #[test]
    fn top_and_bottom_settle_within_the_window_and_ignore_holes() {
        let nan = f32::NAN;
        // Uneven top: the nearest reading within 2 samples of the edge is the top; the hole is skipped.
        let row = [0.80, 0.80, 0.80, 0.77, nan, 0.769, 0.768, 0.77];
        let e = edges(&row);
        assert_eq!(e.len(), 1);
        assert_eq!((e[0].far, e[0].near), (2, 3));
        assert_eq!(e[0].z_top, 0.769);
        assert_eq!(e[0].z_bottom, 0.80);
    }
}
