//! `--bin auto`: the tote found in a frame (src/depth/tote.rs) on rendered totes with sloped walls
//! whose answer is known, on a frame without walls, and on the real ARC frames when
//! `../shared/data` is present.

use std::path::Path;
use std::process::Command;

use grasptune::depth::{find_tote, DepthMap, Intrinsics, Mask, ToteFinder, Workspace, BASE_HEIGHT, RIM_REACH};
use grasptune::sim::{render, Camera, Scene};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;

const ENV: u32 = 0;

/// A tote with walls leaning outward by `slope_deg`: inner floor `2 ix x 2 iy`, walls `height` tall
/// (measured vertically) and `t` thick, on a table slab whose top is the floor (z = 0), as the
/// simulated cell's bin but sloped. Returns the scene and the walls' inner planes as
/// (inward normal, offset) in the world frame.
fn sloped_tote(ix: f32, iy: f32, height: f32, t: f32, slope_deg: f32) -> (Scene, Vec<([f32; 3], f32)>) {
    let a = slope_deg.to_radians();
    let (sa, ca) = (a.sin(), a.cos());
    let slant = height / ca;
    // Long enough to close the corners at the top, where the walls are farthest apart.
    let reach = height * a.tan() + t;
    let mut scene = Scene::new().with(ENV, SharedShape::cuboid(2.0, 2.0, 0.1), Pose::translation(0.0, 0.0, -0.1));
    let mut planes = Vec::new();
    // (outward direction in the floor plane, inner half-size along it, half-length of the wall)
    for (dir, inner, half_len) in [
        ([1.0f32, 0.0], ix, iy + reach),
        ([-1.0, 0.0], ix, iy + reach),
        ([0.0, 1.0], iy, ix + reach),
        ([0.0, -1.0], iy, ix + reach),
    ] {
        let out = Vector::new(dir[0], dir[1], 0.0);
        // The wall's up direction leans outward; its thickness direction is perpendicular to it.
        let up = Vector::new(dir[0] * sa, dir[1] * sa, ca);
        let across = Vector::new(dir[0] * ca, dir[1] * ca, -sa);
        let along = up.cross(across);
        let rotation = Rotation::from_mat3(&parry3d::math::Mat3::from_cols(across, along, up));
        let centre = out * inner + up * (slant / 2.0) + across * (t / 2.0);
        scene =
            scene.with(ENV, SharedShape::cuboid(t / 2.0, half_len, slant / 2.0), Pose::from_parts(centre, rotation));
        // Inner face: through (inner * out) with normal -across (pointing inside).
        let n = -across;
        planes.push(([n.x, n.y, n.z], -n.dot(out * inner)));
    }
    (scene, planes)
}

fn intrinsics() -> Intrinsics {
    Intrinsics::new(320, 240, 285.0, 285.0, 159.5, 119.5).unwrap()
}

/// The boxes inside the tote: ids 1.., one 2 cm from a wall.
fn with_boxes(scene: Scene) -> Scene {
    scene
        .with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.05], 20.0)
        .with_box_on_floor(2, [-0.11, 0.06], [0.06, 0.05, 0.03], -10.0)
        .with_box_on_floor(3, [0.15, -0.09], [0.06, 0.06, 0.04], 0.0)
}

/// Checks the auto mask of a rendering against the truth: no environment pixel (floor, walls, rim,
/// the table outside) is in it, nothing outside the objects is, and every object pixel more than
/// `margin + 3 mm` above the floor is, but those the tote's base band leaves out (within
/// `RIM_REACH` of a wall `planes`, lower than `BASE_HEIGHT`; the boxes are far below the rim
/// band). Returns (mask pixels, object pixels, missed object pixels).
fn check_against_truth(
    scene: &Scene,
    camera: &Camera,
    ws: &Workspace,
    margin: f32,
    planes: &[([f32; 3], f32)],
) -> (usize, usize, usize) {
    let r = render(scene, camera);
    let k = camera.intrinsics;
    let mask = ws.object_mask(&r.depth, &k).unwrap();
    let (mut objects, mut missed) = (0, 0);
    for v in 0..k.height {
        for u in 0..k.width {
            let i = v * k.width + u;
            let id = r.instance[i];
            if mask.at(u, v) {
                assert!(id != ENV && id != u32::MAX, "({u}, {v}) is in the mask but is environment");
            }
            if id == ENV || id == u32::MAX {
                continue;
            }
            let z = r.depth.at(u, v) as f64;
            let p = k.deproject(u as f64, v as f64, z);
            let w = camera.camera_to_world(Vector::new(p[0] as f32, p[1] as f32, p[2] as f32));
            let in_base_band = (w.z as f64) < BASE_HEIGHT + 0.003
                && planes.iter().any(|(n, d)| ((dot(*n, w) + d) as f64) < RIM_REACH + 0.003);
            if w.z > margin + 0.003 && !in_base_band {
                objects += 1;
                if !mask.at(u, v) {
                    missed += 1;
                }
            }
        }
    }
    (mask.count(), objects, missed)
}

