//! Graspability metrics and the score (paper section 3.4): proximity, convex height, linearity
//! (and the exposure of [`exposure`](super::exposure) and the levelness of
//! [`levelness`](super::levelness), which are not the paper's).
//!
//! Linearity of the gripped portion: a finger presses on the object along its whole width, so the
//! contact edge should be present, straight and square to the closing line over the rows the finger
//! covers. For each one-finger candidate, the same-side edges nearest to its contact in the finger's
//! rows are collected and a line `x = a + b t` is fitted (least squares, t = row offset). Then
//! - coverage = fraction of the finger's rows where the edge is found (a finger hanging past the end
//!   of an object grips with part of its width only);
//! - straightness = `1 / (1 + (rms / tolerance)^2)`, rms = residual of the fit in metres;
//! - squareness = `cos^2` of the angle between the edge and the normal to the closing line
//!   (`1 / (1 + b^2)`): an oblique contact lets the object slide out along it. Both edges square to
//!   the closing line are also parallel, so this covers parallelism.
//!
//! A side's linearity is the product of the three; a pair's is the geometric mean of its two sides.
//! The score is the weighted mean of the normalised metrics (see [`Normaliser`]), in [0, 1].

use super::edges::{row_edges, Edge, EdgeConfig, Side};

/// Edges of every row of a rotated map, flat, with the offsets of each row's first edge. Within a row
/// the edges (runs that share at most an end sample) are in increasing x and so in increasing contact.
#[derive(Clone, Debug, Default)]
pub(super) struct RowEdges {
    /// All edges, row after row, each row's in increasing x.
    pub edges: Vec<Edge>,
    /// `contacts[i] = edges[i].contact()`, kept beside them: the linearity search bisects and scans
    /// these for every candidate and every finger row, and a flat `f32` slice is what makes that cheap.
    pub contacts: Vec<f32>,
    /// `edges[offsets[y]..offsets[y + 1]]` are row y's edges.
    pub offsets: Vec<usize>,
}

impl RowEdges {
    /// Empties the list, keeping the allocation.
    pub(super) fn clear(&mut self) {
        self.edges.clear();
        self.contacts.clear();
        self.offsets.clear();
        self.offsets.push(0);
    }

    /// Appends the next row without edges (a row nothing will look at).
    pub(super) fn push_empty_row(&mut self) {
        self.offsets.push(self.edges.len());
    }

    /// Appends the next row: its edges ([`row_edges`]) and their contacts.
    pub(super) fn push_row(&mut self, row: &[f32], cfg: &EdgeConfig) {
        let start = self.edges.len();
        row_edges(row, cfg, &mut self.edges);
        self.contacts.extend(self.edges[start..].iter().map(Edge::contact));
        self.offsets.push(self.edges.len());
    }

    /// Number of rows recorded.
    pub(super) fn rows(&self) -> usize {
        self.offsets.len() - 1
    }

    /// Row y's edges.
    pub(super) fn row(&self, y: usize) -> &[Edge] {
        &self.edges[self.offsets[y]..self.offsets[y + 1]]
    }
}

/// What [`side_linearity`] measured of one side's contact edge over the finger's rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct SideFit {
    /// Linearity in [0, 1] (see the module docs).
    pub linearity: f32,
    /// The outermost far column of the edge over the finger's rows: a finger as wide as those rows
    /// first touches the object where it sticks out farthest, so that is where its free space starts.
    pub outermost: u32,
    /// Angle (radians, >= 0) between the fitted edge and the normal to the closing line: how
    /// obliquely the finger pushes. 0 when fewer than two rows have the edge.
    pub obliqueness: f32,
}

