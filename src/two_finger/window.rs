//! Sliding-window minimum (van Herk / Gil-Werman): the min over a window of any size in O(1) per sample.
//!
//! The finger interference check asks, for every edge pixel, whether any reading inside the finger's
//! footprint is nearer than the finger tip. That is a minimum of depth over a rectangle; computed for
//! the whole rotated map at once with a separable sliding min (rows, then columns), each query is one
//! lookup.
//!
//! Van Herk / Gil-Werman: cut the (padded) sequence into blocks of the window length k; a running min
//! forward inside each block (`g`) and one backward (`h`); the window starting at `i` then spans the
//! tail of one block and the head of the next, so its min is `min(h[i], g[i + k - 1])`: three
//! comparisons per sample whatever k is.
//!
//! Missing readings (`NaN`) are ignored: `f32::min` returns the other operand when one is `NaN`, so a
//! hole never hides a neighbouring obstacle. A window without any reading gives `+inf` (free space).
//! The vertical pass works on whole rows at a time (element-wise mins of contiguous slices), which the
//! compiler vectorises.

/// Reusable buffers for [`min_filter`], so that repeated calls do not allocate.
#[derive(Clone, Debug, Default)]
pub struct MinScratch {
    g: Vec<f32>,
    h: Vec<f32>,
    rows: Vec<f32>,
}

impl MinScratch {
    /// After [`min_filter`]: the vertical-only minimum (rows `y - up ..= y + down`, a single column),
    /// `+inf` where those rows have no reading. Row-major, the size of the last filtered image.
    pub fn vertical(&self) -> &[f32] {
        &self.rows
    }
}

/// A rectangular window relative to the output sample: columns `x - left ..= x + right`, rows
/// `y - up ..= y + down`, clipped to the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Window {
    /// Columns before the sample.
    pub left: usize,
    /// Columns after the sample.
    pub right: usize,
    /// Rows above the sample.
    pub up: usize,
    /// Rows below the sample.
    pub down: usize,
}

/// `dst[y * width + x]` = the minimum reading of `src` in `window` around (x, y); `NaN` readings are
/// ignored and a window with none gives `+inf`. `src` and `dst` are `width x height`, row-major.
pub fn min_filter(src: &[f32], width: usize, height: usize, window: Window, dst: &mut [f32], scratch: &mut MinScratch) {
    assert_eq!(src.len(), width * height, "min_filter: source size");
    assert_eq!(dst.len(), width * height, "min_filter: destination size");
    if width == 0 || height == 0 {
        return;
    }
    // Vertical pass on whole rows first, into scratch.rows: that intermediate (the min over the rows
    // of the window, column by column) is what the finger's sweep check reads, see [`MinScratch::vertical`].
    let mut rows = std::mem::take(&mut scratch.rows);
    rows.clear();
    rows.resize(width * height, f32::INFINITY);
    sliding_min_rows(src, width, window.up, window.down, &mut rows, &mut scratch.g, &mut scratch.h);
    for z in rows.iter_mut() {
        if z.is_nan() {
            *z = f32::INFINITY;
        }
    }
    // Horizontal pass, row by row.
    for (s, d) in rows.chunks_exact(width).zip(dst.chunks_exact_mut(width)) {
        sliding_min_1d(s, window.left, window.right, d, &mut scratch.g, &mut scratch.h);
    }
    scratch.rows = rows;
}

/// 1-D: `dst[i] = min(src[i - before ..= i + after])`, clipped to the slice (`NaN` ignored).
pub fn sliding_min_1d(src: &[f32], before: usize, after: usize, dst: &mut [f32], g: &mut Vec<f32>, h: &mut Vec<f32>) {
    let n = src.len();
    let k = before + after + 1;
    let m = n + k - 1; // the sequence padded with `before` +inf in front and `after` behind
    let padded = |p: usize| if p >= before && p - before < n { src[p - before] } else { f32::INFINITY };
    g.clear();
    g.resize(m, f32::INFINITY);
    h.clear();
    h.resize(m, f32::INFINITY);
    // Block boundaries by counters, not `p % k`: an integer division per sample would cost more
    // than the whole min.
    let mut in_block = 0;
    for p in 0..m {
        g[p] = if in_block == 0 { padded(p) } else { g[p - 1].min(padded(p)) };
        in_block += 1;
        if in_block == k {
            in_block = 0;
        }
    }
    let mut offset = (m - 1) % k; // position of p inside its block, walking backward
    for p in (0..m).rev() {
        h[p] = if offset == k - 1 || p == m - 1 { padded(p) } else { h[p + 1].min(padded(p)) };
        offset = if offset == 0 { k - 1 } else { offset - 1 };
    }
    for (i, d) in dst.iter_mut().enumerate().take(n) {
        *d = h[i].min(g[i + k - 1]);
    }
}