#[test]
fn a_sloped_tote_seen_from_above_is_removed_and_the_boxes_kept() {
    let (env, planes) = sloped_tote(0.2, 0.15, 0.15, 0.01, 20.0);
    let scene = with_boxes(env);
    let camera = Camera::looking_down(intrinsics(), 0.8);
    let ws = Workspace { tote: Some(ToteFinder::default()), ..Default::default() };
    let (mask, objects, missed) = check_against_truth(&scene, &camera, &ws, 0.01, &planes);
    eprintln!("downward camera: mask {mask} px, objects {objects} px, missed {missed}");
    assert!(objects > 1000, "{objects}");
    assert_eq!(missed, 0, "every object pixel above the margin is kept");
    // The walls found are the rendered ones: in the camera frame, compare each with the truth.
    let r = render(&scene, &camera);
    let tote = ws.tote(&r.depth, &camera.intrinsics).unwrap().unwrap();
    assert_eq!(tote.walls.len(), 4, "{:?}", tote.walls);
    for wall in &tote.walls {
        let n_world =
            camera.pose.rotation * Vector::new(wall.normal[0] as f32, wall.normal[1] as f32, wall.normal[2] as f32);
        let (n, _) = planes.iter().max_by(|a, b| dot(a.0, n_world).total_cmp(&dot(b.0, n_world))).unwrap();
        let angle = dot(*n, n_world).clamp(-1.0, 1.0).acos().to_degrees();
        assert!(angle < 2.0, "wall normal {angle} deg off the truth: {wall:?}");
        assert!((wall.height - 0.15).abs() < 0.015, "{wall:?}");
    }
}

fn dot(a: [f32; 3], b: Vector) -> f32 {
    a[0] * b.x + a[1] * b.y + a[2] * b.z
}

