//! The suction estimator on scenes whose right answer is known in closed form, its fast stages against
//! slow obviously-correct references, its parameter validation, and a real sensor frame.
//!
//! Scenes: camera 0.8 m above the floor looking down, 640x480, fx = fy = 600; world x = image u,
//! world y = -image v, camera z = 0.8 - world z. Objects = pixels nearer than the floor by 5 mm.

use grasptune::depth::{DepthMap, Intrinsics, Mask};
use grasptune::hand::SuctionHand;
use grasptune::params::Tunable;
use grasptune::sim::{render, Camera, Rendering, Scene};
use grasptune::suction::normals::{self, min_valid, Window};
use grasptune::suction::working::Cloud;
use grasptune::suction::{detect, flatness, watershed, SuctionDetection, SuctionParams};
use nalgebra::{Matrix3, Vector3};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;
use proptest::prelude::*;

const CAMERA_HEIGHT: f32 = 0.8;

fn intrinsics() -> Intrinsics {
    Intrinsics::new(640, 480, 600.0, 600.0, 319.5, 239.5).unwrap()
}

fn objects_above_floor(depth: &DepthMap) -> Mask {
    let data = depth.data().iter().map(|&z| !z.is_nan() && z < CAMERA_HEIGHT - 0.005).collect();
    Mask::new(depth.width(), depth.height(), data).unwrap()
}

fn run(scene: &Scene, params: &SuctionParams) -> (Rendering, SuctionDetection) {
    let k = intrinsics();
    let r = render(scene, &Camera::looking_down(k, CAMERA_HEIGHT));
    let objects = objects_above_floor(&r.depth);
    let det = detect(&r.depth, &k, Some(&objects), params).unwrap();
    (r, det)
}

/// World coordinates of a camera-frame point of the looking-down camera.
fn world(p: [f64; 3]) -> [f64; 3] {
    [p[0], -p[1], CAMERA_HEIGHT as f64 - p[2]]
}