/// Fits one side's contact edge over the finger's rows: its linearity, outermost column and
/// obliqueness ([`SideFit`]).
///
/// `half_width` = the finger's rows on each side of row `y`; `search` = how far (samples) from the
/// contact a neighbouring row's edge may be to count as the same edge; `metres_per_sample` converts
/// the residual; `tolerance` is the residual (metres) at which straightness is 1/2.
///
/// `cursors` remembers where each finger row's search stopped for the previous call on the same
/// row `y`: called for a row's edges in increasing contact (as [`RowEdges::row`] lists them), each
/// neighbouring row is then swept once per row instead of bisected per edge (any order gives the
/// same result, only slower).
#[allow(clippy::too_many_arguments)]
pub(super) fn side_linearity(
    rows: &RowEdges,
    y: usize,
    edge: &Edge,
    half_width: usize,
    search: f32,
    metres_per_sample: f32,
    tolerance: f32,
    cursors: &mut RowCursors,
) -> SideFit {
    let c = edge.contact();
    let mut outermost = edge.far;
    let (y0, y1) = (y.saturating_sub(half_width), (y + half_width).min(rows.rows() - 1));
    cursors.start_row(y, y1 - y0 + 1);
    // Running sums for the least-squares line x = a + b t.
    let (mut n, mut st, mut sx, mut stt, mut stx, mut sxx) = (0f32, 0f32, 0f32, 0f32, 0f32, 0f32);
    for r in y0..=y1 {
        // A row's edges are in increasing contact column: look only near the contact. The nearest
        // same-side one wins; on a tie the first (as `min_by` would).
        let (start, end) = (rows.offsets[r], rows.offsets[r + 1]);
        let contacts = &rows.contacts[start..end];
        let at = cursors.seek(r - y0, contacts, c - search);
        let mut best: Option<(usize, f32)> = None;
        for (k, &x) in contacts.iter().enumerate().skip(at) {
            if x > c + search {
                break;
            }
            let d = (x - c).abs();
            if rows.edges[start + k].side == edge.side && best.is_none_or(|(_, bd)| d < bd) {
                best = Some((k, d));
            }
        }
        if let Some((k, _)) = best {
            let (e, x) = (&rows.edges[start + k], contacts[k]);
            outermost = match edge.side {
                Side::Left => outermost.min(e.far),
                Side::Right => outermost.max(e.far),
            };
            let t = r as f32 - y as f32;
            n += 1.0;
            st += t;
            sx += x;
            stt += t * t;
            stx += t * x;
            sxx += x * x;
        }
    }
    let coverage = n / (2 * half_width + 1) as f32;
    if n < 2.0 {
        return SideFit { linearity: coverage, outermost, obliqueness: 0.0 };
    }
    let vt = stt - st * st / n;
    let vx = (sxx - sx * sx / n).max(0.0);
    let cov = stx - st * sx / n;
    let (slope, residual_ss) = if vt > 0.0 { (cov / vt, (vx - cov * cov / vt).max(0.0)) } else { (0.0, vx) };
    let rms = (residual_ss / n).sqrt() * metres_per_sample;
    let straightness = 1.0 / (1.0 + (rms / tolerance).powi(2));
    let squareness = 1.0 / (1.0 + slope * slope);
    // Rows and columns of the rotated grid are the same size, so the slope is the tangent.
    SideFit { linearity: coverage * straightness * squareness, outermost, obliqueness: slope.abs().atan() }
}

/// Per finger row of one row's [`side_linearity`] calls, the index its last search started at.
#[derive(Clone, Debug, Default)]
pub(super) struct RowCursors {
    /// The row `y` the cursors are for (`None` before the first call).
    row: Option<usize>,
    /// `at[r - y0]`: the first edge of finger row `r` whose contact is at least the last searched
    /// lower bound.
    at: Vec<usize>,
}

impl RowCursors {
    /// Starts over when the calls move to another row `y` with `count` finger rows.
    fn start_row(&mut self, y: usize, count: usize) {
        if self.row != Some(y) || self.at.len() != count {
            self.row = Some(y);
            self.at.clear();
            self.at.resize(count, 0);
        }
    }

