//! Judging a two-finger grasp against the true scene.
//!
//! The grasp (camera frame) becomes a gripper pose in the world: the grasp centre at the finger-tip
//! depth, the closing line `d` (the image angle turned into a camera-frame direction with the focal
//! lengths), the approach `a` = the camera's optical axis, and `e = a x d` across the fingers. That
//! pose is then moved by the robot's [`Placement`] error (about the grasp centre): the judge executes
//! the grasp where a real robot would put it, not where it was planned. The hand is the config's
//! [`TwoFingerHand`](crate::hand::TwoFingerHand), whole: each finger is a box (thickness along `d`,
//! width along `e`, length along `a`) whose inner face is `opening_width / 2` from the centre and
//! whose tip stops `position_tolerance` short of the planned depth; behind the fingers the gripper
//! body (a box `body_length` x `body_width` x `body_height`) and the robot flange (a cylinder).
//!
//! The checks, in the order a real pick meets them:
//! 1. closing: each finger is swept toward the other along the closing line over the whole opening;
//!    the first body each meets is its contact (point and true outward normal, cast exactly by
//!    [`crate::sim::sweep`]).
//!    No contact: `Missed`; the floor or a wall: `GraspedFloor`; two bodies: `TwoObjects`.
//! 2. descent: each finger is swept from the camera plane down the approach to the tip depth; hitting
//!    the gripped object itself means it does not fit the opening (`TooWide`), hitting anything else
//!    is a `FingerCollision`. (Step 1 is computed first only so that this distinction can be made.)
//!    The body and the flange are swept the same way: fingers inserted deeper than they are long push
//!    the body into the object's top, and a body wider than the gap between two tall neighbours or a
//!    bin wall meets them (`FingerCollision` too).
//! 3. the grip: each pad has one friction budget for everything it must hold at once (the soft-finger
//!    contact's ellipsoidal limit surface, Howe and Cutkosky, "Practical force-motion models for
//!    sliding manipulation", IJRR 15(6), 1996): its tangential force `f_t` and its torsional moment
//!    `tau` must satisfy `(f_t / (mu N))^2 + (tau / (2/3 mu N r))^2 <= 1` (2/3 mu N r: the most a
//!    uniform circular patch of radius `r` holds in torsion alone). The contact force is the finger's
//!    squeeze `F` along the closing line plus half the lift `W (g + a) S / g` upward (the vendors'
//!    sizing rule, see [`JudgeParams`]); `N` is its part along the inward normal, `f_t` the rest, so a
//!    contact oblique to the closing line spends budget on the squeeze itself (with no load this is
//!    the friction cone `tan(theta) <= mu`, which is checked on its own as well: below an object's
//!    equator the lift cancels part of the squeeze's pull along the surface, but before the lift the
//!    squeeze acts alone). `tau` is half the gravity torque about the grip axis (the closing line
//!    through the pads), with the same load factor. Over budget: `Unstable` when the
//!    torque term is the larger (a long object swings out), else `Slip`. Flexible objects (cables)
//!    hang from the grip instead and carry no torque.
//! 4. `Pinned`: the neighbours resting on the object or in the way of its lift (the share of their
//!    weight the object carries by the lever rule when they also rest elsewhere, all of it when they
//!    do not, at the point where they press on it) come up with it, so step 3 must hold again with
//!    their weight and torque added: a light potato on a banana's far end levers it out of the
//!    fingers, the same potato over the grip rides along. This is the suction judge's rule with the
//!    fingers' friction in place of the seal; a cable lying across another far from the grip bends
//!    there and only adds its weight.

use parry3d::math::{Mat3, Pose, Rotation, Vector};
use parry3d::shape::{Cuboid, Cylinder};

use super::query::{mass_and_com, Hit, SceneQuery};
use super::{is_flexible, resting_loads, FailureReason, JudgeParams, Placement, Verdict, UP};
use crate::grasp::TwoFingerGrasp;
use crate::sim::scene::{Camera, Scene, ENVIRONMENT};

