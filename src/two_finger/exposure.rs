//! Which surfaces lie on top of the pile: the exposure metric of the score.
//!
//! An object with another lying across it is pinned: lifting it drags or jams the other, and a bin
//! picker must take the one on top first. The paper's proximity (how near the gripped portion is to
//! the camera) does not see this: the free half of a banana lying half under another is as near as
//! anything in the bin.
//!
//! The working grid is split into smooth surfaces: 4-connected samples whose depths differ by less
//! than `step` (the edge threshold: a smaller step within a surface, a larger one is an edge). Each
//! step across a surface's border to another surface goes either down (to the floor or a lower
//! object: this surface overhangs it) or up (something nearer borders it: it lies on this surface,
//! or stands beside it and is taller). A surface's exposure is the fraction of its border steps that
//! go down: 1 for an object on top of the pile, less the more of its outline disappears under
//! others. One view cannot tell "lies on" from "stands taller beside"; both count, so the estimator
//! prefers what is locally on top. A hole (no reading) is no border step either way, except that
//! a short one (up to the edge's `max_hole`) is looked across: a structured-light sensor leaves such
//! a shadow right beside the edge of an object lying on another, and without bridging it the lower
//! object would read as fully exposed, the very case the metric is for.
//!
//! The same surfaces give the centrality metric: how near a grasp is to the middle of the surface
//! it grips. A long object (a banana) gripped near one end swings out of the fingers about the grip
//! axis; its centre of mass lies under the middle of its visible surface. Centrality is
//! `1 - d / (2 r)`, clamped to [0, 1], with `d` the distance from the grasp to the surface's
//! centroid and `r` the surface's RMS radius (about 0.29 of a long surface's length): 1 at the
//! middle, 0 from about 0.6 of the half-length outward.

use crate::depth::components::label_4_connected;

/// Surface labels of a working grid and each surface's exposure.
#[derive(Clone, Debug, Default)]
pub(super) struct Exposure {
    width: usize,
    height: usize,
    /// Surface of each sample, 1.. (0 = no reading).
    labels: Vec<u32>,
    /// Exposure of surface `l` at index `l` (index 0 unused), in [0, 1].
    exposure: Vec<f32>,
    /// Centroid (grid samples) and RMS radius of surface `l` at index `l`.
    shape: Vec<([f64; 2], f64)>,
}

impl Exposure {
    /// Labels the smooth surfaces of the working grid's `depth` (`w x h`, `NaN` = no reading;
    /// samples joined when their depths differ by less than `step` metres) and measures each one's
    /// exposure. Border steps are taken between neighbouring readings along rows and columns, also
    /// across runs of at most `max_gap` missing samples: a structured-light sensor leaves a shadow
    /// (no reading) right beside the edge of an object lying on another, and without bridging it the
    /// lower object would never see the one on top of it.
    pub(super) fn measure(depth: &[f32], w: usize, h: usize, step: f32, max_gap: usize) -> Self {
        let labels = label_surfaces(depth, w, h, step);
        let count = labels.iter().copied().max().unwrap_or(0) as usize;
        let (mut up, mut border) = (vec![0u32; count + 1], vec![0u32; count + 1]);
        // Each pair of successive readings (along a row, then a column) once, counted for both of
        // its surfaces. Adjacent readings of different surfaces always differ by `step` or more;
        // bridged ones must too, else two objects at one height beside a gap would count.
        let mut count_step = |a: usize, b: usize| {
            let (la, lb) = (labels[a] as usize, labels[b] as usize);
            if la == lb || (depth[b] - depth[a]).abs() < step {
                return;
            }
            border[la] += 1;
            border[lb] += 1;
            if depth[b] < depth[a] {
                up[la] += 1; // b is nearer the camera: it borders a from above
            } else {
                up[lb] += 1;
            }
        };
        for y in 0..h {
            successive_readings(y * w..(y + 1) * w, &labels, max_gap, &mut count_step);
        }
        for x in 0..w {
            successive_readings((x..w * h).step_by(w), &labels, max_gap, &mut count_step);
        }
        let exposure =
            up.iter().zip(&border).map(|(&u, &b)| if b == 0 { 1.0 } else { 1.0 - u as f32 / b as f32 }).collect();
        // Moments of each surface's samples: count, sums of x, y and of x^2 + y^2.
        let mut moments = vec![[0.0f64; 4]; count + 1];
        for (i, &l) in labels.iter().enumerate() {
            let (x, y) = ((i % w) as f64, (i / w) as f64);
            let m = &mut moments[l as usize];
            m[0] += 1.0;
            m[1] += x;
            m[2] += y;
            m[3] += x * x + y * y;
        }
        let shape = moments
            .iter()
            .map(|m| {
                let n = m[0].max(1.0);
                let c = [m[1] / n, m[2] / n];
                let var = (m[3] / n - c[0] * c[0] - c[1] * c[1]).max(0.0);
                (c, var.sqrt())
            })
            .collect();
        Exposure { width: w, height: h, labels, exposure, shape }
    }