#[test]
fn a_sloped_tote_seen_by_a_tilted_camera_is_removed_and_the_boxes_kept() {
    let (env, planes) = sloped_tote(0.2, 0.15, 0.15, 0.01, 15.0);
    let scene = with_boxes(env);
    for (tilt, az) in [(25.0f32, 0.0f32), (35.0, -90.0)] {
        let (t, a) = (tilt.to_radians(), az.to_radians());
        let dist = 0.75;
        let eye = [dist * t.sin() * a.cos(), dist * t.sin() * a.sin(), dist * t.cos()];
        let camera = Camera::looking_at(intrinsics(), eye, [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        let ws = Workspace { tote: Some(ToteFinder::default()), ..Default::default() };
        let (mask, objects, missed) = check_against_truth(&scene, &camera, &ws, 0.01, &planes);
        eprintln!("tilt {tilt} deg: mask {mask} px, objects {objects} px, missed {missed}");
        assert!(objects > 500, "{objects}");
        // The boxes' side faces meet the walls' planes' margins nowhere, but a tilted view sees
        // pixels where a box's edge mixes with the floor: allow 1% of the object pixels.
        assert!(missed * 100 <= objects, "tilt {tilt}: missed {missed} of {objects}");
    }
}

#[test]
fn a_plane_beyond_a_wall_reaching_above_the_rim_does_not_stand_for_that_wall() {
    // A board 10 cm beyond the +x wall, reaching 20 cm above the tote's rim (another tote, a
    // machine's side): in view it holds more points than that wall's inner face, so it is the first
    // plane found on that side. All walls of one tote end at its rim: the board is not one of them,
    // and the wall's inner face, found next, is. Were the board kept as the wall, the inner face
    // would lie inside the tote and in the mask (on the ARC parallel-jaw view 0 without its empty
    // frame, a strip along each side wall).
    let (env, planes) = sloped_tote(0.2, 0.15, 0.12, 0.01, 15.0);
    let beyond = 0.2 + 0.12 * 15f32.to_radians().tan() + 0.01 + 0.10;
    let board = (SharedShape::cuboid(0.01, 0.4, 0.16), Pose::translation(beyond + 0.01, 0.0, 0.16));
    let scene = with_boxes(env.with(ENV, board.0, board.1));
    let camera = Camera::looking_down(intrinsics(), 0.8);
    let ws = Workspace { tote: Some(ToteFinder::default()), ..Default::default() };
    let (_, objects, missed) = check_against_truth(&scene, &camera, &ws, 0.01, &planes);
    assert_eq!(missed, 0, "of {objects}");
    let r = render(&scene, &camera);
    let tote = ws.tote(&r.depth, &camera.intrinsics).unwrap().unwrap();
    assert_eq!(tote.walls.len(), 4, "{:?}", tote.walls);
    for wall in &tote.walls {
        assert!((wall.height - 0.12).abs() < 0.015, "{wall:?}");
    }
}

#[test]
fn the_empty_bin_frame_is_where_the_tote_is_fitted() {
    // Boxes as tall as the walls would pass for walls in the pile frame; fitted to the empty-bin
    // frame (the background), the tote is the same as without them.
    let (env, planes) = sloped_tote(0.2, 0.15, 0.12, 0.01, 20.0);
    let camera = Camera::looking_down(intrinsics(), 0.8);
    let empty = render(&env, &camera).depth;
    let scene = env.clone().with_box_on_floor(1, [0.0, 0.0], [0.10, 0.08, 0.11], 0.0);
    let ws = Workspace {
        tote: Some(ToteFinder::default()),
        background: Some(empty.clone()),
        background_threshold: 0.005,
        ..Default::default()
    };
    let (_, objects, missed) = check_against_truth(&scene, &camera, &ws, 0.01, &planes);
    assert_eq!(missed, 0, "of {objects}");
    let k = camera.intrinsics;
    // The walls found in the empty frame, refitted to the frame, stay where they are (the box stands
    // 11 cm and more from them).
    let a = ws.tote(&render(&scene, &camera).depth, &k).unwrap().unwrap();
    let b = find_tote(&empty, &k, &Mask::filled(k.width, k.height, true), &ToteFinder::default()).unwrap();
    assert_eq!((a.floor, a.walls.len()), (b.floor, b.walls.len()));
    for (wa, wb) in a.walls.iter().zip(&b.walls) {
        let cos: f64 = (0..3).map(|i| wa.normal[i] * wb.normal[i]).sum();
        assert!(cos > 0.9998 && (wa.offset - wb.offset).abs() < 0.002, "{wa:?} vs {wb:?}");
    }
}

#[test]
fn the_empty_bin_tote_found_once_gives_what_finding_it_per_frame_gives() {
    // A batch or a dataset finds the empty bin's tote once (`with_background_tote`); each frame's
    // mask and tote must be what finding it again for that frame gives, and frames of another
    // camera must not use it.
    let (env, _) = sloped_tote(0.2, 0.15, 0.12, 0.01, 20.0);
    let camera = Camera::looking_down(intrinsics(), 0.8);
    let empty = render(&env, &camera).depth;
    let per_frame = Workspace {
        tote: Some(ToteFinder::default()),
        background: Some(empty.clone()),
        background_threshold: 0.005,
        ..Default::default()
    };
    let k = camera.intrinsics;
    let once = per_frame.clone().with_background_tote(&k).unwrap();
    assert!(once.background_tote.is_some());
    for (i, size) in [[0.10, 0.08, 0.11], [0.05, 0.05, 0.03]].into_iter().enumerate() {
        let frame = render(&env.clone().with_box_on_floor(1, [0.02 * i as f32, 0.0], size, 0.3), &camera).depth;
        assert_eq!(once.tote(&frame, &k).unwrap(), per_frame.tote(&frame, &k).unwrap());
        assert_eq!(once.object_mask(&frame, &k).unwrap(), per_frame.object_mask(&frame, &k).unwrap());
    }
    // Another camera (a shifted principal point): the stored tote is not used.
    let other = Intrinsics { cx: k.cx + 7.0, ..k };
    let frame = render(&env, &camera).depth;
    assert_eq!(once.tote(&frame, &other).unwrap(), per_frame.tote(&frame, &other).unwrap());
    // Without a background there is nothing to store.
    let no_background = Workspace { background: None, ..per_frame };
    assert_eq!(no_background.with_background_tote(&k).unwrap().background_tote, None);
}

#[test]
fn a_frame_without_walls_is_an_error_naming_the_flag() {
    let camera = Camera::looking_down(intrinsics(), 0.8);
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.08, 0.06, 0.02], 0.0);
    let depth = render(&scene, &camera).depth;
    let ws = Workspace { tote: Some(ToteFinder::default()), ..Default::default() };
    let e = ws.object_mask(&depth, &camera.intrinsics).unwrap_err().to_string();
    assert!(e.contains("workspace.bin") && e.contains("no tote wall") && !e.contains('\n'), "{e}");

    // Through the CLI: the error names the flag, one line, exit code of a usage error, no panic.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("floor.png");
    grasptune::depth::write_depth_png16(&d, &depth, 0.001).unwrap();
    let zeros = dir.path().join("zeros.png");
    grasptune::depth::write_depth_png16(&zeros, &DepthMap::filled(320, 240, 0.0).unwrap(), 0.001).unwrap();
    let nan_bg = dir.path().join("nan.png");
    grasptune::depth::write_depth_png16(&nan_bg, &DepthMap::filled(320, 240, f32::NAN).unwrap(), 0.001).unwrap();
    let k = ["--fx", "285", "--fy", "285", "--cx", "159.5", "--cy", "119.5"];
    let run = |extra: &[&str], depth: &Path| {
        let out = Command::new(env!("CARGO_BIN_EXE_grasptune"))
            .args(["detect", "--hand", "suction", "--bin", "auto"])
            .arg("--depth")
            .arg(depth)
            .args(k)
            .args(extra)
            .output()
            .unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).trim().to_string())
    };
    let nan_path = nan_bg.to_str().unwrap().to_string();
    for (extra, depth, what) in [
        (&[][..], &d, "no tote wall"),
        (&[][..], &zeros, "too few"),
        (&["--background", nan_path.as_str()][..], &d, "too few"),
        (&["--bin-margin", "5"][..], &d, "--bin-margin"),
        (&["--bin-margin", "NaN"][..], &d, "--bin-margin"),
        (&["--bin-margin=-0.01"][..], &d, "--bin-margin"),
    ] {
        let (code, err) = run(extra, depth);
        assert!(code.is_some_and(|c| c != 0 && c != 101), "{extra:?}: {code:?} {err}");
        assert!(err.contains(what) && err.lines().count() == 1, "{extra:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
}

// ---------------------------------------------------------------------------------------------------
// Real frames.

fn arc() -> Option<std::path::PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/arc-robot-vision");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("SKIPPED: {} is absent: real-frame --bin auto tests not run", dir.display());
        None
    }
}

