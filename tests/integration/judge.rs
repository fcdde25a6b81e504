//! The grasp judge on hand-made scenes whose outcome is certain: a camera 0.8 m above a floor, boxes,
//! bars and plates with realistic masses and friction, grasps placed by hand in the world frame.

use grasptune::depth::Intrinsics;
use grasptune::grasp::{ScoreParts, SuctionGrasp, TwoFingerGrasp};
use grasptune::hand::{SuctionHand, TwoFingerHand};
use grasptune::sim::judge::{
    judge_suction, judge_suction_labels, judge_suction_mask, judge_two_finger, judge_two_finger_mask, FailureReason,
    JudgeParams, Verdict,
};
use grasptune::sim::scene::ENVIRONMENT;
use grasptune::sim::{Camera, ObjectKind, ObjectProps, Scene};
use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;

fn camera() -> Camera {
    Camera::looking_down(Intrinsics::new(320, 240, 300.0, 300.0, 159.5, 119.5).unwrap(), 0.8)
}

/// Gives body `id` realistic props: `mass` kg, friction `mu`, centre of mass at the body origin.
fn with_props(mut scene: Scene, id: u32, kind: ObjectKind, mass: f32, mu: f32) -> Scene {
    for b in scene.bodies.iter_mut().filter(|b| b.id == id) {
        b.props =
            Some(ObjectProps { kind: Some(kind), mass, local_com: Vector::ZERO, friction: mu, mass_properties: None });
    }
    scene
}

/// A two-finger grasp with its centre (finger-tip depth) at world point `at`, closing along the world
/// direction `closing` (horizontal), opening `opening` metres.
fn two_finger(cam: &Camera, at: [f32; 3], closing: [f32; 3], opening: f64) -> TwoFingerGrasp {
    let p = cam.world_to_camera(Vector::from(at));
    let d = cam.pose.rotation.inverse() * Vector::from(closing);
    let k = cam.intrinsics;
    let angle = (d.y as f64 * k.fy).atan2(d.x as f64 * k.fx).rem_euclid(std::f64::consts::PI);
    let [u, v] = k.project([p.x as f64, p.y as f64, p.z as f64]);
    TwoFingerGrasp {
        rank: 1,
        u,
        v,
        position: [p.x as f64, p.y as f64, p.z as f64],
        score: 1.0,
        angle,
        opening_width: opening,
        convex_height: 0.02,
        linearity: 1.0,
        object_width: 0.0,
        z_top: 0.0,
        score_parts: ScoreParts::default(),
        approach: None,
        closing: None,
        position_world: None,
        approach_world: None,
        closing_world: None,
    }
}

/// A suction grasp at world point `at`, the tool moving along the world direction `approach`.
fn suction(cam: &Camera, at: [f32; 3], approach: [f32; 3]) -> SuctionGrasp {
    let p = cam.world_to_camera(Vector::from(at));
    let a = (cam.pose.rotation.inverse() * Vector::from(approach)).normalize();
    let [u, v] = cam.intrinsics.project([p.x as f64, p.y as f64, p.z as f64]);
    SuctionGrasp {
        rank: 1,
        u,
        v,
        position: [p.x as f64, p.y as f64, p.z as f64],
        score: 3.0,
        approach: [a.x as f64, a.y as f64, a.z as f64],
        region: 1,
        area: 0.001,
        centroid_distance: 0.0,
        normal_variance: 0.0,
        approach_angle: 0.0,
        depth_below_top: 0.0,
        edge_distance: 0.0,
        position_world: None,
        approach_world: None,
    }
}

const X: [f32; 3] = [1.0, 0.0, 0.0];
const Y: [f32; 3] = [0.0, 1.0, 0.0];
const DOWN: [f32; 3] = [0.0, 0.0, -1.0];

fn reason(v: Verdict) -> Option<FailureReason> {
    assert_eq!(v.success, v.reason.is_none(), "success and reason disagree: {v:?}");
    v.reason
}

/// A 40 mm cube of 50 g on the floor at the origin.
fn lone_box() -> Scene {
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.04, 0.04], 0.0);
    with_props(s, 1, ObjectKind::Potato, 0.05, 0.5)
}

// ---------------------------------------------------------------- two-finger

#[test]
fn centred_two_finger_grasp_on_an_isolated_box_succeeds_along_either_axis() {
    let cam = camera();
    let p = JudgeParams::default();
    for closing in [X, Y] {
        let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.02], closing, 0.06), &lone_box(), &cam, &p);
        assert_eq!(v, Verdict::success(1), "closing along {closing:?}");
    }
}

