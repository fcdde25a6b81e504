//! Background subtraction against a depth frame of the empty bin.
//!
//! Where the background has a reading, a pixel is foreground iff it is nearer than the background
//! by more than the threshold. Real background frames have holes (steep tote walls, dark or shiny
//! spots, occlusion edges), and an object may well cover such a hole. The rule there: compare with
//! the *nearest* background reading within [`HOLE_RADIUS`] pixels: foreground iff nearer than that
//! by more than the threshold, which is conservative (a wall that happens to read this time is at
//! about the depth of its readable neighbours, so it stays background). Where the background has
//! no reading anywhere in that window there is no evidence that anything was added there, and the
//! pixel is background: such wide holes are where the sensor never reads (outside the tote, beyond
//! its range, a black or steep surface), and counting them as objects put a suction cup's top grasps
//! on the floor around the tote in the ARC frames. This is the ARC baselines' rule (a pixel is
//! foreground by depth only where the background has a reading). `holes_are_objects` keeps the older
//! rule (such pixels foreground, the other workspace criteria deciding), for an empty-bin frame that
//! misses parts of the bin itself.

use rayon::prelude::*;

use super::map::{DepthMap, Mask};

/// Half-size (pixels) of the window searched for background readings around a background hole.
pub(super) const HOLE_RADIUS: usize = 5;

/// Foreground pixels of `frame` against `background` (same size, checked by the caller);
/// `holes_are_objects`: where the background has no reading within [`HOLE_RADIUS`], the pixel is
/// foreground (else background, the default).
pub(super) fn foreground(frame: &DepthMap, background: &DepthMap, threshold: f32, holes_are_objects: bool) -> Mask {
    let (w, h) = (frame.width(), frame.height());
    let needs_fill = frame.data().iter().zip(background.data()).any(|(z, b)| !z.is_nan() && b.is_nan());
    let nearest_bg = needs_fill.then(|| min_filter(background, HOLE_RADIUS));
    let mut out = Mask::filled(w, h, false);
    out.data_mut().par_chunks_mut(w).enumerate().for_each(|(v, row)| {
        let near_row = nearest_bg.as_ref().map(|n| &n[v * w..(v + 1) * w]);
        for (u, ((o, &z), &b)) in row.iter_mut().zip(frame.row(v)).zip(background.row(v)).enumerate() {
            if z.is_nan() {
                continue;
            }
            *o = if !b.is_nan() {
                b - z > threshold
            } else {
                // The nearest background reading in the window; +inf when the window has none.
                let near = near_row.expect("computed when a hole exists")[u];
                if near.is_finite() {
                    near - z > threshold
                } else {
                    holes_are_objects
                }
            };
        }
    });
    out
}

/// Minimum over a `(2r+1)^2` window of the readings of `d` (+inf where the window has none);
/// separable: a horizontal then a vertical pass, rows in parallel.
pub(super) fn min_filter(d: &DepthMap, r: usize) -> Vec<f32> {
    let (w, h) = (d.width(), d.height());
    let mut horiz = vec![f32::INFINITY; w * h];
    horiz.par_chunks_mut(w).enumerate().for_each(|(v, out)| {
        let row = d.row(v);
        for (u, o) in out.iter_mut().enumerate() {
            let (a, b) = (u.saturating_sub(r), (u + r + 1).min(w));
            *o = row[a..b].iter().fold(f32::INFINITY, |m, &z| if z < m { z } else { m });
        }
    });
    let mut out = vec![f32::INFINITY; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(v, o)| {
        for src in v.saturating_sub(r)..(v + r + 1).min(h) {
            for (x, &y) in o.iter_mut().zip(&horiz[src * w..(src + 1) * w]) {
                *x = x.min(y);
            }
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_filter_matches_brute_force() {
        let (w, h) = (13, 9);
        let data: Vec<f32> =
            (0..w * h).map(|i| if i % 5 == 0 { f32::NAN } else { ((i * 37) % 11) as f32 * 0.1 + 0.2 }).collect();
        let d = DepthMap::new(w, h, data).unwrap();
        let fast = min_filter(&d, 2);
        for v in 0..h {
            for u in 0..w {
                let mut m = f32::INFINITY;
                for vv in v.saturating_sub(2)..(v + 3).min(h) {
                    for uu in u.saturating_sub(2)..(u + 3).min(w) {
                        let z = d.at(uu, vv);
                        if !z.is_nan() && z < m {
                            m = z;
                        }
                    }
                }
                assert_eq!(fast[v * w + u], m, "({u},{v})");
            }
        }
    }

    #[test]
    fn background_hole_uses_nearest_neighbouring_reading() {
        // Background: 1.0 m everywhere except a hole at (5,5) and a fully empty left strip.
        let mut bg = vec![1.0f32; 20 * 20];
        bg[5 * 20 + 5] = f32::NAN;
        for v in 0..20 {
            for u in 0..3 {
                bg[v * 20 + u] = f32::NAN;
            }
        }
        // Put a nearer neighbour at 0.9 m next to the hole.
        bg[5 * 20 + 6] = 0.9;
        let bg = DepthMap::new(20, 20, bg).unwrap();
        let mut frame = vec![0.99f32; 400];
        frame[5 * 20 + 5] = 0.89; // only 1 cm nearer than the nearest background reading
        frame[10 * 20 + 10] = 0.95; // 5 cm nearer than a valid background reading
        let frame = DepthMap::new(20, 20, frame).unwrap();
        let fg = foreground(&frame, &bg, 0.02, false);
        assert!(!fg.at(5, 5), "hole pixel not clearly in front of its neighbours");
        assert!(fg.at(10, 10));
        assert!(!fg.at(12, 12), "1 cm in front is within the threshold");
        // Column 0 is > HOLE_RADIUS from every reading? No: reading at u = 3 is within 5 px.
        assert!(!fg.at(0, 0));
    }

    #[test]
    fn a_pixel_where_the_background_never_reads_is_background_unless_asked_otherwise() {
        // Background: no reading in columns 0..12 (more than HOLE_RADIUS = 5 from column 12), 1.0 m
        // elsewhere; the frame reads 0.8 m everywhere: 20 cm nearer than the background.
        let bg: Vec<f32> = (0..400).map(|i| if i % 20 < 12 { f32::NAN } else { 1.0 }).collect();
        let bg = DepthMap::new(20, 20, bg).unwrap();
        let frame = DepthMap::filled(20, 20, 0.8).unwrap();
        let fg = foreground(&frame, &bg, 0.02, false);
        // Column 6 is 6 px from the first reading (column 12): no evidence, background.
        assert!(!fg.at(6, 10) && !fg.at(0, 0));
        // Column 7 is within 5 px of a reading: compared with it, foreground.
        assert!(fg.at(7, 10) && fg.at(15, 10));
        let old_rule = foreground(&frame, &bg, 0.02, true);
        assert!(old_rule.at(6, 10) && old_rule.at(0, 0) && old_rule.at(15, 10));
    }
}
