//! Window sums over a rectangle of an image, computed band by band of rows in parallel.
//!
//! The plane fits and the normal variances need, at every pixel of a rectangle, channel sums over a
//! square window whose size varies per pixel (metric windows). A summed-area table answers any window
//! in four look-ups; one table over the whole rectangle is several megabytes of f64 (9 channels for
//! the plane fits), written once and read back from far cache levels. Here each band of rows builds its
//! own small table over its rows plus a `halo` of rows above and below (the largest half-window), uses
//! it while it is still in the core's cache, and reuses its allocation for the next band it runs.
//!
//! The halo rows are summed by both bands that need them: with bands of at least
//! [`BAND_HALO_RATIO`] halos, that is at most a quarter more table rows, for any window size.
//! Window sums equal the whole-image table's up to floating-point rounding (they are differences of
//! prefix sums started at the band's top instead of the image's top, so if anything closer to exact).

use rayon::prelude::*;

use super::integral::Integral;
use super::working::Rect;

/// Fewest output rows per band: fewer bands would leave the second core idle on small crops, more
/// would spend most of the work on halos.
pub(super) const MIN_BAND_ROWS: usize = 16;

/// Bands are at least this many halos tall, so the halo rows (two per band) cost at most a quarter of
/// the band's own rows.
pub(super) const BAND_HALO_RATIO: usize = 8;

/// One band's summed-area table, addressed in image coordinates.
#[derive(Clone, Debug, Default)]
pub(super) struct Tile<const N: usize> {
    table: Integral<N>,
    /// Image column and row of the table's pixel (0, 0).
    u0: usize,
    v0: usize,
}

impl<const N: usize> Tile<N> {
    /// Channel sums over the `(2 half + 1)^2` window centred on image pixel (u, v), clipped to the
    /// image, and the number of pixels the clipped window covers. `half` must not exceed the halo the
    /// tile was built with (the table then reaches every window, except where the image ends).
    #[inline]
    pub(super) fn window(&self, u: usize, v: usize, half: usize) -> ([f64; N], usize) {
        self.table.window(u - self.u0, v - self.v0, half)
    }
}

/// Pixels whose window sums a stage turns into results together (see [`Batch`]).
pub(super) const BATCH: usize = 8;

/// The window sums of up to [`BATCH`] pixels of one row, channel by channel: the per-pixel solves
/// (plane fits, variances) are divisions and square roots, whose latency one pixel at a time leaves
/// the core waiting; over a batch laid out like this the compiler emits packed instructions, two
/// pixels per division. Packed and scalar IEEE operations round alike, so a batch's results are the
/// same floats as one pixel's solve at a time.
#[derive(Clone, Debug)]
pub(super) struct Batch<const N: usize> {
    /// `sums[c][k]`: channel `c` of lane `k`. Lanes from `len` on hold stale or zero sums, whose
    /// (meaningless, possibly infinite or NaN) results the solvers compute and callers ignore.
    pub sums: [[f64; BATCH]; N],
    /// The image column of each lane in use.
    pub columns: [usize; BATCH],
    /// Lanes in use.
    pub len: usize,
}

impl<const N: usize> Default for Batch<N> {
    fn default() -> Self {
        Batch { sums: [[0.0; BATCH]; N], columns: [0; BATCH], len: 0 }
    }
}

impl<const N: usize> Batch<N> {
    /// Adds the sums of the pixel at `column`; true when the batch is then full.
    #[inline]
    pub(super) fn push(&mut self, column: usize, sums: [f64; N]) -> bool {
        let k = self.len;
        for (channel, x) in self.sums.iter_mut().zip(sums) {
            channel[k] = x;
        }
        self.columns[k] = column;
        self.len += 1;
        self.len == BATCH
    }

    /// Empties the batch for the next pixels (the stale sums stay, see [`Batch::sums`]).
    #[inline]
    pub(super) fn clear(&mut self) {
        self.len = 0;
    }

    /// The lanes in use with their columns.
    pub(super) fn lanes(&self) -> impl Iterator<Item = (usize, usize)> + '_ {
        self.columns[..self.len].iter().copied().enumerate()
    }
}