#[test]
fn two_finger_grasp_on_the_bare_floor_misses_and_below_the_floor_collides() {
    let cam = camera();
    let p = JudgeParams::default();
    let scene = lone_box();
    let v = judge_two_finger(&two_finger(&cam, [0.15, 0.0, 0.01], X, 0.06), &scene, &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::Missed));
    let v = judge_two_finger(&two_finger(&cam, [0.15, 0.0, -0.01], X, 0.06), &scene, &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::FingerCollision));
}

#[test]
fn two_finger_grasp_closing_on_a_bin_wall_grips_the_environment() {
    let cam = camera();
    // A 6 mm thick, 60 mm high wall (environment) with a box leaning nowhere near it.
    let wall = Scene::new().with_floor().with_box_on_floor(ENVIRONMENT, [0.1, 0.0], [0.006, 0.2, 0.06], 0.0);
    let v = judge_two_finger(&two_finger(&cam, [0.1, 0.0, 0.03], X, 0.04), &wall, &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::GraspedFloor));
}

#[test]
fn two_finger_grasp_straddling_two_boxes_grips_two_objects() {
    let cam = camera();
    let s = Scene::new().with_floor().with_box_on_floor(1, [-0.015, 0.0], [0.02, 0.04, 0.03], 0.0).with_box_on_floor(
        2,
        [0.015, 0.0],
        [0.02, 0.04, 0.03],
        0.0,
    );
    let s = with_props(with_props(s, 1, ObjectKind::Nugget, 0.02, 0.5), 2, ObjectKind::Nugget, 0.02, 0.5);
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.015], X, 0.07), &s, &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::TwoObjects));
}

#[test]
fn finger_landing_on_a_neighbour_collides_and_one_landing_on_the_target_is_too_wide() {
    let cam = camera();
    let p = JudgeParams::default();
    // The right finger (inner face at x = 0.03, 8 mm thick) comes down onto a tall neighbour at x >= 0.032.
    let s = lone_box().with_box_on_floor(2, [0.052, 0.0], [0.04, 0.04, 0.08], 0.0);
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06), &s, &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::FingerCollision));
    // Alone, the same box with an opening narrower than the box: the fingers land on it.
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.02], X, 0.03), &lone_box(), &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::TooWide));
}

#[test]
fn tips_deeper_below_the_top_than_the_fingers_are_long_push_the_palm_into_it() {
    let cam = camera();
    let p = JudgeParams::default(); // 40 mm fingers, 1 mm position tolerance
                                    // An 80 mm tall box: tips 45 mm below its top put the palm 5 mm into it; 35 mm below leave 5 mm.
    let tall = with_props(
        Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.04, 0.08], 0.0),
        1,
        ObjectKind::Potato,
        0.1,
        0.5,
    );
    let deep = two_finger(&cam, [0.0, 0.0, 0.08 - 0.046], X, 0.06);
    assert_eq!(reason(judge_two_finger(&deep, &tall, &cam, &p)), Some(FailureReason::FingerCollision));
    let within = two_finger(&cam, [0.0, 0.0, 0.08 - 0.036], X, 0.06);
    assert_eq!(judge_two_finger(&within, &tall, &cam, &p), Verdict::success(1));
    // Longer fingers reach deeper.
    let long = JudgeParams { two_finger: TwoFingerHand { finger_length: 0.06, ..p.two_finger.clone() }, ..p };
    assert_eq!(judge_two_finger(&deep, &tall, &cam, &long), Verdict::success(1));
}

#[test]
fn a_body_blocked_by_a_bin_wall_clears_it_when_the_hand_tilts_away() {
    let cam = camera();
    let p = JudgeParams::default(); // body 130 x 60 mm, 40 mm fingers
                                    // A 150 mm bin wall 5 mm beside the cube's +y face (inner face at y = 0.025): the 20 mm fingers
                                    // (y in +-10 mm) fit, the 60 mm body (y up to 30 mm) lands on the wall.
    let s = lone_box().with_box_on_floor(ENVIRONMENT, [0.0, 0.03], [0.3, 0.01, 0.15], 0.0);
    let straight = two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06);
    assert_eq!(reason(judge_two_finger(&straight, &s, &cam, &p)), Some(FailureReason::FingerCollision));
    // Tilted about the closing line so the hand moves toward +y on the way down: the body's
    // underside corner nearest the wall is at 30 cos(t) - 40 sin(t) mm: 14.5 mm at 20 degrees,
    // clear of the wall; the same tilt toward the wall puts the body deeper into it.
    let tilted = |deg: f32| {
        let t = deg.to_radians();
        let a = cam.pose.rotation.inverse() * Vector::new(0.0, t.sin(), -t.cos());
        let d = cam.pose.rotation.inverse() * Vector::from(X);
        TwoFingerGrasp {
            approach: Some([a.x as f64, a.y as f64, a.z as f64]),
            closing: Some([d.x as f64, d.y as f64, d.z as f64]),
            ..straight.clone()
        }
    };
    assert_eq!(judge_two_finger(&tilted(20.0), &s, &cam, &p), Verdict::success(1));
    assert_eq!(reason(judge_two_finger(&tilted(-20.0), &s, &cam, &p)), Some(FailureReason::FingerCollision));
    // 3 degrees leave the corner at 27.9 mm: still on the wall.
    assert_eq!(reason(judge_two_finger(&tilted(3.0), &s, &cam, &p)), Some(FailureReason::FingerCollision));
}