fn pixel_index(g: &grasptune::grasp::SuctionGrasp, width: usize) -> usize {
    g.v.round() as usize * width + g.u.round() as usize
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let na = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let nb = (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt();
    (dot / (na * nb)).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The true approach at a grasp: the rendered normal (toward the camera) negated.
fn true_approach(r: &Rendering, g: &grasptune::grasp::SuctionGrasp) -> [f64; 3] {
    let n = r.normal[pixel_index(g, 640)];
    [-n[0] as f64, -n[1] as f64, -n[2] as f64]
}

fn assert_grasps_sane(det: &SuctionDetection) {
    for g in &det.grasps {
        assert!(g.position.iter().chain(&g.approach).all(|x| x.is_finite()), "{g:?}");
        assert!(g.area.is_finite() && g.score.is_finite());
        assert_eq!(det.regions[pixel_index(g, det.width)], g.region, "grasp lies on its region: {g:?}");
    }
}

#[test]
fn box_top_grasp_lies_inside_the_top_face_facing_the_camera() {
    let params = SuctionParams::default();
    let (cx, cy) = (0.03, -0.02);
    let scene = Scene::new().with_floor().with_box_on_floor(1, [cx, cy], [0.10, 0.08, 0.05], 0.0);
    let (r, det) = run(&scene, &params);
    assert_grasps_sane(&det);
    let g = det.grasps.first().expect("a grasp on the box top");
    assert_eq!(r.instance[pixel_index(g, 640)], 1);
    let p = world(g.position);
    assert!((p[2] - 0.05).abs() < 0.002, "on the top face: {p:?}");
    let margin = params.hand.cup_radius;
    assert!((p[0] - cx as f64).abs() <= 0.05 - margin, "cup inside the face along x: {p:?}");
    assert!((p[1] - cy as f64).abs() <= 0.04 - margin, "cup inside the face along y: {p:?}");
    assert!(angle_deg(g.approach, [0.0, 0.0, 1.0]) < 3.0, "{:?}", g.approach);
    assert!((g.area - 0.10 * 0.08).abs() < 0.4 * 0.10 * 0.08, "region area {} about the face's", g.area);
}

#[test]
fn two_touching_boxes_of_equal_height_give_one_grasp_each_away_from_the_seam() {
    // Real boxes have rounded edges (2 mm here); the seam between them is otherwise invisible in depth.
    let params = SuctionParams::default();
    let edge = 0.002;
    let rounded = |x: f32, y: f32| {
        (
            SharedShape::round_cuboid(0.05 - edge, 0.04 - edge, 0.025 - edge, edge),
            Pose::from_parts(Vector::new(x, y, 0.025), Rotation::IDENTITY),
        )
    };
    let (a, pa) = rounded(-0.05, 0.0);
    let (b, pb) = rounded(0.05, 0.0);
    let scene = Scene::new().with_floor().with(1, a, pa).with(2, b, pb);
    let (r, det) = run(&scene, &params);
    assert_grasps_sane(&det);
    eprintln!("two boxes: {} regions, grasps {:?}", det.region_count, det.grasps);
    assert!(det.grasps.len() >= 2, "{:?}", det.grasps);
    let (g1, g2) = (&det.grasps[0], &det.grasps[1]);
    let (i1, i2) = (r.instance[pixel_index(g1, 640)], r.instance[pixel_index(g2, 640)]);
    assert!([i1, i2].contains(&1) && [i1, i2].contains(&2), "one grasp per box: {i1} {i2}");
    assert_ne!(g1.region, g2.region);
    for g in [g1, g2] {
        let p = world(g.position);
        assert!(p[0].abs() >= params.hand.cup_radius, "cup clear of the seam at x = 0: {p:?}");
        assert!((p[2] - 0.05).abs() < 0.002, "{p:?}");
    }
}

#[test]
fn a_large_face_in_full_view_outranks_a_small_one_of_equal_grades_otherwise() {
    // Two boxes of equal height: a 100 x 80 mm top and a 50 x 50 mm one. Their flat regions end about
    // 5 mm inside each edge (half the variance window): about 5900 mm^2 (grade A area) and 1400 mm^2
    // (between the thresholds: grade B). Both hold the whole cup well inside.
    let params = SuctionParams::default();
    let scene = Scene::new()
        .with_floor()
        .with_box_on_floor(1, [0.0, -0.05], [0.10, 0.08, 0.05], 0.0)
        .with_box_on_floor(2, [0.0, 0.065], [0.05, 0.05, 0.05], 0.0);
    let (r, det) = run(&scene, &params);
    assert_grasps_sane(&det);
    assert_eq!(det.grasps.len(), 2, "{:?}", det.grasps);
    let (g1, g2) = (&det.grasps[0], &det.grasps[1]);
    assert_eq!(r.instance[pixel_index(g1, 640)], 1, "the large top first: {:?}", det.grasps);
    assert!(g1.area > params.region_area_a, "{:?}", det.grasps);
    assert!((params.region_area_c..params.region_area_a).contains(&g2.area), "{:?}", det.grasps);
    assert_eq!(g1.score, g2.score + 1.0, "the area grade is all that separates them: {:?}", det.grasps);
    // With both areas grade A, the two score the same.
    let both_a = SuctionParams { region_area_a: 0.001, region_area_c: 0.0005, ..params };
    let (_, det) = run(&scene, &both_a);
    assert_eq!(det.grasps[0].score, det.grasps[1].score, "{:?}", det.grasps);
}

/// A 160 x 80 mm plate: a base 8 mm thick; on the right half (x > 0) a flat 2 mm layer; on the left
/// half ribs 5 mm wide, 2 mm high every 8 mm, i.e. grooves 3 mm wide and 2 mm deep.
fn grooved_plate() -> Scene {
    let block = |sx: f32, sy: f32, sz: f32, x: f32, z0: f32| {
        (SharedShape::cuboid(sx / 2.0, sy / 2.0, sz / 2.0), Pose::translation(x, 0.0, z0 + sz / 2.0))
    };
    let mut scene = Scene::new().with_floor();
    let (s, p) = block(0.16, 0.08, 0.008, 0.0, 0.0);
    scene = scene.with(1, s, p);
    let (s, p) = block(0.08, 0.08, 0.002, 0.04, 0.008);
    scene = scene.with(1, s, p);
    for k in 0..10 {
        let x = -0.08 + 0.0025 + 0.008 * k as f32 + 0.0015;
        let (s, p) = block(0.005, 0.08, 0.002, x, 0.008);
        scene = scene.with(1, s, p);
    }
    scene
}

#[test]
fn grooved_half_of_a_plate_loses_to_its_flat_half() {
    let params = SuctionParams::default();
    let (_, det) = run(&grooved_plate(), &params);
    assert_grasps_sane(&det);
    let g = det.grasps.first().expect("a grasp on the plate");
    let p = world(g.position);
    assert!(p[0] > params.hand.cup_radius, "best grasp on the flat half (x > 0) clear of the grooves: {p:?}");
    assert!((p[2] - 0.010).abs() < 0.002, "{p:?}");
    // No grasp at all may seal over the grooves.
    for g in &det.grasps {
        assert!(world(g.position)[0] > -0.0, "grasp over the grooves: {g:?}");
    }
}

#[test]
fn tilted_box_is_approached_along_its_top_face_normal() {
    let params = SuctionParams::default();
    let tilt = 20f32.to_radians();
    let pose = Pose::from_parts(Vector::new(0.0, 0.01, 0.08), Rotation::from_rotation_x(tilt));
    let scene = Scene::new().with_floor().with(1, SharedShape::cuboid(0.05, 0.04, 0.015), pose);
    let (r, det) = run(&scene, &params);
    assert_grasps_sane(&det);
    let g = det.grasps.first().expect("a grasp on the tilted top");
    assert_eq!(r.instance[pixel_index(g, 640)], 1);
    let truth = true_approach(&r, g);
    // The top face's normal in the world is R_x(20 deg) z = (0, -sin, cos); in the camera frame (y and z
    // flipped) it is (0, sin, -cos), and the approach, into the surface, is (0, -sin, cos).
    let expected = [0.0, -tilt.sin() as f64, tilt.cos() as f64];
    assert!(angle_deg(truth, expected) < 0.5, "rendered normal {truth:?} vs {expected:?}");
    assert!(angle_deg(g.approach, truth) < 3.0, "approach {:?} vs true {truth:?}", g.approach);
    assert!((g.approach_angle.to_degrees() - 20.0).abs() < 3.0);
}

#[test]
fn no_objects_or_only_holes_give_no_grasp_and_no_error() {
    let k = intrinsics();
    let depth = DepthMap::filled(640, 480, f32::NAN).unwrap();
    let det = detect(&depth, &k, None, &SuctionParams::default()).unwrap();
    assert!(det.grasps.is_empty() && det.regions.iter().all(|&l| l == 0));
    let floor = DepthMap::filled(640, 480, 0.8).unwrap();
    let nothing = Mask::filled(640, 480, false);
    assert!(detect(&floor, &k, Some(&nothing), &SuctionParams::default()).unwrap().grasps.is_empty());
}

#[test]
fn holes_in_the_box_top_never_carry_a_grasp_or_a_nan() {
    let params = SuctionParams::default();
    let k = intrinsics();
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.10, 0.08, 0.05], 0.0);
    let r = render(&scene, &Camera::looking_down(k, CAMERA_HEIGHT));
    // Punch a grid of 3x3-pixel holes over the whole image.
    let mut data = r.depth.data().to_vec();
    for v in 0..480 {
        for u in 0..640 {
            if (u / 3) % 5 == 0 && (v / 3) % 5 == 0 {
                data[v * 640 + u] = f32::NAN;
            }
        }
    }
    let depth = DepthMap::new(640, 480, data).unwrap();
    let det = detect(&depth, &k, Some(&objects_above_floor(&depth)), &params).unwrap();
    assert_grasps_sane(&det);
    let g = det.grasps.first().expect("still a grasp on the top");
    assert!(!depth.data()[pixel_index(g, 640)].is_nan());
    assert!(angle_deg(g.approach, [0.0, 0.0, 1.0]) < 3.0);
    for (l, z) in det.regions.iter().zip(depth.data()) {
        assert!(*l == 0 || !z.is_nan(), "no region label on a hole");
    }
}