    /// The first index of `contacts` (increasing) whose contact is not below `lo`:
    /// `contacts.partition_point(|&x| x < lo)`, walked from where finger row `slot` stopped last.
    fn seek(&mut self, slot: usize, contacts: &[f32], lo: f32) -> usize {
        let at = &mut self.at[slot];
        *at = (*at).min(contacts.len());
        while *at > 0 && contacts[*at - 1] >= lo {
            *at -= 1;
        }
        while *at < contacts.len() && contacts[*at] < lo {
            *at += 1;
        }
        *at
    }
}

/// The pair's linearity from its two sides': their geometric mean.
#[inline]
pub(super) fn pair_linearity(left: f32, right: f32) -> f32 {
    (left * right).max(0.0).sqrt()
}

/// Normalises the score's parts: nearness to the camera over a frame's candidates (1 for the nearest
/// top, 0 for the farthest; 1 for all when they are equally far), and convex height against a fixed
/// scale (a portion `height_scale` tall or more scores 1). A fixed scale, not the frame's tallest,
/// because one very tall edge (a bin wall, a flying pixel) would otherwise flatten every other
/// candidate's height part.
#[derive(Clone, Copy, Debug)]
pub(super) struct Normaliser {
    z_near: f64,
    z_far: f64,
    height_scale: f64,
}

impl Normaliser {
    /// From the candidates' tops `z_top` and the height that scores 1 (> 0).
    pub(super) fn new(z_tops: impl Iterator<Item = f64>, height_scale: f64) -> Self {
        let mut n = Normaliser { z_near: f64::INFINITY, z_far: f64::NEG_INFINITY, height_scale };
        for z in z_tops {
            n.z_near = n.z_near.min(z);
            n.z_far = n.z_far.max(z);
        }
        n
    }

    /// Proximity in [0, 1].
    pub(super) fn proximity(&self, z_top: f64) -> f64 {
        let span = self.z_far - self.z_near;
        if span > 1e-9 {
            ((self.z_far - z_top) / span).clamp(0.0, 1.0)
        } else {
            1.0
        }
    }

    /// Convex height in [0, 1].
    pub(super) fn height(&self, convex_height: f64) -> f64 {
        (convex_height / self.height_scale).clamp(0.0, 1.0)
    }
}