/// A banana-like bar: a lying cylinder, 18 cm long, 36 mm thick, 120 g, axis along world y.
fn banana() -> Scene {
    let s = Scene::new().with_floor().with_lying_cylinder(1, [0.0, 0.0], 0.018, 0.18, 0.0);
    with_props(s, 1, ObjectKind::Banana, 0.12, 0.5)
}

#[test]
fn banana_gripped_at_its_middle_succeeds_but_at_its_end_swings_out() {
    let cam = camera();
    let p = JudgeParams::default();
    let middle = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.012], X, 0.05), &banana(), &cam, &p);
    assert_eq!(middle, Verdict::success(1));
    // 1 cm from the end: 80 mm lever, 0.094 N m of gravity torque against ~0.067 N m of pad friction.
    let end = judge_two_finger(&two_finger(&cam, [0.0, 0.08, 0.012], X, 0.05), &banana(), &cam, &p);
    assert_eq!(reason(end), Some(FailureReason::Unstable));
    assert_eq!(end.object, Some(1));
}

#[test]
fn fingers_on_steep_sloped_faces_slip_out_of_the_friction_cone() {
    let cam = camera();
    // A trapezoidal prism: 60 mm wide at the floor, 20 mm at the top, 30 mm high, 50 mm long (along y).
    // Its side faces lean 33.7 degrees from vertical, more than atan(0.5) = 26.6 degrees.
    let pts: Vec<Vector> = [-0.025f32, 0.025]
        .iter()
        .flat_map(|&y| {
            [
                Vector::new(-0.03, y, 0.0),
                Vector::new(0.03, y, 0.0),
                Vector::new(-0.01, y, 0.03),
                Vector::new(0.01, y, 0.03),
            ]
        })
        .collect();
    let prism = SharedShape::convex_hull(&pts).unwrap();
    let s = with_props(Scene::new().with_floor().with(1, prism, Pose::IDENTITY), 1, ObjectKind::Potato, 0.05, 0.5);
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.015], X, 0.07), &s, &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::Slip));
    // The same prism gripped along its straight length (faces vertical) holds.
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.01], Y, 0.07), &s, &cam, &JudgeParams::default());
    assert_eq!(v, Verdict::success(1));
}

/// A 100 g, 100 x 40 x 30 mm bar on the floor with a 40 mm cube of `cube_mass` resting on its right
/// end (centre 30 mm right of the bar's), both of `kind`.
fn bar_with_cube(kind: ObjectKind, cube_mass: f32) -> Scene {
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.1, 0.04, 0.03], 0.0).with(
        2,
        SharedShape::cuboid(0.02, 0.02, 0.02),
        Pose::translation(0.03, 0.0, 0.05),
    );
    with_props(with_props(s, 1, kind, 0.1, 0.5), 2, kind, cube_mass, 0.5)
}

#[test]
fn an_object_with_another_resting_on_it_is_pinned() {
    let cam = camera();
    // A 100 g, 100 x 40 x 30 mm bar with a 50 g, 40 mm cube resting on its right end, gripped 20 mm
    // left of its centre: the cube's weight 50 mm from the grip axis (0.025 N m) and the bar's own
    // 20 mm off (0.020 N m) are together, times the load factor 2.265 and shared by two pads
    // (0.050 N m each), above each pad's torsional friction 2/3 mu F r = 0.033 N m; the bar alone
    // (0.022 N m a pad) is not.
    // The hand's body is kept narrow (20 mm): the default 60 mm body would touch the cube.
    let p = JudgeParams {
        two_finger: TwoFingerHand { body_width: 0.02, ..TwoFingerHand::default() },
        ..JudgeParams::default()
    };
    let s = bar_with_cube(ObjectKind::Potato, 0.05);
    let grasp = two_finger(&cam, [-0.02, 0.0, 0.015], Y, 0.06);
    let v = judge_two_finger(&grasp, &s, &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::Pinned));
    assert_eq!(v.object, Some(1));
    // Without the cube on top the same grasp holds.
    let alone = with_props(
        Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.1, 0.04, 0.03], 0.0),
        1,
        ObjectKind::Potato,
        0.1,
        0.5,
    );
    assert_eq!(judge_two_finger(&grasp, &alone, &cam, &p), Verdict::success(1));
}

