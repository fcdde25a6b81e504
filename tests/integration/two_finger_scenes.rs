//! The two-finger estimator on scenes whose right answer is known in closed form (camera 0.8 m above a
//! floor, 640 x 480, fx = fy = 600, looking straight down: image u = world +x, v = world -y), on
//! parameter errors, and on a real sensor frame when `../shared/data` is present.

use std::f64::consts::PI;

use grasptune::depth::{DepthMap, Intrinsics, Mask};
use grasptune::grasp::TwoFingerGrasp;
use grasptune::hand::TwoFingerHand;
use grasptune::params::Tunable;
use grasptune::sim::judge::{judge_two_finger, FailureReason, JudgeParams, Verdict};
use grasptune::sim::{render, Camera, Scene};
use grasptune::two_finger::{detect, TwoFingerDetection, TwoFingerParams};
use grasptune::Error;
use rand::{Rng, SeedableRng};

const HEIGHT: f32 = 0.8;

fn intrinsics() -> Intrinsics {
    Intrinsics::new(640, 480, 600.0, 600.0, 319.5, 239.5).unwrap()
}

fn camera() -> Camera {
    Camera::looking_down(intrinsics(), HEIGHT)
}

/// Objects = pixels more than 5 mm nearer than the floor (the floor is 0.8 m away everywhere).
fn objects_of(depth: &DepthMap) -> Mask {
    let data = depth.data().iter().map(|&z| z < HEIGHT - 0.005).collect();
    Mask::new(depth.width(), depth.height(), data).unwrap()
}

fn detect_scene(scene: &Scene, params: &TwoFingerParams) -> (DepthMap, TwoFingerDetection) {
    let depth = render(scene, &camera()).depth;
    let mask = objects_of(&depth);
    let found = detect(&depth, &intrinsics(), Some(&mask), params).unwrap();
    (depth, found)
}

fn box_scene(yaw_deg: f32) -> Scene {
    Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.1, 0.04], yaw_deg)
}

/// World (x, y) of a grasp: camera x = world x, camera y = world -y.
fn world_xy(g: &TwoFingerGrasp) -> (f64, f64) {
    (g.position[0], -g.position[1])
}