/// The gripper's pose for a grasp, in the world frame, as executed.
struct Gripper {
    /// Grasp centre at the (tolerance-shortened) finger-tip depth.
    tip: Vector,
    /// Unit closing direction (from the first finger toward the second).
    d: Vector,
    /// Unit approach direction (camera optical axis, turned by the placement error).
    a: Vector,
    /// Unit direction across the finger width.
    e: Vector,
    /// Distance from the camera plane to the tip along the approach.
    travel: f32,
    half_opening: f32,
    finger: Cuboid,
    body: Cuboid,
    flange: Cylinder,
    rotation: Rotation,
}

impl Gripper {
    fn new(g: &TwoFingerGrasp, camera: &Camera, p: &JudgeParams, placement: &Placement) -> Option<Gripper> {
        let finite = g.position.iter().all(|x| x.is_finite()) && g.angle.is_finite() && g.opening_width.is_finite();
        if !finite || g.opening_width <= 0.0 {
            return None;
        }
        let hand = &p.two_finger;
        let k = camera.intrinsics;
        // The grasp's own approach and closing line (camera frame); a grasp without them approaches
        // along the optical axis and closes along its image angle.
        let [ax, ay, az] = g.approach_dir();
        let [dx, dy, dz] = g.closing_dir(k.fx, k.fy);
        let a_cam = Vector::new(ax as f32, ay as f32, az as f32).normalize();
        // Closing perpendicular to the approach (it is, up to rounding, for the estimators' grasps).
        let d_cam = Vector::new(dx as f32, dy as f32, dz as f32);
        let d_cam = (d_cam - a_cam * d_cam.dot(a_cam)).normalize();
        if !(a_cam.is_finite() && d_cam.is_finite()) {
            return None;
        }
        let a = placement.direction(camera.pose.rotation * a_cam);
        let d = placement.direction(camera.pose.rotation * d_cam);
        let e = a.cross(d);
        let centre =
            camera.camera_to_world(Vector::new(g.position[0] as f32, g.position[1] as f32, g.position[2] as f32));
        let centre = placement.point(centre, centre);
        let tip = centre - a * p.position_tolerance as f32;
        let travel = (tip - camera.pose.translation).dot(a);
        if travel <= 0.0 {
            return None;
        }
        let finger = Cuboid::new(Vector::new(
            hand.finger_thickness as f32 / 2.0,
            hand.finger_width as f32 / 2.0,
            hand.finger_length as f32 / 2.0,
        ));
        let half_opening = g.opening_width as f32 / 2.0;
        let body = Cuboid::new(Vector::new(
            hand.body_length as f32 / 2.0,
            hand.body_width as f32 / 2.0,
            hand.body_height as f32 / 2.0,
        ));
        let flange = Cylinder::new(hand.flange_length as f32 / 2.0, hand.flange_radius as f32);
        let rotation = Rotation::from_mat3(&Mat3::from_cols(d, e, a));
        Some(Gripper { tip, d, a, e, travel, half_opening, finger, body, flange, rotation })
    }

    /// Pose of finger `side` (-1: the first finger, on the -d side; +1: the second) at the grip depth.
    fn finger_pose(&self, side: f32) -> Pose {
        let centre = self.tip + self.d * side * (self.half_opening + self.finger.half_extents.x)
            - self.a * self.finger.half_extents.z;
        Pose::from_parts(centre, self.rotation)
    }

    /// How far behind the tips the body starts.
    fn finger_length(&self) -> f32 {
        2.0 * self.finger.half_extents.z
    }

    /// Pose of the body when the tips are at the grip depth: right behind the fingers.
    fn body_pose(&self) -> Pose {
        let centre = self.tip - self.a * (self.finger_length() + self.body.half_extents.z);
        Pose::from_parts(centre, self.rotation)
    }

