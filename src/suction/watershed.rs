//! The paper's watershed split of flat areas (section 4.2): distance transform, erosion to cores,
//! relabelling, and a priority flood that grows the cores back until they meet.
//!
//! Two objects of the same height side by side form one flat area joined by a neck; the distance to
//! the nearest non-flat pixel is small in the neck and large in each object's middle. Pixels farther
//! than the erosion depth form the cores, one per object; the flood then gives every other pixel of the
//! flat area the label of the core that reaches it first, highest distance first (a marker watershed on
//! the negated distance).
//!
//! Flood order (deterministic): pixels are processed by decreasing flood level, first in first out
//! within a level. A pixel's level is its integer distance `floor(d)` (pixels), but never more than the
//! level of the pixel that reached it (Meyer's hierarchical queue: the flood never climbs back up).
//! Cores are queued in raster order; a processed pixel labels its unlabelled flat 4-neighbours in the
//! order up, left, right, down, and a pixel keeps the first label it receives. Flat components without
//! any core (narrower than twice the erosion depth everywhere) keep one label of their own.
//!
//! Holes: a sensor dropout or a speck of noise inside a face is a small island of non-flat pixels
//! enclosed by flat ones. Left as it is, it pulls the distance down around it and cuts the face's
//! core in two, so one face becomes several regions, each with its own centroid off the object's
//! balance point. Enclosed islands of at most `max_hole` pixels are therefore filled before the
//! distance transform and the flood; the labels are then cleared on them again, so regions hold
//! flat pixels only (a face with a hole is one region around it).

use super::segment::label_components;
use crate::depth::components::label_runs_4;

/// Exact squared Euclidean distance (pixels^2) from each `mask` pixel to the nearest pixel outside the
/// mask, counting everything beyond the image border as outside; 0 off the mask.
///
/// Separable, O(pixels): exact column distances by two sweeps, then Felzenszwalb and Huttenlocher's
/// lower envelope along each row, in integer arithmetic (see [`Envelope`]).
pub fn squared_distance(mask: &[bool], width: usize, height: usize) -> Vec<u32> {
    let (w, h) = (width, height);
    // Columns: vertical distance to the nearest background, borders included. On a binary input
    // this is the nearer of the background above and below: two sweeps down and up the rows, each
    // a whole row at a time (contiguous), instead of a lower envelope per column. Kept unsquared in
    // u32 (half the memory of squares in i64: this pass is memory-bound on a frame-sized area).
    let mut g = vec![0u32; w * h];
    let mut run = vec![0u32; w];
    for v in 0..h {
        // Distance to the background at or above (row -1 is background).
        for ((r, &m), gv) in run.iter_mut().zip(&mask[v * w..(v + 1) * w]).zip(&mut g[v * w..(v + 1) * w]) {
            *r = if m { *r + 1 } else { 0 };
            *gv = *r;
        }
    }
    run.fill(0);
    for v in (0..h).rev() {
        // ... and at or below (row h is background): the nearer of the two.
        for ((r, &m), gv) in run.iter_mut().zip(&mask[v * w..(v + 1) * w]).zip(&mut g[v * w..(v + 1) * w]) {
            *r = if m { *r + 1 } else { 0 };
            *gv = (*gv).min(*r);
        }
    }
    let mut f = vec![0i64; w];
    let mut d = vec![0i64; w];
    let mut env = Envelope::with_capacity(w);
    let mut out = vec![0u32; w * h];
    for v in 0..h {
        let (row, mask_row) = (&g[v * w..(v + 1) * w], &mask[v * w..(v + 1) * w]);
        // A row with no mask pixel has nothing to measure (its output stays 0).
        if !mask_row.contains(&true) {
            continue;
        }
        for (fu, &gu) in f.iter_mut().zip(row) {
            *fu = gu as i64 * gu as i64;
        }
        env.transform(&f, &mut d);
        for (u, (o, &m)) in out[v * w..(v + 1) * w].iter_mut().zip(mask_row).enumerate() {
            let border = ((u + 1).min(w - u) as i64).pow(2);
            *o = if m { d[u].min(border).min(u32::MAX as i64) as u32 } else { 0 };
        }
    }
    out
}

/// `a * b` without overflow: the envelope's fractions have numerators up to `f(q) + q^2` (twice a
/// side squared) and denominators up to twice a side, so their cross products pass `i64::MAX` once a
/// side exceeds about a million pixels (a 64 M pixel image may be that wide); one widening multiply.
#[inline]
fn cross(a: i64, b: i64) -> i128 {
    a as i128 * b as i128
}