    /// The surface at working-grid sample `(i, j)` (fractional, rounded); where that sample has no
    /// reading, the first labelled one among its 8 neighbours; `None` when there is none.
    fn surface_at(&self, i: f64, j: f64) -> Option<usize> {
        let (x, y) = (i.round() as i64, j.round() as i64);
        let offsets = [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)];
        offsets.iter().find_map(|&(dx, dy)| {
            let (u, v) = (x + dx, y + dy);
            if u < 0 || v < 0 || u as usize >= self.width || v as usize >= self.height {
                return None;
            }
            let label = self.labels[v as usize * self.width + u as usize];
            (label != 0).then_some(label as usize)
        })
    }

    /// Centrality (see the module docs) of a grasp at working-grid sample `(i, j)` on the surface
    /// found as [`Exposure::at`] finds it; 1 when there is none (no evidence against the grasp).
    pub(super) fn centrality(&self, i: f64, j: f64) -> f32 {
        let Some(l) = self.surface_at(i, j) else { return 1.0 };
        let ([cx, cy], r) = self.shape[l];
        let d = ((i - cx).powi(2) + (j - cy).powi(2)).sqrt();
        if r <= 0.0 {
            return 1.0;
        }
        (1.0 - d / (2.0 * r)).clamp(0.0, 1.0) as f32
    }

    /// Exposure of the surface at working-grid sample `(i, j)` (fractional, rounded); where that
    /// sample has no reading, of the first labelled sample among its 8 neighbours; 1 (no evidence of
    /// anything on top) when there is none.
    pub(super) fn at(&self, i: f64, j: f64) -> f32 {
        self.surface_at(i, j).map_or(1.0, |l| self.exposure[l])
    }
}

/// Calls `f(a, b)` for each two successive readings `a`, `b` along `line` (sample indices in order)
/// with at most `max_gap` missing samples (label 0) between them.
fn successive_readings(
    line: impl Iterator<Item = usize>,
    labels: &[u32],
    max_gap: usize,
    f: &mut impl FnMut(usize, usize),
) {
    // The last reading seen and how many samples ago.
    let mut last: Option<(usize, usize)> = None;
    for i in line {
        if labels[i] == 0 {
            last = last.map(|(a, gap)| (a, gap + 1));
            continue;
        }
        if let Some((a, gap)) = last {
            if gap <= max_gap {
                f(a, i);
            }
        }
        last = Some((i, 0));
    }
}

