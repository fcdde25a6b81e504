//! Sliding-window minimum down the columns (van Herk / Gil-Werman): the min over any number of rows
//! in O(1) per sample.
//!
//! The finger interference check asks whether any reading inside the finger's footprint (its rows
//! across the closing line, its columns along it) is nearer than the finger tip. The rows are the
//! same for every finger of a rotated map, so the minimum over them is taken once for the whole map
//! (this module); the walk along the columns from an edge outward is then a few lookups per
//! candidate ([`reach`](super::insertion::reach)), and it answers both the one-finger check and how
//! far the finger could go. A full 2-D filter would spend a second pass over every sample for the
//! few hundred edges that read it.
//!
//! Van Herk / Gil-Werman: cut the (padded) sequence into blocks of the window length k; a running min
//! forward inside each block (`g`) and one backward (`h`); the window starting at `i` then spans the
//! tail of one block and the head of the next, so its min is `min(h[i], g[i + k - 1])`: three
//! comparisons per sample whatever k is. Each element here is a whole row, so every step is an
//! element-wise min of contiguous slices, which the compiler vectorises.
//!
//! Missing readings (`NaN`) are ignored: `f32::min` returns the other operand when one is `NaN`, so a
//! hole never hides a neighbouring obstacle. A window without any reading gives `+inf` (free space).

/// Reusable buffers for [`vertical_min`], so that repeated calls do not allocate.
#[derive(Clone, Debug, Default)]
pub(super) struct MinScratch {
    g: Vec<f32>,
    h: Vec<f32>,
}

/// `dst[y * width + x]` = the minimum reading of `src` in column x over rows `y - up ..= y + down`
/// (clipped to the image); `NaN` readings are ignored and a window with none gives `+inf`. `src` is
/// `width x height`, row-major; `dst` is resized to match.
pub(super) fn vertical_min(
    src: &[f32],
    width: usize,
    height: usize,
    up: usize,
    down: usize,
    dst: &mut Vec<f32>,
    scratch: &mut MinScratch,
) {
    assert_eq!(src.len(), width * height, "vertical_min: source size");
    dst.clear();
    dst.resize(width * height, f32::INFINITY);
    if width == 0 || height == 0 {
        return;
    }
    // A window reaching past the image is the same as one reaching to its end (windows are
    // clipped); capping the reach keeps the padding (and `k`) bounded whatever the caller's sizes (a
    // near-zero depth reading makes a finger millions of samples wide).
    let (up, down) = (up.min(height), down.min(height));
    let (n, k) = (height, up + down + 1);
    let m = n + k - 1; // rows padded with `up` rows of +inf in front and `down` behind
    let (g, h) = (&mut scratch.g, &mut scratch.h);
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
            (true, None) => {} // already +inf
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
            (true, None) => {} // already +inf
            (false, Some(r)) => {
                let next = &tail[..width];
                for ((o, &a), &b) in out.iter_mut().zip(next).zip(r) {
                    *o = a.min(b);
                }
            }
            (false, None) => out.copy_from_slice(&tail[..width]),
        }
    }
    for (i, out) in dst.chunks_exact_mut(width).enumerate() {
        let a = &h[i * width..(i + 1) * width];
        let b = &g[(i + k - 1) * width..(i + k) * width];
        for ((o, &x), &y) in out.iter_mut().zip(a).zip(b) {
            // NaN only where every row of the window is a hole: free space.
            let z = x.min(y);
            *o = if z.is_nan() { f32::INFINITY } else { z };
        }
    }
}

