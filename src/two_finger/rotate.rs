//! Rotated copies of the working grid ([`WorkingGrid`]).
//!
//! The paper searches every closing direction along image rows: for direction theta the working grid
//! is rotated so that the closing line becomes the +x axis.
//!
//! The rotation samples the working grid by nearest neighbour: no interpolation means a hole (`NaN`)
//! never bleeds into a valid neighbour, and a depth discontinuity stays a discontinuity (a bilinear
//! blend would invent points in mid-air between an object's top and the floor).
//!
//! Frames: rotated sample (x, y) at angle theta maps to working `c + (x - c') d + (y - c'') n`, with
//! `d = (cos theta, sin theta)` the closing direction in the image (+u toward +v) and
//! `n = (-sin theta, cos theta)` perpendicular to it.

use super::pool::WorkingGrid;

/// The rotation of a `src_width x src_height` grid by `theta`, onto a grid just large enough to hold
/// all of it plus a one-sample border.
#[derive(Clone, Copy, Debug)]
pub(super) struct Rotation {
    cos: f64,
    sin: f64,
    src_width: usize,
    src_height: usize,
    /// Width of the rotated grid.
    pub width: usize,
    /// Height of the rotated grid.
    pub height: usize,
}

impl Rotation {
    /// The rotated grid for direction `theta` of a source grid.
    pub(super) fn new(theta: f64, src_width: usize, src_height: usize) -> Self {
        let (sin, cos) = theta.sin_cos();
        // Snap tiny values so that 0 and 90 degrees give exact axis-aligned copies.
        let (sin, cos) = (snap(sin), snap(cos));
        let (w, h) = (src_width as f64, src_height as f64);
        // One extra sample on every side, always outside the source: an obstacle border, so that a
        // finger footprint reaching past the ROI (an object at the image border) always collides.
        let width = ((cos.abs() * w + sin.abs() * h) - 1e-9).ceil().max(1.0) as usize + 2;
        let height = ((sin.abs() * w + cos.abs() * h) - 1e-9).ceil().max(1.0) as usize + 2;
        Rotation { cos, sin, src_width, src_height, width, height }
    }

    fn centres(&self) -> (f64, f64, f64, f64) {
        (
            (self.src_width as f64 - 1.0) / 2.0,
            (self.src_height as f64 - 1.0) / 2.0,
            (self.width as f64 - 1.0) / 2.0,
            (self.height as f64 - 1.0) / 2.0,
        )
    }

    /// Source (working-grid) coordinates of rotated coordinates (x, y).
    #[inline]
    pub(super) fn to_source(self, x: f64, y: f64) -> (f64, f64) {
        let (cu, cv, cx, cy) = self.centres();
        let (dx, dy) = (x - cx, y - cy);
        (cu + dx * self.cos - dy * self.sin, cv + dx * self.sin + dy * self.cos)
    }

    /// Rotated coordinates of source coordinates (the inverse of [`Self::to_source`]); only the
    /// tests map this way.
    #[cfg(test)]
    #[allow(clippy::wrong_self_convention)] // the inverse of `to_source`, not a constructor
    pub(super) fn from_source(self, u: f64, v: f64) -> (f64, f64) {
        let (cu, cv, cx, cy) = self.centres();
        let (du, dv) = (u - cu, v - cv);
        (cx + du * self.cos + dv * self.sin, cy - du * self.sin + dv * self.cos)
    }

    /// Fills the rotated copy of `grid` by nearest neighbour: `depth` (`NaN` outside the source or
    /// where it has no reading), `obstacle` (like `depth`, but 0 m, i.e. a sure collision, outside the
    /// source: space the ROI does not cover is never assumed free) and `object`.
    ///
    /// Source coordinates walk each row in 32.32 fixed point (the nearest source sample is then a
    /// shift, not a float `floor`, which is a library call on baseline x86-64), and the run of the
    /// row that falls inside the source is solved for exactly, so the inner loop has no test.
    pub(super) fn fill(
        &self,
        grid: &WorkingGrid,
        depth: &mut Vec<f32>,
        obstacle: &mut Vec<f32>,
        object: &mut Vec<bool>,
    ) {
        let n = self.width * self.height;
        depth.clear();
        depth.resize(n, f32::NAN);
        obstacle.clear();
        obstacle.resize(n, 0.0);
        object.clear();
        object.resize(n, false);
        let (du, dv) = (fixed(self.cos), fixed(self.sin));
        for y in 0..self.height {
            // Nearest sample = floor(coordinate + 0.5): fold the 0.5 into the start.
            let (u, v) = self.to_source(0.0, y as f64);
            let (mut fu, mut fv) = (fixed(u + 0.5), fixed(v + 0.5));
            let (ulo, uhi) = inside_run(fu, du, self.src_width, self.width);
            let (vlo, vhi) = inside_run(fv, dv, self.src_height, self.width);
            let (lo, hi) = (ulo.max(vlo), uhi.min(vhi));
            if lo >= hi {
                continue;
            }
            fu += lo as i64 * du;
            fv += lo as i64 * dv;
            let run = y * self.width + lo..y * self.width + hi;
            let outputs = depth[run.clone()].iter_mut().zip(&mut obstacle[run.clone()]).zip(&mut object[run]);
            for ((z, o), m) in outputs {
                let s = (fv >> FRAC) as usize * self.src_width + (fu >> FRAC) as usize;
                (*z, *o, *m) = (grid.depth[s], grid.depth[s], grid.object[s]);
                fu += du;
                fv += dv;
            }
        }
    }
}

