//! The finger interference check (paper section 3.2, condition 2: room to insert the finger).
//!
//! A finger is a box `finger_width` wide (across the closing line: rows of the rotated map) and
//! `finger_thickness` thick (along it: columns). Lowered beside an edge to `z_top + insertion_depth`,
//! with its inner face `g` outside the contact, it and the gap it sweeps while closing occupy the
//! columns from the contact outward over `g + finger_thickness`. Every reading there must be deeper
//! than the finger tip. Missing readings are not obstacles (they are the sensor's shadows beside
//! objects, exactly where fingers go); space outside the ROI is.
//!
//! Both checks read one map, the minimum over the finger's rows of the obstacle map, column by
//! column ([`vertical_min`](super::window::vertical_min)), and walk it outward from the edge: the
//! finger's *reach* is how many columns stay deeper than its tip ([`reach`]).
//! - the one-finger check at the smallest gap (`g = clearance / 2`), for every edge: the reach covers
//!   the footprint's `span` columns ([`FingerFootprint::is_free`]);
//! - the pair check at the gap the snapped opening actually leaves: a pair is kept when both reaches
//!   cover `g + finger_thickness`. The reach is measured once per one-finger candidate (bounded by
//!   half the widest opening), so it costs nothing per supported width.

use super::edges::{Edge, Side};

/// The finger's footprint in samples of the rotated grid, at the smallest gap.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) struct FingerFootprint {
    /// Columns from the edge's far-side reading outward: covers `clearance / 2 + finger_thickness`.
    pub span: usize,
    /// Rows on each side of the edge's row: `2 half_width + 1` rows cover `finger_width`.
    pub half_width: usize,
}

/// Longer than any accepted image side (64 M pixels at least 8 high): sizes in samples are capped
/// here, which changes nothing for any size that fits an image.
pub(super) const MAX_SAMPLES: f64 = (1u64 << 24) as f64;

/// A size in samples, capped at [`MAX_SAMPLES`]: a near-zero depth reading or an absurd focal
/// length makes `metres * focal / z` astronomically large, and sums of such sizes overflowed
/// (found by examples/fuzz_inputs).
pub(super) fn samples(x: f64) -> usize {
    x.min(MAX_SAMPLES) as usize
}

impl FingerFootprint {
    /// The footprint of a finger `finger_width` x (`clearance / 2 + finger_thickness`) metres with
    /// samples `metres_per_sample` wide (take the nearest depth: more samples, conservative).
    pub(super) fn new(finger_width: f64, clearance: f64, finger_thickness: f64, metres_per_sample: f64) -> Self {
        let span = samples(((clearance / 2.0 + finger_thickness) / metres_per_sample).ceil().max(1.0));
        let half_width = samples((finger_width / metres_per_sample / 2.0 - 0.5).ceil().max(0.0));
        FingerFootprint { span, half_width }
    }

    /// Whether a finger whose [`reach`] is `reach` (measured with a cap of at least `span`) fits at the smallest
    /// gap: its footprint's columns are all free. A footprint that would leave the grid (unknown
    /// space) is refused, since the reach stops at the grid's border.
    #[inline]
    pub(super) fn is_free(&self, reach: usize) -> bool {
        reach >= self.span
    }
}

/// How many consecutive columns, from the edge's far column outward (at most `cap`), have every
/// reading of the finger's rows deeper than `limit`. `vertical` is the vertical-only min of the
/// obstacle map over the finger's rows ([`vertical_min`](super::window::vertical_min), `half_width`
/// rows up and down). With `cap >= span` it also answers [`FingerFootprint::is_free`].
pub(super) fn reach(vertical: &[f32], width: usize, y: usize, edge: &Edge, limit: f32, cap: usize) -> usize {
    let row = &vertical[y * width..(y + 1) * width];
    let far = edge.far as usize;
    let mut n = 0;
    while n < cap {
        let x = match edge.side {
            Side::Left => match far.checked_sub(n) {
                Some(x) => x,
                None => break,
            },
            Side::Right => far + n,
        };
        if x >= width || row[x] <= limit {
            break;
        }
        n += 1;
    }
    n
}

#[cfg(test)]
mod tests {
    use super::super::window::{vertical_min, MinScratch};
    use super::*;
    use proptest::prelude::*;

    /// Reference: scan the footprint's rectangle directly in the obstacle map.
    fn brute_is_free(obstacle: &[f32], w: usize, h: usize, y: usize, fp: FingerFootprint, e: &Edge, ins: f32) -> bool {
        let far = e.far as isize;
        let (x0, x1) = match e.side {
            Side::Left => (far - fp.span as isize + 1, far),
            Side::Right => (far, far + fp.span as isize - 1),
        };
        if x0 < 0 || x1 >= w as isize {
            return false;
        }
        let limit = e.z_top + ins;
        for yy in y.saturating_sub(fp.half_width)..=(y + fp.half_width).min(h - 1) {
            for x in x0..=x1 {
                let z = obstacle[yy * w + x as usize];
                if !z.is_nan() && z <= limit {
                    return false;
                }
            }
        }
        true
    }

    fn scene() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
        (2usize..16, 1usize..10).prop_flat_map(|(w, h)| {
            let px = prop_oneof![4 => 0.70f32..0.80, 1 => Just(f32::NAN)];
            (Just(w), Just(h), proptest::collection::vec(px, w * h))
        })
    }

    proptest! {
        #[test]
        fn finger_check_matches_a_direct_scan_of_the_footprint(
            (w, h, obstacle) in scene(), span in 1usize..5, half_width in 0usize..4,
            far in 0u32..16, y in 0usize..10, left in any::<bool>(), z_top in 0.68f32..0.78,
        ) {
            let far = far % w as u32;
            let y = y % h;
            let fp = FingerFootprint { span, half_width };
            let side = if left { Side::Left } else { Side::Right };
            let e = Edge { side, far, near: far, z_top, z_bottom: 0.8 };
            let mut vertical = vec![];
            vertical_min(&obstacle, w, h, half_width, half_width, &mut vertical, &mut MinScratch::default());
            let ins = 0.015;
            let r = reach(&vertical, w, y, &e, z_top + ins, 6);
            prop_assert_eq!(fp.is_free(r), brute_is_free(&obstacle, w, h, y, fp, &e, ins));
            // The reach agrees with growing footprints checked directly.
            for n in 1..=6usize {
                let bigger = FingerFootprint { span: n, half_width };
                let free = brute_is_free(&obstacle, w, h, y, bigger, &e, ins);
                prop_assert_eq!(free, n <= r, "span {} reach {}", n, r);
            }
        }
    }

    #[test]
    fn footprint_covers_the_finger_in_samples() {
        // 2 mm samples: a 20 mm wide finger needs 10 rows -> half width 5 (11 rows); 5 + 10 mm -> 8 columns.
        let fp = FingerFootprint::new(0.02, 0.01, 0.01, 0.002);
        assert_eq!(fp, FingerFootprint { span: 8, half_width: 5 });
        let fp = FingerFootprint::new(0.019, 0.0, 0.009, 0.002);
        assert_eq!(fp, FingerFootprint { span: 5, half_width: 5 });
    }
}