/// Band height (output rows) for windows of at most `halo` pixels of half-size.
pub(super) fn band_rows(halo: usize) -> usize {
    MIN_BAND_ROWS.max(BAND_HALO_RATIO * halo)
}

/// Fills the rows `rect.1..rect.3` of `out` (a `width x height` image, row-major) band by band of
/// `band_rows` rows, in parallel: each band builds a [`Tile`] of `value(u, v)` over its rows and the
/// rect's columns, both grown by `halo` (clipped to the image; `None` adds nothing), then calls
/// `per_row(v, row, &tile)` for each of its rows, `row` being the whole image row `v` of `out`.
#[allow(clippy::too_many_arguments)]
pub(super) fn for_each_band<T: Send, const N: usize>(
    out: &mut [T],
    (width, height): (usize, usize),
    rect: Rect,
    halo: usize,
    band_rows: usize,
    value: impl Fn(usize, usize) -> Option<[f64; N]> + Sync,
    per_row: impl Fn(usize, &mut [T], &Tile<N>) + Sync,
) {
    let (i0, j0, i1, j1) = rect;
    if i0 >= i1 || j0 >= j1 {
        return;
    }
    let band_rows = band_rows.max(1);
    let (t0, t1) = (i0.saturating_sub(halo), (i1 + halo).min(width));
    out[j0 * width..j1 * width].par_chunks_mut(band_rows * width).enumerate().for_each_init(
        Tile::<N>::default,
        |tile, (b, band)| {
            let r0 = j0 + b * band_rows;
            let r1 = r0 + band.len() / width;
            let (s0, s1) = (r0.saturating_sub(halo), (r1 + halo).min(height));
            tile.u0 = t0;
            tile.v0 = s0;
            tile.table.rebuild(t1 - t0, s1 - s0, |u, v| value(t0 + u, s0 + v));
            for (dv, row) in band.chunks_mut(width).enumerate() {
                per_row(r0 + dv, row, tile);
            }
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // Integer-valued channels: every sum is exact, so the banded sums must equal a direct loop
        // over each window bit for bit, whatever the band height, halo, rect and clipping.
        #[test]
        fn banded_window_sums_equal_direct_sums(
            (w, h) in (1usize..30, 1usize..70),
            rect in (0usize..30, 0usize..70, 0usize..30, 0usize..70),
            halo in 0usize..5,
            band in 1usize..12,
            seed in any::<u64>(),
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let cells: Vec<Option<[f64; 2]>> =
                (0..w * h).map(|_| (next() % 4 != 0).then(|| [1.0, (next() % 100) as f64])).collect();
            let halves: Vec<usize> = (0..w * h).map(|_| (next() % (halo as u64 + 1)) as usize).collect();
            let (a, b, c, d) = rect;
            let rect = ((a % w).min(c % w), (b % h).min(d % h), (a % w).max(c % w) + 1, (b % h).max(d % h) + 1);
            let mut out = vec![None; w * h];
            for_each_band(&mut out, (w, h), rect, halo, band, |u, v| cells[v * w + u], |v, row, tile| {
                for (u, o) in row.iter_mut().enumerate().take(rect.2).skip(rect.0) {
                    *o = Some(tile.window(u, v, halves[v * w + u]));
                }
            });
            for v in 0..h {
                for u in 0..w {
                    let got = out[v * w + u];
                    if !(rect.0..rect.2).contains(&u) || !(rect.1..rect.3).contains(&v) {
                        prop_assert!(got.is_none(), "({}, {}) outside the rect", u, v);
                        continue;
                    }
                    let k = halves[v * w + u];
                    let (x0, y0, x1, y1) = (u.saturating_sub(k), v.saturating_sub(k), (u + k + 1).min(w), (v + k + 1).min(h));
                    let mut sum = [0.0; 2];
                    for y in y0..y1 {
                        for x in x0..x1 {
                            if let Some(c) = cells[y * w + x] {
                                sum[0] += c[0];
                                sum[1] += c[1];
                            }
                        }
                    }
                    prop_assert_eq!(got, Some((sum, (x1 - x0) * (y1 - y0))), "pixel ({}, {})", u, v);
                }
            }
        }
    }
}