#[test]
fn bad_parameters_are_refused_naming_the_key() {
    let err = |p: SuctionParams| {
        detect(&DepthMap::filled(8, 8, 1.0).unwrap(), &Intrinsics::new(8, 8, 10.0, 10.0, 4.0, 4.0).unwrap(), None, &p)
            .unwrap_err()
            .to_string()
    };
    let e =
        err(SuctionParams { hand: SuctionHand { cup_radius: -0.01, ..SuctionHand::default() }, ..Default::default() });
    assert!(e.contains("suction.hand.cup_radius"), "{e}");
    let e = err(SuctionParams { normal_window: f64::NAN, ..Default::default() });
    assert!(e.contains("suction.normal_window") && e.contains("finite"), "{e}");
    let e = err(SuctionParams { variance_a: 0.01, variance_c: 0.001, ..Default::default() });
    assert!(e.contains("suction.variance_a") && e.contains("suction.variance_c"), "{e}");
    let e = err(SuctionParams { approach_angle_a_deg: 40.0, ..Default::default() });
    assert!(e.contains("suction.approach_angle_a_deg"), "{e}");

    let e = toml::from_str::<SuctionParams>("[hand]\ncup_radius = 0.01\ncup_radiu = 0.02\n").unwrap_err().to_string();
    assert!(e.contains("cup_radiu"), "{e}");
    let e = toml::from_str::<SuctionParams>("tie_break = \"height\"\n").unwrap_err().to_string();
    assert!(e.contains("height"), "{e}");
    let p: SuctionParams = toml::from_str("tie_break = \"approach_angle\"\n[hand]\ncup_radius = 0.015\n").unwrap();
    assert_eq!(p.hand.cup_radius, 0.015);
    assert_eq!(p.variance_window, SuctionParams::default().variance_window, "unset keys keep defaults");
}

#[test]
fn mask_or_intrinsics_of_another_size_is_an_error() {
    let depth = DepthMap::filled(8, 8, 1.0).unwrap();
    let k = Intrinsics::new(8, 8, 10.0, 10.0, 4.0, 4.0).unwrap();
    let m = Mask::filled(7, 8, true);
    assert!(detect(&depth, &k, Some(&m), &SuctionParams::default()).is_err());
    let k2 = Intrinsics::new(9, 8, 10.0, 10.0, 4.0, 4.0).unwrap();
    assert!(detect(&depth, &k2, None, &SuctionParams::default()).is_err());
}

// ---------------------------------------------------------------------------------------------------
// Fast stages against slow references.

fn depth_strategy() -> impl Strategy<Value = (usize, usize, Vec<f32>)> {
    (4usize..18, 4usize..18).prop_flat_map(|(w, h)| {
        let cell = prop_oneof![1 => Just(f32::NAN), 4 => 0.5f32..1.5];
        (Just(w), Just(h), proptest::collection::vec(cell, w * h))
    })
}

/// Plane fit of the valid points in the clipped window by the full 3x3 normal equations.
fn naive_approach(cloud: &Cloud, u: usize, v: usize, half: usize) -> Option<[f64; 3]> {
    let (w, h) = (cloud.width, cloud.height);
    let (u0, v0, u1, v1) =
        (u.saturating_sub(half), v.saturating_sub(half), (u + half + 1).min(w), (v + half + 1).min(h));
    let mut ata = Matrix3::<f64>::zeros();
    let mut atb = Vector3::<f64>::zeros();
    let mut n = 0usize;
    for y in v0..v1 {
        for x in u0..u1 {
            let p = cloud.points[y * w + x];
            if p[0].is_nan() {
                continue;
            }
            let row = Vector3::new(p[0] as f64, p[1] as f64, 1.0);
            ata += row * row.transpose();
            atb += row * p[2] as f64;
            n += 1;
        }
    }
    if (n as f64) < min_valid((u1 - u0) * (v1 - v0)) {
        return None;
    }
    let sol = ata.lu().solve(&atb)?;
    let (a, b) = (sol[0], sol[1]);
    let norm = (a * a + b * b + 1.0).sqrt();
    Some([-a / norm, -b / norm, 1.0 / norm])
}

