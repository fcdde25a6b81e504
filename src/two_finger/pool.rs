//! The working grid: the object ROI min-pooled to a metric resolution.
//!
//! Only the region of interest is searched (the objects' bounding box plus the margin the fingers can
//! reach), after min-pooling it so that one sample is `working_resolution` metres at the objects'
//! median depth: the work then depends on the size of the objects in metres, not on the sensor's
//! pixel count. Min-pooling keeps the nearest reading of each block, which is conservative for
//! collisions (an obstacle never disappears by pooling).
//!
//! The pooling factor `s` (original pixels per working sample along each axis) is real, not an
//! integer: with an integer factor a 640 x 480 camera (1.3 mm pixels at 0.8 m) could only be searched
//! at its full resolution (factor 1, 2.4 times the samples of the 2 mm grid) or at 2.6 mm. Block `i`
//! covers the original pixels whose centres fall in `[i s, (i + 1) s)` (offsets from the ROI's first
//! pixel, in pixel-edge coordinates), i.e. pixel `k` goes to block `floor((k + 0.5) / s)`; with
//! `s >= 1` every block holds at least one pixel, and an integer `s` gives the usual `s x s` blocks.
//! The block's centre is original `u0 + (i + 0.5) s - 0.5` (same for rows).

use rayon::prelude::*;

use crate::depth::{DepthMap, Mask};

/// The ROI of the depth map, min-pooled by a factor `scale >= 1`.
#[derive(Clone, Debug)]
pub(super) struct WorkingGrid {
    /// Pooling factor (original pixels per working pixel along each axis, >= 1).
    pub scale: f64,
    /// Original column of the ROI's first pixel.
    pub u0: usize,
    /// Original row of the ROI's first pixel.
    pub v0: usize,
    /// Width in working pixels.
    pub width: usize,
    /// Height in working pixels.
    pub height: usize,
    /// Nearest reading of each block (`NaN` = none).
    pub depth: Vec<f32>,
    /// Whether the block's nearest reading is an object pixel.
    pub object: Vec<bool>,
}

/// The block of pixel offset `k` for pooling factor `s` (see the module docs).
#[inline]
fn block_of(k: usize, s: f64) -> usize {
    ((k as f64 + 0.5) / s).floor() as usize
}

impl WorkingGrid {
    /// Pools `depth` inside `roi = (u0, v0, u1, v1)` (inclusive-exclusive, original pixels, not
    /// empty) by `scale` (values below 1 count as 1). `objects` = which pixels are objects (`None`:
    /// every pixel with a reading).
    pub(super) fn pool(
        depth: &DepthMap,
        objects: Option<&Mask>,
        roi: (usize, usize, usize, usize),
        scale: f64,
    ) -> Self {
        let (u0, v0, u1, v1) = roi;
        let scale = if scale.is_finite() { scale.max(1.0) } else { 1.0 };
        // Column -> block, once: the inner loop is then a lookup, not a division per pixel.
        let cols: Vec<u32> = (0..u1 - u0).map(|k| block_of(k, scale) as u32).collect();
        let width = cols.last().map_or(0, |&i| i as usize + 1);
        // First original row offset of each block row, and one past the last.
        let mut row_starts: Vec<usize> = Vec::new();
        for k in 0..v1 - v0 {
            if block_of(k, scale) == row_starts.len() {
                row_starts.push(k);
            }
        }
        let height = row_starts.len();
        row_starts.push(v1 - v0);
        let mut grid_depth = vec![f32::NAN; width * height];
        let mut grid_object = vec![false; width * height];
        let (img_w, mask) = (depth.width(), objects.map(|m| m.data()));
        grid_depth.par_chunks_mut(width).zip(grid_object.par_chunks_mut(width)).enumerate().for_each(
            |(j, (drow, orow))| {
                for v in v0 + row_starts[j]..v0 + row_starts[j + 1] {
                    let row = &depth.row(v)[u0..u1];
                    let Some(m) = mask else {
                        // Every reading is an object: only the nearest matters, and `f32::min`
                        // (which skips a NaN operand) keeps it without a branch per pixel.
                        for (&z, &i) in row.iter().zip(&cols) {
                            drow[i as usize] = drow[i as usize].min(z);
                        }
                        continue;
                    };
                    let mrow = &m[v * img_w + u0..v * img_w + u1];
                    for ((&z, &i), &o) in row.iter().zip(&cols).zip(mrow) {
                        let i = i as usize;
                        // Keep the nearest reading; an empty block (NaN) takes any reading.
                        let nearer = drow[i].is_nan() || z < drow[i];
                        if !z.is_nan() && nearer {
                            drow[i] = z;
                            orow[i] = o;
                        }
                    }
                }
                if mask.is_none() {
                    for (o, z) in orow.iter_mut().zip(drow.iter()) {
                        *o = !z.is_nan();
                    }
                }
            },
        );
        WorkingGrid { scale, u0, v0, width, height, depth: grid_depth, object: grid_object }
    }

    /// Original-image pixel coordinates of working coordinates (sub-pixel).
    pub(super) fn to_original(&self, i: f64, j: f64) -> (f64, f64) {
        let s = self.scale;
        (self.u0 as f64 + (i + 0.5) * s - 0.5, self.v0 as f64 + (j + 0.5) * s - 0.5)
    }