/// Scratch space of the 1D lower-envelope transform `d(p) = min_q (p - q)^2 + f(q)` over finite `f`.
///
/// The parabolas' intersections are kept as exact fractions `num / den` (`den > 0`) and compared by
/// cross multiplication: no division per site, where the floating-point version spent most of its
/// time. The output is the exact minimum either way (the envelope only decides which site gives it).
struct Envelope {
    sites: Vec<usize>,
    /// Intersection of site `k - 1`'s parabola with site `k`'s, as (numerator, denominator); entry 0
    /// (minus infinity) is never read.
    bounds: Vec<(i64, i64)>,
}

impl Envelope {
    fn with_capacity(n: usize) -> Self {
        Envelope { sites: vec![0; n], bounds: vec![(0, 1); n] }
    }

    fn transform(&mut self, f: &[i64], d: &mut [i64]) {
        let n = f.len();
        if n == 0 {
            return;
        }
        // Sites 0..=k form the envelope; site k's interval ends at site k + 1's bound (+infinity
        // past the last).
        let mut k = 0usize;
        self.sites[0] = 0;
        for q in 1..n {
            let fq = f[q] + (q * q) as i64;
            loop {
                let p = self.sites[k];
                // s = (fq - fp) / (2 (q - p)), the abscissa where q's parabola drops below p's.
                let num = fq - (f[p] + (p * p) as i64);
                let den = 2 * (q - p) as i64;
                // s <= bound[k] (= bn / bd), both denominators positive; bound[0] is -infinity.
                if k > 0 && {
                    let (bn, bd) = self.bounds[k];
                    cross(num, bd) <= cross(bn, den)
                } {
                    k -= 1;
                    continue;
                }
                k += 1;
                self.sites[k] = q;
                self.bounds[k] = (num, den);
                break;
            }
        }
        let mut j = 0usize;
        for (p, out) in d.iter_mut().enumerate() {
            // Move on while the next site's interval starts before p: bound[j + 1] < p.
            while j < k && {
                let (bn, bd) = self.bounds[j + 1];
                i128::from(bn) < cross(p as i64, bd)
            } {
                j += 1;
            }
            let q = self.sites[j];
            let dq = p as i64 - q as i64;
            *out = dq * dq + f[q];
        }
    }
}

/// Grows `labels` (non-zero = a marker) over the `mask` pixels reachable from them, in the flood order
/// of the module docs, with `level[i]` the flood level of pixel `i`. Returns the grown labels;
/// unreachable mask pixels stay 0.
pub fn priority_flood(mask: &[bool], level: &[u32], labels: Vec<u32>, width: usize, height: usize) -> Vec<u32> {
    priority_flood_by(mask, |i| level[i], labels, width, height)
}

/// [`priority_flood`] with the levels given by `level(i)`, asked only of the pixels that are queued
/// (on a large flat area, the cores' inner pixels are most of the image and never are).
fn priority_flood_by(
    mask: &[bool],
    level: impl Fn(usize) -> u32,
    mut labels: Vec<u32>,
    width: usize,
    height: usize,
) -> Vec<u32> {
    let (w, h) = (width, height);
    // A marker whose mask neighbours are all markers already labels nothing when its turn comes
    // (labels only grow), so it is not queued: dropping no-ops from a FIFO keeps the order of the
    // rest, and on a large flat area the cores are most of the pixels. Scanned by rows, so that no
    // pixel pays a division for its coordinates.
    let mut seeds: Vec<(u32, u32)> = Vec::new();
    for v in 0..h {
        for u in 0..w {
            let i = v * w + u;
            if labels[i] == 0 {
                continue;
            }
            let free = |q: usize| mask[q] && labels[q] == 0;
            let grows = (v > 0 && free(i - w))
                || (u > 0 && free(i - 1))
                || (u + 1 < w && free(i + 1))
                || (v + 1 < h && free(i + w));
            if grows {
                seeds.push((i as u32, level(i)));
            }
        }
    }
    // Hierarchical queue: one FIFO bucket per level; pixels are only ever queued at or below the level
    // being processed, so a single downward sweep suffices. Levels above the highest queued marker's
    // would hold nothing.
    let Some(top) = seeds.iter().map(|&(_, l)| l).max() else { return labels };
    let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); top as usize + 1];
    for (i, l) in seeds {
        buckets[l as usize].push(i);
    }
    for current in (0..=top as usize).rev() {
        let mut head = 0;
        while head < buckets[current].len() {
            let i = buckets[current][head] as usize;
            head += 1;
            let (u, v) = (i % w, i / w);
            let label = labels[i];
            let neighbours = [
                (v > 0).then(|| i - w),
                (u > 0).then(|| i - 1),
                (u + 1 < w).then(|| i + 1),
                (v + 1 < h).then(|| i + w),
            ];
            for q in neighbours.into_iter().flatten() {
                if mask[q] && labels[q] == 0 {
                    labels[q] = label;
                    let lq = (level(q) as usize).min(current);
                    buckets[lq].push(q as u32);
                }
            }
        }
        buckets[current] = Vec::new();
    }
    labels
}

