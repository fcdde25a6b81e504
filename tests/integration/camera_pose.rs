//! Camera poses (`detect --camera-pose`, tilted cells): the pose files, the gravity-aligned view
//! against a slow reference, closed-form tilted scenes (a box and a cylinder seen from 20-40
//! degrees off vertical), the CLI, and the ARC parallel-jaw frames with their own poses.

use std::path::Path;
use std::process::Command;

use grasptune::depth::{DepthMap, Intrinsics, Mask};
use grasptune::grasp::SuctionGrasp;
use grasptune::gravity::view::{AlignedView, NO_SOURCE};
use grasptune::gravity::{detect_suction, detect_two_finger, mapping};
use grasptune::pose::PoseDesc;
use grasptune::sim::{render, Camera, Scene};
use grasptune::suction::SuctionParams;
use grasptune::two_finger::TwoFingerParams;
use proptest::prelude::*;

fn intrinsics() -> Intrinsics {
    Intrinsics::new(320, 240, 300.0, 300.0, 159.5, 119.5).unwrap()
}

/// A camera `tilt_deg` off vertical, `dist` metres from `target`, on the side of azimuth `az_deg`.
fn tilted_camera(tilt_deg: f32, az_deg: f32, dist: f32, target: [f32; 3]) -> Camera {
    let (t, a) = (tilt_deg.to_radians(), az_deg.to_radians());
    let eye = [target[0] + dist * t.sin() * a.cos(), target[1] + dist * t.sin() * a.sin(), target[2] + dist * t.cos()];
    Camera::looking_at(intrinsics(), eye, target, [0.0, 0.0, 1.0])
}

fn pose_of(cam: &Camera) -> PoseDesc {
    PoseDesc::from_pose(&cam.pose)
}

/// The objects (truth ids, not the floor) of a clean rendering.
fn render_objects(scene: &Scene, cam: &Camera) -> (DepthMap, Mask) {
    let r = render(scene, cam);
    let k = cam.intrinsics;
    let m = Mask::new(k.width, k.height, r.instance.iter().map(|&i| i != 0 && i != u32::MAX).collect()).unwrap();
    (r.depth, m)
}

fn angle_deg(a: [f64; 3], b: [f64; 3]) -> f64 {
    let dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let n = (a.iter().map(|x| x * x).sum::<f64>() * b.iter().map(|x| x * x).sum::<f64>()).sqrt();
    (dot / n).clamp(-1.0, 1.0).acos().to_degrees()
}

const DOWN: [f64; 3] = [0.0, 0.0, -1.0];

/// `d` (camera frame) turned into the world with the pose, independently of the library's mapping.
fn to_world(cam: &Camera, d: [f64; 3]) -> [f64; 3] {
    let v = cam.pose.rotation * parry3d::math::Vector::new(d[0] as f32, d[1] as f32, d[2] as f32);
    [v.x as f64, v.y as f64, v.z as f64]
}