    /// Pose of the flange cylinder (its axis, parry's local y, along the approach) behind the body.
    fn flange_pose(&self) -> Pose {
        let back = self.finger_length() + 2.0 * self.body.half_extents.z + self.flange.half_height;
        Pose::from_parts(self.tip - self.a * back, Rotation::from_rotation_arc(Vector::Y, self.a))
    }

    /// Whether a part of the hand that ends `behind` metres behind the tips, at `end`, meets anything
    /// on its way down from the camera plane (touching within 10 um does not count).
    fn descent_hits(&self, q: &SceneQuery, shape: &dyn parry3d::shape::Shape, end: &Pose, behind: f32) -> Option<Hit> {
        let travel = self.travel - behind;
        if travel <= 0.0 {
            return None;
        }
        let start = Pose::from_parts(end.translation - self.a * travel, end.rotation);
        q.cast_shape(shape, &start, self.a, travel, |_| false).filter(|hit| hit.toi < travel - 1e-5)
    }
}

/// The share of one pad's friction budget a grip uses (> 1: the pad slides), split into its
/// translational and torsional terms, which add: see step 3 of the module docs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct BudgetUse {
    /// `(f_t / (mu N))^2`.
    pub translation: f32,
    /// `(tau / (2/3 mu N r))^2`.
    pub torsion: f32,
}

impl BudgetUse {
    /// Whether the pad holds.
    pub(super) fn holds(&self) -> bool {
        self.translation + self.torsion <= 1.0
    }
}

/// One pad's budget use: the finger pushes with `squeeze` newtons along the unit `push`; the pad must
/// also pass `lift` (a force on the object, world frame) and a torsional moment `torsion` (N m) to
/// the object, through a surface whose outward normal is `normal`, with friction `mu` over a patch
/// of radius `pad_radius`. A pad that does not press on the surface (`N <= 0`) cannot hold anything.
pub(crate) fn pad_budget(
    squeeze: f32,
    push: Vector,
    normal: Vector,
    lift: Vector,
    torsion: f32,
    mu: f32,
    pad_radius: f32,
) -> BudgetUse {
    let inward = -normal;
    let force = push * squeeze + lift;
    let pressing = force.dot(inward);
    if pressing <= 0.0 {
        return BudgetUse { translation: f32::INFINITY, torsion: 0.0 };
    }
    let tangential = (force - inward * pressing).length();
    let translation = (tangential / (mu * pressing)).powi(2);
    let torsion = (torsion / (2.0 / 3.0 * mu * pressing * pad_radius)).powi(2);
    BudgetUse { translation, torsion }
}

/// Judges a two-finger grasp (camera frame, as the estimator returns it) against the true `scene`
/// seen by `camera`, executed exactly as planned. See the module docs for the checks and their order.
pub fn judge_two_finger(g: &TwoFingerGrasp, scene: &Scene, camera: &Camera, p: &JudgeParams) -> Verdict {
    judge_two_finger_placed(g, scene, camera, p, &Placement::IDENTITY)
}