/// The weighted mean of the normalised parts (weights >= 0, not all zero: checked by validation).
pub(super) fn weighted_score<const N: usize>(parts: [f64; N], weights: [f64; N]) -> f64 {
    let total: f64 = weights.iter().sum();
    parts.iter().zip(&weights).map(|(p, w)| p * w).sum::<f64>() / total
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows_with_left_edges(xs: &[Option<u32>]) -> RowEdges {
        let mut r = RowEdges::default();
        r.clear();
        for x in xs {
            if let Some(far) = x {
                let e = Edge { side: Side::Left, far: *far, near: far + 1, z_top: 0.76, z_bottom: 0.8 };
                r.edges.push(e);
                r.contacts.push(e.contact());
            }
            r.offsets.push(r.edges.len());
        }
        r
    }

    #[test]
    fn a_straight_square_edge_has_linearity_one() {
        let rows = rows_with_left_edges(&[Some(10); 7]);
        let e = rows.row(3)[0];
        let fit = side_linearity(&rows, 3, &e, 3, 3.0, 0.002, 0.002, &mut RowCursors::default());
        assert_eq!(fit.outermost, 10);
        assert_eq!(fit.obliqueness, 0.0);
        assert!((fit.linearity - 1.0).abs() < 1e-6, "{fit:?}");
    }

    #[test]
    fn oblique_ragged_and_short_edges_score_lower() {
        let straight = rows_with_left_edges(&[Some(10); 7]);
        let e = straight.row(3)[0];
        let oblique = rows_with_left_edges(&[7, 8, 9, 10, 11, 12, 13].map(Some));
        let fit = side_linearity(&oblique, 3, &oblique.row(3)[0], 3, 3.5, 0.002, 0.002, &mut RowCursors::default());
        assert_eq!(fit.outermost, 7, "the finger touches first where the edge sticks out most");
        assert!((fit.linearity - 0.5).abs() < 1e-5, "45 degrees off square: cos^2 = 1/2, got {fit:?}");
        assert!((fit.obliqueness - std::f32::consts::FRAC_PI_4).abs() < 1e-5, "{fit:?}");
        let ragged = rows_with_left_edges(&[10, 12, 10, 12, 10, 12, 10].map(Some));
        let l =
            side_linearity(&ragged, 3, &ragged.row(3)[0], 3, 3.0, 0.002, 0.002, &mut RowCursors::default()).linearity;
        assert!(l < 0.7, "{l}");
        let short = rows_with_left_edges(&[None, None, None, Some(10), Some(10), Some(10), Some(10)]);
        let l = side_linearity(&short, 3, &short.row(3)[0], 3, 3.0, 0.002, 0.002, &mut RowCursors::default()).linearity;
        assert!((l - 4.0 / 7.0).abs() < 1e-6, "coverage 4 of 7 rows: {l}");
        let one_row = side_linearity(&straight, 3, &e, 0, 3.0, 0.002, 0.002, &mut RowCursors::default());
        assert_eq!(one_row, SideFit { linearity: 1.0, outermost: 10, obliqueness: 0.0 }, "one row: coverage only");
    }

    proptest::proptest! {
        /// Rows of random edges, each row's fits taken in increasing contact with one set of
        /// cursors (as the search does) and each alone (a fresh set: the bisection's answer).
        #[test]
        fn cursors_give_the_fits_of_independent_calls(
            rows_far in proptest::collection::vec(proptest::collection::vec((0u32..60, proptest::bool::ANY), 0..8), 1..14),
            half_width in 0usize..5,
            search in 0.5f32..8.0,
        ) {
            let mut rows = RowEdges::default();
            rows.clear();
            for row in &rows_far {
                let mut fars: Vec<(u32, bool)> = row.clone();
                fars.sort_by_key(|f| f.0);
                fars.dedup_by_key(|f| f.0);
                for (far, left) in fars {
                    let side = if left { Side::Left } else { Side::Right };
                    let e = Edge { side, far: far * 2 + 1, near: far * 2 + 2, z_top: 0.76, z_bottom: 0.8 };
                    rows.edges.push(e);
                    rows.contacts.push(e.contact());
                }
                rows.offsets.push(rows.edges.len());
            }
            let mut cursors = RowCursors::default();
            for y in 0..rows.rows() {
                for e in rows.row(y).to_vec() {
                    let swept = side_linearity(&rows, y, &e, half_width, search, 0.002, 0.002, &mut cursors);
                    let alone = side_linearity(&rows, y, &e, half_width, search, 0.002, 0.002, &mut RowCursors::default());
                    proptest::prop_assert_eq!(swept, alone);
                }
            }
        }
    }

    #[test]
    fn normalised_parts_and_score_stay_in_unit_range() {
        let n = Normaliser::new([0.70, 0.75, 0.80].into_iter(), 0.03);
        assert_eq!(n.proximity(0.70), 1.0);
        assert_eq!(n.proximity(0.80), 0.0);
        assert!((n.proximity(0.75) - 0.5).abs() < 1e-9);
        assert_eq!(n.height(0.04), 1.0);
        assert!((n.height(0.015) - 0.5).abs() < 1e-12);
        assert!((weighted_score([1.0, 0.5, 0.0], [1.0, 1.0, 2.0]) - 0.375).abs() < 1e-12);
        let single = Normaliser::new([0.7].into_iter(), 0.03);
        assert_eq!((single.proximity(0.7), single.height(0.0)), (1.0, 0.0));
    }
}