#[test]
fn a_box_seen_from_20_to_40_degrees_is_gripped_and_sucked_from_above_at_its_true_place() {
    // 40 x 100 mm, 40 mm tall, long side along world y.
    let (h, size) = (0.04f32, [0.04f32, 0.10, 0.04]);
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], size, 0.0);
    // The camera on the side of a box end (the closing line, world x, runs across the view
    // direction): the side facing away from a tilted camera is hidden, and its shadow in the
    // gravity-aligned view is a real gap, never filled; at -100 degrees its 4 mm are bridged.
    for (tilt, az) in [(20.0, -90.0), (30.0, 90.0), (40.0, -90.0), (30.0, -100.0)] {
        let cam = tilted_camera(tilt, az, 0.7, [0.0, 0.0, h]);
        let (depth, objects) = render_objects(&scene, &cam);
        let k = cam.intrinsics;
        let pose = pose_of(&cam);

        let tf = detect_two_finger(&depth, &k, Some(&objects), &TwoFingerParams::default(), Some(&pose)).unwrap();
        let g = tf.grasps.first().unwrap_or_else(|| panic!("tilt {tilt} az {az}: no two-finger grasp"));
        let (aw, cw, pw) = (g.approach_world.unwrap(), g.closing_world.unwrap(), g.position_world.unwrap());
        assert!(angle_deg(aw, DOWN) < 3.0, "tilt {tilt}: approach {aw:?}");
        // The camera-frame fields the judge executes say the same, turned with the pose.
        assert!(angle_deg(to_world(&cam, g.approach.unwrap()), DOWN) < 3.0, "{g:?}");
        assert!(angle_deg(to_world(&cam, g.closing.unwrap()), cw) < 0.5, "{g:?}");
        // Across the 40 mm side (world x), centred on the box's axis, the tips below its top.
        // (within the estimator's 15 degree angle step: the view's x is the camera's laid flat)
        assert!(cw[0].abs() > 15f64.to_radians().cos(), "tilt {tilt} az {az}: closing {cw:?}");
        assert!(pw[0].abs() < 0.002, "tilt {tilt} az {az}: centre x {pw:?}");
        assert!(pw[1].abs() < 0.05 && pw[2] > 0.0 && pw[2] < f64::from(h), "{pw:?}");
        // Never narrower than the box; wider by what the 2.3 mm pixels and the hidden side's
        // bridged shadow add (an edge across a hole assumes the object fills it: the safe side).
        assert!(g.object_width > 0.038 && g.object_width < 0.05, "{g:?}");
        // u, v is where the position is seen in the original image.
        let [u, v] = k.project(g.position);
        assert!((u - g.u).abs() < 1e-6 && (v - g.v).abs() < 1e-6);

        let sc = detect_suction(&depth, &k, Some(&objects), &SuctionParams::default(), Some(&pose)).unwrap();
        let s = sc.grasps.first().unwrap_or_else(|| panic!("tilt {tilt} az {az}: no suction grasp"));
        let (aw, pw) = (s.approach_world.unwrap(), s.position_world.unwrap());
        assert!(angle_deg(aw, DOWN) < 3.0, "tilt {tilt}: suction approach {aw:?}");
        assert!(angle_deg(to_world(&cam, s.approach), DOWN) < 3.0, "{s:?}");
        assert!((pw[2] - f64::from(h)).abs() < 0.002, "tilt {tilt} az {az}: on the top face {pw:?}");
        assert!(pw[0].abs() < 0.02 - 0.005 && pw[1].abs() < 0.05 - 0.005, "inside the top face {pw:?}");
        assert_eq!(sc.regions.len(), k.width * k.height, "regions are the original image's");
    }
}

#[test]
fn a_lying_cylinder_seen_tilted_is_gripped_across_its_axis_from_above() {
    let (r, len) = (0.02f32, 0.12f32);
    let scene = Scene::new().with_floor().with_lying_cylinder(1, [0.0, 0.0], r, len, 0.0);
    // Seen along its axis (see the box test for why), the cylinder's flanks are in view.
    for (tilt, az) in [(20.0, 90.0), (30.0, -90.0), (40.0, -85.0)] {
        let cam = tilted_camera(tilt, az, 0.7, [0.0, 0.0, r]);
        let (depth, objects) = render_objects(&scene, &cam);
        let pose = pose_of(&cam);
        let tf = detect_two_finger(&depth, &cam.intrinsics, Some(&objects), &TwoFingerParams::default(), Some(&pose))
            .unwrap();
        let g = tf.grasps.first().unwrap_or_else(|| panic!("tilt {tilt} az {az}: no grasp"));
        let (aw, cw, pw) = (g.approach_world.unwrap(), g.closing_world.unwrap(), g.position_world.unwrap());
        assert!(angle_deg(aw, DOWN) < 3.0, "tilt {tilt}: approach {aw:?}");
        assert!(cw[0].abs() > 0.99, "across the axis (world y): closing {cw:?}");
        assert!(pw[0].abs() < 0.002, "tilt {tilt} az {az}: centred on the axis {pw:?}");
        assert!(pw[1].abs() < f64::from(len) / 2.0 && pw[2] > 0.0 && pw[2] < f64::from(2.0 * r), "{pw:?}");
    }
}