/// Angle between two closing lines (radians, modulo pi).
fn line_diff(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

fn assert_sane(g: &TwoFingerGrasp) {
    let p = &g.score_parts;
    for x in [g.u, g.v, g.score, g.angle, g.opening_width, g.convex_height, g.linearity, g.object_width, g.z_top]
        .iter()
        .chain(&g.position)
        .chain(&[p.proximity, p.height, p.linearity, p.exposure, p.centrality, p.levelness])
    {
        assert!(x.is_finite(), "non-finite field in {g:?}");
    }
    assert!((0.0..PI).contains(&g.angle), "{g:?}");
    for part in [g.score, p.proximity, p.height, p.linearity, p.exposure, p.centrality, p.levelness] {
        assert!((0.0..=1.0).contains(&part), "{g:?}");
    }
}

#[test]
fn box_is_gripped_across_its_narrow_side_at_its_axis() {
    let params = TwoFingerParams::default();
    let (_, found) = detect_scene(&box_scene(0.0), &params);
    let best = found.grasps.first().expect("a grasp on the box");
    found.grasps.iter().for_each(assert_sane);
    assert!(line_diff(best.angle, 0.0) <= params.angle_step_deg.to_radians() + 1e-9, "{best:?}");
    assert!(best.opening_width >= 0.04, "{best:?}");
    assert!((best.object_width - 0.04).abs() < 0.005, "{best:?}");
    let (x, y) = world_xy(best);
    assert!(x.abs() < 0.005, "centre {x} m off the box axis");
    assert!(y.abs() < 0.05, "centre within the box's length: {y}");
    // The fingers close somewhere between the box top (0.76 m) and the floor.
    assert!((best.z_top - 0.76).abs() < 0.002 && best.position[2] > 0.76 && best.position[2] < 0.8, "{best:?}");
    assert!((best.convex_height - 0.04).abs() < 0.003, "{best:?}");
    assert_eq!(best.rank, 1);
}

#[test]
fn levelness_measures_a_bar_tilted_up_its_length_and_ranks_the_level_bar_first() {
    // Two 40 x 200 x 40 mm bars along world y: one lying at x = -0.12, one at x = +0.12 turned 30
    // degrees about world x so that it rises along its length, its low edge on the floor. Closing
    // across the bars (image angle 0), the fingers' width runs along the length: levelness
    // 1 - 30 / 90 = 2/3 on the tilted bar, 1 on the level one.
    use parry3d::math::{Pose, Rotation, Vector};
    use parry3d::shape::SharedShape;
    let tilt = 30f32.to_radians();
    let lift = 0.1 * tilt.sin() + 0.02 * tilt.cos();
    let scene = Scene::new().with_floor().with_box_on_floor(1, [-0.12, 0.0], [0.04, 0.2, 0.04], 0.0).with(
        2,
        SharedShape::cuboid(0.02, 0.1, 0.02),
        Pose::from_parts(Vector::new(0.12, 0.0, lift), Rotation::from_rotation_x(tilt)),
    );
    // A slim gripper body: this is about the metric, and a 60 mm wide body over the tilted bar would
    // meet the bar's own rising top (17 mm over 30 mm at 30 degrees) and refuse those grasps.
    let params = TwoFingerParams { weight_levelness: 4.0, hand: slim_body(), ..TwoFingerParams::default() };
    let (_, found) = detect_scene(&scene, &params);
    found.grasps.iter().for_each(assert_sane);
    let on_tilted = |g: &&TwoFingerGrasp| world_xy(g).0 > 0.0;
    // Away from the tilted bar's ends (where a finger end would sample the floor), and closing across it.
    let mid_tilted: Vec<&TwoFingerGrasp> = found
        .grasps
        .iter()
        .filter(on_tilted)
        .filter(|g| world_xy(g).1.abs() < 0.04 && line_diff(g.angle, 0.0) < 0.01)
        .collect();
    assert!(!mid_tilted.is_empty(), "grasps across the middle of the tilted bar");
    for g in &mid_tilted {
        assert!((g.score_parts.levelness - 2.0 / 3.0).abs() < 0.03, "{g:?}");
    }
    let best = &found.grasps[0];
    assert!(world_xy(best).0 < 0.0, "the level bar first: {best:?}");
    assert!((best.score_parts.levelness - 1.0).abs() < 0.01, "{best:?}");
    // Without the weight the metric is not measured: every grasp reads 1.
    let (_, plain) = detect_scene(&scene, &TwoFingerParams { weight_levelness: 0.0, ..TwoFingerParams::default() });
    assert!(plain.grasps.iter().all(|g| g.score_parts.levelness == 1.0));
    assert!(plain.grasps.iter().any(|g| on_tilted(&g)), "the tilted bar is graspable");
}

#[test]
fn turned_box_turns_the_closing_line_with_it() {
    // World yaw +60 degrees: the box's 40 mm side points along world (cos 60, sin 60), i.e. image
    // (cos 60, -sin 60) since v = world -y: the image angle is -60 = 120 degrees.
    let params = TwoFingerParams::default();
    let (_, found) = detect_scene(&box_scene(60.0), &params);
    let best = found.grasps.first().expect("a grasp on the turned box");
    assert!(line_diff(best.angle, 120f64.to_radians()) <= params.angle_step_deg.to_radians() + 1e-9, "{best:?}");
    let (x, y) = world_xy(best);
    let (s, c) = 60f64.to_radians().sin_cos();
    let off_axis = x * c + y * s; // component along the box's short side
    assert!(off_axis.abs() < 0.005, "centre {off_axis} m off the box axis");
    assert!(best.opening_width >= 0.04);
}

#[test]
fn lying_cylinder_is_gripped_across_its_diameter() {
    // Axis along world y (yaw 0): the diameter is along u.
    let scene = Scene::new().with_floor().with_lying_cylinder(1, [0.0, 0.0], 0.015, 0.1, 0.0);
    let params = TwoFingerParams::default();
    let (_, found) = detect_scene(&scene, &params);
    let best = found.grasps.first().expect("a grasp on the cylinder");
    assert!(line_diff(best.angle, 0.0) <= params.angle_step_deg.to_radians() + 1e-9, "{best:?}");
    assert!((best.object_width - 0.03).abs() < 0.005, "{best:?}");
    assert!(best.opening_width >= 0.03);
    assert!(world_xy(best).0.abs() < 0.004, "{best:?}");
}

#[test]
fn tips_go_below_a_lying_cylinders_axis_where_the_paper_depth_stays_above_it() {
    // Radius 30 mm: axis (widest point) 0.77 m from the camera, floor at 0.8 m.
    let scene = Scene::new().with_floor().with_lying_cylinder(1, [0.0, 0.0], 0.03, 0.12, 0.0);
    let deep = TwoFingerParams::default();
    let (_, found) = detect_scene(&scene, &deep);
    let best = found.grasps.first().expect("a grasp on the cylinder");
    let tip = best.position[2];
    // Down to 4 mm above the floor, at most 15 + 20 mm below the cylinder's top (0.74 m).
    assert!(tip > 0.77 && tip <= 0.775 + 1e-5, "{best:?}");
    let judge = JudgeParams::default();
    assert_eq!(judge_two_finger(best, &scene, &camera(), &judge), Verdict::success(1), "{best:?}");
    // The paper's fixed depth: 15 mm below the edge's top, above the axis.
    let paper = TwoFingerParams { extra_insertion_depth: 0.0, ..deep };
    let (_, found) = detect_scene(&scene, &paper);
    let best = found.grasps.first().expect("a grasp on the cylinder");
    assert!(best.position[2] < 0.77, "{best:?}");
}

#[test]
fn a_width_limit_keeps_the_fingers_off_two_touching_cylinders() {
    // Two 18 mm cylinders side by side along world y, touching at x = 0, and a third alone at
    // x = 0.08. Seen from above the pair is one 36 mm wide object with a shallow groove, every
    // reading above the finger tips, so nothing but its width tells it from one object (and no
    // finger fits between the two).
    let r = 0.009;
    let scene = Scene::new()
        .with_floor()
        .with_lying_cylinder(1, [-r, 0.0], r, 0.12, 0.0)
        .with_lying_cylinder(2, [r, 0.0], r, 0.12, 0.0)
        .with_lying_cylinder(3, [0.08, 0.0], r, 0.12, 0.0);
    let judge = JudgeParams::default();
    let (_, found) = detect_scene(&scene, &TwoFingerParams::default());
    let across_both = found.grasps.iter().find(|g| g.object_width > 0.03).expect("a grasp across the pair");
    assert!(world_xy(across_both).0.abs() < 0.004, "{across_both:?}");
    let verdict = judge_two_finger(across_both, &scene, &camera(), &judge);
    assert_eq!(verdict.reason, Some(FailureReason::TwoObjects), "{across_both:?}");
    // At 25 mm (one cylinder and a half) no grasp closes on the pair; the lone one is gripped.
    let limited = TwoFingerParams { max_object_width: 0.025, ..TwoFingerParams::default() };
    let (_, found) = detect_scene(&scene, &limited);
    assert!(found.grasps.iter().all(|g| g.object_width <= 0.025 && world_xy(g).0 > 0.06), "{:?}", found.grasps);
    let best = found.grasps.first().expect("a grasp on the lone cylinder");
    assert_eq!(judge_two_finger(best, &scene, &camera(), &judge), Verdict::success(3), "{best:?}");
}

#[test]
fn empty_floor_has_no_grasp() {
    let depth = render(&Scene::new().with_floor(), &camera()).depth;
    let params = TwoFingerParams::default();
    // Without a mask the floor itself counts as an object: still no edge, no grasp.
    let found = detect(&depth, &intrinsics(), None, &params).unwrap();
    assert!(found.grasps.is_empty(), "{:?}", found.grasps.first());
    let found = detect(&depth, &intrinsics(), Some(&objects_of(&depth)), &params).unwrap();
    assert!(found.grasps.is_empty() && found.working.is_none());
}

fn walled_box(gap: f32) -> Scene {
    // Walls 200 mm thick (too wide to grasp), 80 mm tall, `gap` from the box's long sides.
    let x = 0.02 + gap + 0.1;
    box_scene(0.0).with_box_on_floor(2, [-x, 0.0], [0.2, 0.3, 0.08], 0.0).with_box_on_floor(
        3,
        [x, 0.0],
        [0.2, 0.3, 0.08],
        0.0,
    )
}

#[test]
fn box_wedged_between_tall_walls_has_no_grasp_but_with_room_it_has() {
    let params = TwoFingerParams::default();
    let on_box = |g: &&TwoFingerGrasp| {
        let (x, y) = world_xy(g);
        x.abs() < 0.03 && y.abs() < 0.06
    };
    let (_, wedged) = detect_scene(&walled_box(0.002), &params);
    assert!(!wedged.grasps.iter().any(|g| on_box(&g)), "{:?}", wedged.grasps.iter().find(on_box));
    // (The walls' corners may still be gripped diagonally; the walls themselves are too wide.)
    assert!(wedged.grasps.iter().all(|g| line_diff(g.angle, 0.0) > 0.1 || g.object_width < 0.1));
    // Control: 40 mm on each side leaves room for 10 mm fingers at the 60 mm opening (the taller
    // walls' corners rank higher: nearer to the camera, taller), for a hand whose body fits
    // between the walls as well.
    let slim = TwoFingerParams { hand: slim_body(), ..params.clone() };
    let (_, free) = detect_scene(&walled_box(0.04), &slim);
    let on = free.grasps.iter().find(on_box).expect("room for the fingers");
    assert!(line_diff(on.angle, 0.0) < 0.3, "{on:?}");
    // The default body (130 mm along the closing line) does not: its underside, 40 mm above the
    // tips, is below the 80 mm walls' tops wherever the fingers close across the gap.
    let (_, blocked) = detect_scene(&walled_box(0.04), &params);
    assert!(
        blocked.grasps.iter().filter(on_box).all(|g| line_diff(g.angle, 0.0) > 0.5),
        "{:?}",
        blocked.grasps.iter().find(on_box)
    );
}

#[test]
fn a_cube_beside_a_bin_wall_is_gripped_with_the_hand_tilted_away_from_it() {
    // A 40 mm cube 5 mm from a 150 mm bin wall (200 mm thick, too wide to grip) on its +y side.
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.04, 0.04], 0.0).with_box_on_floor(
        2,
        [0.0, 0.025 + 0.1],
        [0.4, 0.2, 0.15],
        0.0,
    );
    let on_cube = |g: &&TwoFingerGrasp| {
        let (x, y) = world_xy(g);
        x.abs() < 0.02 && y.abs() < 0.02
    };
    // Straight down only (the paper's hand): closing toward the wall leaves no room for the
    // finger in the 5 mm gap, and closing along it puts the 60 mm body on the wall unless the
    // grasp moves at least 5 mm off the cube's centre, away from the wall (30 mm half-width).
    let straight = TwoFingerParams { max_tilt_deg: 0.0, ..TwoFingerParams::default() };
    let (_, found) = detect_scene(&scene, &straight);
    assert!(found.grasps.iter().filter(on_cube).all(|g| world_xy(g).1 < -0.005 + 1e-3), "{:?}", found.grasps);
    // With tilts: the cube is gripped at its centre along the wall, the hand moving toward the
    // wall on the way down (world +y, camera -y) so that its body swings away from it, by at
    // least the 7 degrees the body's corner needs (30 cos t - 40 sin t < 25 mm); the judge agrees.
    let (_, found) = detect_scene(&scene, &TwoFingerParams::default());
    let best = found.grasps.iter().find(on_cube).expect("a grasp on the cube");
    assert!(line_diff(best.angle, 0.0) < 0.1, "closes along the wall: {best:?}");
    assert!(world_xy(best).1.abs() < 0.003, "at the centre: {best:?}");
    let a = best.approach_dir();
    let tilt = a[2].acos().to_degrees();
    assert!(a[1] < 0.0 && (7.0..=30.0 + 1e-9).contains(&tilt), "tilted {tilt} deg away from the wall: {best:?}");
    assert_eq!(judge_two_finger(best, &scene, &camera(), &JudgeParams::default()), Verdict::success(1), "{best:?}");
    // Tilts are the fallback: every straight grasp ranks before every tilted one.
    let first_tilted = found.grasps.iter().position(|g| g.approach_dir()[2] < 1.0).expect("a tilted grasp");
    assert!(found.grasps[first_tilted..].iter().all(|g| g.approach_dir()[2] < 1.0), "{:?}", found.grasps);
    assert!(found.grasps.iter().enumerate().all(|(i, g)| g.rank == i + 1));
    // An untilted grasp still says so: every grasp off the wall's reach approaches straight down.
    assert!(
        found.grasps.iter().filter(|g| g.approach_dir()[2] < 1.0).all(|g| world_xy(g).1 > -0.08),
        "{:?}",
        found.grasps
    );
}

