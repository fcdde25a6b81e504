//! Room for the whole hand: the gripper body and the robot flange behind the fingers.
//!
//! The fingers' own check ([`super::insertion`]) clears the space beside each contact. Behind the
//! fingers sits the gripper body, a box `body_length` along the closing line and `body_width` across
//! it, whose underside is `finger_length` above the finger tips, and behind the body the flange, a
//! cylinder of `flange_radius` (both from [`TwoFingerHand`]). The hand comes down along the camera
//! axis, so a measured point lies inside the body's path when its offset from the grasp's axis
//! (measured at the point's own depth) falls inside the body's rectangle and the point is nearer to
//! the camera than the body's underside; likewise for the flange. Any such point refuses the grasp:
//! the body would land on a taller neighbour or a bin wall the fingers clear.
//!
//! The search covers the grid samples within the hand's half-diagonal, sized at the nearest reading
//! of the grid (a nearer point is drawn larger), and reads the min-pooled grid (the nearest reading
//! of each block: conservative).
//!
//! **Tilted approach** ([`tilted_hand_clear`]). Beside a bin wall the body often cannot come straight
//! down even where the fingers fit: the wall stands inside the body's footprint. A robot then tilts
//! the hand about the closing line, swinging the body away from the wall while the fingers' contacts
//! and the squeeze along the closing line stay where they were. The tilted hand is checked whole
//! (fingers, body, flange), each part swept back along the tilted approach. A measured point hides
//! what lies behind it, so the check counts the point's whole column behind it (deeper along the
//! optical axis) as solid, as a wall or an object is: a tilted box meets a column when some depth
//! below the point falls inside it, which is one interval test per part (closed form, no sampling).
//! At zero tilt the body and flange test is exactly [`body_clear`]'s.

use super::pool::WorkingGrid;
use crate::depth::Intrinsics;
use crate::hand::TwoFingerHand;

/// The hand behind the fingers, in the form the check needs (metres).
#[derive(Clone, Copy, Debug)]
pub(crate) struct BodyEnvelope {
    half_length: f64,
    half_width: f64,
    finger_length: f64,
    body_height: f64,
    flange_radius: f64,
    finger_thickness: f64,
    finger_width: f64,
    /// Farthest the body or the flange reaches from the grasp axis (m).
    reach: f64,
}

impl BodyEnvelope {
    pub(crate) fn of(hand: &TwoFingerHand) -> BodyEnvelope {
        let (half_length, half_width) = (hand.body_length / 2.0, hand.body_width / 2.0);
        BodyEnvelope {
            half_length,
            half_width,
            finger_length: hand.finger_length,
            body_height: hand.body_height,
            flange_radius: hand.flange_radius,
            finger_thickness: hand.finger_thickness,
            finger_width: hand.finger_width,
            reach: half_length.hypot(half_width).max(hand.flange_radius),
        }
    }

    /// How far the hand reaches from the grasp axis (m).
    pub(crate) fn reach(&self) -> f64 {
        self.reach
    }
}

/// The grid's nearest reading (m), or `None` when it has none: sizes the search window.
pub(crate) fn nearest_reading(grid: &WorkingGrid) -> Option<f32> {
    grid.depth.iter().copied().filter(|z| !z.is_nan()).min_by(f32::total_cmp)
}

/// Whether the body and the flange clear every reading of `grid` when the finger tips close at
/// `position` (camera frame, m) along the image direction `angle` (radians, +u toward +v). `nearest`
/// is the grid's nearest reading ([`nearest_reading`]).
#[cfg(test)]
pub(crate) fn body_clear(
    grid: &WorkingGrid,
    k: &Intrinsics,
    body: &BodyEnvelope,
    position: [f64; 3],
    angle: f64,
    nearest: f32,
) -> bool {
    body_blocker(grid, k, body, position, angle, nearest).is_none()
}