/// `mask` with its holes filled: every 4-connected component of off-mask pixels that does not touch
/// the image border (so it is enclosed by mask pixels) and has at most `max_hole` pixels.
pub fn fill_holes(mask: &[bool], width: usize, height: usize, max_hole: usize) -> Vec<bool> {
    let mut filled = mask.to_vec();
    if max_hole == 0 {
        return filled;
    }
    let (islands, count) = label_runs_4(mask, width, height, false);
    let mut size = vec![0usize; count as usize + 1];
    for &l in &islands {
        size[l as usize] += 1;
    }
    let mut border = |l: u32| size[l as usize] = usize::MAX;
    for u in 0..width {
        border(islands[u]);
        border(islands[(height - 1) * width + u]);
    }
    for v in 0..height {
        border(islands[v * width]);
        border(islands[v * width + width - 1]);
    }
    for (f, &l) in filled.iter_mut().zip(&islands) {
        if l != 0 && size[l as usize] <= max_hole {
            *f = true;
        }
    }
    filled
}

/// The flat regions of a mask and the distances they were split by.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Split {
    /// Region label per pixel, 1.. (0 off the mask).
    pub labels: Vec<u32>,
    /// Number of labels.
    pub count: u32,
    /// Squared distance (pixels^2) from each pixel of the hole-filled mask to the nearest pixel off
    /// it (0 off it): how far a cup centred there is from the edge of its flat area.
    pub squared_distance: Vec<u32>,
}

/// Splits the flat `mask` into regions: holes of at most `max_hole` pixels filled, distance transform,
/// cores where `is_core(index, distance_px)`, cores relabelled, flooded back; core-less components
/// labelled on their own. Labels are 1.. with 0 off the mask.
pub fn split(
    mask: &[bool],
    width: usize,
    height: usize,
    max_hole: usize,
    is_core: impl Fn(usize, f64) -> bool,
) -> Split {
    split_by_rows(mask, width, height, max_hole, |u, v, d| is_core(v * width + u, d))
}

/// [`split`] with `is_core(column, row, distance_px)`: [`split_within`] maps a sub-image's pixel to
/// the whole image's without a division per pixel.
fn split_by_rows(
    mask: &[bool],
    width: usize,
    height: usize,
    max_hole: usize,
    is_core: impl Fn(usize, usize, f64) -> bool,
) -> Split {
    let filled = fill_holes(mask, width, height, max_hole);
    let d2 = squared_distance(&filled, width, height);
    let mut core = vec![false; width * height];
    for v in 0..height {
        let row = v * width..(v + 1) * width;
        for (u, ((c, &f), &d)) in core[row.clone()].iter_mut().zip(&filled[row.clone()]).zip(&d2[row]).enumerate() {
            *c = f && is_core(u, v, (d as f64).sqrt());
        }
    }
    let (markers, count) = label_components(&core, width, height);
    // Truncation is the floor of a non-negative root (and no libm call per pixel); only the queued
    // pixels' levels are asked for.
    let mut labels = priority_flood_by(&filled, |i| (d2[i] as f64).sqrt() as u32, markers, width, height);
    // Regions hold flat pixels only: the holes were filled for the distances and the flood. The
    // same pass notes whether a flat pixel was left unlabelled.
    let mut unreached = false;
    for (l, &m) in labels.iter_mut().zip(mask) {
        if !m {
            *l = 0;
        } else {
            unreached |= *l == 0;
        }
    }
    // Flat components no core reached (usually the cores reached everything: no labelling pass for
    // nothing).
    let rest_count = if unreached {
        let rest: Vec<bool> = mask.iter().zip(&labels).map(|(&m, &l)| m && l == 0).collect();
        let (rest_labels, rest_count) = label_components(&rest, width, height);
        for (l, r) in labels.iter_mut().zip(rest_labels) {
            if r != 0 {
                *l = count + r;
            }
        }
        rest_count
    } else {
        0
    };
    Split { labels, count: count + rest_count, squared_distance: d2 }
}