/// A hand whose body and flange are no wider than its open fingers: only the fingers need room.
fn slim_body() -> TwoFingerHand {
    TwoFingerHand { body_length: 0.105, body_width: 0.02, flange_radius: 0.01, ..TwoFingerHand::default() }
}

#[test]
fn nan_holes_neither_poison_grasps_nor_move_the_best_one() {
    let params = TwoFingerParams::default();
    let clean = render(&box_scene(0.0), &camera()).depth;
    let mask = objects_of(&clean);
    let mut data = clean.data().to_vec();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    for z in data.iter_mut() {
        if rng.random::<f64>() < 0.05 {
            *z = f32::NAN;
        }
    }
    for _ in 0..300 {
        let (u, v) = (rng.random_range(250..390usize), rng.random_range(150..330usize));
        for dv in 0..3 {
            for du in 0..3 {
                data[(v + dv) * 640 + u + du] = f32::NAN;
            }
        }
    }
    let holed = DepthMap::new(640, 480, data).unwrap();
    let found = detect(&holed, &intrinsics(), Some(&mask), &params).unwrap();
    found.grasps.iter().for_each(assert_sane);
    let best = found.grasps.first().expect("still a grasp on the box");
    let (x, y) = world_xy(best);
    assert!(x.abs() < 0.006 && y.abs() < 0.05, "{best:?}");
    assert!(line_diff(best.angle, 0.0) <= params.angle_step_deg.to_radians() + 1e-9, "{best:?}");
    // With no mask (objects = readings), a hole is never an object.
    let found = detect(&holed, &intrinsics(), None, &params).unwrap();
    found.grasps.iter().for_each(assert_sane);
}