#[test]
fn a_neighbour_touching_from_the_side_does_not_pin() {
    let cam = camera();
    let s = lone_box().with_box_on_floor(2, [0.0, 0.04], [0.04, 0.04, 0.04], 0.0);
    let s = with_props(s, 2, ObjectKind::Potato, 0.05, 0.5);
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06), &s, &cam, &JudgeParams::default());
    assert_eq!(v, Verdict::success(1));
}

#[test]
fn a_too_heavy_object_slips_through_the_fingers() {
    let cam = camera();
    // 3 kg: 29 N of weight against 2 x 0.5 x 20 N of friction.
    let s = with_props(
        Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.04, 0.04], 0.0),
        1,
        ObjectKind::Potato,
        3.0,
        0.5,
    );
    let v = judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06), &s, &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::Slip));
}

#[test]
fn non_finite_two_finger_grasps_are_misses_not_panics() {
    let cam = camera();
    let mut g = two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06);
    g.position[2] = f64::NAN;
    assert_eq!(reason(judge_two_finger(&g, &lone_box(), &cam, &JudgeParams::default())), Some(FailureReason::Missed));
}

// ---------------------------------------------------------------- suction

/// An 80 x 60 x 30 mm box of 100 g (a soap-bottle-like flat face).
fn flat_box() -> Scene {
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.03], 0.0);
    with_props(s, 1, ObjectKind::SoapBottle, 0.1, 0.5)
}

#[test]
fn centred_suction_on_a_flat_box_top_succeeds() {
    let cam = camera();
    let v = judge_suction(&suction(&cam, [0.0, 0.0, 0.03], DOWN), &flat_box(), &cam, &JudgeParams::default());
    assert_eq!(v, Verdict::success(1));
}

#[test]
fn suction_on_the_floor_picks_the_floor() {
    let cam = camera();
    let v = judge_suction(&suction(&cam, [0.15, 0.0, 0.0], DOWN), &flat_box(), &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::PickedFloor));
}

#[test]
fn suction_cup_over_a_packet_edge_has_its_rim_off_the_object() {
    let cam = camera();
    // A thin packet: 80 x 60 x 5 mm; the cup (10 mm radius) centred 5 mm inside the edge at x = 0.04.
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.005], 0.0);
    let s = with_props(s, 1, ObjectKind::MayoPacket, 0.03, 0.5);
    let p = JudgeParams::default();
    let v = judge_suction(&suction(&cam, [0.035, 0.0, 0.005], DOWN), &s, &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::RimOffObject));
    assert_eq!(v.object, Some(1));
    // 15 mm inside the edge the whole rim is on the packet.
    assert_eq!(judge_suction(&suction(&cam, [0.025, 0.0, 0.005], DOWN), &s, &cam, &p), Verdict::success(1));
}

/// A plastic part: an 80 x 60 x 10 mm plate with a 3 mm wide, 2 mm deep groove along y at x = 0.
fn grooved_plate() -> Scene {
    let base = (Pose::translation(0.0, 0.0, 0.004), SharedShape::cuboid(0.04, 0.03, 0.004));
    let left = (Pose::translation(-0.0215, 0.0, 0.009), SharedShape::cuboid(0.0185, 0.03, 0.001));
    let right = (Pose::translation(0.0215, 0.0, 0.009), SharedShape::cuboid(0.0185, 0.03, 0.001));
    let part = SharedShape::compound(vec![base, left, right]);
    with_props(Scene::new().with_floor().with(1, part, Pose::IDENTITY), 1, ObjectKind::PlasticPart, 0.04, 0.5)
}

#[test]
fn suction_cup_whose_rim_crosses_a_shallow_groove_leaks() {
    let cam = camera();
    let p = JudgeParams::default();
    // Centred 5 mm beside the groove: the rim crosses it twice.
    let v = judge_suction(&suction(&cam, [0.006, 0.0, 0.01], DOWN), &grooved_plate(), &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::Leak));
    // 20 mm beside it the rim stays on the flat land.
    let v = judge_suction(&suction(&cam, [0.022, 0.0, 0.01], DOWN), &grooved_plate(), &cam, &p);
    assert_eq!(v, Verdict::success(1));
}