#[test]
fn a_straight_down_pose_finds_what_the_paper_camera_finds() {
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.10, 0.04], 0.0);
    let cam = Camera::looking_down(intrinsics(), 0.7);
    let (depth, objects) = render_objects(&scene, &cam);
    let k = cam.intrinsics;
    let p = TwoFingerParams::default();
    let plain = detect_two_finger(&depth, &k, Some(&objects), &p, None).unwrap();
    let posed = detect_two_finger(&depth, &k, Some(&objects), &p, Some(&pose_of(&cam))).unwrap();
    assert!(plain.grasps[0].position_world.is_none(), "no pose, no world fields");
    let (a, b) = (&plain.grasps[0], &posed.grasps[0]);
    // Across the box (camera x) and in depth the same; along the box the grasp may slide (the
    // view's pixel grid is not the original's).
    assert!(
        (a.position[0] - b.position[0]).abs() < 0.002 && (a.position[2] - b.position[2]).abs() < 0.002,
        "{a:?} vs {b:?}"
    );
    assert!(b.position[1].abs() < 0.03 && (a.object_width - b.object_width).abs() < 0.005, "{b:?}");
    assert!(angle_deg(b.approach.unwrap(), [0.0, 0.0, 1.0]) < 0.1);
}

/// The slow reference: every reading lifted to the world and projected into the view's virtual
/// camera one by one; per pixel the nearest, by brute force.
fn reference_zbuffer(depth: &DepthMap, k: &Intrinsics, pose: &PoseDesc, view: &AlignedView) -> Vec<f32> {
    let vk = &view.intrinsics;
    let mut z = vec![f32::NAN; vk.width * vk.height];
    for v in 0..depth.height() {
        for u in 0..depth.width() {
            let d = depth.at(u, v);
            if d.is_nan() {
                continue;
            }
            let w = pose.transform_point(k.deproject(u as f64, v as f64, f64::from(d)));
            let q = view.virtual_to_world.inverse_transform_point(&nalgebra::Point3::from(w));
            if q.z < 0.01 {
                continue;
            }
            let [pu, pv] = vk.project([q.x, q.y, q.z]);
            let (pu, pv) = (pu.round(), pv.round());
            if pu < 0.0 || pv < 0.0 || pu >= vk.width as f64 || pv >= vk.height as f64 {
                continue;
            }
            let j = pv as usize * vk.width + pu as usize;
            if z[j].is_nan() || (q.z as f32) < z[j] {
                z[j] = q.z as f32;
            }
        }
    }
    z
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    #[test]
    fn the_view_is_the_brute_force_zbuffer_plus_only_bridged_gaps(
        tilt in 0.0f32..45.0, az in -180.0f32..180.0, seed in 0u64..1000,
    ) {
        // A few boxes on a floor, seen tilted at a small resolution.
        let mut scene = Scene::new().with_floor();
        let mut s = seed;
        let mut next = || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 33) as f32 / (1u64 << 31) as f32 };
        for id in 1..=3 {
            let xy = [next() * 0.2 - 0.1, next() * 0.2 - 0.1];
            scene = scene.with_box_on_floor(id, xy, [0.03 + next() * 0.04, 0.03 + next() * 0.06, 0.02 + next() * 0.04], next() * 90.0);
        }
        let k = Intrinsics::new(96, 72, 90.0, 90.0, 47.5, 35.5).unwrap();
        let (t, a) = (tilt.to_radians(), az.to_radians());
        let eye = [0.6 * t.sin() * a.cos(), 0.6 * t.sin() * a.sin(), 0.6 * t.cos()];
        let cam = Camera::looking_at(k, eye, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        let depth = render(&scene, &cam).depth;
        let pose = pose_of(&cam);
        let view = AlignedView::build(&depth, &k, None, &pose).unwrap();
        let reference = reference_zbuffer(&depth, &k, &pose, &view);
        let mut bridged = 0;
        for (j, (&got, &want)) in view.depth.data().iter().zip(&reference).enumerate() {
            if want.is_nan() {
                // Only a filled sampling gap may read where no point landed.
                if !got.is_nan() { bridged += 1; }
                prop_assert!(got.is_nan() || view.source[j] != NO_SOURCE);
            } else {
                prop_assert!((got - want).abs() <= 1e-5 * want, "pixel {}: {} vs {}", j, got, want);
            }
            // Every reading shows its source's point: its depth is that point's.
            if view.source[j] != NO_SOURCE && !want.is_nan() {
                let s = view.source[j] as usize;
                let p = pose.transform_point(k.deproject((s % 96) as f64, (s / 96) as f64, f64::from(depth.data()[s])));
                let q = view.virtual_to_world.inverse_transform_point(&nalgebra::Point3::from(p));
                prop_assert!((q.z as f32 - got).abs() <= 1e-5 * got);
            }
        }
        prop_assert_eq!(bridged, view.filled);
    }

    #[test]
    fn a_point_found_in_the_view_comes_back_to_its_original_pixel(
        tilt in 0.0f64..50.0, az in -180.0f64..180.0, u in 5usize..91, v in 5usize..67, z in 0.3f32..1.5,
    ) {
        let k = Intrinsics::new(96, 72, 90.0, 90.0, 47.5, 35.5).unwrap();
        let mut data = vec![f32::NAN; 96 * 72];
        data[v * 96 + u] = z;
        let depth = DepthMap::new(96, 72, data).unwrap();
        let cam = tilted_camera(tilt as f32, az as f32, 0.8, [0.0, 0.0, 0.0]);
        let pose = pose_of(&Camera { intrinsics: k, ..cam });
        let view = AlignedView::build(&depth, &k, None, &pose).unwrap();
        let j = view.source.iter().position(|&s| s != NO_SOURCE).expect("the one point is in the view");
        prop_assert_eq!(view.source[j] as usize, v * 96 + u);
        let vk = view.intrinsics;
        let p = vk.deproject((j % vk.width) as f64, (j / vk.width) as f64, f64::from(view.depth.data()[j]));
        let g = SuctionGrasp {
            rank: 1, u: 0.0, v: 0.0, position: p, score: 0.0, approach: [0.0, 0.0, 1.0], region: 1, area: 0.0,
            centroid_distance: 0.0, normal_variance: 0.0, approach_angle: 0.0, depth_below_top: 0.0,
            edge_distance: 0.0, position_world: None, approach_world: None,
        };
        let back = mapping::suction_back(&view, &k, &g).unwrap();
        // Within the half pixel the splat rounds to, scaled back to the original.
        prop_assert!((back.u - u as f64).abs() < 1.0 && (back.v - v as f64).abs() < 1.0, "{} {} vs {u} {v}", back.u, back.v);
        prop_assert!((back.position[2] - f64::from(z)).abs() < 0.01 * f64::from(z));
        prop_assert!(angle_deg(back.approach_world.unwrap(), DOWN) < 1e-6);
    }
}

