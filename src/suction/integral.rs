//! Summed-area tables (integral images) of `N` f64 channels.
//!
//! `table[(v, u)]` holds the sum of every channel over the pixels `[0, u) x [0, v)`, so the sum over
//! any rectangle costs four look-ups whatever its size: this is what makes the plane fits and normal
//! variances cost the same per pixel for every window size.
//!
//! A table is built by one thread: the stages build one small table per band of rows in parallel
//! ([`super::bands`]), and [`Integral::rebuild`] reuses a table's allocation from band to band.

/// An integral image of `N` channels over a `width x height` image.
#[derive(Clone, Debug, Default)]
pub(super) struct Integral<const N: usize> {
    width: usize,
    height: usize,
    /// `(height + 1) x (width + 1)` prefix sums, row-major; row 0 and column 0 are zero. Its capacity
    /// is kept from build to build.
    table: Vec<[f64; N]>,
}

impl<const N: usize> Integral<N> {
    /// Builds the table of `value(u, v)` for every pixel (column u, row v); `None` adds nothing (how
    /// holes are excluded from every sum). The estimator reuses one table per band with
    /// [`Integral::rebuild`]; this is for the tests.
    #[cfg(test)]
    pub(super) fn build(width: usize, height: usize, value: impl Fn(usize, usize) -> Option<[f64; N]>) -> Self {
        let mut t = Integral::default();
        t.rebuild(width, height, value);
        t
    }

    /// [`Integral::build`] into this table's allocation, which it only grows: every entry is
    /// written once, in order, and nothing is zero-filled first (a band's table is most of a
    /// megabyte, and bands are many per frame).
    pub(super) fn rebuild(&mut self, width: usize, height: usize, value: impl Fn(usize, usize) -> Option<[f64; N]>) {
        let stride = width + 1;
        self.width = width;
        self.height = height;
        self.table.clear();
        self.table.reserve(stride * (height + 1));
        self.table.resize(stride, [0.0; N]);
        for v in 0..height {
            let above = self.table.len() - stride;
            self.table.push([0.0; N]);
            // Prefix along the row, plus the table row above: the sum over [0, u + 1) x [0, v + 1).
            // A hole adds +0.0, the same as adding nothing: `run` starts at +0.0 and a sum is -0.0
            // only when both terms are, so `run` is never -0.0, and `x + 0.0 == x` for every other x.
            let mut run = [0.0; N];
            for u in 0..width {
                let x = value(u, v).unwrap_or([0.0; N]);
                let a = self.table[above + 1 + u];
                let mut t = [0.0; N];
                for c in 0..N {
                    run[c] += x[c];
                    t[c] = run[c] + a[c];
                }
                self.table.push(t);
            }
        }
    }

    /// Channel sums over the pixels `[u0, u1) x [v0, v1)` (the caller clips to the image).
    #[inline]
    pub(super) fn sum(&self, u0: usize, v0: usize, u1: usize, v1: usize) -> [f64; N] {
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
    pub(super) fn window(&self, u: usize, v: usize, half: usize) -> ([f64; N], usize) {
        let (u0, v0) = (u.saturating_sub(half), v.saturating_sub(half));
        let (u1, v1) = ((u + half + 1).min(self.width), (v + half + 1).min(self.height));
        (self.sum(u0, v0, u1, v1), (u1 - u0) * (v1 - v0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rectangle_sums_match_direct_sums_after_a_rebuild_into_a_larger_table() {
        let (w, h) = (7, 40);
        let value = |i: usize| if i % 5 == 0 { None } else { Some([1.0, i as f64]) };
        // A larger table first: the rebuild must not read its stale entries.
        let mut t = Integral::<2>::build(11, 50, |_, _| Some([3.0, 5.0]));
        t.rebuild(w, h, |u, v| value(v * w + u));
        for &(u0, v0, u1, v1) in &[(0, 0, 7, 40), (2, 30, 5, 34), (1, 13, 6, 37), (3, 3, 3, 9), (0, 0, 1, 1)] {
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