/// Fractional bits of the fixed-point source coordinates.
const FRAC: u32 = 32;

/// `x` in 32.32 fixed point (rounded).
fn fixed(x: f64) -> i64 {
    (x * (1i64 << FRAC) as f64).round() as i64
}

/// The steps `x` in `0..count` for which `floor((a + x d) / 2^32)` lies in `0..len`, as a half-open
/// range (empty when `lo >= hi`). The sequence is linear, so they form one run.
fn inside_run(a: i64, d: i64, len: usize, count: usize) -> (usize, usize) {
    let limit = (len as i64) << FRAC; // need 0 <= a + x d < limit
    let (lo, hi) = if d == 0 {
        if (0..limit).contains(&a) {
            (0, count as i64)
        } else {
            (0, 0)
        }
    } else if d > 0 {
        // x >= -a / d and x < (limit - a) / d.
        (div_ceil(-a, d), div_ceil(limit - a, d))
    } else {
        // x <= a / -d and x > (a - limit) / -d.
        (div_floor(a - limit, -d) + 1, div_floor(a, -d) + 1)
    };
    (lo.clamp(0, count as i64) as usize, hi.clamp(0, count as i64) as usize)
}

fn div_floor(a: i64, b: i64) -> i64 {
    a.div_euclid(b) // b > 0
}

fn div_ceil(a: i64, b: i64) -> i64 {
    -(-a).div_euclid(b) // b > 0
}