/// The default parameters planning for `hand`.
fn with_hand(hand: TwoFingerHand) -> TwoFingerParams {
    TwoFingerParams { hand, ..TwoFingerParams::default() }
}

fn param_error_name(p: &TwoFingerParams) -> String {
    match p.validate() {
        Err(Error::InvalidParameter { name, .. }) => name,
        other => panic!("expected an invalid parameter, got {other:?}"),
    }
}

#[test]
fn bad_parameters_are_refused_naming_the_key() {
    let d = TwoFingerParams::default();
    assert_eq!(
        param_error_name(&with_hand(TwoFingerHand { finger_width: -0.01, ..TwoFingerHand::default() })),
        "two_finger.hand.finger_width"
    );
    assert_eq!(
        param_error_name(&with_hand(TwoFingerHand {
            min_opening: 0.09,
            max_opening: 0.05,
            ..TwoFingerHand::default()
        })),
        "two_finger.hand.min_opening"
    );
    assert_eq!(
        param_error_name(&TwoFingerParams { edge_threshold: f64::NAN, ..d.clone() }),
        "two_finger.edge_threshold"
    );
    assert_eq!(
        param_error_name(&with_hand(TwoFingerHand { opening_widths: vec![0.04, 0.03], ..TwoFingerHand::default() })),
        "two_finger.hand.opening_widths"
    );
    assert_eq!(
        param_error_name(&with_hand(TwoFingerHand { opening_widths: vec![0.2], ..TwoFingerHand::default() })),
        "two_finger.hand.opening_widths"
    );
    let zero = TwoFingerParams {
        weight_proximity: 0.0,
        weight_height: 0.0,
        weight_linearity: 0.0,
        weight_exposure: 0.0,
        weight_centrality: 0.0,
        weight_levelness: 0.0,
        ..d.clone()
    };
    assert!(zero.validate().is_err());
    // detect refuses them too, before touching the data.
    let depth = DepthMap::filled(640, 480, 0.8).unwrap();
    let bad = with_hand(TwoFingerHand { finger_width: -0.01, ..TwoFingerHand::default() });
    assert!(detect(&depth, &intrinsics(), None, &bad).is_err());
    // Wrong sizes are refused.
    let small = Mask::filled(10, 10, true);
    assert!(matches!(detect(&depth, &intrinsics(), Some(&small), &d), Err(Error::SizeMismatch { .. })));
    // Config files: unknown keys name the key; partial tables keep the defaults.
    let err = toml::from_str::<TwoFingerParams>("finger_widht = 0.02").unwrap_err().to_string();
    assert!(err.contains("finger_widht"), "{err}");
    let partial: TwoFingerParams =
        toml::from_str("angle_step_deg = 10.0\n[hand]\nopening_widths = [0.03, 0.05]").unwrap();
    assert_eq!(partial.angle_step_deg, 10.0);
    assert_eq!(partial.hand.opening_widths, vec![0.03, 0.05]);
    assert_eq!(partial.hand.finger_width, d.hand.finger_width);
    partial.validate().unwrap();
    // Tuner access by name.
    let mut p = d.clone();
    assert!(p.set("no_such_key", grasptune::params::ParamValue::Num(1.0)).is_err());
    p.set("edge_threshold", grasptune::params::ParamValue::Num(0.006)).unwrap();
    assert_eq!(p.edge_threshold, 0.006);
}