/// [`body_clear`]'s answer as the first reading (index into `grid.depth`) that blocks the body or
/// the flange, `None` when they clear: the tilted checks try that reading first.
pub(crate) fn body_blocker(
    grid: &WorkingGrid,
    k: &Intrinsics,
    body: &BodyEnvelope,
    position: [f64; 3],
    angle: f64,
    nearest: f32,
) -> Option<usize> {
    let underside = position[2] - body.finger_length;
    let flange_underside = underside - body.body_height;
    // The closing line in the camera frame, as the judge turns the image angle into it.
    let [dx, dy, _] = crate::grasp::image_direction(angle, k.fx, k.fy);
    let (i0, i1, j0, j1) = window_around(grid, k, position, body.reach, nearest);
    let r2 = body.flange_radius * body.flange_radius;
    for j in j0..j1 {
        let row = &grid.depth[j * grid.width..(j + 1) * grid.width];
        for (i, &z) in row.iter().enumerate().take(i1).skip(i0) {
            let z = z as f64;
            // Deeper than the body's underside (or no reading, NaN): out of its way.
            if z.is_nan() || z >= underside {
                continue;
            }
            let (u, v) = grid.to_original(i as f64, j as f64);
            let (x, y) = ((u - k.cx) * z / k.fx - position[0], (v - k.cy) * z / k.fy - position[1]);
            let along = x * dx + y * dy;
            let across = -x * dy + y * dx;
            if along.abs() <= body.half_length && across.abs() <= body.half_width {
                return Some(j * grid.width + i);
            }
            if z < flange_underside && x * x + y * y <= r2 {
                return Some(j * grid.width + i);
            }
        }
    }
    None
}

/// The grid cells (`i0..i1`, `j0..j1`) that can hold a reading within `reach` (m, sideways) of the
/// grasp at `position` (camera frame): the reach is drawn in pixels at the grid's nearest reading
/// `nearest`, where it is largest, plus one cell.
fn window_around(
    grid: &WorkingGrid,
    k: &Intrinsics,
    position: [f64; 3],
    reach: f64,
    nearest: f32,
) -> (usize, usize, usize, usize) {
    let (u_c, v_c) = (position[0] * k.fx / position[2] + k.cx, position[1] * k.fy / position[2] + k.cy);
    let (i_c, j_c) = grid.from_original(u_c, v_c);
    let focal = k.fx.max(k.fy);
    let window = (reach * focal / (nearest as f64).max(1e-3) / grid.scale).ceil() + 1.0;
    let i0 = (i_c - window).floor().max(0.0) as usize;
    let j0 = (j_c - window).floor().max(0.0) as usize;
    let i1 = ((i_c + window).ceil().max(0.0) as usize).min(grid.width);
    let j1 = ((j_c + window).ceil().max(0.0) as usize).min(grid.height);
    (i0, i1, j0, j1)
}

/// One part of the hand in the hand frame (closing `d`, across `e`, approach `a`, origin at the
/// finger tips' centre), swept back along the approach: every point with `d` in `[d_lo, d_hi]`,
/// `|e| <= e_half(d)` and `a < a_max` (nearer the flange than `a_max`).
#[derive(Clone, Copy, Debug)]
struct SweptPart {
    d_lo: f64,
    d_hi: f64,
    /// Half extent across: a box's half width, or the flange's `sqrt(r^2 - d^2)`.
    e_half: f64,
    a_max: f64,
}

impl SweptPart {
    /// Whether the column from the hand-frame point `(qd, qe, qa)` deeper along the optical axis
    /// meets the part. In the hand frame the optical axis is `(0, -sin, cos)` for a tilt with sine
    /// `sin` and cosine `cos` (> 0): along the column `a` grows, so it leaves the part once
    /// `t >= (a_max - qa) / cos`, and `e = qe - t sin` must enter `[-e_half, e_half]` before that.
    fn meets_column(&self, qd: f64, qe: f64, qa: f64, sin: f64, cos: f64) -> bool {
        if qd < self.d_lo || qd > self.d_hi || qa >= self.a_max {
            return false;
        }
        if sin == 0.0 {
            return qe.abs() <= self.e_half;
        }
        let t_exit = (self.a_max - qa) / cos;
        let (t1, t2) = ((qe - self.e_half) / sin, (qe + self.e_half) / sin);
        let (enter, leave) = (t1.min(t2), t1.max(t2));
        enter < t_exit && leave >= 0.0
    }
}

