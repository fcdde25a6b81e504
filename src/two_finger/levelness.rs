//! How level the gripped portion's top is across the fingers: the levelness metric of the score
//! (not the paper's).
//!
//! A long object lying up a bin wall or across another one is tilted along its length, which is
//! across the closing line (along the fingers' width). Gripped there, it is also the nearest thing to
//! the camera, so the paper's proximity ranks it first; but its contacts lie on a slope, the fingers
//! meet it above or below its widest line along their width, and it slips or turns out of the grip.
//! On simulated bananas (two sets of 80 scenes) a levelness weight of 1 took top-1 success from 136 to
//! 145 of 160 (`slip` 15 -> 5); on the other two-finger types it moved a scene or two either way
//! (nuggets, whose rounded tops fall away within a finger width whatever their pose, lost 2), so
//! the default weight is 1 and the tuner may change it per object type.
//!
//! The metric samples the working grid's depth at the grasp centre and at the two ends of the
//! fingers' width, `finger_width / 2` either side (the nearest samples). Each half's tilt is
//! `atan(dz / w)`, with `dz` the depth difference from the centre and `w` the span between the
//! samples; the steeper half counts (near an object's end, one half may run onto an end face that
//! falls away, and the two ends alone would read level). The levelness is `1 - tilt / 90 degrees`: 1
//! for a level top, 0 for a vertical one, and 1 (no evidence against the grasp) where the centre or
//! an end has no reading.

use super::pool::WorkingGrid;

/// Levelness (see the module docs) of a grasp at working-grid sample `(i, j)` (fractional, rounded
/// to the nearest sample) whose closing line runs at `angle` radians in the image (from +u toward
/// +v); `half_span` metres either side along the fingers' width, at `focal` working samples per
/// unit depth ratio (a length `l` at depth `z` spans `l * focal / z` samples).
pub(super) fn levelness(grid: &WorkingGrid, (i, j): (f64, f64), angle: f64, half_span: f64, focal: f64) -> f64 {
    // The sample nearest (x, y), and its depth (`NaN` off the grid or without a reading).
    let sample = |x: f64, y: f64| {
        let (x, y) = (x.round(), y.round());
        let inside = x >= 0.0 && y >= 0.0 && (x as usize) < grid.width && (y as usize) < grid.height;
        let z = if inside { grid.depth[y as usize * grid.width + x as usize] } else { f32::NAN };
        ((x, y), z)
    };
    let ((xc, yc), centre) = sample(i, j);
    if centre.is_nan() {
        return 1.0;
    }
    let samples = half_span * focal / centre as f64;
    // Across the closing line (cos, sin): (-sin, cos).
    let (ex, ey) = (-angle.sin() * samples, angle.cos() * samples);
    // The tilt from the centre to one end, over the span between the samples actually read
    // (rounding moves the ends), in metres at the centre's depth.
    let half_tilt = |((x, y), z): ((f64, f64), f32)| {
        let span = (x - xc).hypot(y - yc) * centre as f64 / focal;
        (span > 0.0).then(|| ((z - centre).abs() as f64 / span).atan())
    };
    let (a, b) = (sample(i + ex, j + ey), sample(i - ex, j - ey));
    if a.1.is_nan() || b.1.is_nan() {
        return 1.0;
    }
    // The steeper half: near an object's end one half may run onto a face that falls away the
    // other way, and the two ends alone would then read level.
    let Some(tilt) = half_tilt(a).into_iter().chain(half_tilt(b)).reduce(f64::max) else { return 1.0 };
    1.0 - tilt / std::f64::consts::FRAC_PI_2
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` grid of a plane `z = z0 + slope_x * x_m + slope_y * y_m`, metric coordinates
    /// `x_m = (i - cx) z / focal` (so a sample spans `z / focal` metres at its own depth: close
    /// enough to a pinhole for the small slopes here).
    fn plane(w: usize, h: usize, z0: f64, slope: (f64, f64), focal: f64) -> WorkingGrid {
        let (cx, cy) = (w as f64 / 2.0, h as f64 / 2.0);
        let depth = (0..w * h)
            .map(|k| {
                let (i, j) = ((k % w) as f64, (k / w) as f64);
                let (x, y) = ((i - cx) * z0 / focal, (j - cy) * z0 / focal);
                (z0 + slope.0 * x + slope.1 * y) as f32
            })
            .collect();
        WorkingGrid { scale: 1.0, u0: 0, v0: 0, width: w, height: h, depth, object: vec![true; w * h] }
    }

    #[test]
    fn a_level_top_is_one_and_a_tilt_across_the_closing_line_counts_in_degrees() {
        let focal = 400.0; // 2 mm samples at 0.8 m
        let level = plane(60, 60, 0.8, (0.0, 0.0), focal);
        assert_eq!(levelness(&level, (30.0, 30.0), 0.3, 0.01, focal), 1.0);
        // Rising 0.5 m per metre along v: closing along u (angle 0) has the fingers' width along v,
        // so the tilt is atan(0.5) = 26.57 degrees; closing along v sees no tilt across it.
        let tilted = plane(60, 60, 0.8, (0.0, 0.5), focal);
        let expected = 1.0 - 0.5f64.atan() / std::f64::consts::FRAC_PI_2;
        let across = levelness(&tilted, (30.0, 30.0), 0.0, 0.01, focal);
        assert!((across - expected).abs() < 0.01, "{across} vs {expected}");
        let along = levelness(&tilted, (30.0, 30.0), std::f64::consts::FRAC_PI_2, 0.01, focal);
        assert!((along - 1.0).abs() < 1e-6, "{along}");
        // At 45 degrees to the slope the fingers' width sees its component, 0.5 / sqrt(2) (a wider
        // span, so that rounding the ends to samples moves the tilt little).
        let diagonal = levelness(&tilted, (30.0, 30.0), std::f64::consts::FRAC_PI_4, 0.05, focal);
        let expected = 1.0 - (0.5 / 2f64.sqrt()).atan() / std::f64::consts::FRAC_PI_2;
        assert!((diagonal - expected).abs() < 0.01, "{diagonal} vs {expected}");
    }

    #[test]
    fn missing_readings_and_the_grid_border_are_no_evidence() {
        let focal = 400.0;
        let mut g = plane(20, 20, 0.8, (0.0, 1.0), focal);
        assert!(levelness(&g, (10.0, 10.0), 0.0, 0.01, focal) < 0.9);
        // The ends lie 5 samples away: off the grid near its edge.
        assert_eq!(levelness(&g, (10.0, 2.0), 0.0, 0.01, focal), 1.0);
        g.depth[15 * 20 + 10] = f32::NAN;
        assert_eq!(levelness(&g, (10.0, 10.0), 0.0, 0.01, focal), 1.0, "an end without a reading");
        g.depth[10 * 20 + 10] = f32::NAN;
        assert_eq!(levelness(&g, (10.0, 10.0), 0.0, 0.01, focal), 1.0, "the centre without a reading");
    }
}