fn test_cloud(w: usize, h: usize, data: Vec<f32>) -> Cloud {
    let k = Intrinsics::new(w, h, 40.0, 40.0, w as f64 / 2.0, h as f64 / 2.0).unwrap();
    Cloud::full(&DepthMap::new(w, h, data).unwrap(), &k)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn integral_image_normals_match_per_window_least_squares((w, h, data) in depth_strategy(), half in 1usize..4) {
        let cloud = test_cloud(w, h, data);
        let fast = normals::estimate(&cloud, Window::Pixels(half));
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let slow = if cloud.depth[i].is_nan() { None } else { naive_approach(&cloud, u, v, half) };
                match slow {
                    None => prop_assert!(fast[i][0].is_nan(), "pixel ({u},{v}): fast {:?}, naive none", fast[i]),
                    Some(s) => {
                        let f = fast[i];
                        prop_assert!(!f[0].is_nan(), "pixel ({u},{v}): fast none, naive {s:?}");
                        for c in 0..3 {
                            prop_assert!((f[c] as f64 - s[c]).abs() < 2e-4, "pixel ({u},{v}): {f:?} vs {s:?}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn integral_image_variance_matches_per_window_mean((w, h, data) in depth_strategy(), half in 1usize..4, seed in any::<u64>()) {
        let cloud = test_cloud(w, h, data);
        // Random unit normals wherever the cloud has a reading.
        let mut state = seed | 1;
        let mut next = move || { state ^= state << 13; state ^= state >> 7; state ^= state << 17; (state % 20001) as f32 / 10000.0 - 1.0 };
        let normals: Vec<[f32; 3]> = cloud.depth.iter().map(|z| {
            if z.is_nan() { return [f32::NAN; 3]; }
            let v = [next(), next(), next() + 2.0];
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            [v[0] / n, v[1] / n, v[2] / n]
        }).collect();
        let fast = flatness::normal_variance(&cloud, &normals, Window::Pixels(half));
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let (u0, v0, u1, v1) = (u.saturating_sub(half), v.saturating_sub(half), (u + half + 1).min(w), (v + half + 1).min(h));
                let mut sum = [0.0f64; 3];
                let mut n = 0usize;
                for y in v0..v1 {
                    for x in u0..u1 {
                        let q = normals[y * w + x];
                        if !q[0].is_nan() {
                            for c in 0..3 { sum[c] += q[c] as f64; }
                            n += 1;
                        }
                    }
                }
                if normals[i][0].is_nan() || (n as f64) < min_valid((u1 - u0) * (v1 - v0)) {
                    prop_assert!(fast[i].is_nan());
                } else {
                    let m2 = (sum[0] * sum[0] + sum[1] * sum[1] + sum[2] * sum[2]) / (n * n) as f64;
                    prop_assert!((fast[i] as f64 - (1.0 - m2)).abs() < 1e-5, "({u},{v}): {} vs {}", fast[i], 1.0 - m2);
                }
            }
        }
    }

    #[test]
    fn distance_transform_matches_brute_force(w in 1usize..20, h in 1usize..20, bits in proptest::collection::vec(proptest::bool::weighted(0.75), 400)) {
        let mask: Vec<bool> = bits[..w * h].to_vec();
        let fast = watershed::squared_distance(&mask, w, h);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                if !mask[i] { prop_assert_eq!(fast[i], 0); continue; }
                // Outside the image counts as background: the nearest virtual border pixel.
                let mut best = [(u + 1).pow(2), (w - u).pow(2), (v + 1).pow(2), (h - v).pow(2)].into_iter().min().unwrap();
                for y in 0..h {
                    for x in 0..w {
                        if !mask[y * w + x] {
                            best = best.min(x.abs_diff(u).pow(2) + y.abs_diff(v).pow(2));
                        }
                    }
                }
                prop_assert_eq!(fast[i] as usize, best, "pixel ({}, {})", u, v);
            }
        }
    }

    #[test]
    fn priority_flood_matches_brute_force_flooding(
        w in 2usize..16, h in 2usize..16,
        bits in proptest::collection::vec(proptest::bool::weighted(0.8), 256),
        levels in proptest::collection::vec(0u32..6, 256),
        marks in proptest::collection::vec((0usize..256, 1u32..4), 1..6),
    ) {
        let n = w * h;
        let mask: Vec<bool> = bits[..n].to_vec();
        let level: Vec<u32> = levels[..n].to_vec();
        let mut markers = vec![0u32; n];
        for &(i, l) in &marks {
            if mask[i % n] { markers[i % n] = l; }
        }
        let fast = watershed::priority_flood(&mask, &level, markers.clone(), w, h);
        prop_assert_eq!(fast, brute_force_flood(&mask, &level, &markers, w, h));
    }

    #[test]
    fn normals_and_variance_in_a_rect_equal_the_whole_cloud_ones(
        (w, h, data) in depth_strategy(),
        rect in (0usize..18, 0usize..18, 0usize..18, 0usize..18),
        sides in (0.02f64..0.2, 0.02f64..0.2),
    ) {
        let cloud = test_cloud(w, h, data);
        let (a, b, c, d) = rect;
        let rect = ((a % w).min(c % w), (b % h).min(d % h), (a % w).max(c % w) + 1, (b % h).max(d % h) + 1);
        // Metric windows: the half-size varies with each pixel's depth (about 1 to 4 pixels here).
        let normal_window = Window::Metric { side: sides.0, focal: 40.0 };
        let variance_window = Window::Metric { side: sides.1, focal: 40.0 };
        let whole_normals = normals::estimate(&cloud, normal_window);
        let whole_variance = flatness::normal_variance(&cloud, &whole_normals, variance_window);
        // As detect calls them: normals over the rect plus the variance windows' reach.
        let reach = grasptune::suction::working::grow(rect, variance_window.max_half(&cloud, rect), w, h);
        let part_normals = normals::estimate_in(&cloud, normal_window, reach);
        let part_variance = flatness::normal_variance_in(&cloud, &part_normals, variance_window, rect);
        let inside = |(i0, j0, i1, j1): (usize, usize, usize, usize), u: usize, v: usize| (i0..i1).contains(&u) && (j0..j1).contains(&v);
        for v in 0..h {
            for u in 0..w {
                let i = v * w + u;
                let (p, q) = (part_normals[i], whole_normals[i]);
                if inside(reach, u, v) {
                    prop_assert_eq!(p[0].is_nan(), q[0].is_nan(), "normal at ({}, {})", u, v);
                    for k in 0..3 {
                        prop_assert!(p[k].is_nan() || (p[k] - q[k]).abs() < 1e-5, "({u},{v}): {p:?} vs {q:?}");
                    }
                } else {
                    prop_assert!(p[0].is_nan(), "no normal outside the rect's reach at ({}, {})", u, v);
                }
                let (p, q) = (part_variance[i], whole_variance[i]);
                if inside(rect, u, v) {
                    prop_assert_eq!(p.is_nan(), q.is_nan(), "variance at ({}, {})", u, v);
                    prop_assert!(p.is_nan() || (p - q).abs() < 1e-5, "({u},{v}): {p} vs {q}");
                } else {
                    prop_assert!(p.is_nan(), "no variance outside the rect at ({}, {})", u, v);
                }
            }
        }
    }

    #[test]
    fn split_within_a_rect_equals_split_of_the_whole_image(
        w in 1usize..24, h in 1usize..24,
        rect in (0usize..24, 0usize..24, 0usize..24, 0usize..24),
        bits in proptest::collection::vec(proptest::bool::weighted(0.85), 576),
        core in 0.5f64..4.0,
        max_hole in 0usize..6,
    ) {
        let (a, b, c, d) = rect;
        let rect = ((a % w).min(c % w), (b % h).min(d % h), (a % w).max(c % w) + 1, (b % h).max(d % h) + 1);
        let mask: Vec<bool> = (0..w * h)
            .map(|i| bits[i] && (rect.0..rect.2).contains(&(i % w)) && (rect.1..rect.3).contains(&(i / w)))
            .collect();
        // A core test that depends on the pixel, as detect's does through the depth.
        let is_core = |i: usize, d: f64| d > core + (i % 3) as f64 * 0.5;
        let whole = watershed::split(&mask, w, h, max_hole, is_core);
        prop_assert_eq!(watershed::split_within(&mask, w, h, rect, max_hole, is_core), whole);
    }
}