/// The tote's inside in each real view's image, drawn by hand from its overlay: below the far
/// wall's top (its rim and handle pockets), between the side walls' inner edges, to the image's
/// bottom (the near wall is out of view).
const SUCTION_TOTE: [(f64, f64); 4] = [(165.0, 60.0), (470.0, 60.0), (600.0, 479.0), (40.0, 479.0)];
const PARALLEL_JAW_TOTE: [[(f64, f64); 4]; 2] = [
    [(165.0, 50.0), (435.0, 50.0), (525.0, 479.0), (125.0, 479.0)],
    [(175.0, 60.0), (465.0, 60.0), (615.0, 479.0), (35.0, 479.0)],
];

#[test]
fn the_real_suction_frame_top5_lie_inside_the_tote() {
    let Some(dir) = arc() else { return };
    let s = dir.join("suction");
    let (d, bg, k) =
        (s.join("test-image.depth.png"), s.join("test-background.depth.png"), s.join("test-camera-intrinsics.txt"));
    let grasps = detect_real("suction", &d, Some(&bg), &k, &[]);
    eprintln!("suction frame, --bin auto: top 5 {grasps:?}");
    assert_eq!(grasps.len(), 5, "{grasps:?}");
    for g in &grasps {
        assert!(in_polygon(&SUCTION_TOTE, *g), "{g:?} lies outside the tote: {grasps:?}");
    }
}

#[test]
fn the_real_parallel_jaw_views_top5_lie_inside_the_tote() {
    let Some(dir) = arc() else { return };
    let p = dir.join("parallel-jaw");
    for (n, tote) in PARALLEL_JAW_TOTE.iter().enumerate() {
        let f = |name: &str| p.join(format!("{name}-{n}.depth.png"));
        let (k, pose) = (p.join(format!("camera-{n}.intrinsics.txt")), p.join(format!("camera-{n}.pose.txt")));
        let pose_flag = ["--camera-pose", pose.to_str().unwrap()];
        for hand in ["two-finger", "suction"] {
            let grasps = detect_real(hand, &f("input"), Some(&f("background")), &k, &pose_flag);
            eprintln!("parallel-jaw view {n}, {hand}, --bin auto: top 5 {grasps:?}");
            if hand == "two-finger" {
                assert!(grasps.len() >= 3, "view {n}: {grasps:?}");
            }
            for g in &grasps {
                assert!(in_polygon(tote, *g), "view {n}, {hand}: {g:?} lies outside the tote: {grasps:?}");
            }
        }
    }
}