#[test]
fn suction_approach_30_degrees_off_the_true_normal_is_a_bad_approach() {
    let cam = camera();
    let tilt = 30f32.to_radians();
    let approach = [tilt.sin(), 0.0, -tilt.cos()];
    let v = judge_suction(&suction(&cam, [0.0, 0.0, 0.03], approach), &flat_box(), &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::BadApproach));
    // 10 degrees off is within the cup's tolerance.
    let tilt = 10f32.to_radians();
    let approach = [tilt.sin(), 0.0, -tilt.cos()];
    let v = judge_suction(&suction(&cam, [0.0, 0.0, 0.03], approach), &flat_box(), &cam, &JudgeParams::default());
    assert_eq!(v, Verdict::success(1));
}

#[test]
fn suction_tool_next_to_a_taller_neighbour_collides_only_when_the_shaft_is_wider_than_the_gap() {
    let cam = camera();
    // A low 30 mm box and, touching its right side (x >= 0.015), a box 100 mm tall.
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.03, 0.04, 0.02], 0.0).with_box_on_floor(
        2,
        [0.025, 0.0],
        [0.02, 0.04, 0.1],
        0.0,
    );
    let s = with_props(with_props(s, 1, ObjectKind::Hinge, 0.05, 0.5), 2, ObjectKind::Hinge, 0.05, 0.5);
    let grasp = suction(&cam, [0.0, 0.0, 0.02], DOWN);
    // The default 12 mm shaft clears the neighbour's wall 15 mm from the contact ...
    assert_eq!(judge_suction(&grasp, &s, &cam, &JudgeParams::default()), Verdict::success(1));
    // ... a 20 mm one does not.
    let wide =
        JudgeParams { suction: SuctionHand { shaft_radius: 0.02, ..SuctionHand::default() }, ..JudgeParams::default() };
    assert_eq!(reason(judge_suction(&grasp, &s, &cam, &wide)), Some(FailureReason::ToolCollision));
}

#[test]
fn suction_drops_a_heavy_object_and_a_long_bar_held_at_its_end() {
    let cam = camera();
    let p = JudgeParams::default();
    // 3 kg on a 20 mm cup at 60 kPa (18.8 N of seal force).
    let heavy = with_props(
        Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.03], 0.0),
        1,
        ObjectKind::SoapBottle,
        3.0,
        0.5,
    );
    assert_eq!(
        reason(judge_suction(&suction(&cam, [0.0, 0.0, 0.03], DOWN), &heavy, &cam, &p)),
        Some(FailureReason::Drops)
    );
    // A 300 g, 200 mm bar held 10 mm from its end: 0.26 N m against a 0.094 N m moment capacity.
    let bar = with_props(
        Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.2, 0.04, 0.02], 0.0),
        1,
        ObjectKind::Hinge,
        0.3,
        0.5,
    );
    assert_eq!(
        reason(judge_suction(&suction(&cam, [0.09, 0.0, 0.02], DOWN), &bar, &cam, &p)),
        Some(FailureReason::Drops)
    );
    assert_eq!(judge_suction(&suction(&cam, [0.0, 0.0, 0.02], DOWN), &bar, &cam, &p), Verdict::success(1));
}

#[test]
fn suction_on_nothing_misses() {
    let cam = camera();
    let v = judge_suction(&suction(&cam, [0.0, 0.0, 0.03], DOWN), &Scene::new(), &cam, &JudgeParams::default());
    assert_eq!(reason(v), Some(FailureReason::Missed));
}

#[test]
fn judge_params_validation_names_the_bad_key() {
    assert!(JudgeParams::default().validate().is_ok());
    let p = JudgeParams {
        suction: SuctionHand { lip_conformance: -1.0, ..SuctionHand::default() },
        ..JudgeParams::default()
    };
    assert!(p.validate().unwrap_err().to_string().contains("judge.suction.hand.lip_conformance"));
    let p: JudgeParams = toml::from_str("[two_finger]\ngrip_force = 30.0").unwrap();
    assert_eq!(p.two_finger.grip_force, 30.0);
    assert!(toml::from_str::<JudgeParams>("grip = 30.0").is_err(), "unknown keys are refused");
}

// ---------------------------------------------------------------- labels only