/// Whether the whole hand, tilted by `tilt` (radians) about the closing line, clears every reading
/// of `grid` (each as a solid column behind it) when its finger tips close at `position` (camera
/// frame, m) along the image direction `angle` with the opening `opening` (m).
///
/// The tilted approach is `a = cos(tilt) z + sin(tilt) (z x d)` ([`tilted_approach`]): a positive tilt
/// moves the hand toward `z x d` as it descends, so its body swings the other way. Checked: both
/// fingers (`finger_thickness` along `d` outside `opening / 2`, `finger_width` across, from the tips
/// back), the body (`body_length` x `body_width`, from `finger_length` behind the tips back) and the
/// flange (radius `flange_radius`, from `finger_length + body_height` back).
#[cfg(test)]
#[allow(clippy::too_many_arguments)]
pub(crate) fn tilted_hand_clear(
    grid: &WorkingGrid,
    k: &Intrinsics,
    body: &BodyEnvelope,
    position: [f64; 3],
    angle: f64,
    opening: f64,
    tilt: f64,
    nearest: f32,
) -> bool {
    TiltedHand::new(body, k, position, angle, opening, tilt).blocker(grid, k, nearest, &[]).is_none()
}

/// The whole hand tilted about the closing line, placed for one grasp: see [`tilted_hand_clear`].
pub(crate) struct TiltedHand {
    position: [f64; 3],
    /// The closing line in the camera frame (horizontal).
    d: (f64, f64),
    sin: f64,
    cos: f64,
    /// Both fingers and the body.
    boxes: [SweptPart; 3],
    flange_a_max: f64,
    flange_r2: f64,
    reach: f64,
}

impl TiltedHand {
    pub(crate) fn new(
        body: &BodyEnvelope,
        k: &Intrinsics,
        position: [f64; 3],
        angle: f64,
        opening: f64,
        tilt: f64,
    ) -> TiltedHand {
        let [dx, dy, _] = crate::grasp::image_direction(angle, k.fx, k.fy);
        let (sin, cos) = tilt.sin_cos();
        let half_open = opening / 2.0;
        let finger_half = body.finger_width / 2.0;
        let (thick, a_body) = (body.finger_thickness, -body.finger_length);
        TiltedHand {
            position,
            d: (dx, dy),
            sin,
            cos,
            boxes: [
                SweptPart { d_lo: -half_open - thick, d_hi: -half_open, e_half: finger_half, a_max: 0.0 },
                SweptPart { d_lo: half_open, d_hi: half_open + thick, e_half: finger_half, a_max: 0.0 },
                SweptPart { d_lo: -body.half_length, d_hi: body.half_length, e_half: body.half_width, a_max: a_body },
            ],
            flange_a_max: a_body - body.body_height,
            flange_r2: body.flange_radius * body.flange_radius,
            reach: body.reach.max(half_open + thick),
        }
    }

    /// Whether the column behind the grid reading `index` meets the hand.
    fn meets(&self, grid: &WorkingGrid, k: &Intrinsics, index: usize) -> bool {
        let z = grid.depth[index] as f64;
        if z.is_nan() {
            return false;
        }
        let (u, v) = grid.to_original((index % grid.width) as f64, (index / grid.width) as f64);
        let p = self.position;
        let (x, y, h) = ((u - k.cx) * z / k.fx - p[0], (v - k.cy) * z / k.fy - p[1], z - p[2]);
        // Hand frame: d = (dx, dy, 0), e0 = z x d = (-dy, dx, 0), a = cos z + sin e0,
        // e = a x d = cos e0 - sin z.
        let (dx, dy) = self.d;
        let (sin, cos) = (self.sin, self.cos);
        let qd = x * dx + y * dy;
        let across = -x * dy + y * dx;
        let qa = cos * h + sin * across;
        let qe = cos * across - sin * h;
        if self.boxes.iter().any(|b| b.meets_column(qd, qe, qa, sin, cos)) {
            return true;
        }
        qd * qd <= self.flange_r2 && {
            let e_half = (self.flange_r2 - qd * qd).sqrt();
            SweptPart { d_lo: -f64::INFINITY, d_hi: f64::INFINITY, e_half, a_max: self.flange_a_max }
                .meets_column(qd, qe, qa, sin, cos)
        }
    }