fn snap(x: f64) -> f64 {
    if x.abs() < 1e-12 {
        0.0
    } else {
        x
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(width: usize, height: usize) -> WorkingGrid {
        let depth: Vec<f32> = (0..width * height).map(|i| 1.0 + i as f32).collect();
        WorkingGrid { scale: 1.0, u0: 0, v0: 0, width, height, depth, object: vec![true; width * height] }
    }

    #[test]
    fn rotation_round_trips_known_points() {
        for deg in [0.0, 15.0, 45.0, 90.0, 120.0, 165.0] {
            let r = Rotation::new(f64::to_radians(deg), 31, 17);
            for (u, v) in [(0.0, 0.0), (30.0, 16.0), (12.25, 3.5)] {
                let (x, y) = r.from_source(u, v);
                let (u2, v2) = r.to_source(x, y);
                assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9, "{deg}: {u},{v}");
                assert!(x > -0.5 && y > -0.5 && x < r.width as f64 && y < r.height as f64, "{deg}: inside");
            }
        }
    }

    #[test]
    fn plus_x_in_the_rotated_grid_is_the_closing_direction() {
        // theta = 90 deg: the closing line runs along +v, so a step in +x is a step in +v.
        let r = Rotation::new(90f64.to_radians(), 10, 20);
        let (u0, v0) = r.to_source(3.0, 4.0);
        let (u1, v1) = r.to_source(4.0, 4.0);
        assert!((u1 - u0).abs() < 1e-12 && (v1 - v0 - 1.0).abs() < 1e-12);
        assert_eq!((r.width, r.height), (22, 12));
        // theta = 30 deg: +x = (cos 30, sin 30) in (u, v).
        let r = Rotation::new(30f64.to_radians(), 10, 20);
        let (a, b) = (r.to_source(0.0, 0.0), r.to_source(1.0, 0.0));
        assert!((b.0 - a.0 - 30f64.to_radians().cos()).abs() < 1e-12);
        assert!((b.1 - a.1 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn zero_degrees_is_an_exact_copy_inside_an_obstacle_border_and_ninety_a_transpose() {
        let g = grid(5, 3);
        let (mut d, mut o, mut m) = (vec![], vec![], vec![]);
        let r = Rotation::new(0.0, 5, 3);
        r.fill(&g, &mut d, &mut o, &mut m);
        assert_eq!((r.width, r.height), (7, 5));
        for v in 0..3 {
            assert_eq!(&d[(v + 1) * 7 + 1..(v + 1) * 7 + 6], &g.depth[v * 5..(v + 1) * 5]);
        }
        assert!(d[..7].iter().all(|z| z.is_nan()) && o[..7].iter().all(|&z| z == 0.0));
        let r = Rotation::new(std::f64::consts::FRAC_PI_2, 5, 3);
        r.fill(&g, &mut d, &mut o, &mut m);
        assert_eq!((r.width, r.height), (5, 7));
        // Rotated (x, y) reads source (u, v) with u = y-ish, v = x: check every sample against to_source.
        for y in 1..r.height - 1 {
            for x in 1..r.width - 1 {
                let (u, v) = r.to_source(x as f64, y as f64);
                let s = v.round() as usize * 5 + u.round() as usize;
                assert_eq!(d[y * r.width + x], g.depth[s]);
            }
        }
    }

    #[test]
    fn outside_the_source_is_no_reading_but_an_obstacle() {
        let g = grid(8, 8);
        let r = Rotation::new(45f64.to_radians(), 8, 8);
        let (mut d, mut o, mut m) = (vec![], vec![], vec![]);
        r.fill(&g, &mut d, &mut o, &mut m);
        assert!(d[0].is_nan() && o[0] == 0.0 && !m[0], "corner of a 45-degree rotation is outside");
        let centre = (r.height / 2) * r.width + r.width / 2;
        assert!(d[centre].is_finite());
    }

    #[test]
    fn inside_run_matches_testing_every_step() {
        let mut rng = 0x2545_f491_4f6c_dd1du64;
        let mut next = |m: i64| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            (rng % (2 * m as u64 + 1)) as i64 - m
        };
        for _ in 0..20_000 {
            let (a, d) = (next(40 << FRAC), next(2 << FRAC));
            let (len, count) = (next(30).unsigned_abs() as usize, next(60).unsigned_abs() as usize);
            let inside = |x: usize| (0..len as i64).contains(&((a + x as i64 * d) >> FRAC));
            let (lo, hi) = inside_run(a, d, len, count);
            for x in 0..count {
                assert_eq!(inside(x), x >= lo && x < hi, "a {a} d {d} len {len} x {x}: run {lo}..{hi}");
            }
        }
    }

    /// The obviously-correct reference fill: round every rotated sample's source coordinates.
    fn brute_fill(r: &Rotation, g: &WorkingGrid) -> Vec<f32> {
        let mut out = vec![f32::NAN; r.width * r.height];
        for y in 0..r.height {
            for x in 0..r.width {
                let (u, v) = r.to_source(x as f64, y as f64);
                let (u, v) = ((u + 0.5).floor(), (v + 0.5).floor());
                if u >= 0.0 && v >= 0.0 && u < g.width as f64 && v < g.height as f64 {
                    out[y * r.width + x] = g.depth[v as usize * g.width + u as usize];
                }
            }
        }
        out
    }

    #[test]
    fn fixed_point_fill_matches_rounding_every_sample_away_from_ties() {
        let g = grid(37, 23);
        let (mut d, mut o, mut m) = (vec![], vec![], vec![]);
        for k in 0..72 {
            let r = Rotation::new(f64::to_radians(k as f64 * 2.5), g.width, g.height);
            r.fill(&g, &mut d, &mut o, &mut m);
            let slow = brute_fill(&r, &g);
            let mut differ = 0;
            for (i, (a, b)) in d.iter().zip(&slow).enumerate() {
                if a.to_bits() != b.to_bits() {
                    // Only where a coordinate is within rounding of a half-sample tie.
                    let (u, v) = r.to_source((i % r.width) as f64, (i / r.width) as f64);
                    let tie = |c: f64| ((c + 0.5) - (c + 0.5).round()).abs() < 1e-6;
                    assert!(tie(u) || tie(v), "angle {} sample {i}", k as f64 * 2.5);
                    differ += 1;
                }
                assert!(o[i] == 0.0 || o[i].to_bits() == d[i].to_bits(), "obstacle = depth inside, 0 outside");
            }
            assert!(differ * 50 <= d.len(), "{differ} of {}", d.len());
        }
    }
}