#[test]
fn mask_judges_accept_one_instance_and_reject_straddles_and_background() {
    let cam = camera();
    let k = cam.intrinsics;
    let r = grasptune::sim::render(&lone_box().with_box_on_floor(2, [0.05, 0.0], [0.04, 0.04, 0.04], 0.0), &cam);
    let (w, h) = (k.width, k.height);
    let mut g = two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06);
    g.object_width = 0.04;
    assert_eq!(judge_two_finger_mask(&g, &r.instance, w, h, &k).unwrap(), Verdict::success(1));
    // Centred on box 1, spanning the floor gap into box 2 (x from 0.03).
    let mut straddle = two_finger(&cam, [0.015, 0.0, 0.02], X, 0.07);
    straddle.object_width = 0.05;
    assert_eq!(
        reason(judge_two_finger_mask(&straddle, &r.instance, w, h, &k).unwrap()),
        Some(FailureReason::TwoObjects)
    );
    let s = suction(&cam, [0.0, 0.0, 0.04], DOWN);
    assert_eq!(judge_suction_mask(&s, &r.instance, w, h, &k, 0.01).unwrap(), Verdict::success(1));
    let edge = suction(&cam, [0.015, 0.0, 0.04], DOWN);
    assert_eq!(
        reason(judge_suction_mask(&edge, &r.instance, w, h, &k, 0.01).unwrap()),
        Some(FailureReason::RimOffObject)
    );
    let floor = suction(&cam, [0.15, 0.0, 0.0], DOWN);
    assert_eq!(
        reason(judge_suction_mask(&floor, &r.instance, w, h, &k, 0.01).unwrap()),
        Some(FailureReason::PickedFloor)
    );
    assert!(judge_suction_mask(&s, &r.instance[1..], w, h, &k, 0.01).is_err(), "wrong size is an error");
}

#[test]
fn suction_labels_good_bad_and_unknown() {
    let (w, h) = (4, 1);
    let labels = [0u8, 128, 255, 128];
    let at = |u: f64| SuctionGrasp { u, v: 0.0, ..suction(&camera(), [0.0, 0.0, 0.0], DOWN) };
    assert_eq!(
        reason(judge_suction_labels(&at(0.0), &labels, w, h).unwrap().unwrap()),
        Some(FailureReason::LabelledBad)
    );
    assert!(judge_suction_labels(&at(1.2), &labels, w, h).unwrap().unwrap().success);
    assert_eq!(judge_suction_labels(&at(2.0), &labels, w, h).unwrap(), None);
    assert_eq!(reason(judge_suction_labels(&at(9.0), &labels, w, h).unwrap().unwrap()), Some(FailureReason::Missed));
}

#[test]
fn suction_lifts_an_object_under_a_light_neighbour_but_not_under_a_heavy_one() {
    // A 100 x 40 x 30 mm, 100 g bar with a 40 mm cube resting on its right end (x 0.01..0.05); a
    // 15 mm cup (27.1 N at 60 kPa on its 12 mm effective radius, 0.163 N m) 20 mm left of the
    // bar's centre. Alone: 2.265 x (0.98 / 27.1 + 0.0196 / 0.163) = 0.35. A 50 g cube on it, its
    // weight 0.49 N pressing about 50 mm right of the cup: 2.265 x (1.47 / 27.1 + 0.044 / 0.163)
    // = 0.73, it comes along; a 2 kg one holds the bar down.
    let cam = camera();
    let pile = |cube_mass: f32| bar_with_cube(ObjectKind::SoapBottle, cube_mass);
    let cup = suction(&cam, [-0.02, 0.0, 0.03], DOWN);
    let p =
        JudgeParams { suction: SuctionHand { cup_radius: 0.015, ..SuctionHand::default() }, ..JudgeParams::default() };
    assert_eq!(judge_suction(&cup, &pile(0.05), &cam, &p), Verdict::success(1));
    let v = judge_suction(&cup, &pile(2.0), &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::Pinned));
    assert_eq!(v.object, Some(1));
    // Fingers 30 mm left of the centre: the light cube levers the bar out of the pads (see
    // an_object_with_another_resting_on_it_is_pinned).
    let grasp = two_finger(&cam, [-0.03, 0.0, 0.015], Y, 0.06);
    assert_eq!(reason(judge_two_finger(&grasp, &pile(0.05), &cam, &p)), Some(FailureReason::Pinned));
}