/// 4-connected smooth surfaces of `depth` (`width x height`, `NaN` = no reading): neighbours with
/// readings whose depths differ by less than `step` share a label, 1.. in raster order of their
/// first sample; 0 = no reading.
pub(super) fn label_surfaces(depth: &[f32], width: usize, height: usize, step: f32) -> Vec<u32> {
    label_4_connected(width, height, |i| !depth[i].is_nan(), |i, q| (depth[q] - depth[i]).abs() < step).0
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 20 x 12 floor at 0.8 m; a "lower" object (0.76 m) at x 2..14, and an "upper" one (0.72 m)
    /// lying across its right part at x 10..18, rows 3..9.
    fn pile() -> Vec<f32> {
        let (w, h) = (20, 12);
        let mut d = vec![0.8f32; w * h];
        for y in 2..10 {
            for x in 2..14 {
                d[y * w + x] = 0.76;
            }
        }
        for y in 3..9 {
            for x in 10..18 {
                d[y * w + x] = 0.72;
            }
        }
        d
    }

    #[test]
    fn the_object_on_top_is_fully_exposed_and_the_one_under_it_partly() {
        let e = Exposure::measure(&pile(), 20, 12, 0.004, 0);
        assert_eq!(e.at(15.0, 5.0), 1.0, "upper object");
        // Lower object's border: down to the floor along rows 2 and 9 (12 + 12), column 2 (8) and
        // column 13 at rows 2 and 9 (2); up to the upper object from column 9 at rows 3..9 (6) and
        // from rows 2 and 9 at columns 10..14 (4 + 4).
        let lower = e.at(4.0, 5.0);
        let (up, border) = (14.0, 34.0 + 14.0);
        assert!((lower - (1.0 - up / border)).abs() < 1e-6, "{lower}");
        assert!(e.at(0.0, 0.0) < 0.01, "the floor is bordered by objects from above");
    }

    #[test]
    fn holes_are_no_border_and_unlabelled_samples_take_a_neighbours_surface() {
        let mut d = pile();
        // A hole ring between the lower and the upper object: the lower one no longer "sees" it.
        for y in 2..10 {
            d[y * 20 + 9] = f32::NAN;
        }
        for x in 9..14 {
            d[2 * 20 + x] = f32::NAN;
            d[9 * 20 + x] = f32::NAN;
        }
        for y in 3..9 {
            for x in 10..14 {
                d[y * 20 + x] = 0.72;
            }
        }
        let e = Exposure::measure(&d, 20, 12, 0.004, 0);
        assert_eq!(e.at(4.0, 5.0), 1.0);
        assert_eq!(e.at(9.0, 5.0), e.at(8.0, 5.0), "a hole sample takes its neighbour's surface");

        // Bridging one missing sample: the lower object (now columns 2..9, rows 2..10) sees the upper
        // one across the hole in rows 3..9 (6 steps up); rows 2 and 9 cross 5 missing samples, too
        // many. Down to the floor: rows 1 and 10 over columns 2..9 (7 + 7), column 1 over rows 2..10 (8).
        let bridged = Exposure::measure(&d, 20, 12, 0.004, 1);
        let (up, border) = (6.0, 6.0 + 22.0);
        assert!((bridged.at(4.0, 5.0) - (1.0 - up / border)).abs() < 1e-6, "{}", bridged.at(4.0, 5.0));
        assert_eq!(bridged.at(15.0, 5.0), 1.0, "upper object");
    }

    #[test]
    fn bridged_border_steps_match_a_pairwise_reference() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        for _ in 0..200 {
            let (w, h) = (rng.random_range(1..10), rng.random_range(1..10));
            let max_gap = rng.random_range(0..4);
            let d: Vec<f32> = (0..w * h)
                .map(|_| if rng.random_bool(0.3) { f32::NAN } else { 0.7 + 0.003 * rng.random_range(0..8) as f32 })
                .collect();
            let e = Exposure::measure(&d, w, h, 0.005, max_gap);
            let labels = label_surfaces(&d, w, h, 0.005);
            let count = labels.iter().copied().max().unwrap_or(0) as usize;
            // Reference: every pair of readings on one row or one column with only missing samples
            // (at most `max_gap`) between them, on different surfaces and at least a step apart.
            let (mut up, mut border) = (vec![0u32; count + 1], vec![0u32; count + 1]);
            let mut pair = |a: usize, b: usize| {
                let (la, lb) = (labels[a] as usize, labels[b] as usize);
                if la != 0 && lb != 0 && la != lb && (d[a] - d[b]).abs() >= 0.005 {
                    border[la] += 1;
                    border[lb] += 1;
                    up[if d[b] < d[a] { la } else { lb }] += 1;
                }
            };
            for y in 0..h {
                for x0 in 0..w {
                    for x1 in x0 + 1..w.min(x0 + max_gap + 2) {
                        if (x0 + 1..x1).all(|x| d[y * w + x].is_nan()) {
                            pair(y * w + x0, y * w + x1);
                        }
                    }
                }
            }
            for x in 0..w {
                for y0 in 0..h {
                    for y1 in y0 + 1..h.min(y0 + max_gap + 2) {
                        if (y0 + 1..y1).all(|y| d[y * w + x].is_nan()) {
                            pair(y0 * w + x, y1 * w + x);
                        }
                    }
                }
            }
            for (i, &l) in labels.iter().enumerate() {
                let l = l as usize;
                if l == 0 {
                    continue;
                }
                let expected = if border[l] == 0 { 1.0 } else { 1.0 - up[l] as f32 / border[l] as f32 };
                let (x, y) = ((i % w) as f64, (i / w) as f64);
                assert!((e.at(x, y) - expected).abs() < 1e-6, "sample {i} of {w}x{h}, gap {max_gap}");
            }
        }
    }

    #[test]
    fn surfaces_match_a_brute_force_union_of_close_neighbours() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..20 {
            let (w, h) = (rng.random_range(1..12), rng.random_range(1..12));
            let d: Vec<f32> = (0..w * h)
                .map(|_| if rng.random_bool(0.1) { f32::NAN } else { 0.7 + 0.002 * rng.random_range(0..6) as f32 })
                .collect();
            let labels = label_surfaces(&d, w, h, 0.005);
            // Reference: repeat "merge neighbours closer than the step" until nothing changes.
            let mut reference: Vec<usize> = (0..w * h).collect();
            loop {
                let mut changed = false;
                for i in 0..w * h {
                    let (x, y) = (i % w, i / w);
                    for q in [(x + 1 < w).then(|| i + 1), (y + 1 < h).then(|| i + w)].into_iter().flatten() {
                        if (d[q] - d[i]).abs() < 0.005 {
                            let m = reference[i].min(reference[q]);
                            if reference[i] != m || reference[q] != m {
                                reference[i] = m;
                                reference[q] = m;
                                changed = true;
                            }
                        }
                    }
                }
                if !changed {
                    break;
                }
            }
            for i in 0..w * h {
                assert_eq!(labels[i] == 0, d[i].is_nan());
                for j in 0..w * h {
                    if labels[i] != 0 && labels[j] != 0 {
                        assert_eq!(labels[i] == labels[j], reference[i] == reference[j], "{i} {j}");
                    }
                }
            }
        }
    }

    #[test]
    fn centrality_is_one_at_the_middle_of_a_long_surface_and_falls_to_its_ends() {
        // A 41 x 3 bar at 0.76 m over a floor at 0.8 m: centroid (22, 3), RMS radius
        // sqrt((41^2 - 1) / 12 + (3^2 - 1) / 12) = 11.86.
        let (w, h) = (45, 7);
        let mut d = vec![0.8f32; w * h];
        for y in 2..5 {
            for x in 2..43 {
                d[y * w + x] = 0.76;
            }
        }
        let e = Exposure::measure(&d, w, h, 0.004, 0);
        let r = ((41.0f64 * 41.0 - 1.0) / 12.0 + (9.0 - 1.0) / 12.0).sqrt();
        assert_eq!(e.centrality(22.0, 3.0), 1.0);
        let near_end = e.centrality(4.0, 3.0) as f64;
        assert!((near_end - (1.0 - 18.0 / (2.0 * r))).abs() < 1e-5, "{near_end}");
        assert!(e.centrality(12.0, 3.0) > e.centrality(6.0, 3.0));
        let mut holes = d.clone();
        holes.fill(f32::NAN);
        assert_eq!(Exposure::measure(&holes, w, h, 0.004, 0).centrality(5.0, 3.0), 1.0, "no surface: no evidence");
    }
}