/// The flood order of the watershed module docs, by exhaustive search: repeatedly process the reached,
/// unprocessed pixel of highest flood level (earliest reached among equals), which labels its
/// unlabelled mask neighbours up, left, right, down.
fn brute_force_flood(mask: &[bool], level: &[u32], markers: &[u32], w: usize, h: usize) -> Vec<u32> {
    let n = w * h;
    let mut labels = markers.to_vec();
    let mut flood_level = vec![0u32; n];
    let mut reached_at = vec![usize::MAX; n];
    let mut clock = 0;
    for i in 0..n {
        if labels[i] != 0 {
            flood_level[i] = level[i];
            reached_at[i] = clock;
            clock += 1;
        }
    }
    let mut processed = vec![false; n];
    loop {
        let mut pick: Option<usize> = None;
        for i in 0..n {
            if labels[i] == 0 || processed[i] {
                continue;
            }
            pick = match pick {
                None => Some(i),
                Some(j)
                    if flood_level[i] > flood_level[j]
                        || (flood_level[i] == flood_level[j] && reached_at[i] < reached_at[j]) =>
                {
                    Some(i)
                }
                keep => keep,
            };
        }
        let Some(p) = pick else { break };
        processed[p] = true;
        let (u, v) = (p % w, p / w);
        let mut neighbours = Vec::new();
        if v > 0 {
            neighbours.push(p - w);
        }
        if u > 0 {
            neighbours.push(p - 1);
        }
        if u + 1 < w {
            neighbours.push(p + 1);
        }
        if v + 1 < h {
            neighbours.push(p + w);
        }
        for q in neighbours {
            if mask[q] && labels[q] == 0 {
                labels[q] = labels[p];
                flood_level[q] = level[q].min(flood_level[p]);
                reached_at[q] = clock;
                clock += 1;
            }
        }
    }
    labels
}

// ---------------------------------------------------------------------------------------------------
// A real frame.

fn read_depth_png(path: &std::path::Path) -> DepthMap {
    let img = image::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).into_luma16();
    let (w, h) = (img.width() as usize, img.height() as usize);
    let data = img.as_raw().iter().map(|&d| if d == 0 { f32::NAN } else { d as f32 * 1e-4 }).collect();
    DepthMap::new(w, h, data).unwrap()
}