/// The same as [`sliding_min_1d`] with each element a whole row of `width` samples: rows
/// `y - up ..= y + down`, clipped.
fn sliding_min_rows(
    src: &[f32],
    width: usize,
    up: usize,
    down: usize,
    dst: &mut [f32],
    g: &mut Vec<f32>,
    h: &mut Vec<f32>,
) {
    let n = src.len() / width;
    let k = up + down + 1;
    let m = n + k - 1;
    g.clear();
    g.resize(m * width, f32::INFINITY);
    h.clear();
    h.resize(m * width, f32::INFINITY);
    let row = |p: usize| (p >= up && p - up < n).then(|| &src[(p - up) * width..(p - up + 1) * width]);
    for p in 0..m {
        let (before, rest) = g.split_at_mut(p * width);
        let out = &mut rest[..width];
        match (p % k == 0, row(p)) {
            (true, Some(r)) => out.copy_from_slice(r),
            (true, None) => out.fill(f32::INFINITY),
            (false, Some(r)) => {
                let prev = &before[(p - 1) * width..];
                for ((o, &a), &b) in out.iter_mut().zip(prev).zip(r) {
                    *o = a.min(b);
                }
            }
            (false, None) => out.copy_from_slice(&before[(p - 1) * width..]),
        }
    }
    for p in (0..m).rev() {
        let (head, tail) = h.split_at_mut((p + 1) * width);
        let out = &mut head[p * width..];
        let block_end = p % k == k - 1 || p == m - 1;
        match (block_end, row(p)) {
            (true, Some(r)) => out.copy_from_slice(r),
            (true, None) => out.fill(f32::INFINITY),
            (false, Some(r)) => {
                let next = &tail[..width];
                for ((o, &a), &b) in out.iter_mut().zip(next).zip(r) {
                    *o = a.min(b);
                }
            }
            (false, None) => out.copy_from_slice(&tail[..width]),
        }
    }
    for (i, out) in dst.chunks_exact_mut(width).enumerate().take(n) {
        let a = &h[i * width..(i + 1) * width];
        let b = &g[(i + k - 1) * width..(i + k) * width];
        for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
            *o = x.min(y);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The obviously-correct reference: scan the clipped rectangle.
    fn brute(src: &[f32], w: usize, h: usize, win: Window) -> Vec<f32> {
        let mut out = vec![f32::INFINITY; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut m = f32::INFINITY;
                for yy in y.saturating_sub(win.up)..=(y + win.down).min(h - 1) {
                    for xx in x.saturating_sub(win.left)..=(x + win.right).min(w - 1) {
                        let z = src[yy * w + xx];
                        if !z.is_nan() && z < m {
                            m = z;
                        }
                    }
                }
                out[y * w + x] = m;
            }
        }
        out
    }

    fn image() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
        (1usize..14, 1usize..12).prop_flat_map(|(w, h)| {
            let px = prop_oneof![3 => 0.5f32..1.5, 1 => Just(f32::NAN)];
            (Just(w), Just(h), proptest::collection::vec(px, w * h))
        })
    }

    proptest! {
        #[test]
        fn min_filter_matches_brute_force_with_holes(
            (w, h, src) in image(), left in 0usize..6, right in 0usize..6, up in 0usize..6, down in 0usize..6,
        ) {
            let win = Window { left, right, up, down };
            let mut dst = vec![0.0; w * h];
            let mut scratch = MinScratch::default();
            min_filter(&src, w, h, win, &mut dst, &mut scratch);
            prop_assert_eq!(dst, brute(&src, w, h, win));
        let column = Window { left: 0, right: 0, ..win };
        prop_assert_eq!(scratch.vertical(), &brute(&src, w, h, column)[..]);
        }
    }

    #[test]
    fn scratch_reuse_across_sizes_gives_the_same_result() {
        let mut scratch = MinScratch::default();
        let a: Vec<f32> = (0..200).map(|i| ((i * 37) % 11) as f32 + 1.0).collect();
        let win = Window { left: 3, right: 0, up: 2, down: 2 };
        let mut big = vec![0.0; 200];
        min_filter(&a, 20, 10, win, &mut big, &mut scratch);
        let mut small = vec![0.0; 12];
        min_filter(&a[..12], 4, 3, win, &mut small, &mut scratch);
        assert_eq!(small, brute(&a[..12], 4, 3, win));
        min_filter(&a, 20, 10, win, &mut big, &mut scratch);
        assert_eq!(big, brute(&a, 20, 10, win));
    }

    #[test]
    fn window_without_readings_is_free_space() {
        let src = vec![f32::NAN; 9];
        let mut dst = vec![0.0; 9];
        min_filter(&src, 3, 3, Window { left: 1, right: 1, up: 1, down: 1 }, &mut dst, &mut MinScratch::default());
        assert!(dst.iter().all(|z| *z == f32::INFINITY));
    }
}