/// Several objects with at least 100 mm between them, so that any opening leaves the fingers room.
fn spaced_scene() -> Scene {
    Scene::new()
        .with_floor()
        .with_box_on_floor(1, [-0.12, 0.08], [0.04, 0.06, 0.035], 20.0)
        .with_box_on_floor(2, [0.1, 0.09], [0.05, 0.03, 0.03], -35.0)
        .with_lying_cylinder(3, [-0.1, -0.1], 0.018, 0.07, 70.0)
        .with_lying_cylinder(4, [0.11, -0.1], 0.012, 0.09, 10.0)
}

#[test]
fn number_of_opening_widths_changes_only_the_snapped_width() {
    let one = with_hand(TwoFingerHand { opening_widths: vec![0.085], ..TwoFingerHand::default() });
    let widths: Vec<f64> = (1..=20).map(|i| 0.01 + 0.075 * i as f64 / 20.0).collect();
    let twenty = with_hand(TwoFingerHand { opening_widths: widths.clone(), ..TwoFingerHand::default() });
    let (_, a) = detect_scene(&spaced_scene(), &one);
    let (_, b) = detect_scene(&spaced_scene(), &twenty);
    assert!(a.grasps.len() >= 4, "grasps on every object: {}", a.grasps.len());
    // The pairing (everything before the snap) is the same...
    let formed = |d: &TwoFingerDetection| d.per_angle.iter().map(|s| s.pairs_formed).collect::<Vec<_>>();
    assert_eq!(formed(&a), formed(&b));
    assert_eq!(a.candidates_before_merge, b.candidates_before_merge);
    // ...and so are the ranked grasps, apart from the opening each one snaps to.
    assert_eq!(a.grasps.len(), b.grasps.len());
    for (x, y) in a.grasps.iter().zip(&b.grasps) {
        assert_eq!(
            TwoFingerGrasp { opening_width: 0.0, ..x.clone() },
            TwoFingerGrasp { opening_width: 0.0, ..y.clone() }
        );
        assert_eq!(x.opening_width, 0.085);
        assert!(y.opening_width <= x.opening_width);
        assert!(widths.contains(&y.opening_width) && y.opening_width >= y.object_width + twenty.clearance - 1e-12);
    }
}