#[test]
fn real_suction_frame_top_grasps_lie_on_foreground() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision/suction");
    if !dir.is_dir() {
        eprintln!("SKIPPED: {} is absent: real-frame suction test not run", dir.display());
        return;
    }
    let depth = read_depth_png(&dir.join("test-image.depth.png"));
    let background = read_depth_png(&dir.join("test-background.depth.png"));
    let k = Intrinsics::new(640, 480, 616.52, 616.52, 311.35, 231.09).unwrap();
    let fg: Vec<bool> =
        depth.data().iter().zip(background.data()).map(|(&z, &b)| !z.is_nan() && !b.is_nan() && z < b - 0.02).collect();
    let objects = Mask::new(640, 480, fg.clone()).unwrap();
    let start = std::time::Instant::now();
    let det = detect(&depth, &k, Some(&objects), &SuctionParams::default()).unwrap();
    let elapsed = start.elapsed();
    assert_grasps_sane(&det);
    eprintln!(
        "real frame: {} foreground px, {} regions, {} grasps, {} refused poses, working {}x{} (scale {}), {:.1} ms",
        objects.count(),
        det.region_count,
        det.grasps.len(),
        det.refused_poses,
        det.working.width,
        det.working.height,
        det.working.scale,
        elapsed.as_secs_f64() * 1e3
    );
    for g in det.grasps.iter().take(8) {
        eprintln!(
            "  #{} u {:.1} v {:.1} z {:.3} score {} angle {:.1} deg area {:.1} cm2 centroid {:.1} mm var {:.5}",
            g.rank,
            g.u,
            g.v,
            g.position[2],
            g.score,
            g.approach_angle.to_degrees(),
            g.area * 1e4,
            g.centroid_distance * 1e3,
            g.normal_variance
        );
    }
    assert!(det.grasps.len() >= 5, "at least 5 grasps in a cluttered tote, got {}", det.grasps.len());
    for g in det.grasps.iter().take(5) {
        let i = pixel_index(g, 640);
        assert!(fg[i], "grasp {} at ({}, {}) is not on a foreground pixel", g.rank, g.u, g.v);
        assert!(!depth.data()[i].is_nan());
    }
    let _ = Tunable::validate(&SuctionParams::default());
}

#[test]
fn the_box_on_top_of_the_pile_ranks_before_an_equal_box_lower_down() {
    // Two identical 80 x 60 mm tops, one 60 mm above the floor and one 15 mm: every other metric ties,
    // so the depth below the pile's top decides (the lower one is 45 mm down: grade C by default).
    let params = SuctionParams::default();
    let scene = Scene::new()
        .with_floor()
        .with_box_on_floor(1, [-0.07, 0.0], [0.08, 0.06, 0.015], 0.0)
        .with_box_on_floor(2, [0.07, 0.0], [0.08, 0.06, 0.06], 0.0);
    let (r, det) = run(&scene, &params);
    assert_grasps_sane(&det);
    assert!(det.grasps.len() >= 2, "{:?}", det.grasps);
    assert_eq!(r.instance[pixel_index(&det.grasps[0], 640)], 2, "the higher box first: {:?}", det.grasps);
    assert_eq!(r.instance[pixel_index(&det.grasps[1], 640)], 1);
    assert!(det.grasps[0].score > det.grasps[1].score, "{:?}", det.grasps);
}

/// Renders `scene` and passes it through the default (structured-light) sensor model: noise growing
/// with z^2, 1 mm quantisation, dropouts at steep faces and shadows.
fn run_noisy(scene: &Scene, params: &SuctionParams, seed: u64) -> (Rendering, SuctionDetection) {
    let k = intrinsics();
    let camera = Camera::looking_down(k, CAMERA_HEIGHT);
    let r = render(scene, &camera);
    let depth = grasptune::sim::SensorModel::default().apply(scene, &camera, &r, seed);
    let objects = objects_above_floor(&depth);
    let det = detect(&depth, &k, Some(&objects), params).unwrap();
    (r, det)
}

#[test]
fn a_box_top_seen_through_sensor_noise_still_seals_and_grooves_still_leak() {
    // End to end through the sensor model: the seal test's allowance for noise (unit-tested in
    // `interference`) must neither lose a plain box top nor let a cup seal over the grooves.
    let params = SuctionParams::default();
    let boxed = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.10, 0.08, 0.05], 0.0);
    for seed in 0..4 {
        let (r, det) = run_noisy(&boxed, &params, seed);
        let g = det.grasps.first().unwrap_or_else(|| panic!("seed {seed}: no grasp on a noisy box top"));
        assert_eq!(r.instance[pixel_index(g, 640)], 1);
        assert!((world(g.position)[2] - 0.05).abs() < 0.004, "seed {seed}: {g:?}");
    }
    // The grooved plate of the closed-form test, through the same sensor.
    let plate = grooved_plate();
    for seed in 0..4 {
        let (_, det) = run_noisy(&plate, &params, seed);
        for g in &det.grasps {
            assert!(world(g.position)[0] > 0.0, "seed {seed}: over the grooves: {g:?}");
        }
    }
}