    /// Working coordinates of original-image pixel coordinates (the inverse of [`Self::to_original`]).
    #[allow(clippy::wrong_self_convention)] // the inverse of `to_original`, not a constructor
    pub(super) fn from_original(&self, u: f64, v: f64) -> (f64, f64) {
        let s = self.scale;
        ((u - self.u0 as f64 + 0.5) / s - 0.5, (v - self.v0 as f64 + 0.5) / s - 0.5)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn pooling_keeps_the_nearest_reading_and_maps_back_to_block_centres() {
        let mut data = vec![1.0f32; 6 * 4];
        data[7] = 0.5; // (1, 1)
        data[8] = f32::NAN; // (2, 1)
        let depth = DepthMap::new(6, 4, data).unwrap();
        let mut objects = Mask::filled(6, 4, false);
        objects.set(1, 1, true);
        let g = WorkingGrid::pool(&depth, Some(&objects), (0, 0, 6, 4), 2.0);
        assert_eq!((g.width, g.height), (3, 2));
        assert_eq!(g.depth[0], 0.5);
        assert!(g.object[0] && !g.object[1]);
        assert_eq!(g.depth[1], 1.0, "a hole in a block does not poison it");
        assert_eq!(g.to_original(0.0, 0.0), (0.5, 0.5));
        assert_eq!(g.from_original(2.5, 0.5), (1.0, 0.0));
        let roi = WorkingGrid::pool(&depth, None, (1, 1, 6, 4), 2.0);
        assert_eq!((roi.width, roi.height), (3, 2));
        assert_eq!(roi.to_original(2.0, 1.0), (5.5, 3.5));
    }

    /// The obviously-correct reference: for every block, scan every ROI pixel and keep those whose
    /// centre lies inside the block's span.
    fn brute(
        depth: &DepthMap,
        objects: &Mask,
        roi: (usize, usize, usize, usize),
        s: f64,
    ) -> (usize, Vec<f32>, Vec<bool>) {
        let (u0, v0, u1, v1) = roi;
        // Blocks that hold a pixel centre: block i starts at i s, the last centre is at n - 0.5.
        let blocks = |n: usize| (0..n).filter(|&i| i as f64 * s <= n as f64 - 0.5).count();
        let (w, h) = (blocks(u1 - u0), blocks(v1 - v0));
        let mut d = vec![f32::NAN; w * h];
        let mut o = vec![false; w * h];
        for j in 0..h {
            for i in 0..w {
                for v in v0..v1 {
                    for u in u0..u1 {
                        let (cu, cv) = ((u - u0) as f64 + 0.5, (v - v0) as f64 + 0.5);
                        let inside = cu >= i as f64 * s && cu < (i + 1) as f64 * s;
                        let inside = inside && cv >= j as f64 * s && cv < (j + 1) as f64 * s;
                        let z = depth.at(u, v);
                        if inside && !z.is_nan() && (d[j * w + i].is_nan() || z < d[j * w + i]) {
                            d[j * w + i] = z;
                            o[j * w + i] = objects.at(u, v);
                        }
                    }
                }
            }
        }
        (w, d, o)
    }

    proptest! {
        #[test]
        fn fractional_pooling_matches_a_scan_of_each_block(
            (w, h, data, flags) in (1usize..14, 1usize..12).prop_flat_map(|(w, h)| {
                let px = prop_oneof![3 => 0.5f32..1.5, 1 => Just(f32::NAN)];
                (Just(w), Just(h), proptest::collection::vec(px, w * h), proptest::collection::vec(any::<bool>(), w * h))
            }),
            s in 1.0f64..4.0, cut in (0usize..4, 0usize..4),
        ) {
            let depth = DepthMap::new(w, h, data).unwrap();
            let objects = Mask::new(w, h, flags).unwrap();
            let roi = (cut.0.min(w - 1), cut.1.min(h - 1), w, h);
            let g = WorkingGrid::pool(&depth, Some(&objects), roi, s);
            let (bw, d, o) = brute(&depth, &objects, roi, s);
            prop_assert_eq!((g.width, g.width * g.height), (bw, d.len()));
            // NaN != NaN: compare bit patterns.
            prop_assert_eq!(g.depth.iter().map(|z| z.to_bits()).collect::<Vec<_>>(), d.iter().map(|z| z.to_bits()).collect::<Vec<_>>());
            // Both keep the first nearest reading in row-major order: the object flags agree too.
            prop_assert_eq!(g.object, o);
            // Without a mask every reading is an object (the branch-free path).
            let all = Mask::new(w, h, depth.data().iter().map(|z| !z.is_nan()).collect()).unwrap();
            let g = WorkingGrid::pool(&depth, None, roi, s);
            let (_, d, o) = brute(&depth, &all, roi, s);
            prop_assert_eq!(g.depth.iter().map(|z| z.to_bits()).collect::<Vec<_>>(), d.iter().map(|z| z.to_bits()).collect::<Vec<_>>());
            prop_assert_eq!(g.object, o);
        }
    }
}