#[test]
fn fingers_lift_a_light_neighbour_near_the_grip_but_not_a_heavy_one() {
    // The bar of the test above gripped at its centre, the cube 30 mm to the side: 50 g adds
    // 0.015 N m, 0.017 N m a pad after the load factor 2.265, under the pads' 2/3 mu N r = 0.033 N m
    // each, and rides along; 2 kg is more weight than the pads' friction 2 mu F = 20 N carries
    // (x 2.265: 46.6 N). The hand's body is kept narrow (20 mm): the default 60 mm body would land
    // on the cube, whose top is 26 mm above the body's underside.
    let cam = camera();
    let pile = |cube_mass: f32| bar_with_cube(ObjectKind::Potato, cube_mass);
    let grasp = two_finger(&cam, [0.0, 0.0, 0.015], Y, 0.06);
    let slim = TwoFingerHand { body_width: 0.02, ..TwoFingerHand::default() };
    let p = JudgeParams { two_finger: slim, ..JudgeParams::default() };
    assert_eq!(
        reason(judge_two_finger(&grasp, &pile(0.05), &cam, &JudgeParams::default())),
        Some(FailureReason::FingerCollision),
        "the default body lands on the cube"
    );
    assert_eq!(judge_two_finger(&grasp, &pile(0.05), &cam, &p), Verdict::success(1));
    let v = judge_two_finger(&grasp, &pile(2.0), &cam, &p);
    assert_eq!(reason(v), Some(FailureReason::Pinned));
    assert_eq!(v.object, Some(1));
    // With check_pinned off the neighbours are ignored.
    let off = JudgeParams { check_pinned: false, ..p.clone() };
    assert_eq!(judge_two_finger(&grasp, &pile(2.0), &cam, &off), Verdict::success(1));
}

#[test]
fn a_cable_hangs_from_the_grip_where_a_rigid_bar_levers_out() {
    // A 30 g, 300 x 8 x 8 mm body gripped 60 mm left of its centre, a 50 g cube lying across it
    // 100 mm right of its centre. Rigid (a potato's props): its own weight 0.0177 N m, 0.020 N m a
    // pad after the load factor 2.265, holds against the pads' 0.033 N m each (budget 0.36); the
    // cube 160 mm from the grip adds 0.078 N m: pinned. A cable bends: neither torque reaches the
    // fingers, only the weights (0.79 N x 2.265 against 20 N).
    let cam = camera();
    let body = |kind: ObjectKind, with_cube: bool| {
        let mut s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.3, 0.008, 0.008], 0.0);
        if with_cube {
            s = s.with(2, SharedShape::cuboid(0.02, 0.02, 0.02), Pose::translation(0.1, 0.0, 0.028));
            s = with_props(s, 2, ObjectKind::Potato, 0.05, 0.5);
        }
        with_props(s, 1, kind, 0.03, 0.5)
    };
    let grasp = two_finger(&cam, [-0.06, 0.0, 0.004], Y, 0.03);
    let p = JudgeParams::default();
    assert_eq!(judge_two_finger(&grasp, &body(ObjectKind::Potato, false), &cam, &p), Verdict::success(1));
    assert_eq!(
        reason(judge_two_finger(&grasp, &body(ObjectKind::Potato, true), &cam, &p)),
        Some(FailureReason::Pinned)
    );
    assert_eq!(judge_two_finger(&grasp, &body(ObjectKind::Cable, true), &cam, &p), Verdict::success(1));
    // A 100 g body gripped near its end, 140 mm from its centre: rigid, it swings out of the pads
    // (0.137 N m x 2.265 / 2 a pad against 0.033); a cable hangs.
    let heavy = |kind: ObjectKind| {
        with_props(
            Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.3, 0.008, 0.008], 0.0),
            1,
            kind,
            0.1,
            0.5,
        )
    };
    let end = two_finger(&cam, [-0.14, 0.0, 0.004], Y, 0.03);
    assert_eq!(reason(judge_two_finger(&end, &heavy(ObjectKind::Potato), &cam, &p)), Some(FailureReason::Unstable));
    assert_eq!(judge_two_finger(&end, &heavy(ObjectKind::Cable), &cam, &p), Verdict::success(1));
}

// ---------------------------------------------------------------- the hand, the robot, the sizing rule

/// A 40 x 40 x 40 mm box of `mass` kg and friction 0.5 at the origin: gripped at its centre between
/// vertical faces, the grip's torque is zero and only the lift loads the pads.
fn box_of_mass(mass: f32) -> Scene {
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.04, 0.04], 0.0);
    with_props(s, 1, ObjectKind::Potato, mass, 0.5)
}

#[test]
fn two_finger_lift_holds_up_to_the_sizing_rules_mass() {
    // Two pads of mu F = 0.5 x 20 N hold W (g + a) S / g = 2 mu F: m* = 2 mu F / ((g + a) S).
    let cam = camera();
    let p = JudgeParams::default();
    let m_star = (2.0 * 0.5 * p.two_finger.grip_force / ((p.gravity + p.lift_acceleration) * p.safety_factor)) as f32;
    assert!((m_star - 0.9003).abs() < 1e-3, "{m_star}");
    let grasp = two_finger(&cam, [0.0, 0.0, 0.02], X, 0.06);
    assert_eq!(judge_two_finger(&grasp, &box_of_mass(0.99 * m_star), &cam, &p), Verdict::success(1));
    assert_eq!(reason(judge_two_finger(&grasp, &box_of_mass(1.01 * m_star), &cam, &p)), Some(FailureReason::Slip));
}