#[test]
fn on_a_hinge_pile_the_strict_level_moves_the_cup_off_a_merged_near_flat_hinge() {
    // Scene 0000 of the seed-0 hinge set (the full tuning run's scenes; `grasptune eval --object hinge
    // --scene-seed 0`): at the regular level alone the top-1 lies on one region of about 11 cm^2
    // spanning both leaves of a hinge opened almost flat (larger than any leaf: 15 cm^2 at most), and
    // leaks; at the strict level that hinge's leaves are regions of their own and
    // the top-1 lifts its object.
    use grasptune::config::Config;
    use grasptune::objective::{judge_candidate, EvalOptions, HandParams};
    use grasptune::sim::episode::Candidate;
    use grasptune::sim::judge::{FailureReason, Placement};
    use grasptune::tuning::{build_scenes, SceneSource};
    let kind: grasptune::sim::ObjectKind = "hinge".parse().unwrap();
    let source = SceneSource::Synthetic { kind, scenes: 1, objects: None, seed: 0 };
    let eval = EvalOptions::default();
    let scene = build_scenes(&source, &eval, &|_| {}).unwrap().scenes.remove(0);
    let params = Config::load_for(None, Some(kind)).unwrap().suction;
    let judge = eval.for_hand(&HandParams::Suction(params.clone())).judge;
    let top1 = |p: &SuctionParams| {
        let det = detect(&scene.depth, &scene.intrinsics, scene.workspace.as_ref(), p).unwrap();
        let g = det.grasps.first().expect("a grasp on the pile").clone();
        // The estimator's choice is the question here: judged as planned, without placement error.
        let placed = Placement::IDENTITY;
        (judge_candidate(&scene, &Candidate::Suction(g.clone()), &judge, &placed).unwrap().expect("judged"), g)
    };
    let (verdict, g) = top1(&SuctionParams { strict_variance_threshold: 0.0, ..params.clone() });
    assert_eq!(verdict.reason, Some(FailureReason::Leak), "one level: {g:?}");
    assert!(g.area > 0.0009, "one level: a region wider than a leaf: {g:?}");
    let (verdict, g) = top1(&params);
    // The seam no longer leaks; whether the leaf's seal then holds the hinge's moment is the
    // sizing rule's business, not the flatness levels'.
    assert!(verdict.success || verdict.reason == Some(FailureReason::Drops), "two levels: {verdict:?} {g:?}");
    assert!(g.area < 0.0006, "two levels: a leaf's region: {g:?}");
}

#[test]
fn where_nothing_is_flat_at_the_strict_level_the_regular_level_still_finds_the_grasp() {
    // A strict threshold so low that sensor noise makes nothing flat at it, while the regular level
    // seals on the box top.
    let boxed = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.10, 0.08, 0.05], 0.0);
    let strict_level_empty = SuctionParams { strict_variance_threshold: 1e-7, ..SuctionParams::default() };
    let (r, det) = run_noisy(&boxed, &strict_level_empty, 0);
    let g = det.grasps.first().expect("the regular level's grasp");
    assert_eq!(r.instance[pixel_index(g, 640)], 1);
    let (_, regular) =
        run_noisy(&boxed, &SuctionParams { strict_variance_threshold: 0.0, ..SuctionParams::default() }, 0);
    assert_eq!(det.grasps, regular.grasps, "the fallback is the regular level exactly");
}