#[test]
fn a_real_gap_is_not_filled_but_a_sampling_gap_is() {
    use grasptune::gravity::view::fill_sampling_gaps;
    // 5 x 1 view of an original 10 px wide: sources 0, -, 1 (neighbours: filled), then -, 9 (far apart).
    let mut z = vec![0.5, f32::NAN, 0.6, f32::NAN, 0.4];
    let mut src = vec![0, NO_SOURCE, 1, NO_SOURCE, 9];
    assert_eq!(fill_sampling_gaps(&mut z, &mut src, 5, 1, 10), 1);
    assert_eq!((z[1], src[1]), (0.5, 0), "the nearer end");
    assert!(z[3].is_nan() && src[3] == NO_SOURCE, "ends 8 original pixels apart: a real gap");
    // Three empty pixels in a run: longer than a resampling leaves.
    let mut z = vec![0.5, f32::NAN, f32::NAN, f32::NAN, 0.5];
    let mut src = vec![0, NO_SOURCE, NO_SOURCE, NO_SOURCE, 1];
    assert_eq!(fill_sampling_gaps(&mut z, &mut src, 5, 1, 10), 0);
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn pose_files_in_both_formats_read_the_same_and_bad_ones_are_refused_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
    // rot_x(180 + 30): down, tilted toward +y.
    let m = format!("1 0 0 0.1\n0 {:.9} {:.9} -0.3\n0 {:.9} {:.9} 0.7\n0 0 0 1\n", -c, s, -s, -c);
    let from_matrix = PoseDesc::load(&write(dir.path(), "m.pose.txt", &m)).unwrap();
    let [qx, qy, qz, qw] = from_matrix.rotation;
    let toml = format!("translation = [0.1, -0.3, 0.7]\nrotation = [{qx}, {qy}, {qz}, {qw}]\n");
    let json = format!("{{\"translation\": [0.1, -0.3, 0.7], \"rotation\": [{qx}, {qy}, {qz}, {qw}]}}");
    assert_eq!(PoseDesc::load(&write(dir.path(), "p.toml", &toml)).unwrap(), from_matrix);
    assert_eq!(PoseDesc::load(&write(dir.path(), "p.json", &json)).unwrap(), from_matrix);
    let back = from_matrix.to_matrix();
    assert!((back[1][2] - s).abs() < 1e-6 && (back[2][1] + s).abs() < 1e-6, "{back:?}");

    let bad = [
        ("nan.txt", m.replace("0.1", "nan"), "non-finite"),
        ("rows.txt", m.lines().take(3).collect::<Vec<_>>().join("\n"), "4 rows"),
        ("short.txt", m.replacen("1 0 0 0.1", "1 0 0", 1), "row 1"),
        ("mirror.txt", m.replacen("1 0 0 0.1", "-1 0 0 0.1", 1), "not a rotation"),
        ("scaled.txt", m.replacen("1 0 0 0.1", "1.05 0 0 0.1", 1), "not a rotation"),
        ("last.txt", m.replace("0 0 0 1", "0 0 1 1"), "last row"),
        ("q.toml", "translation = [0.0, 0.0, 1.0]\nrotation = [0.0, 0.0, 0.0, 1.2]\n".into(), "norm"),
        ("key.toml", format!("{toml}scale = 2\n"), "scale"),
        ("qnan.json", json.replace("0.7", "NaN"), "pose"),
        ("empty.toml", String::new(), "missing"),
    ];
    for (name, text, what) in bad {
        let e = PoseDesc::load(&write(dir.path(), name, &text)).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains(what) && !e.contains('\n'), "{name}: {e}");
    }
}

