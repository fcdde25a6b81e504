//! Judging a two-finger grasp against the true scene.
//!
//! The grasp (camera frame) becomes a gripper pose in the world: the grasp centre at the finger-tip
//! depth, the closing line `d` (the image angle turned into a camera-frame direction with the focal
//! lengths), the approach `a` = the camera's optical axis, and `e = a x d` across the fingers. Each
//! finger is a box (thickness along `d`, width along `e`, length along `a`) whose inner face is
//! `opening_width / 2` from the centre and whose tip stops `position_tolerance` short of the planned
//! depth.
//!
//! The checks, in the order a real pick meets them:
//! 1. closing: each finger is swept toward the other along the closing line over the whole opening;
//!    the first body each meets is its contact (point and true outward normal, cast exactly by
//!    [`crate::sim::sweep`]).
//!    No contact: `Missed`; the floor or a wall: `GraspedFloor`; two bodies: `TwoObjects`.
//! 2. descent: each finger is swept from the camera plane down the approach to the tip depth; hitting
//!    the gripped object itself means it does not fit the opening (`TooWide`), hitting anything else
//!    is a `FingerCollision`. (Step 1 is computed first only so that this distinction can be made.)
//!    The palm (a slab across both fingers and the opening, `palm_thickness` thick, right behind the
//!    fingers' `finger_length`) is swept the same way: fingers inserted deeper than they are long
//!    push the palm into the object's top (`FingerCollision` too).
//! 3. `Slip`: the force each finger applies (along the closing line) must lie in the friction cone
//!    of the contact normal (half-angle `atan(mu)`), and the two pads' friction `2 mu F` must carry
//!    the weight.
//! 4. `Unstable`: the gravity torque about the grip axis (the closing line through the pads) must stay
//!    below the pads' torsional friction, `2 * (2/3) mu F r` for two uniform circular patches of
//!    radius `r`: a long object gripped far from its centre of mass swings out. Flexible objects
//!    (cables) hang from the grip instead and carry no torque.
//! 5. `Pinned`: the neighbours resting on the object or in the way of its lift (the share of their
//!    weight the object carries by the lever rule when they also rest elsewhere, all of it when they
//!    do not, at the point where they press on it) come up with it, so steps 3 and 4 must hold again with
//!    their weight and torque added: a light potato on a banana's far end levers it out of the
//!    fingers, the same potato over the grip rides along. This is the suction judge's rule with the
//!    fingers' friction in place of the seal; a cable lying across another far from the grip bends
//!    there and only adds its weight.

use parry3d::math::{Mat3, Pose, Rotation, Vector};
use parry3d::shape::Cuboid;

use super::query::{mass_and_com, Hit, SceneQuery};
use super::{is_flexible, resting_loads, FailureReason, JudgeParams, Verdict};
use crate::grasp::TwoFingerGrasp;
use crate::sim::scene::{Camera, Scene, ENVIRONMENT};

/// The gripper's pose for a grasp, in the world frame.
struct Gripper {
    /// Grasp centre at the (tolerance-shortened) finger-tip depth.
    tip: Vector,
    /// Unit closing direction (from the first finger toward the second).
    d: Vector,
    /// Unit approach direction (camera optical axis).
    a: Vector,
    /// Unit direction across the finger width.
    e: Vector,
    /// Distance from the camera plane to the tip along the approach.
    travel: f32,
    half_opening: f32,
    finger: Cuboid,
    palm: Cuboid,
    rotation: Rotation,
}

impl Gripper {
    fn new(g: &TwoFingerGrasp, camera: &Camera, p: &JudgeParams) -> Option<Gripper> {
        let finite = g.position.iter().all(|x| x.is_finite()) && g.angle.is_finite() && g.opening_width.is_finite();
        if !finite || g.opening_width <= 0.0 {
            return None;
        }
        let k = camera.intrinsics;
        // An image direction (cos, sin) in pixels is (cos / fx, sin / fy) in the camera frame.
        let d_cam = Vector::new((g.angle.cos() / k.fx) as f32, (g.angle.sin() / k.fy) as f32, 0.0).normalize();
        let a = camera.pose.rotation * Vector::Z;
        let d = camera.pose.rotation * d_cam;
        let e = a.cross(d);
        let centre =
            camera.camera_to_world(Vector::new(g.position[0] as f32, g.position[1] as f32, g.position[2] as f32));
        let tip = centre - a * p.position_tolerance as f32;
        let travel = (tip - camera.pose.translation).dot(a);
        if travel <= 0.0 {
            return None;
        }
        let finger = Cuboid::new(Vector::new(
            p.finger_thickness as f32 / 2.0,
            p.finger_width as f32 / 2.0,
            p.finger_length as f32 / 2.0,
        ));
        let half_opening = g.opening_width as f32 / 2.0;
        let palm = Cuboid::new(Vector::new(
            half_opening + p.finger_thickness as f32,
            p.finger_width as f32 / 2.0,
            p.palm_thickness as f32 / 2.0,
        ));
        let rotation = Rotation::from_mat3(&Mat3::from_cols(d, e, a));
        Some(Gripper { tip, d, a, e, travel, half_opening, finger, palm, rotation })
    }