#[test]
fn every_object_of_a_spaced_scene_gets_a_grasp_centred_on_it() {
    let (depth, found) = detect_scene(&spaced_scene(), &TwoFingerParams::default());
    let rendering = render(&spaced_scene(), &camera());
    let mut seen = [false; 5];
    for g in &found.grasps {
        assert_sane(g);
        let (u, v) = (g.u.round() as usize, g.v.round() as usize);
        let id = rendering.instance[v * 640 + u];
        assert!((1..=4).contains(&id), "grasp centre off the objects: {g:?}");
        assert!(depth.at(u, v) < 0.795);
        seen[id as usize] = true;
    }
    assert!(seen[1..].iter().all(|&s| s), "{seen:?}");
}

/// A uint16 PNG in units of 0.1 mm (0 = no reading) as metres.
fn read_arc_depth(path: &std::path::Path) -> DepthMap {
    let img = image::ImageReader::open(path).unwrap().decode().unwrap().into_luma16();
    let (w, h) = img.dimensions();
    let data = img.as_raw().iter().map(|&d| if d == 0 { f32::NAN } else { d as f32 * 1e-4 }).collect();
    DepthMap::new(w as usize, h as usize, data).unwrap()
}

#[test]
fn real_frame_grasps_land_on_foreground_and_have_no_nan() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision/parallel-jaw");
    if !dir.exists() {
        eprintln!("SKIPPED: {} is absent", dir.display());
        return;
    }
    let depth = read_arc_depth(&dir.join("input-0.depth.png"));
    let background = read_arc_depth(&dir.join("background-0.depth.png"));
    let k = Intrinsics::new(depth.width(), depth.height(), 619.87, 619.87, 314.24, 238.91).unwrap();
    // Foreground: more than 0.02 m nearer than the empty tote (and both read).
    let fg: Vec<bool> = depth.data().iter().zip(background.data()).map(|(&z, &b)| z < b - 0.02).collect();
    let mask = Mask::new(depth.width(), depth.height(), fg).unwrap();
    let params = TwoFingerParams::default();
    let start = std::time::Instant::now();
    let found = detect(&depth, &k, Some(&mask), &params).unwrap();
    let elapsed = start.elapsed();
    eprintln!(
        "real frame: {} grasps ({} before merging) in {:.1} ms (test profile); working {:?}",
        found.grasps.len(),
        found.candidates_before_merge,
        elapsed.as_secs_f64() * 1e3,
        found.working
    );
    assert!(found.grasps.len() >= 5, "a cluttered tote has graspable objects");
    for g in found.grasps.iter().take(5) {
        let (u, v) = (g.u.round() as usize, g.v.round() as usize);
        eprintln!(
            "  #{} u {:.1} v {:.1} angle {:.0} deg open {:.3} width {:.3} convex {:.3} lin {:.2} score {:.3} z_top {:.3}",
            g.rank,
            g.u,
            g.v,
            g.angle.to_degrees(),
            g.opening_width,
            g.object_width,
            g.convex_height,
            g.linearity,
            g.score,
            g.z_top
        );
        assert_sane(g);
        assert!(mask.at(u, v), "grasp centre on the foreground: {g:?}");
        assert!(!depth.at(u, v).is_nan());
    }
    for g in &found.grasps {
        assert_sane(g);
    }
}

