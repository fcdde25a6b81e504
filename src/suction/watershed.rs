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

use super::segment::label_components;

/// Exact squared Euclidean distance (pixels^2) from each `mask` pixel to the nearest pixel outside the
/// mask, counting everything beyond the image border as outside; 0 off the mask.
///
/// Separable, O(pixels): exact column distances by two sweeps, then Felzenszwalb and Huttenlocher's
/// lower envelope along each row.
pub fn squared_distance(mask: &[bool], width: usize, height: usize) -> Vec<u32> {
    let (w, h) = (width, height);
    // Columns: squared vertical distance to the nearest background, borders included. On a binary
    // input this is the nearer of the background above and below: two sweeps down and up the
    // rows, each a whole row at a time (contiguous), instead of a lower envelope per column.
    let mut g = vec![0i64; w * h];
    let mut run = vec![0i64; w];
    for v in 0..h {
        // Distance to the background at or above (row -1 is background).
        for ((r, &m), gv) in run.iter_mut().zip(&mask[v * w..(v + 1) * w]).zip(&mut g[v * w..(v + 1) * w]) {
            *r = if m { *r + 1 } else { 0 };
            *gv = *r;
        }
    }
    run.fill(0);
    for v in (0..h).rev() {
        // ... and at or below (row h is background); squared, the nearer of the two.
        for ((r, &m), gv) in run.iter_mut().zip(&mask[v * w..(v + 1) * w]).zip(&mut g[v * w..(v + 1) * w]) {
            *r = if m { *r + 1 } else { 0 };
            let d = (*gv).min(*r);
            *gv = d * d;
        }
    }
    let mut f = vec![0i64; w];
    let mut d = vec![0i64; w];
    let mut env = Envelope::with_capacity(w);
    let mut out = vec![0u32; w * h];
    for v in 0..h {
        f[..w].copy_from_slice(&g[v * w..(v + 1) * w]);
        env.transform(&f[..w], &mut d[..w]);
        for u in 0..w {
            let border = ((u + 1).min(w - u) as i64).pow(2);
            out[v * w + u] = if mask[v * w + u] { d[u].min(border).min(u32::MAX as i64) as u32 } else { 0 };
        }
    }
    out
}

/// Scratch space of the 1D lower-envelope transform `d(p) = min_q (p - q)^2 + f(q)`.
struct Envelope {
    sites: Vec<usize>,
    bounds: Vec<f64>,
}

impl Envelope {
    fn with_capacity(n: usize) -> Self {
        Envelope { sites: vec![0; n], bounds: vec![0.0; n + 1] }
    }

    fn transform(&mut self, f: &[i64], d: &mut [i64]) {
        const INF: i64 = i64::MAX / 4;
        let n = f.len();
        // Only finite sites matter; with none, every distance is infinite.
        let mut k: isize = -1;
        for q in 0..n {
            if f[q] >= INF {
                continue;
            }
            loop {
                if k < 0 {
                    k = 0;
                    self.sites[0] = q;
                    self.bounds[0] = f64::NEG_INFINITY;
                    self.bounds[1] = f64::INFINITY;
                    break;
                }
                let p = self.sites[k as usize];
                let s = ((f[q] + (q * q) as i64) - (f[p] + (p * p) as i64)) as f64 / (2.0 * (q as f64 - p as f64));
                if s <= self.bounds[k as usize] {
                    k -= 1;
                    continue;
                }
                k += 1;
                self.sites[k as usize] = q;
                self.bounds[k as usize] = s;
                self.bounds[k as usize + 1] = f64::INFINITY;
                break;
            }
        }
        if k < 0 {
            d.iter_mut().for_each(|x| *x = INF);
            return;
        }
        let mut j = 0usize;
        for (p, out) in d.iter_mut().enumerate() {
            while self.bounds[j + 1] < p as f64 {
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
pub fn priority_flood(mask: &[bool], level: &[u32], mut labels: Vec<u32>, width: usize, height: usize) -> Vec<u32> {
    let top = labels.iter().zip(level).filter(|(&l, _)| l != 0).map(|(_, &d)| d).max();
    let Some(top) = top else { return labels };
    // Hierarchical queue: one FIFO bucket per level; pixels are only ever queued at or below the level
    // being processed, so a single downward sweep suffices.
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
                    let lq = (level[q] as usize).min(current);
                    buckets[lq].push(q as u32);
                }
            }
        }
        buckets[current] = Vec::new();
    }
    labels
}

/// Splits the flat `mask` into regions: distance transform, cores where `is_core(index, distance_px)`,
/// cores relabelled, flooded back; core-less components labelled on their own. Labels are 1.. with 0 off
/// the mask; returns the labels and the number of labels.
pub fn split(mask: &[bool], width: usize, height: usize, is_core: impl Fn(usize, f64) -> bool) -> (Vec<u32>, u32) {
    let d2 = squared_distance(mask, width, height);
    let core: Vec<bool> = d2.iter().enumerate().map(|(i, &d)| mask[i] && is_core(i, (d as f64).sqrt())).collect();
    let (markers, count) = label_components(&core, width, height);
    // Truncation is the floor of a non-negative root (and no libm call per pixel).
    let level: Vec<u32> = d2.iter().map(|&d| (d as f64).sqrt() as u32).collect();
    let mut labels = priority_flood(mask, &level, markers, width, height);
    // Flat components no core reached.
    let rest: Vec<bool> = mask.iter().zip(&labels).map(|(&m, &l)| m && l == 0).collect();
    let (rest_labels, rest_count) = label_components(&rest, width, height);
    for (l, r) in labels.iter_mut().zip(rest_labels) {
        if r != 0 {
            *l = count + r;
        }
    }
    (labels, count + rest_count)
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
    is_core: impl Fn(usize, f64) -> bool,
) -> (Vec<u32>, u32) {
    let mut labels = vec![0u32; width * height];
    let (i0, j0, i1, j1) = rect;
    if i0 >= i1 || j0 >= j1 {
        return (labels, 0);
    }
    let (i0, j0) = (i0.saturating_sub(1), j0.saturating_sub(1));
    let (i1, j1) = ((i1 + 1).min(width), (j1 + 1).min(height));
    let sw = i1 - i0;
    let sub: Vec<bool> = (j0..j1).flat_map(|j| mask[j * width + i0..j * width + i1].iter().copied()).collect();
    let (sub_labels, count) = split(&sub, sw, j1 - j0, |k, d| is_core((j0 + k / sw) * width + i0 + k % sw, d));
    for (dj, row) in sub_labels.chunks(sw).enumerate() {
        let j = j0 + dj;
        labels[j * width + i0..j * width + i1].copy_from_slice(row);
    }
    debug_assert!(
        labels.iter().zip(mask).all(|(&l, &m)| !m || l != 0),
        "a mask pixel outside the rect given to split_within"
    );
    (labels, count)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        let (labels, n) = split(&mask, w, h, |_, d| d > 4.0);
        assert_eq!(n, 2);
        assert_ne!(labels[15 * w + 15], labels[15 * w + 44]);
        assert!(labels.iter().zip(&mask).all(|(&l, &m)| (l != 0) == m), "every flat pixel is labelled");
    }
}