fn arc_dir() -> Option<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision/parallel-jaw");
    if dir.exists() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: {} is absent", dir.display());
        None
    }
}

#[test]
fn the_arc_parallel_jaw_poses_read_as_rotations_about_30_degrees_off_vertical() {
    let Some(dir) = arc_dir() else { return };
    for n in 0..2 {
        let pose = PoseDesc::load(&dir.join(format!("camera-{n}.pose.txt"))).unwrap();
        let axis = pose.transform_vector([0.0, 0.0, 1.0]);
        let tilt = angle_deg(axis, DOWN);
        assert!((20.0..50.0).contains(&tilt), "camera {n}: {tilt} deg off vertical");
    }
}

#[test]
fn the_arc_parallel_jaw_grasps_with_their_poses_approach_along_world_vertical() {
    let Some(dir) = arc_dir() else { return };
    let bin = env!("CARGO_BIN_EXE_grasptune");
    // The straight-down hand (no tilted fallback): every approach along gravity within 5 degrees.
    // With the default tilts (up to 30 degrees about the closing line where the body does not fit
    // straight down), every approach within 30 degrees of gravity, the closing line level.
    let straight = tempfile::tempdir().unwrap();
    let straight_config = straight.path().join("straight.toml");
    std::fs::write(&straight_config, "[two_finger]\nmax_tilt_deg = 0\n").unwrap();
    for (config, limit) in [(Some(straight_config.as_path()), 5.0), (None, 30.0 + 0.5)] {
        for n in 0..2 {
            let f = |name: &str| {
                dir.join(format!("{name}-{n}.{}", if name.starts_with("camera") { "txt" } else { "depth.png" }))
            };
            let out = Command::new(bin)
                .args(["detect", "--hand", "two-finger", "--depth-scale", "0.0001", "--top", "5"])
                .arg("--depth")
                .arg(f("input"))
                .arg("--background")
                .arg(f("background"))
                .arg("--intrinsics")
                .arg(dir.join(format!("camera-{n}.intrinsics.txt")))
                .arg("--camera-pose")
                .arg(dir.join(format!("camera-{n}.pose.txt")))
                .args(config.map(|c| vec![std::ffi::OsStr::new("--config"), c.as_os_str()]).unwrap_or_default())
                .output()
                .unwrap();
            assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
            let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let pose = PoseDesc::load(&dir.join(format!("camera-{n}.pose.txt"))).unwrap();
            let grasps = json["grasps"].as_array().unwrap();
            assert!(grasps.len() >= 3, "view {n}: a cluttered tote has graspable objects");
            for g in grasps {
                let v = |key: &str| -> [f64; 3] {
                    let a = g[key].as_array().unwrap_or_else(|| panic!("{key} missing: {g}"));
                    std::array::from_fn(|i| a[i].as_f64().unwrap())
                };
                // The camera-frame approach, turned with the pose file itself.
                let tilt = angle_deg(pose.transform_vector(v("approach")), DOWN);
                assert!(tilt < limit, "view {n}: approach {tilt} deg off world vertical: {g}");
                assert!(angle_deg(v("approach_world"), DOWN) < limit);
                let level = v("closing_world")[2].abs().asin().to_degrees();
                assert!(level < 5.0, "view {n}: closing line {level} deg off level: {g}");
                let (pw, p) = (v("position_world"), pose.transform_point(v("position")));
                assert!((0..3).all(|i| (pw[i] - p[i]).abs() < 1e-4), "{pw:?} vs {p:?}");
                let (u, vv) = (g["u"].as_f64().unwrap(), g["v"].as_f64().unwrap());
                assert!((0.0..640.0).contains(&u) && (0.0..480.0).contains(&vv), "{g}");
            }
        }
    }
}