/// [`judge_two_finger`] with the hand put where the robot really puts it: `placement` moves the
/// planned gripper pose about the grasp centre.
pub fn judge_two_finger_placed(
    g: &TwoFingerGrasp,
    scene: &Scene,
    camera: &Camera,
    p: &JudgeParams,
    placement: &Placement,
) -> Verdict {
    let Some(grip) = Gripper::new(g, camera, p, placement) else {
        return Verdict::failure(FailureReason::Missed, None);
    };
    let q = SceneQuery::new(scene);

    // 1. Closing: first contact of each finger moving toward the other.
    let opening = 2.0 * grip.half_opening;
    let contact = |side: f32| q.cast_shape(&grip.finger, &grip.finger_pose(side), -grip.d * side, opening, |_| false);
    let (first, second) = (contact(-1.0), contact(1.0));
    let object_of = |h: &Option<Hit>| h.filter(|h| h.id != ENVIRONMENT).map(|h| h.id);
    let target = object_of(&first).or(object_of(&second));

    // 2. Descent from the camera plane down to the grip depth: the fingers, the body, the flange.
    for side in [-1.0, 1.0] {
        if let Some(hit) = grip.descent_hits(&q, &grip.finger, &grip.finger_pose(side), 0.0) {
            let reason = if Some(hit.id) == target { FailureReason::TooWide } else { FailureReason::FingerCollision };
            return Verdict::failure(reason, target);
        }
    }
    let body_behind = grip.finger_length();
    let flange_behind = body_behind + 2.0 * grip.body.half_extents.z;
    if grip.descent_hits(&q, &grip.body, &grip.body_pose(), body_behind).is_some()
        || grip.descent_hits(&q, &grip.flange, &grip.flange_pose(), flange_behind).is_some()
    {
        return Verdict::failure(FailureReason::FingerCollision, target);
    }

    let (first, second) = match (first, second) {
        (Some(f), Some(s)) => (f, s),
        _ => return Verdict::failure(FailureReason::Missed, target),
    };
    if first.id == ENVIRONMENT || second.id == ENVIRONMENT {
        return Verdict::failure(FailureReason::GraspedFloor, target);
    }
    if first.index != second.index {
        return Verdict::failure(FailureReason::TwoObjects, target);
    }
    let object = first.id;
    let body = q.body(first.index);

    // 3. The grip: one friction budget per pad for squeeze, lift and torsion together.
    let hand = &p.two_finger;
    let mu = body.props.as_ref().map_or(p.default_friction as f32, |pr| pr.friction);
    let (mass, com) = mass_and_com(body, p.default_density as f32);
    let weight = mass * p.gravity as f32;
    let load_factor = p.load_factor() as f32;
    // The grip axis: the closing line through the pads' centres. The pads are centred on the grasp
    // centre across the finger width unless the contacts say otherwise.
    let half_w = grip.finger.half_extents.y;
    let across =
        (((first.point - grip.tip).dot(grip.e) + (second.point - grip.tip).dot(grip.e)) / 2.0).clamp(-half_w, half_w);
    let axis_point = (first.point + second.point) / 2.0;
    let axis_point = axis_point - grip.e * (axis_point - grip.tip).dot(grip.e) + grip.e * across;
    // Signed torque of a weight `w` pressing down at `at`, about the grip axis.
    let torque_of = |at: Vector, w: f32| (at - axis_point).cross(Vector::new(0.0, 0.0, -w)).dot(grip.d);
    let flexible = is_flexible(body);
    let own_torque = if flexible { 0.0 } else { torque_of(com, weight) };
    // The worst pad's budget for a total weight `w` and torque `tau` (both before the load factor),
    // at the lift and while the fingers only squeeze (before the object leaves the floor): a lift can
    // cancel part of the squeeze's pull along an oblique contact, but the squeeze alone must hold
    // too, so the friction cone is always checked.
    let grip_use = |w: f32, tau: f32| {
        let squeeze = hand.grip_force as f32;
        let pad = hand.pad_radius as f32;
        let mut worst = BudgetUse { translation: 0.0, torsion: 0.0 };
        for (lift, torsion) in [(UP * (w * load_factor / 2.0), tau.abs() * load_factor / 2.0), (Vector::ZERO, 0.0)] {
            for (push, normal) in [(grip.d, first.normal), (-grip.d, second.normal)] {
                let b = pad_budget(squeeze, push, normal, lift, torsion, mu, pad);
                if b.translation + b.torsion > worst.translation + worst.torsion {
                    worst = b;
                }
            }
        }
        worst
    };
    let own = grip_use(weight, own_torque);
    if !own.holds() {
        let reason = if own.torsion > own.translation { FailureReason::Unstable } else { FailureReason::Slip };
        return Verdict::failure(reason, Some(object));
    }

    // 4. What comes up with it.
    if p.check_pinned {
        let loads = resting_loads(&q, first.index, p);
        let carried: f32 = loads.iter().map(|l| l.weight).sum();
        let load_torque: f32 = if flexible { 0.0 } else { loads.iter().map(|l| torque_of(l.point, l.weight)).sum() };
        if !grip_use(weight + carried, own_torque + load_torque).holds() {
            return Verdict::failure(FailureReason::Pinned, Some(object));
        }
    }
    Verdict::success(object)
}