/// [`split`] of a `mask` whose pixels all lie inside `rect` (`(i0, j0, i1, j1)`, exclusive ends): the
/// same labels, at the cost of `rect` instead of the whole image. The sub-image is `rect` plus a ring
/// of one off-mask pixel (where the image allows), so distances to the nearest off-mask pixel, the
/// raster order of the markers and the flood are those of the whole image.
pub fn split_within(
    mask: &[bool],
    width: usize,
    height: usize,
    rect: (usize, usize, usize, usize),
    max_hole: usize,
    is_core: impl Fn(usize, f64) -> bool,
) -> Split {
    let (i0, j0, i1, j1) = rect;
    if i0 >= i1 || j0 >= j1 {
        return Split { labels: vec![0u32; width * height], count: 0, squared_distance: vec![0u32; width * height] };
    }
    let (i0, j0) = (i0.saturating_sub(1), j0.saturating_sub(1));
    let (i1, j1) = ((i1 + 1).min(width), (j1 + 1).min(height));
    if (i0, j0, i1, j1) == (0, 0, width, height) {
        // The sub-image is the image (a floor filling the frame): no copies in and out.
        return split(mask, width, height, max_hole, is_core);
    }
    let mut out = Split { labels: vec![0u32; width * height], count: 0, squared_distance: vec![0u32; width * height] };
    let sw = i1 - i0;
    let sub: Vec<bool> = (j0..j1).flat_map(|j| mask[j * width + i0..j * width + i1].iter().copied()).collect();
    let sub = split_by_rows(&sub, sw, j1 - j0, max_hole, |u, v, d| is_core((j0 + v) * width + i0 + u, d));
    for (dj, (labels, d2)) in sub.labels.chunks(sw).zip(sub.squared_distance.chunks(sw)).enumerate() {
        let j = j0 + dj;
        out.labels[j * width + i0..j * width + i1].copy_from_slice(labels);
        out.squared_distance[j * width + i0..j * width + i1].copy_from_slice(d2);
    }
    out.count = sub.count;
    debug_assert!(
        out.labels.iter().zip(mask).all(|(&l, &m)| !m || l != 0),
        "a mask pixel outside the rect given to split_within"
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The flood as first written: every marker queued.
    fn priority_flood_reference(
        mask: &[bool],
        level: &[u32],
        mut labels: Vec<u32>,
        width: usize,
        height: usize,
    ) -> Vec<u32> {
        let top = labels.iter().zip(level).filter(|(&l, _)| l != 0).map(|(_, &d)| d).max();
        let Some(top) = top else { return labels };
        let mut buckets: Vec<Vec<u32>> = vec![Vec::new(); top as usize + 1];
        for (i, &l) in labels.iter().enumerate() {
            if l != 0 {
                buckets[level[i] as usize].push(i as u32);
            }
        }
        let (w, h) = (width, height);
        for current in (0..=top as usize).rev() {
            let mut head = 0;
            while head < buckets[current].len() {
                let i = buckets[current][head] as usize;
                head += 1;
                let (u, v) = (i % w, i / w);
                let label = labels[i];
                let neighbours = [
                    (v > 0).then(|| i - w),
                    (u > 0).then(|| i - 1),
                    (u + 1 < w).then(|| i + 1),
                    (v + 1 < h).then(|| i + w),
                ];
                for q in neighbours.into_iter().flatten() {
                    if mask[q] && labels[q] == 0 {
                        labels[q] = label;
                        buckets[(level[q] as usize).min(current)].push(q as u32);
                    }
                }
            }
        }
        labels
    }

    proptest! {
        #[test]
        fn the_flood_without_idle_markers_labels_like_the_full_queue(
            (w, h) in (1usize..40, 1usize..30),
            seed in any::<u64>(),
            density in 4u64..8,
            core_depth in 0u32..5,
            random_levels in any::<bool>(),
        ) {
            let mut state = seed | 1;
            let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; state };
            let mask: Vec<bool> = (0..w * h).map(|_| next() % 8 < density).collect();
            let d2 = squared_distance(&mask, w, h);
            // The watershed's levels, or arbitrary ones (the flood must not rely on their shape).
            let level: Vec<u32> = d2
                .iter()
                .map(|&d| if random_levels { (next() % 6) as u32 } else { (d as f64).sqrt() as u32 })
                .collect();
            let core: Vec<bool> = (0..w * h).map(|i| mask[i] && d2[i] > core_depth * core_depth).collect();
            let (markers, _) = label_components(&core, w, h);
            let fast = priority_flood(&mask, &level, markers.clone(), w, h);
            prop_assert_eq!(fast, priority_flood_reference(&mask, &level, markers, w, h));
        }
    }

    #[test]
    fn two_disks_joined_by_a_neck_split_into_two_regions() {
        let (w, h) = (60, 30);
        let mut mask = vec![false; w * h];
        for v in 0..h {
            for u in 0..w {
                let d1 = ((u as f64 - 15.0).powi(2) + (v as f64 - 15.0).powi(2)).sqrt();
                let d2 = ((u as f64 - 44.0).powi(2) + (v as f64 - 15.0).powi(2)).sqrt();
                let neck = (14..17).contains(&v) && (15..45).contains(&u);
                mask[v * w + u] = d1 < 12.0 || d2 < 12.0 || neck;
            }
        }
        let (plain, n_plain) = label_components(&mask, w, h);
        assert_eq!(n_plain, 1);
        assert!(plain.iter().zip(&mask).all(|(&l, &m)| (l != 0) == m));
        let Split { labels, count: n, .. } = split(&mask, w, h, 0, |_, d| d > 4.0);
        assert_eq!(n, 2);
        assert_ne!(labels[15 * w + 15], labels[15 * w + 44]);
        assert!(labels.iter().zip(&mask).all(|(&l, &m)| (l != 0) == m), "every flat pixel is labelled");
    }

    /// A 40 x 14 face with a 4 x 4 dropout in the middle: the hole brings the distance down to 2
    /// around it, so cores deeper than 3 fall apart into a left and a right one.
    fn face_with_hole() -> (Vec<bool>, usize, usize) {
        let (w, h) = (44, 18);
        let mask = (0..w * h)
            .map(|i| {
                let (u, v) = (i % w, i / w);
                let face = (2..42).contains(&u) && (2..16).contains(&v);
                let hole = (20..24).contains(&u) && (7..11).contains(&v);
                face && !hole
            })
            .collect();
        (mask, w, h)
    }

    #[test]
    fn a_dropout_inside_a_face_no_longer_splits_it() {
        let (mask, w, h) = face_with_hole();
        let plain = split(&mask, w, h, 0, |_, d| d > 3.0);
        assert_eq!(plain.count, 2, "the paper's watershed cuts the face at the hole");
        let filled = split(&mask, w, h, 16, |_, d| d > 3.0);
        assert_eq!(filled.count, 1, "the hole (16 pixels) is filled for the split");
        assert!(filled.labels.iter().zip(&mask).all(|(&l, &m)| (l != 0) == m), "regions hold flat pixels only");
        // The hole counts as flat for the distances: the face's middle row is 7 from its edge.
        assert_eq!(filled.squared_distance[9 * w + 22], 7 * 7);
        assert_eq!(split(&mask, w, h, 15, |_, d| d > 3.0).count, 2, "a hole larger than max_hole stays");
    }

    #[test]
    fn only_enclosed_islands_up_to_the_size_are_filled() {
        let (w, h) = (12, 8);
        // A ring (enclosing a 2 x 2 island) next to a notch open to the border.
        let mask: Vec<bool> = (0..w * h)
            .map(|i| {
                let (u, v) = (i % w, i / w);
                let ring = (1..7).contains(&u) && (1..7).contains(&v) && !((3..5).contains(&u) && (3..5).contains(&v));
                let notch = (8..11).contains(&u) && v >= 2 && !(u == 9 && v >= 4);
                ring || notch
            })
            .collect();
        let filled = fill_holes(&mask, w, h, 4);
        for (i, (&f, &m)) in filled.iter().zip(&mask).enumerate() {
            let (u, v) = (i % w, i / w);
            let island = (3..5).contains(&u) && (3..5).contains(&v);
            assert_eq!(f, m || island, "pixel ({u}, {v})");
        }
        assert_eq!(fill_holes(&mask, w, h, 3), mask, "the island has 4 pixels");
        assert_eq!(fill_holes(&mask, w, h, 0), mask);
    }
}