#[test]
fn suction_lift_holds_up_to_the_effective_areas_mass() {
    // F = 60 kPa x pi (0.8 x 10 mm)^2 = 12.06 N holds m (g + a) S: m* = F / ((g + a) S) = 0.543 kg.
    let cam = camera();
    let p = JudgeParams::default();
    let m_star = (p.suction.holding_force() / ((p.gravity + p.lift_acceleration) * p.safety_factor)) as f32;
    assert!((m_star - 0.5431).abs() < 1e-3, "{m_star}");
    let heavy = |m: f32| {
        let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.03], 0.0);
        with_props(s, 1, ObjectKind::SoapBottle, m, 0.5)
    };
    let grasp = suction(&cam, [0.0, 0.0, 0.03], DOWN);
    assert_eq!(judge_suction(&grasp, &heavy(0.99 * m_star), &cam, &p), Verdict::success(1));
    assert_eq!(reason(judge_suction(&grasp, &heavy(1.01 * m_star), &cam, &p)), Some(FailureReason::Drops));
    // The outer area would have held 1 / 0.8^2 = 1.56 times as much: the judge does not count it.
    let outer = SuctionHand { effective_radius_fraction: 1.0, ..p.suction.clone() };
    let kinder = JudgeParams { suction: outer, ..p.clone() };
    assert_eq!(judge_suction(&grasp, &heavy(1.5 * m_star), &cam, &kinder), Verdict::success(1));
}

#[test]
fn the_gripper_body_must_clear_a_tall_neighbour_the_fingers_miss() {
    // A 40 mm cube gripped along x 15 mm below its top; a 100 mm tall post 50 mm away along y. The
    // fingers (20 mm wide, at y within 10 mm) and a 60 mm wide body (y within 30 mm) miss the post;
    // closing along y puts the body's 130 mm length over it.
    let cam = camera();
    let p = JudgeParams::default();
    let s = box_of_mass(0.05).with_box_on_floor(2, [0.0, 0.06], [0.02, 0.02, 0.1], 0.0);
    let s = with_props(s, 2, ObjectKind::Potato, 0.05, 0.5);
    assert_eq!(judge_two_finger(&two_finger(&cam, [0.0, 0.0, 0.025], X, 0.06), &s, &cam, &p), Verdict::success(1));
    let along_y = two_finger(&cam, [0.0, 0.0, 0.025], Y, 0.06);
    assert_eq!(reason(judge_two_finger(&along_y, &s, &cam, &p)), Some(FailureReason::FingerCollision));
    // A hand whose body is only as long as the open fingers clears it.
    let short = TwoFingerHand { body_length: 0.08, ..p.two_finger.clone() };
    assert_eq!(judge_two_finger(&along_y, &s, &cam, &JudgeParams { two_finger: short, ..p }), Verdict::success(1));
}

#[test]
fn the_robots_placement_error_moves_the_cup_off_a_narrow_strip() {
    use grasptune::sim::judge::{judge_suction_placed, Placement};
    use parry3d::math::Rotation;
    // A 30 mm wide strip and a 20 mm cup centred on it: 5 mm to spare on each side.
    let cam = camera();
    let p = JudgeParams::default();
    let s = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.03, 0.2, 0.01], 0.0);
    let s = with_props(s, 1, ObjectKind::Hinge, 0.05, 0.5);
    let grasp = suction(&cam, [0.0, 0.0, 0.01], DOWN);
    let shift = |x: f32| Placement { rotation: Rotation::IDENTITY, translation: Vector::new(x, 0.0, 0.0) };
    assert_eq!(judge_suction_placed(&grasp, &s, &cam, &p, &shift(0.0049)), Verdict::success(1));
    assert_eq!(reason(judge_suction_placed(&grasp, &s, &cam, &p, &shift(0.0051))), Some(FailureReason::RimOffObject));
    // A 25 deg tilt of the tool exceeds the cup's 20 deg: bad approach, though placed at the centre.
    let tilt = Placement { rotation: Rotation::from_rotation_y(25f32.to_radians()), translation: Vector::ZERO };
    assert_eq!(reason(judge_suction_placed(&grasp, &s, &cam, &p, &tilt)), Some(FailureReason::BadApproach));
}