#[test]
fn the_exposure_sees_an_object_lying_across_another_through_the_sensors_shadow() {
    // A 30 mm cylinder along world y, and another along world x lying across it at y = 0.06 (its
    // axis 45 mm up: on top of the lower one). A structured-light sensor leaves no reading right
    // beside the upper one's outline: here a 4-pixel band (5 mm) all around it.
    let r = 0.015;
    let mut scene = Scene::new().with_floor().with_lying_cylinder(1, [0.0, 0.0], r, 0.2, 0.0).with_lying_cylinder(
        2,
        [0.0, 0.06],
        r,
        0.2,
        90.0,
    );
    scene.bodies.last_mut().unwrap().pose.translation.z = 3.0 * r;
    let rendering = render(&scene, &camera());
    let (w, h) = (rendering.depth.width(), rendering.depth.height());
    let upper = |x: usize, y: usize| rendering.instance[y * w + x] == 2;
    let band = 4usize;
    let mut shadowed = rendering.depth.data().to_vec();
    for y in 0..h {
        for x in 0..w {
            let near_upper = (y.saturating_sub(band)..(y + band + 1).min(h))
                .any(|v| (x.saturating_sub(band)..(x + band + 1).min(w)).any(|u| upper(u, v)));
            if near_upper && !upper(x, y) {
                shadowed[y * w + x] = f32::NAN;
            }
        }
    }
    let depth = DepthMap::new(w, h, shadowed).unwrap();
    let found_in = |depth: &DepthMap, params: &TwoFingerParams| {
        detect(depth, &intrinsics(), Some(&objects_of(depth)), params).unwrap()
    };
    // The lower cylinder's own grasps, away from the crossing (the upper one's lie at y 0.06).
    let exposure_of_lower = |found: &TwoFingerDetection| {
        let on_lower = |g: &&TwoFingerGrasp| {
            let (x, y) = world_xy(g);
            x.abs() < 0.01 && y < 0.03
        };
        found.grasps.iter().find(on_lower).map(|g| g.score_parts.exposure).expect("a grasp on the lower cylinder")
    };
    let defaults = TwoFingerParams::default();
    let no_bridge = TwoFingerParams { max_hole: 0.0, ..defaults.clone() };
    // Without a shadow the lower cylinder sees the upper one either way.
    assert!(exposure_of_lower(&found_in(&rendering.depth, &no_bridge)) < 0.95);
    let found = found_in(&depth, &defaults);
    let bridged = exposure_of_lower(&found);
    assert!(bridged < 0.95, "the upper cylinder borders the lower one across the shadow: {bridged}");
    // Looking across no hole at all, the shadow hides the upper cylinder from the lower one.
    assert_eq!(exposure_of_lower(&found_in(&depth, &no_bridge)), 1.0);
    // What the score is for: the first grasp is on the upper cylinder.
    let first = found.grasps.first().expect("a grasp");
    assert!((world_xy(first).1 - 0.06).abs() < 0.02, "{first:?}");
}