    /// The first reading of `grid` whose column meets the hand, `None` when the hand clears them
    /// all. The readings `first` (e.g. what blocked the hand at another tilt) are tried before the
    /// scan: the answer's clear/blocked is the same, found sooner.
    pub(crate) fn blocker(&self, grid: &WorkingGrid, k: &Intrinsics, nearest: f32, first: &[usize]) -> Option<usize> {
        if let Some(&i) = first.iter().find(|&&i| i < grid.depth.len() && self.meets(grid, k, i)) {
            return Some(i);
        }
        // The swept hand drifts sideways by tan(tilt) per metre of height: readings up to the
        // nearest one's height above the tips can meet it.
        let drift = (self.position[2] - nearest as f64).max(0.0) * self.sin.abs() / self.cos;
        let (i0, i1, j0, j1) = window_around(grid, k, self.position, self.reach + drift, nearest);
        (j0..j1).flat_map(|j| (i0..i1).map(move |i| j * grid.width + i)).find(|&i| self.meets(grid, k, i))
    }
}

/// The approach (camera frame, unit) of a grasp closing along the image direction `angle` with its
/// hand tilted by `tilt` (radians) about the closing line: `cos(tilt) z + sin(tilt) (z x d)`.
pub(crate) fn tilted_approach(angle: f64, tilt: f64, k: &Intrinsics) -> [f64; 3] {
    let [dx, dy, _] = crate::grasp::image_direction(angle, k.fx, k.fy);
    let (sin, cos) = tilt.sin_cos();
    [-sin * dy, sin * dx, cos]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::DepthMap;

    /// A flat floor at 0.8 m seen by a 640 x 480 camera (fx 570), with an optional block nearer.
    fn grid(block: Option<(std::ops::Range<usize>, std::ops::Range<usize>, f32)>) -> (WorkingGrid, Intrinsics) {
        let k = Intrinsics::new(640, 480, 570.0, 570.0, 319.5, 239.5).unwrap();
        let mut data = vec![0.8f32; 640 * 480];
        if let Some((us, vs, z)) = block {
            for v in vs {
                for u in us.clone() {
                    data[v * 640 + u] = z;
                }
            }
        }
        let d = DepthMap::new(640, 480, data).unwrap();
        (WorkingGrid::pool(&d, None, (0, 0, 640, 480), 1.0), k)
    }

    #[test]
    fn a_floor_below_the_body_and_a_post_beside_it_are_clear() {
        let body = BodyEnvelope::of(&TwoFingerHand::default());
        // Tips at 0.79 m: the body's underside is at 0.75 m, the floor at 0.8 m.
        let (g, k) = grid(None);
        assert!(body_clear(&g, &k, &body, [0.0, 0.0, 0.79], 0.0, nearest_reading(&g).unwrap()));
        // A post at 0.70 m whose near edge is 80 mm along the closing line from the axis: at
        // 0.70 m, 80 mm is 65 px (beyond the 65 mm half-length).
        let (g, k) = grid(Some((385..400, 230..250, 0.70)));
        assert!(body_clear(&g, &k, &body, [0.0, 0.0, 0.79], 0.0, 0.70));
    }

    #[test]
    fn a_post_under_the_body_refuses_the_grasp_and_turning_the_hand_clears_it() {
        let body = BodyEnvelope::of(&TwoFingerHand::default());
        // A post at 0.70 m, 50 mm (41 px at 0.70 m) along +u from the axis, within the 65 mm
        // half-length but 50 mm across when the hand closes along v, beyond the 30 mm half-width.
        let (g, k) = grid(Some((358..364, 236..244, 0.70)));
        assert!(!body_clear(&g, &k, &body, [0.0, 0.0, 0.79], 0.0, 0.70));
        assert!(body_clear(&g, &k, &body, [0.0, 0.0, 0.79], std::f64::consts::FRAC_PI_2, 0.70));
        // Tips higher (0.74 m): the underside at 0.70 m is level with the post's top: clear.
        assert!(body_clear(&g, &k, &body, [0.0, 0.0, 0.7399], 0.0, 0.70));
    }

    #[test]
    fn the_flange_needs_room_above_the_body() {
        let body = BodyEnvelope::of(&TwoFingerHand::default());
        // The flange's underside is at 0.79 - 0.04 - 0.08 = 0.67 m. With a body 10 mm wide, a spike
        // 20 mm across the closing line misses the body and meets the 31.5 mm flange only.
        let narrow = TwoFingerHand { body_width: 0.01, ..TwoFingerHand::default() };
        let body_narrow = BodyEnvelope::of(&narrow);
        // 20 mm across (v) at 0.60 m = 19 px: outside the 5 mm half-width, inside the 31.5 mm flange.
        let (g, k) = grid(Some((318..322, 258..260, 0.60)));
        assert!(!body_clear(&g, &k, &body_narrow, [0.0, 0.0, 0.79], 0.0, 0.60));
        assert!(!body_clear(&g, &k, &body, [0.0, 0.0, 0.79], 0.0, 0.60));
        // Below the flange's underside (0.68 m) but above the narrow body's: clear.
        let (g, k) = grid(Some((318..322, 262..264, 0.68)));
        assert!(body_clear(&g, &k, &body_narrow, [0.0, 0.0, 0.79], 0.0, 0.68));
    }

    /// A floor at 0.8 m with a bin wall on the +y side: solid for y >= `w` (m) up to 0.65 m (150 mm
    /// high), each pixel reading the first surface its ray meets (the wall's top, its inner face or
    /// the floor), as a straight-down camera sees it.
    fn walled(w: f64) -> (WorkingGrid, Intrinsics) {
        let k = Intrinsics::new(640, 480, 570.0, 570.0, 319.5, 239.5).unwrap();
        let mut data = vec![0.8f32; 640 * 480];
        for v in 0..480 {
            let ty = (v as f64 - k.cy) / k.fy;
            let z = if ty * 0.65 >= w {
                0.65
            } else if ty * 0.8 >= w {
                w / ty
            } else {
                0.8
            };
            for u in 0..640 {
                data[v * 640 + u] = z as f32;
            }
        }
        let d = DepthMap::new(640, 480, data).unwrap();
        (WorkingGrid::pool(&d, None, (0, 0, 640, 480), 1.0), k)
    }

    /// The body's edge nearest a wall on the +y side when the hand closes along x with its tips at
    /// the origin, tilted by `tilt` toward +y: `half_width cos - finger_length sin` (the underside's
    /// corner; the swept body recedes from there as it rises).
    fn body_reach_toward_wall(hand: &TwoFingerHand, tilt: f64) -> f64 {
        hand.body_width / 2.0 * tilt.cos() - hand.finger_length * tilt.sin()
    }

    #[test]
    fn a_wall_beside_the_grasp_is_cleared_by_the_tilt_the_closed_form_needs() {
        let hand = TwoFingerHand::default();
        let body = BodyEnvelope::of(&hand);
        // Tips 20 mm above the floor, closing along u (d = x, z x d = y: positive tilts move the
        // hand toward +y on the way down, the body toward -y, away from the wall).
        let tip = [0.0, 0.0, 0.78];
        for w in [0.020, 0.025] {
            let (g, k) = walled(w);
            let nearest = nearest_reading(&g).unwrap();
            assert!(!body_clear(&g, &k, &body, tip, 0.0, nearest), "w {w}: straight down meets the wall");
            assert!(!tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, 0.0, nearest));
            for deg in [3.0f64, 6.0, 10.0, 14.0, 20.0, 30.0] {
                let t = deg.to_radians();
                // 2 mm each side of the closed form is left to the pixel pitch (1.4 mm at 0.8 m).
                let gap = w - body_reach_toward_wall(&hand, t);
                let clear = tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, t, nearest);
                if gap > 0.002 {
                    assert!(clear, "w {w}, tilt {deg}: the body stays {gap} m off the wall");
                } else if gap < -0.002 {
                    assert!(!clear, "w {w}, tilt {deg}: the body reaches {gap} m into the wall");
                }
                // Tilting toward the wall only makes it worse.
                assert!(!tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, -t, nearest), "w {w}, tilt -{deg}");
            }
        }
    }

    #[test]
    fn the_tilted_approach_is_the_optical_axis_turned_about_the_closing_line() {
        use nalgebra::{Rotation3, Unit, Vector3};
        let k = Intrinsics::new(640, 480, 570.0, 600.0, 319.5, 239.5).unwrap();
        for angle in [0.0, 0.4, 1.2, 2.9] {
            let [dx, dy, dz] = crate::grasp::image_direction(angle, k.fx, k.fy);
            let d = Unit::new_normalize(Vector3::new(dx, dy, dz));
            for tilt in [-0.5, -0.1, 0.0, 0.3] {
                // Turning z about d by -tilt moves it toward z x d for a positive tilt.
                let want = Rotation3::from_axis_angle(&d, -tilt) * Vector3::z();
                let got = Vector3::from(tilted_approach(angle, tilt, &k));
                assert!((got - want).norm() < 1e-12, "angle {angle} tilt {tilt}: {got} vs {want}");
                assert!(got.dot(&d).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn a_tilted_finger_meets_a_neighbour_the_straight_one_misses() {
        let hand = TwoFingerHand::default();
        let body =
            BodyEnvelope::of(&TwoFingerHand { body_width: 0.001, body_length: 0.001, flange_radius: 0.0005, ..hand });
        // Tips at 0.78 m closing along u with a 30 mm opening: the +x finger spans x in [15, 25] mm,
        // y in [-10, 10] mm. A post at 0.74 m (its top 40 mm above the tips) centred at x = 20 mm,
        // y = -25 mm, 6 mm square: beside the straight finger, but a finger tilted 30 degrees
        // (toward +y on the way down, so its upper part leans to -y) reaches y = -10 - 40 tan 30
        // = -33 mm at the post's top.
        let k = Intrinsics::new(640, 480, 570.0, 570.0, 319.5, 239.5).unwrap();
        let mut data = vec![0.8f32; 640 * 480];
        let px = |m: f64, c: f64| (m * 570.0 / 0.74 + c).round() as usize;
        for v in px(-0.028, 239.5)..px(-0.022, 239.5) {
            for u in px(0.017, 319.5)..px(0.023, 319.5) {
                data[v * 640 + u] = 0.74;
            }
        }
        let d = DepthMap::new(640, 480, data).unwrap();
        let g = WorkingGrid::pool(&d, None, (0, 0, 640, 480), 1.0);
        let tip = [0.0, 0.0, 0.78];
        assert!(tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, 0.0, 0.74));
        assert!(!tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, 30f64.to_radians(), 0.74));
        // Tilted the other way the finger leans to +y, away from the post.
        assert!(tilted_hand_clear(&g, &k, &body, tip, 0.0, 0.03, -30f64.to_radians(), 0.74));
    }

    proptest::proptest! {
        /// The closed-form column test against marching down the column in fine steps with the
        /// hand's frame built by a rotation: a sampled point inside the part proves a meeting; a
        /// meeting the samples missed must be shorter than a step.
        #[test]
        fn the_column_test_matches_a_marched_column(
            qd in -0.05f64..0.05, qe in -0.08f64..0.08, qa in -0.15f64..0.05,
            tilt in -0.6f64..0.6, e_half in 0.005f64..0.04, a_max in -0.1f64..0.0,
        ) {
            use nalgebra::{Rotation3, Vector3};
            let part = SweptPart { d_lo: -0.02, d_hi: 0.02, e_half, a_max };
            let (sin, cos) = tilt.sin_cos();
            let analytic = part.meets_column(qd, qe, qa, sin, cos);
            // The optical axis in the hand frame: the camera's z turned by the tilt about d (x here).
            let axis = Rotation3::from_axis_angle(&Vector3::x_axis(), tilt) * Vector3::z();
            let step = 1e-4;
            let inside = |t: f64| {
                let q = Vector3::new(qd, qe, qa) + axis * t;
                q.x >= part.d_lo && q.x <= part.d_hi && q.y.abs() <= e_half && q.z < a_max
            };
            let marched = (0..4000).any(|n| inside(n as f64 * step));
            if marched {
                proptest::prop_assert!(analytic);
            } else if analytic {
                // Only a sliver the samples stepped over (or one beyond the marched 0.4 m).
                let fine = (0..40000).any(|n| inside(n as f64 * step / 10.0));
                proptest::prop_assert!(!fine, "a meeting the fine march sees too");
            }
        }
    }
}