#[test]
fn detect_without_a_pose_writes_no_world_field_and_a_bad_pose_is_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.10, 0.04], 0.0);
    let cam = tilted_camera(30.0, -90.0, 0.7, [0.0, 0.0, 0.04]);
    let depth = render(&scene, &cam).depth;
    let dpath = dir.path().join("d.png");
    grasptune::depth::write_depth_png16(&dpath, &depth, 0.0001).unwrap();
    let k = cam.intrinsics;
    let kpath = write(
        dir.path(),
        "k.json",
        &format!(
            r#"{{"width":{},"height":{},"fx":{},"fy":{},"cx":{},"cy":{}}}"#,
            k.width, k.height, k.fx, k.fy, k.cx, k.cy
        ),
    );
    let p = pose_of(&cam);
    let ppath = write(dir.path(), "pose.json", &serde_json::to_string(&p).unwrap());
    let run = |extra: &[&std::ffi::OsStr]| {
        Command::new(env!("CARGO_BIN_EXE_grasptune"))
            .args(["detect", "--hand", "suction", "--depth-scale", "0.0001", "--remove-floor", "0.005", "--top", "3"])
            .arg("--depth")
            .arg(&dpath)
            .arg("--intrinsics")
            .arg(&kpath)
            .args(extra)
            .output()
            .unwrap()
    };
    let plain = run(&[]);
    assert!(plain.status.success(), "{}", String::from_utf8_lossy(&plain.stderr));
    let text = String::from_utf8_lossy(&plain.stdout);
    assert!(!text.contains("_world"), "{text}");
    let posed = run(&["--camera-pose".as_ref(), ppath.as_os_str()]);
    assert!(posed.status.success(), "{}", String::from_utf8_lossy(&posed.stderr));
    let json: serde_json::Value = serde_json::from_slice(&posed.stdout).unwrap();
    let g = &json["grasps"][0];
    let aw: Vec<f64> = g["approach_world"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    assert!(angle_deg([aw[0], aw[1], aw[2]], DOWN) < 3.0, "{g}");
    let z = g["position_world"][2].as_f64().unwrap();
    assert!((z - 0.04).abs() < 0.003, "the box top: {g}");

    let bad = write(dir.path(), "bad.pose.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n");
    let out = run(&["--camera-pose".as_ref(), bad.as_os_str()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("bad.pose.txt") && err.contains("4 rows"), "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
}