fn dist3(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn fallbacks_on_a_long_box_lie_apart_and_the_best_grasp_is_unchanged() {
    // A 40 x 100 mm box: rows along its length and neighbouring directions give grasps a few mm
    // apart that merging keeps (their directions differ by more than merge_angle_deg).
    let scene = box_scene(0.0);
    let dup = TwoFingerParams { min_separation: 0.0, ..TwoFingerParams::default() };
    let (_, all) = detect_scene(&scene, &dup);
    let params = TwoFingerParams::default();
    let (_, apart) = detect_scene(&scene, &params);
    let close_pairs = |g: &[TwoFingerGrasp]| {
        let mut n = 0;
        for (i, a) in g.iter().enumerate() {
            n += g[i + 1..].iter().filter(|b| dist3(a.position, b.position) < params.min_separation).count();
        }
        n
    };
    assert!(close_pairs(&all.grasps) > 0, "the scene must have near-duplicates for this test to mean anything");
    assert_eq!(close_pairs(&apart.grasps), 0, "{:?}", apart.grasps);
    assert_eq!(apart.grasps[0].position, all.grasps[0].position, "the best grasp stays");
    // Every grasp dropped has a better kept one within the separation; ranks are 1..n.
    for g in &all.grasps {
        let kept = apart.grasps.iter().any(|k| k.position == g.position);
        let covered = apart.grasps.iter().any(|k| k.score >= g.score && dist3(k.position, g.position) < 0.02);
        assert!(kept || covered, "{g:?} dropped without a better neighbour");
    }
    assert!(apart.grasps.iter().enumerate().all(|(i, g)| g.rank == i + 1));
}