#[test]
fn without_their_empty_frames_the_real_parallel_jaw_views_keep_the_side_walls_out() {
    // Without the empty-bin frame the tote is found in the pile frame alone. On both views the
    // first planes found beside the tote reach 7-15 cm above its rim (surfaces beyond it); taken for
    // the side walls, they left each side wall's inner face in the mask: of the mask's pixels, 67 %
    // (view 0) and 76 % (view 1) were the bin by the empty frame's account, and grasps landed on the
    // walls. The empty frames are the judges here: they are not given to `detect`.
    let Some(dir) = arc() else { return };
    let p = dir.join("parallel-jaw");
    let opts = grasptune::depth::ReadOptions { depth_scale: 0.0001, ..Default::default() };
    for n in 0..2 {
        let f = |name: &str| p.join(format!("{name}-{n}.depth.png"));
        let (depth, empty) = (
            grasptune::depth::read_depth(&f("input"), &opts).unwrap(),
            grasptune::depth::read_depth(&f("background"), &opts).unwrap(),
        );
        let k_path = p.join(format!("camera-{n}.intrinsics.txt"));
        let k = grasptune::depth::read_intrinsics(&k_path, Some((depth.width(), depth.height()))).unwrap();
        // The bin by the empty frame: a reading there, and the pile frame no nearer than 2 cm.
        let is_bin = |u: usize, v: usize| {
            let b = empty.at(u, v);
            !b.is_nan() && depth.at(u, v) > b - 0.02
        };
        let ws = Workspace { tote: Some(ToteFinder::default()), ..Default::default() };
        let mask = ws.object_mask(&depth, &k).unwrap();
        let bin_kept = (0..k.height)
            .flat_map(|v| (0..k.width).map(move |u| (u, v)))
            .filter(|&(u, v)| mask.at(u, v) && is_bin(u, v))
            .count();
        // On 2026-12-24 (the change that chose walls by the rim height): 30 % and 20 %, mostly object edges mixed with the
        // floor behind them and where the tote moved between the two frames.
        let share = bin_kept as f64 / mask.count() as f64;
        assert!(share < 0.4, "view {n}: {:.0} % of the mask is the bin", 100.0 * share);
        let pose = p.join(format!("camera-{n}.pose.txt"));
        let flags = ["--camera-pose", pose.to_str().unwrap()];
        let grasps = detect_real("two-finger", &f("input"), None, &k_path, &flags);
        assert!(grasps.len() >= 3, "view {n}: {grasps:?}");
        // A two-finger grasp's centre may fall in a gap of its object: some pixel within 3 px of it
        // must be off the bin.
        let on_an_object = |(u, v): (f64, f64)| {
            let (u, v) = (u.round() as i64, v.round() as i64);
            (-3..=3).flat_map(|dv| (-3..=3).map(move |du| (u + du, v + dv))).any(|(u, v)| {
                u >= 0 && v >= 0 && (u as usize) < k.width && (v as usize) < k.height && !is_bin(u as usize, v as usize)
            })
        };
        for &g in &grasps {
            assert!(on_an_object(g), "view {n}: {g:?} is on the bin: {grasps:?}");
        }
    }
}

/// `detect --bin auto` on a real frame (depth, background if any, intrinsics): the grasps' pixels.
fn detect_real(
    hand: &str,
    depth: &Path,
    background: Option<&Path>,
    intrinsics: &Path,
    flags: &[&str],
) -> Vec<(f64, f64)> {
    let background: Vec<&std::ffi::OsStr> =
        background.map(|b| vec!["--background".as_ref(), b.as_os_str()]).unwrap_or_default();
    let out = Command::new(env!("CARGO_BIN_EXE_grasptune"))
        .args(["detect", "--hand", hand, "--depth-scale", "0.0001", "--top", "5", "--bin", "auto"])
        .arg("--depth")
        .arg(depth)
        .args(background)
        .arg("--intrinsics")
        .arg(intrinsics)
        .args(flags)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    json["grasps"].as_array().unwrap().iter().map(|g| (g["u"].as_f64().unwrap(), g["v"].as_f64().unwrap())).collect()
}

/// Whether (u, v) lies inside the convex polygon `poly` (corners in order).
fn in_polygon(poly: &[(f64, f64)], (u, v): (f64, f64)) -> bool {
    let next = poly.iter().cycle().skip(1);
    let crosses: Vec<f64> =
        poly.iter().zip(next).map(|(a, b)| (b.0 - a.0) * (v - a.1) - (b.1 - a.1) * (u - a.0)).collect();
    crosses.iter().all(|&c| c >= 0.0) || crosses.iter().all(|&c| c <= 0.0)
}