#[cfg(test)]
mod tests {
    use super::*;

    const F: f32 = 20.0;

    #[test]
    fn square_contacts_hold_half_the_lift_each_up_to_mu_times_the_squeeze() {
        // Vertical faces, push horizontal: f_t = W/2 per pad, N = F; the classic 2 mu F >= W.
        let (push, normal) = (Vector::X, -Vector::X);
        let at = |w: f32| pad_budget(F, push, normal, UP * (w / 2.0), 0.0, 0.5, 0.005);
        assert!(at(0.99 * 2.0 * 0.5 * F).holds());
        assert!(!at(1.01 * 2.0 * 0.5 * F).holds());
        assert!((at(F).translation - 1.0).abs() < 1e-5, "W = 2 mu F uses the whole budget");
    }

    #[test]
    fn with_no_load_an_oblique_contact_holds_inside_the_friction_cone_only() {
        // A face tilted by theta from the closing line: holds iff tan(theta) <= mu.
        let mu = 0.5f32;
        let cone = mu.atan();
        for (theta, holds) in [(cone - 0.01, true), (cone + 0.01, false)] {
            let normal = -(Vector::X * theta.cos() + UP * theta.sin());
            let b = pad_budget(F, Vector::X, normal, Vector::ZERO, 0.0, mu, 0.005);
            assert_eq!(b.holds(), holds, "theta {theta}: {b:?}");
        }
    }

    #[test]
    fn torsion_alone_holds_two_thirds_mu_n_r_and_shares_the_budget_with_the_lift() {
        let (mu, r) = (0.5f32, 0.005f32);
        let capacity = 2.0 / 3.0 * mu * F * r;
        let torsion = |t: f32, w: f32| pad_budget(F, Vector::X, -Vector::X, UP * (w / 2.0), t, mu, r);
        assert!(torsion(0.99 * capacity, 0.0).holds());
        assert!(!torsion(1.01 * capacity, 0.0).holds());
        // 80 % of each alone holds; both together use 0.64 + 0.64 > 1 of the budget.
        let w = 0.8 * 2.0 * mu * F;
        assert!(torsion(0.0, w).holds() && torsion(0.8 * capacity, 0.0).holds());
        assert!(!torsion(0.8 * capacity, w).holds());
    }

    #[test]
    fn a_lift_can_cancel_part_of_a_squeeze_below_the_equator_but_not_the_cone() {
        // A face tilted 35 deg (outside the 26.6 deg cone) facing down: the squeeze pulls the object
        // up along it, the lift's share pushes back, and together they fit the budget; the squeeze
        // alone (before the lift) does not, which is why the judge checks both.
        let theta = 35f32.to_radians();
        let normal = -(Vector::X * theta.cos()) - UP * theta.sin();
        let lifted = pad_budget(F, Vector::X, normal, UP * 8.0, 0.0, 0.5, 0.005);
        let squeezed = pad_budget(F, Vector::X, normal, Vector::ZERO, 0.0, 0.5, 0.005);
        assert!(lifted.holds(), "{lifted:?}");
        assert!(!squeezed.holds(), "{squeezed:?}");
    }

    #[test]
    fn a_pad_that_does_not_press_holds_nothing() {
        let b = pad_budget(F, Vector::X, Vector::X, Vector::ZERO, 0.0, 0.5, 0.005);
        assert!(!b.holds());
    }
}