    /// Pose of finger `side` (-1: the first finger, on the -d side; +1: the second) at the grip depth.
    fn finger_pose(&self, side: f32) -> Pose {
        let centre = self.tip + self.d * side * (self.half_opening + self.finger.half_extents.x)
            - self.a * self.finger.half_extents.z;
        Pose::from_parts(centre, self.rotation)
    }

    /// Pose of the palm when the tips are at the grip depth: right behind the fingers.
    fn palm_pose(&self) -> Pose {
        let centre = self.tip - self.a * (2.0 * self.finger.half_extents.z + self.palm.half_extents.z);
        Pose::from_parts(centre, self.rotation)
    }
}

/// Judges a two-finger grasp (camera frame, as the estimator returns it) against the true `scene`
/// seen by `camera`. See the module docs for the checks and their order.
pub fn judge_two_finger(g: &TwoFingerGrasp, scene: &Scene, camera: &Camera, p: &JudgeParams) -> Verdict {
    let Some(grip) = Gripper::new(g, camera, p) else {
        return Verdict::failure(FailureReason::Missed, None);
    };
    let q = SceneQuery::new(scene);

    // 1. Closing: first contact of each finger moving toward the other.
    let opening = 2.0 * grip.half_opening;
    let contact = |side: f32| q.cast_shape(&grip.finger, &grip.finger_pose(side), -grip.d * side, opening, |_| false);
    let (first, second) = (contact(-1.0), contact(1.0));
    let object_of = |h: &Option<Hit>| h.filter(|h| h.id != ENVIRONMENT).map(|h| h.id);
    let target = object_of(&first).or(object_of(&second));

    // 2. Descent from the camera plane down to the grip depth: the fingers, then the palm.
    for side in [-1.0, 1.0] {
        let end = grip.finger_pose(side);
        let start = Pose::from_parts(end.translation - grip.a * grip.travel, end.rotation);
        if let Some(hit) = q.cast_shape(&grip.finger, &start, grip.a, grip.travel, |_| false) {
            if hit.toi < grip.travel - 1e-5 {
                let reason =
                    if Some(hit.id) == target { FailureReason::TooWide } else { FailureReason::FingerCollision };
                return Verdict::failure(reason, target);
            }
        }
    }
    let palm_end = grip.palm_pose();
    let palm_travel = grip.travel - 2.0 * grip.finger.half_extents.z;
    if palm_travel > 0.0 {
        let start = Pose::from_parts(palm_end.translation - grip.a * palm_travel, palm_end.rotation);
        if let Some(hit) = q.cast_shape(&grip.palm, &start, grip.a, palm_travel, |_| false) {
            if hit.toi < palm_travel - 1e-5 {
                return Verdict::failure(FailureReason::FingerCollision, target);
            }
        }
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

    // 3. Friction cones: the first finger pushes along +d, the second along -d; each push must lie
    // within atan(mu) of the inward normal (-n) of the surface it presses.
    let mu = body.props.as_ref().map_or(p.default_friction as f32, |pr| pr.friction);
    let cos_cone = 1.0 / (1.0 + mu * mu).sqrt();
    if (-first.normal).dot(grip.d) < cos_cone || (-second.normal).dot(-grip.d) < cos_cone {
        return Verdict::failure(FailureReason::Slip, Some(object));
    }
    let (mass, com) = mass_and_com(body, p.default_density as f32);
    let weight = mass * p.gravity as f32;
    let sf = p.safety_factor as f32;
    let grip_force = p.grip_force as f32;
    let friction = 2.0 * mu * grip_force;
    if weight * sf > friction {
        return Verdict::failure(FailureReason::Slip, Some(object));
    }

    // 4. Gravity torque about the grip axis: the closing line through the pads' centres. The pads
    // are centred on the grasp centre across the finger width unless the contacts say otherwise.
    let half_w = grip.finger.half_extents.y;
    let across =
        (((first.point - grip.tip).dot(grip.e) + (second.point - grip.tip).dot(grip.e)) / 2.0).clamp(-half_w, half_w);
    let axis_point = (first.point + second.point) / 2.0;
    let axis_point = axis_point - grip.e * (axis_point - grip.tip).dot(grip.e) + grip.e * across;
    // Signed torque of a weight `w` pressing down at `at`, about the grip axis.
    let torque_of = |at: Vector, w: f32| (at - axis_point).cross(Vector::new(0.0, 0.0, -w)).dot(grip.d);
    let flexible = is_flexible(body);
    let own_torque = if flexible { 0.0 } else { torque_of(com, weight) };
    let r = p.contact_patch_radius as f32;
    let capacity = 2.0 * (2.0 / 3.0) * mu * grip_force * r;
    if own_torque.abs() * sf > capacity {
        return Verdict::failure(FailureReason::Unstable, Some(object));
    }

    // 5. What comes up with it.
    if p.check_pinned {
        let loads = resting_loads(&q, first.index, p);
        let carried: f32 = loads.iter().map(|l| l.weight).sum();
        let load_torque: f32 = if flexible { 0.0 } else { loads.iter().map(|l| torque_of(l.point, l.weight)).sum() };
        if (weight + carried) * sf > friction || (own_torque + load_torque).abs() * sf > capacity {
            return Verdict::failure(FailureReason::Pinned, Some(object));
        }
    }
    Verdict::success(object)
}
