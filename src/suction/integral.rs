//! Summed-area tables (integral images) of `N` f64 channels, built in parallel row blocks.
//!
//! `table[(v, u)]` holds the sum of every channel over the pixels `[0, u) x [0, v)`, so the sum over
//! any rectangle costs four look-ups whatever its size: this is what makes the plane fits and normal
//! variances cost the same per pixel for every window size.
//!
//! Parallel build: each block of rows is summed on its own (prefix along the row, then down the block);
//! the blocks' last rows are then chained sequentially (a few rows of work) and each block adds the sum
//! of the blocks above it, again in parallel.

use rayon::prelude::*;

/// An integral image of `N` channels over a `width x height` image.
#[derive(Clone, Debug)]
pub struct Integral<const N: usize> {
    width: usize,
    height: usize,
    /// `(height + 1) x (width + 1)` prefix sums, row-major; row 0 and column 0 are zero.
    table: Vec<[f64; N]>,
}

/// Fewest rows per parallel block.
const MIN_BLOCK_ROWS: usize = 32;

impl<const N: usize> Integral<N> {
    /// Builds the table of `value(u, v)` for every pixel (column u, row v); `None` adds nothing (how
    /// holes are excluded from every sum).
    pub fn build(width: usize, height: usize, value: impl Fn(usize, usize) -> Option<[f64; N]> + Sync) -> Self {
        let stride = width + 1;
        let mut table = vec![[0.0; N]; stride * (height + 1)];
        // One block per thread: every block but the first is passed over twice (local sums, then the
        // blocks above), so fewer blocks cost less memory traffic.
        let block_rows = MIN_BLOCK_ROWS.max(height.div_ceil(rayon::current_num_threads()));
        // Blocks of rows 1..=height, each summed as if it were alone.
        table[stride..].par_chunks_mut(stride * block_rows).enumerate().for_each(|(b, block)| {
            let rows = block.len() / stride;
            for r in 0..rows {
                let v = b * block_rows + r;
                let (above, this) = block.split_at_mut(r * stride);
                let this = &mut this[..stride];
                let mut run = [0.0; N];
                for u in 0..width {
                    if let Some(x) = value(u, v) {
                        for c in 0..N {
                            run[c] += x[c];
                        }
                    }
                    this[u + 1] = run;
                }
                if r > 0 {
                    let prev = &above[(r - 1) * stride..r * stride];
                    for (t, p) in this.iter_mut().zip(prev) {
                        for c in 0..N {
                            t[c] += p[c];
                        }
                    }
                }
            }
        });
        // Chain the blocks: offset of block b = sum of the last rows of blocks 0..b.
        let block_count = height.div_ceil(block_rows);
        let mut offsets: Vec<Vec<[f64; N]>> = Vec::with_capacity(block_count);
        offsets.push(vec![[0.0; N]; stride]);
        for b in 1..block_count {
            let last_row_of_prev = b * block_rows; // table row index (1-based rows)
            let prev_last = &table[last_row_of_prev * stride..(last_row_of_prev + 1) * stride];
            let mut off = offsets[b - 1].clone();
            for (o, p) in off.iter_mut().zip(prev_last) {
                for c in 0..N {
                    o[c] += p[c];
                }
            }
            offsets.push(off);
        }
        table[stride..].par_chunks_mut(stride * block_rows).enumerate().skip(1).for_each(|(b, block)| {
            let off = &offsets[b];
            for row in block.chunks_mut(stride) {
                for (t, o) in row.iter_mut().zip(off) {
                    for c in 0..N {
                        t[c] += o[c];
                    }
                }
            }
        });
        Integral { width, height, table }
    }

    /// Image width.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Image height.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Channel sums over the pixels `[u0, u1) x [v0, v1)` (the caller clips to the image).
    #[inline]
    pub fn sum(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> [f64; N] {
        let s = self.width + 1;
        let (a, b, c, d) =
            (&self.table[v0 * s + u0], &self.table[v0 * s + u1], &self.table[v1 * s + u0], &self.table[v1 * s + u1]);
        let mut out = [0.0; N];
        for k in 0..N {
            out[k] = d[k] - b[k] - c[k] + a[k];
        }
        out
    }

    /// Channel sums over the `(2 half + 1)^2` window centred on (u, v), clipped to the image, and the
    /// number of pixels the clipped window covers.
    #[inline]
    pub fn window(&self, u: usize, v: usize, half: usize) -> ([f64; N], usize) {
        let (u0, v0) = (u.saturating_sub(half), v.saturating_sub(half));
        let (u1, v1) = ((u + half + 1).min(self.width), (v + half + 1).min(self.height));
        (self.sum(u0, v0, u1, v1), (u1 - u0) * (v1 - v0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_sums_match_direct_sums_across_block_boundaries() {
        let (w, h) = (7, 100); // several row blocks
        let value = |i: usize| if i % 5 == 0 { None } else { Some([1.0, i as f64]) };
        let t = Integral::<2>::build(w, h, |u, v| value(v * w + u));
        for &(u0, v0, u1, v1) in &[(0, 0, 7, 100), (2, 30, 5, 34), (1, 63, 6, 97), (3, 3, 3, 9)] {
            let mut direct = [0.0; 2];
            for v in v0..v1 {
                for u in u0..u1 {
                    if let Some(x) = value(v * w + u) {
                        direct[0] += x[0];
                        direct[1] += x[1];
                    }
                }
            }
            assert_eq!(t.sum(u0, v0, u1, v1), direct);
        }
    }
}