#[test]
fn a_suction_grasp_within_the_separation_of_a_better_one_is_dropped_and_zero_keeps_both() {
    // Two 40 x 40 mm blocks 10 mm apart: one grasp each, their centres about 50 mm apart.
    let block = |x: f32| {
        (SharedShape::cuboid(0.02, 0.02, 0.02), Pose::from_parts(Vector::new(x, 0.0, 0.02), Rotation::IDENTITY))
    };
    let ((a, pa), (b, pb)) = (block(-0.025), block(0.025));
    let scene = Scene::new().with_floor().with(1, a, pa).with(2, b, pb);
    let all = run(&scene, &SuctionParams { min_separation: 0.0, ..SuctionParams::default() }).1;
    assert_eq!(all.grasps.len(), 2, "{:?}", all.grasps);
    let d = |a: [f64; 3], b: [f64; 3]| (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt();
    let gap = d(all.grasps[0].position, all.grasps[1].position);
    // Just under the gap: both stay; just over it: the better one alone, with rank 1.
    let below = run(&scene, &SuctionParams { min_separation: gap - 0.001, ..SuctionParams::default() }).1;
    assert_eq!(below.grasps.len(), 2);
    let above = run(&scene, &SuctionParams { min_separation: gap + 0.001, ..SuctionParams::default() }).1;
    assert_eq!(above.grasps.len(), 1, "{:?}", above.grasps);
    assert_eq!(above.grasps[0].position, all.grasps[0].position);
    assert_eq!(above.grasps[0].rank, 1);
}

/// `depth` as a real sensor of the figures gives it: Gaussian noise of `sigma` (m) on every
/// reading, a share `dropout` of readings lost at random, then quantised to whole millimetres (a
/// 16-bit mm PNG).
fn real_sensor(depth: &DepthMap, sigma: f32, dropout: f64, seed: u64) -> DepthMap {
    use rand::{Rng, SeedableRng};
    use rand_distr::{Distribution, Normal};
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let noise = Normal::new(0.0f32, sigma).unwrap();
    let data = depth
        .data()
        .iter()
        .map(|&z| {
            let lost = rng.random_bool(dropout);
            let z = z + noise.sample(&mut rng);
            if lost || z.is_nan() {
                f32::NAN
            } else {
                (z * 1000.0).round() / 1000.0
            }
        })
        .collect();
    DepthMap::new(depth.width(), depth.height(), data).unwrap()
}

/// Pixels of the box top (instance 1) with a reading, 3 px in from its edges (the edges are steps),
/// counted per region label of `det`.
fn top_pixels_per_region(
    r: &Rendering,
    depth: &DepthMap,
    det: &SuctionDetection,
) -> std::collections::BTreeMap<u32, usize> {
    let w = depth.width();
    let mut counts = std::collections::BTreeMap::<u32, usize>::new();
    for v in 3..depth.height() - 3 {
        for u in 3..w - 3 {
            let i = v * w + u;
            let inner = [(-3, 0), (3, 0), (0, -3), (0, 3)].iter().all(|&(du, dv)| {
                let (uu, vv) = (u.wrapping_add_signed(du), v.wrapping_add_signed(dv));
                r.instance[vv * w + uu] == 1
            });
            if inner && !depth.data()[i].is_nan() {
                *counts.entry(det.regions[i]).or_default() += 1;
            }
        }
    }
    counts
}

#[test]
fn a_40_by_100_mm_box_top_under_1_mm_noise_and_5_percent_dropouts_is_one_flat_region() {
    // Issue 23 item 3: a box top at 0.8 m from the camera, seen through 1 mm RMS noise (a D435
    // has about 2.4 mm at that range), 5 % dropouts and mm quantisation, with the objects given and
    // with no workspace at all (where the floor is one large flat region too). Before the noise
    // floor (suction/noise.rs) 199 of the top's 1577 inner pixels were in any region and no grasp
    // lay on it. Now the top is one region, not shrunk by the noise: as large as without noise,
    // where the plane fits' windows already keep it 5-10 mm off the edges. With the defaults
    // (two flatness levels) as at the regular level alone: before strict regions had to span a
    // variance window, seed 1 found the top as one strict speck of 11 pixels, and without a
    // workspace 145-165 specks on the floor ranked before the top on the other seeds.
    let k = intrinsics();
    let height = 0.05;
    let camera = Camera::looking_down(k, 0.8 + height);
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.10, height], 0.0);
    let r = render(&scene, &camera);
    let defaults = SuctionParams::default();
    let one_level = SuctionParams { strict_variance_threshold: 0.0, ..SuctionParams::default() };
    let floor = 0.8 + height;
    let objects_of = |depth: &DepthMap| {
        let data = depth.data().iter().map(|&z| !z.is_nan() && z < floor - 0.01).collect();
        Mask::new(depth.width(), depth.height(), data).unwrap()
    };
    let clean = detect(&r.depth, &k, Some(&objects_of(&r.depth)), &one_level).unwrap();
    let (_, clean_region) = largest_region(&top_pixels_per_region(&r, &r.depth, &clean)).unwrap();
    for seed in 0..4 {
        let depth = real_sensor(&r.depth, 0.001, 0.05, seed);
        let objects = objects_of(&depth);
        for (what, workspace) in [("objects given", Some(&objects)), ("no workspace", None)] {
            for (levels, params) in [("defaults", &defaults), ("regular level alone", &one_level)] {
                let det = detect(&depth, &k, workspace, params).unwrap();
                let what = format!("seed {seed}, {what}, {levels}");
                one_flat_region_on_the_top(&r, &depth, &det, clean_region, &what);
                if workspace.is_some() {
                    let first = det.grasps.first().map(|g| r.instance[pixel_index(g, 640)]);
                    assert_eq!(first, Some(1), "{what}: the best grasp is not on the top: {:?}", det.grasps);
                }
            }
        }
    }
}

/// Asserts the box top (instance 1) of `r` is one flat region of `det`: at least 80 % of
/// `clean_region` pixels (the noise widens the band along the edges where the windows see the step:
/// on 2026-12-22 84-95 % over these seeds, 958-1072 of 1134 pixels, the noise found as 1.04-1.10 mm
/// against 1.04, i.e. 1 mm and the mm rounding's 0.29), other regions holding under 5 % of the top,
/// and a grasp on it.
fn one_flat_region_on_the_top(
    r: &Rendering,
    depth: &DepthMap,
    det: &SuctionDetection,
    clean_region: usize,
    what: &str,
) {
    let counts = top_pixels_per_region(r, depth, det);
    let (label, most) = largest_region(&counts).expect("the top is in some region");
    assert!(
        most as f64 >= 0.8 * clean_region as f64,
        "{what}: the top's region holds {most} pixels, {clean_region} without noise: {counts:?}"
    );
    let top: usize = counts.values().sum();
    let others = counts.iter().filter(|(l, _)| **l != 0 && **l != label).map(|(_, n)| n).sum::<usize>();
    assert!(others * 20 < top, "{what}: other regions on the top: {counts:?}");
    let on_region = det.grasps.iter().any(|g| r.instance[pixel_index(g, 640)] == 1 && g.region == label);
    assert!(on_region, "{what}: no grasp on the top's region: {:?}", det.grasps);
}

/// The label holding the most pixels of `counts` (label 0, no region, aside) and its count.
fn largest_region(counts: &std::collections::BTreeMap<u32, usize>) -> Option<(u32, usize)> {
    counts.iter().filter(|(l, _)| **l != 0).max_by_key(|(_, n)| **n).map(|(l, n)| (*l, *n))
}