/// [`vertical_min`] on the listed `rows` only (each `< height`): those rows of `dst` hold the same
/// values, the others `+inf`. Each listed row costs `up + down + 1` row reads, so when few rows are
/// asked for (a frame whose edges are few: a floor, a lid) this is cheaper than the whole map.
pub(super) fn vertical_min_rows(
    src: &[f32],
    width: usize,
    height: usize,
    up: usize,
    down: usize,
    rows: &[usize],
    dst: &mut Vec<f32>,
) {
    assert_eq!(src.len(), width * height, "vertical_min_rows: source size");
    dst.clear();
    dst.resize(width * height, f32::INFINITY);
    for &y in rows {
        let out = &mut dst[y * width..(y + 1) * width];
        for yy in y.saturating_sub(up)..=y.saturating_add(down).min(height - 1) {
            for (o, &z) in out.iter_mut().zip(&src[yy * width..(yy + 1) * width]) {
                // `f32::min` ignores a NaN operand, and `out` starts at +inf: holes are free space.
                *o = o.min(z);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The obviously-correct reference: scan the clipped column segment.
    fn brute(src: &[f32], w: usize, h: usize, up: usize, down: usize) -> Vec<f32> {
        let mut out = vec![f32::INFINITY; w * h];
        for y in 0..h {
            for x in 0..w {
                let mut m = f32::INFINITY;
                for yy in y.saturating_sub(up)..=(y + down).min(h - 1) {
                    let z = src[yy * w + x];
                    if !z.is_nan() && z < m {
                        m = z;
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
        fn vertical_min_matches_brute_force_with_holes((w, h, src) in image(), up in 0usize..6, down in 0usize..6) {
            let mut dst = vec![];
            vertical_min(&src, w, h, up, down, &mut dst, &mut MinScratch::default());
            prop_assert_eq!(dst, brute(&src, w, h, up, down));
        }
    }

    proptest! {
        #[test]
        fn vertical_min_of_some_rows_matches_brute_force(
            (w, h, src) in image(),
            up in 0usize..6,
            down in 0usize..6,
            pick in proptest::collection::vec(any::<bool>(), 12),
        ) {
            let rows: Vec<usize> = (0..h).filter(|&y| pick[y]).collect();
            let mut dst = vec![];
            vertical_min_rows(&src, w, h, up, down, &rows, &mut dst);
            let full = brute(&src, w, h, up, down);
            for y in 0..h {
                let expected: Vec<f32> =
                    if pick[y] { full[y * w..(y + 1) * w].to_vec() } else { vec![f32::INFINITY; w] };
                prop_assert_eq!(&dst[y * w..(y + 1) * w], &expected[..], "row {}", y);
            }
        }
    }

    #[test]
    fn scratch_reuse_across_sizes_gives_the_same_result() {
        let mut scratch = MinScratch::default();
        let a: Vec<f32> = (0..200).map(|i| ((i * 37) % 11) as f32 + 1.0).collect();
        let mut out = vec![];
        vertical_min(&a, 20, 10, 2, 3, &mut out, &mut scratch);
        assert_eq!(out, brute(&a, 20, 10, 2, 3));
        vertical_min(&a[..12], 4, 3, 2, 3, &mut out, &mut scratch);
        assert_eq!(out, brute(&a[..12], 4, 3, 2, 3));
        vertical_min(&a, 20, 10, 2, 3, &mut out, &mut scratch);
        assert_eq!(out, brute(&a, 20, 10, 2, 3));
    }

    /// Fuzz regression (examples/fuzz_inputs, a frame with a near-zero reading): a reach of
    /// `usize::MAX` rows wrapped the window length to 0 and indexed out of bounds; a reach past the
    /// image is the clipped window.
    #[test]
    fn reaches_past_the_image_are_clipped_windows() {
        let a: Vec<f32> = (0..60).map(|i| ((i * 37) % 11) as f32 + 1.0).collect();
        let mut out = vec![];
        for (up, down) in
            [(usize::MAX, usize::MAX), (usize::MAX / 2 + 1, usize::MAX / 2), (0, usize::MAX), (1 << 40, 2)]
        {
            vertical_min(&a, 6, 10, up, down, &mut out, &mut MinScratch::default());
            assert_eq!(out, brute(&a, 6, 10, up.min(10), down.min(10)), "up {up} down {down}");
        }
    }

    #[test]
    fn window_without_readings_is_free_space() {
        let mut dst = vec![];
        vertical_min(&[f32::NAN; 9], 3, 3, 1, 1, &mut dst, &mut MinScratch::default());
        assert!(dst.iter().all(|z| *z == f32::INFINITY));
    }
}
