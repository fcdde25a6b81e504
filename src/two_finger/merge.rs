//! Merging grasp candidates that are the same grasp (paper section 3.3: "mutually proximate grasp
//! point candidates are merged").
//!
//! The same grasp is found on many neighbouring rows of one rotated map and at neighbouring angles.
//! Candidates are visited best first; one is kept unless a kept candidate lies within `radius` metres
//! (3-D, camera frame) with a closing direction within `max_angle` (directions are lines: modulo pi).
//! A kept candidate absorbs the ones it suppresses (its *support*). Keeping the best member rather than
//! averaging a cluster guarantees the kept grasp is one that passed every check.
//!
//! A hash grid of cells `radius` wide makes each test look at the 3 x 3 neighbouring cells only.

use std::collections::HashMap;
use std::f64::consts::PI;

/// The difference between two line directions (radians), in [0, pi/2].
pub(super) fn line_angle_difference(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// Merges `candidates` (`(position, angle)`, best first). Returns the kept indices, best first, each
/// with the number of candidates it stands for (itself included).
pub(super) fn merge(candidates: &[([f64; 3], f64)], radius: f64, max_angle: f64) -> Vec<(usize, usize)> {
    if radius <= 0.0 {
        return (0..candidates.len()).map(|i| (i, 1)).collect();
    }
    let cell = |p: &[f64; 3]| ((p[0] / radius).floor() as i64, (p[1] / radius).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new(); // cell -> positions in `kept`
    let mut kept: Vec<(usize, usize)> = Vec::new();
    let r2 = radius * radius;
    for (i, (p, a)) in candidates.iter().enumerate() {
        let (cx, cy) = cell(p);
        let mut absorbed_by = None;
        'search: for dx in -1..=1 {
            for dy in -1..=1 {
                // Saturating: a position of 1e300 m (absurd intrinsics or depth) has a cell of i64::MAX.
                let Some(list) = grid.get(&(cx.saturating_add(dx), cy.saturating_add(dy))) else { continue };
                for &k in list {
                    let (q, b) = &candidates[kept[k].0];
                    let d2 = (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2);
                    if d2 < r2 && line_angle_difference(*a, *b) < max_angle {
                        absorbed_by = Some(k);
                        break 'search;
                    }
                }
            }
        }
        match absorbed_by {
            Some(k) => kept[k].1 += 1,
            None => {
                grid.entry((cx, cy)).or_default().push(kept.len());
                kept.push((i, 1));
            }
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reference: the quadratic greedy suppression.
    fn brute(c: &[([f64; 3], f64)], radius: f64, max_angle: f64) -> Vec<(usize, usize)> {
        let mut kept: Vec<(usize, usize)> = vec![];
        for (i, (p, a)) in c.iter().enumerate() {
            let hit = kept.iter().position(|&(k, _)| {
                let (q, b) = &c[k];
                let d2: f64 = (0..3).map(|j| (p[j] - q[j]).powi(2)).sum();
                d2 < radius * radius && line_angle_difference(*a, *b) < max_angle
            });
            match hit {
                Some(h) => kept[h].1 += 1,
                None => kept.push((i, 1)),
            }
        }
        kept
    }

    #[test]
    fn line_directions_wrap_at_pi() {
        assert!((line_angle_difference(0.05, PI - 0.05) - 0.1).abs() < 1e-12);
        assert!((line_angle_difference(0.0, PI / 2.0) - PI / 2.0).abs() < 1e-12);
    }

    #[test]
    fn close_same_direction_candidates_merge_but_crossing_ones_do_not() {
        let c = [([0.0, 0.0, 0.8], 0.0), ([0.004, 0.0, 0.8], 0.1), ([0.0, 0.0, 0.8], 1.5), ([0.05, 0.0, 0.8], 0.0)];
        let kept = merge(&c, 0.01, 0.35);
        assert_eq!(kept, vec![(0, 2), (2, 1), (3, 1)]);
    }

    proptest::proptest! {
        #[test]
        fn hash_grid_merge_matches_quadratic_suppression(
            pts in proptest::collection::vec((-0.05f64..0.05, -0.05f64..0.05, 0.7f64..0.8, 0.0f64..PI), 0..60),
        ) {
            let c: Vec<([f64; 3], f64)> = pts.iter().map(|&(x, y, z, a)| ([x, y, z], a)).collect();
            // The kept set is the same; which kept candidate absorbs a doubly-near one may differ.
            let (fast, slow) = (merge(&c, 0.01, 0.3), brute(&c, 0.01, 0.3));
            let ids = |v: &[(usize, usize)]| v.iter().map(|k| k.0).collect::<Vec<_>>();
            proptest::prop_assert_eq!(ids(&fast), ids(&slow));
            proptest::prop_assert_eq!(fast.iter().map(|k| k.1).sum::<usize>(), c.len());
        }
    }
}
