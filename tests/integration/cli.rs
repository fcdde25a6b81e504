//! The `grasptune` binary against the contract: JSON fields, output files, and bad input that must end
//! in one line on stderr, a non-zero exit, no panic and no output file.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use grasptune::depth::{write_depth_png16, DepthMap, Intrinsics};
use grasptune::sim::{render, Camera, Scene};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grasptune"))
}

fn run(args: &[&str]) -> Output {
    bin().args(args).output().expect("the binary runs")
}

/// A rendered 320x240 frame of a 40 x 100 x 40 mm box on a floor 0.8 m below the camera, written as
/// a millimetre PNG with a project-JSON intrinsics file.
fn box_frame(dir: &Path) -> (PathBuf, PathBuf) {
    let k = Intrinsics::new(320, 240, 300.0, 300.0, 159.5, 119.5).unwrap();
    let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.1, 0.04], 0.0);
    let r = render(&scene, &Camera::looking_down(k, 0.8));
    let depth = dir.join("box.png");
    write_depth_png16(&depth, &r.depth, 0.001).unwrap();
    let intr = dir.join("k.json");
    std::fs::write(&intr, serde_json::to_string(&k).unwrap()).unwrap();
    (depth, intr)
}

/// Asserts a clean failure: non-zero exit, one line on stderr mentioning `needle`, no panic.
fn assert_clean_failure(out: &Output, needle: &str) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "expected failure, stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    assert_eq!(stderr.trim_end().lines().count(), 1, "one line: {stderr}");
    assert!(stderr.contains(needle), "`{needle}` not in: {stderr}");
    assert!(out.stdout.is_empty(), "no partial output on stdout");
}

#[test]
fn detect_prints_the_contract_json_for_both_hands() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, intr) = box_frame(dir.path());
    for hand in ["two-finger", "suction"] {
        let out = run(&[
            "detect",
            "--hand",
            hand,
            "--depth",
            depth.to_str().unwrap(),
            "--intrinsics",
            intr.to_str().unwrap(),
            "--remove-floor",
            "0.005",
            "--top",
            "3",
        ]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["hand"], hand);
        assert_eq!(v["units"], "m");
        assert_eq!(v["frame"], "camera: x right, y down, z forward");
        assert_eq!(v["image"]["width"], 320);
        assert!(v["elapsed_ms"].as_f64().unwrap() >= 0.0);
        let grasps = v["grasps"].as_array().unwrap();
        assert!(!grasps.is_empty() && grasps.len() <= 3, "{hand}: {} grasps", grasps.len());
        assert_eq!(grasps[0]["rank"], 1);
        let keys: &[&str] = if hand == "two-finger" {
            &["u", "v", "position", "score", "angle", "opening_width", "convex_height", "linearity"]
        } else {
            &["u", "v", "position", "score", "approach", "region", "area"]
        };
        for k in keys {
            assert!(!grasps[0][k].is_null(), "{hand}: field {k} missing");
        }
        // The box is the only object: the best grasp is on it (image centre +- the box's half length).
        let (u, v) = (grasps[0]["u"].as_f64().unwrap(), grasps[0]["v"].as_f64().unwrap());
        assert!((u - 159.5).abs() < 25.0 && (v - 119.5).abs() < 40.0, "{hand}: best grasp at ({u}, {v})");
    }
}

#[test]
fn detect_writes_csv_json_and_overlay_files() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, intr) = box_frame(dir.path());
    let csv = dir.path().join("g.csv");
    let png = dir.path().join("o.png");
    let out = run(&[
        "detect",
        "--hand",
        "two-finger",
        "--depth",
        depth.to_str().unwrap(),
        "--intrinsics",
        intr.to_str().unwrap(),
        "--remove-floor",
        "0.005",
        "--output",
        csv.to_str().unwrap(),
        "--overlay",
        png.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(out.stdout.is_empty(), "with --output nothing goes to stdout");
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.starts_with("rank,u,v,x,y,z,score,angle,opening_width"), "{text}");
    let img = image::open(&png).unwrap();
    assert_eq!((img.width(), img.height()), (320, 240));
}

#[test]
fn intrinsics_from_flags_work_and_missing_intrinsics_are_named() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, _) = box_frame(dir.path());
    let d = depth.to_str().unwrap();
    let ok = run(&[
        "detect", "--hand", "suction", "--depth", d, "--fx", "300", "--fy", "300", "--cx", "159.5", "--cy", "119.5",
    ]);
    assert!(ok.status.success(), "{}", String::from_utf8_lossy(&ok.stderr));
    assert_clean_failure(&run(&["detect", "--hand", "suction", "--depth", d]), "intrinsics");
    // The library names the fields (`intrinsics.fy`); the message names the flags the user left out.
    let missing = run(&["detect", "--hand", "suction", "--depth", d, "--fx", "300"]);
    assert_clean_failure(&missing, "missing `--fy`, `--cx`, `--cy`");
}

#[test]
fn bad_input_files_fail_cleanly_without_output() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, intr) = box_frame(dir.path());
    let i = intr.to_str().unwrap();
    let bytes = std::fs::read(&depth).unwrap();
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("truncated.png", bytes[..bytes.len() / 2].to_vec()),
        ("empty.png", vec![]),
        ("text.png", b"this is not a depth image\n".to_vec()),
    ];
    let output = dir.path().join("out.json");
    for (name, content) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, content).unwrap();
        let out = run(&[
            "detect",
            "--hand",
            "two-finger",
            "--depth",
            p.to_str().unwrap(),
            "--intrinsics",
            i,
            "--output",
            output.to_str().unwrap(),
        ]);
        assert_clean_failure(&out, name);
        assert!(!output.exists(), "{name}: no output file");
    }
    // An 8-bit RGB PNG and a 1x1 image.
    let rgb = dir.path().join("rgb.png");
    image::RgbImage::new(320, 240).save(&rgb).unwrap();
    assert_clean_failure(
        &run(&["detect", "--hand", "two-finger", "--depth", rgb.to_str().unwrap(), "--intrinsics", i]),
        "rgb.png",
    );
    let tiny = dir.path().join("tiny.png");
    write_depth_png16(&tiny, &DepthMap::filled(1, 1, 0.8).unwrap(), 0.001).unwrap();
    assert_clean_failure(
        &run(&[
            "detect",
            "--hand",
            "two-finger",
            "--depth",
            tiny.to_str().unwrap(),
            "--fx",
            "1",
            "--fy",
            "1",
            "--cx",
            "0",
            "--cy",
            "0",
        ]),
        "tiny.png",
    );
    // Intrinsics for another image size.
    let wrong = dir.path().join("wrong.json");
    std::fs::write(&wrong, r#"{"width":640,"height":480,"fx":600,"fy":600,"cx":320,"cy":240}"#).unwrap();
    assert_clean_failure(
        &run(&[
            "detect",
            "--hand",
            "two-finger",
            "--depth",
            depth.to_str().unwrap(),
            "--intrinsics",
            wrong.to_str().unwrap(),
        ]),
        "640",
    );
}

#[test]
fn bad_configs_name_the_key_and_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, intr) = box_frame(dir.path());
    let cases = [
        ("neg.toml", "[two_finger.hand]\nfinger_width = -0.01\n", "two_finger.hand.finger_width"),
        ("unknown.toml", "[two_finger]\nfinger_widht = 0.01\n", "finger_widht"),
        ("nan.toml", "[suction.hand]\ncup_radius = nan\n", "suction.hand.cup_radius"),
        ("syntax.toml", "[two_finger\n", "syntax.toml"),
    ];
    let png = dir.path().join("o.png");
    for (name, text, needle) in cases {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        let out = run(&[
            "detect",
            "--hand",
            "two-finger",
            "--depth",
            depth.to_str().unwrap(),
            "--intrinsics",
            intr.to_str().unwrap(),
            "--config",
            p.to_str().unwrap(),
            "--overlay",
            png.to_str().unwrap(),
        ]);
        assert_clean_failure(&out, needle);
        assert!(!png.exists(), "{name}: no overlay written");
    }
}

#[test]
fn absurd_flags_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (depth, intr) = box_frame(dir.path());
    let (d, i) = (depth.to_str().unwrap(), intr.to_str().unwrap());
    let base = ["detect", "--hand", "suction", "--depth", d, "--intrinsics", i];
    let with = |extra: &[&str]| run(&[&base[..], extra].concat());
    // The library names fields (`workspace.roi`); the CLI's message names the flag the user typed.
    assert_clean_failure(&with(&["--depth-scale=-1"]), "parameter `--depth-scale`");
    assert_clean_failure(&with(&["--roi", "0,0,999,999"]), "parameter `--roi`");
    assert_clean_failure(&with(&["--top", "0"]), "--top");
    assert_clean_failure(&with(&["--remove-floor", "nan"]), "parameter `--remove-floor`");
    assert_clean_failure(
        &with(&["--min-depth", "0.9", "--max-depth", "0.5"]),
        "parameter `--min-depth`: 0.9 m is above `--max-depth` 0.5 m",
    );
    assert_clean_failure(&with(&["--max-pixels", "100"]), "limit");
    assert_clean_failure(&run(&["detect", "--hand", "three-finger", "--depth", d, "--intrinsics", i]), "three-finger");
    assert_clean_failure(&run(&["detect", "--hand", "suction", "--depth", d, "--intrinsics", i, "--bogus"]), "--bogus");
}

#[test]
fn judge_scores_detect_output_against_a_dataset_and_matches_eval() {
    // One shipped scene, detected with the CLI, judged by `judge`; the verdict equals eval's.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let ds = grasptune::dataset::Dataset::open(root.join("datasets/nugget")).unwrap();
    let scene = ds.load_scene(0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let one = dir.path().join("one");
    std::fs::create_dir_all(one.join("scenes")).unwrap();
    // A one-scene copy of the dataset.
    std::fs::copy(root.join("datasets/nugget/dataset.toml"), one.join("dataset.toml")).unwrap();
    let src = root.join("datasets/nugget/scenes").join(&scene.name);
    let dst = one.join("scenes").join(&scene.name);
    std::fs::create_dir_all(&dst).unwrap();
    for f in std::fs::read_dir(&src).unwrap() {
        let f = f.unwrap();
        std::fs::copy(f.path(), dst.join(f.file_name())).unwrap();
    }
    let k = scene.intrinsics;
    let opts = grasptune::objective::EvalOptions::default();
    let eval_scene = grasptune::objective::EvalScene::from_loaded(&scene, &opts);
    let mask = eval_scene.workspace.clone().expect("geometry scenes carry the bin workspace");
    let mask_png = dir.path().join("mask.png");
    image::GrayImage::from_fn(k.width as u32, k.height as u32, |u, v| {
        image::Luma([if mask.at(u as usize, v as usize) { 255 } else { 0 }])
    })
    .save(&mask_png)
    .unwrap();
    let grasps = dir.path().join("grasps");
    std::fs::create_dir_all(&grasps).unwrap();
    let intr = dir.path().join("k.json");
    std::fs::write(&intr, serde_json::to_string(&k).unwrap()).unwrap();
    let out = run(&[
        "detect",
        "--hand",
        "two-finger",
        "--depth",
        src.join("depth.png").to_str().unwrap(),
        "--intrinsics",
        intr.to_str().unwrap(),
        "--mask",
        mask_png.to_str().unwrap(),
        "--output",
        grasps.join(format!("{}.json", scene.name)).to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let judged = run(&["judge", "--dataset", one.to_str().unwrap(), "--grasps", grasps.to_str().unwrap()]);
    assert!(judged.status.success(), "{}", String::from_utf8_lossy(&judged.stderr));
    let text = String::from_utf8_lossy(&judged.stdout);
    let params = grasptune::objective::HandParams::TwoFinger(Default::default());
    let m = grasptune::objective::evaluate(&[eval_scene], &params, &opts, false).unwrap();
    let expected = if m.top1_success > 0.5 { "1/1" } else { "0/1" };
    assert!(text.contains(expected), "judge says {text}, eval says {}", m.top1_success);
    // A folder without grasps files for the dataset's scenes is an error, not a 0 % score.
    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    assert_clean_failure(
        &run(&["judge", "--dataset", one.to_str().unwrap(), "--grasps", empty.to_str().unwrap()]),
        "grasps file",
    );
}

#[test]
fn eval_overlays_write_one_annotated_png_per_scene() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let overlays = dir.path().join("overlays");
    let ds = root.join("datasets/nugget");
    let out =
        run(&["eval", "--dataset", ds.to_str().unwrap(), "--no-clearing", "--overlays", overlays.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let scenes = grasptune::dataset::Dataset::open(&ds).unwrap().len();
    let pngs: Vec<_> = std::fs::read_dir(&overlays).unwrap().map(|e| e.unwrap().path()).collect();
    assert_eq!(pngs.len(), scenes, "{pngs:?}");
    for p in pngs {
        let img = image::open(&p).unwrap().into_rgb8();
        assert_eq!((img.width(), img.height()), (640, 480));
        // The left finger's red is drawn for every scene with a grasp; the depth colours never are pure.
        let red = img.pixels().filter(|px| px.0 == [230, 40, 40]).count();
        assert!(red > 10, "{}: no finger drawn", p.display());
    }
}

#[test]
fn eval_summary_json_carries_both_clearing_figures_and_every_try_gets_an_overlay() {
    // The shipped cable dataset (4 piles): the summary's clearing block agrees with its own counts,
    // matches the printed line, and --clearing-overlays writes one PNG per try, per scene.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = tempfile::tempdir().unwrap();
    let (summary, overlays) = (dir.path().join("s.json"), dir.path().join("tries"));
    let ds = root.join("datasets/cable");
    let out = run(&[
        "eval",
        "--dataset",
        ds.to_str().unwrap(),
        "--summary",
        summary.to_str().unwrap(),
        "--clearing-overlays",
        overlays.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert_eq!(s["object"], "cable");
    assert_eq!(s["hand"], "two-finger");
    assert_eq!(s["scenes"], 4);
    let c = &s["clearing"];
    let (tries, successes) = (c["tries"].as_u64().unwrap(), c["successes"].as_u64().unwrap());
    let (objects, removed) = (c["objects"].as_u64().unwrap(), c["objects_removed"].as_u64().unwrap());
    assert_eq!(c["episodes"], 4);
    assert_eq!(removed, successes);
    assert!(removed <= objects && successes <= tries && tries > 0, "{c}");
    assert!((c["success_per_try"].as_f64().unwrap() - successes as f64 / tries as f64).abs() < 1e-12);
    assert!((c["objects_removed_share"].as_f64().unwrap() - removed as f64 / objects as f64).abs() < 1e-12);
    let top1 = s["top1_success"].as_f64().unwrap();
    assert!((0.0..=1.0).contains(&top1) && s["ms_per_frame_median"].as_f64().unwrap() > 0.0);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains(&format!("success per try {successes}/{tries}")), "{text}");
    assert!(text.contains(&format!("objects removed {removed}/{objects}")), "{text}");
    // One `NNN.png` per try; an episode that ended on no_grasp adds its last frame (`NNN-no-grasp.png`,
    // the frame as `.npy` and the workspace mask) so that `detect` can be rerun on it.
    let (mut try_pngs, mut ended_frames) = (0u64, 0u64);
    for scene in std::fs::read_dir(&overlays).unwrap() {
        let scene = scene.unwrap().path();
        let names: Vec<String> =
            std::fs::read_dir(&scene).unwrap().map(|f| f.unwrap().file_name().to_string_lossy().into_owned()).collect();
        try_pngs += names.iter().filter(|n| n.len() == 7 && n.ends_with(".png")).count() as u64;
        for n in names.iter().filter(|n| n.ends_with("-no-grasp.png")) {
            ended_frames += 1;
            let stem = n.trim_end_matches(".png");
            let depth = scene.join(format!("{stem}.npy"));
            let mask = scene.join(format!("{stem}-mask.png"));
            assert!(depth.exists() && mask.exists(), "{n} without its frame and mask");
            let rerun = run(&[
                "detect",
                "--hand",
                "two-finger",
                "--depth",
                depth.to_str().unwrap(),
                "--mask",
                mask.to_str().unwrap(),
                "--fx",
                "570",
                "--fy",
                "570",
                "--cx",
                "319.5",
                "--cy",
                "239.5",
            ]);
            assert!(rerun.status.success(), "{}", String::from_utf8_lossy(&rerun.stderr));
        }
    }
    assert_eq!(try_pngs, tries, "one overlay per try");
    let no_grasp_ends = s["clearing"]["ends"]["no_grasp"].as_u64().unwrap_or(0);
    assert_eq!(ended_frames, no_grasp_ends, "one last frame per episode that ended on no_grasp");
    // Without clearing the block is null.
    let out =
        run(&["eval", "--dataset", ds.to_str().unwrap(), "--no-clearing", "--summary", summary.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&summary).unwrap()).unwrap();
    assert!(s["clearing"].is_null(), "{s}");
    // A summary that is not .json is refused before any work.
    let out =
        run(&["eval", "--dataset", ds.to_str().unwrap(), "--summary", dir.path().join("s.txt").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--summary"));
}

#[test]
fn detect_on_a_dataset_scene_gives_evals_grasps() {
    // `detect --dataset DIR --scene NAME` prepares the frame as `eval` does (the golden files hold
    // eval's top-5 of each shipped scene): the same grasps, to the last digit.
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let golden: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(root.join("tests/golden/potato.json")).unwrap()).unwrap();
    let expected = &golden["detections"][1];
    let scene = expected["scene"].as_str().unwrap();
    for hand in ["two-finger", "suction"] {
        let ds = root.join("datasets/potato");
        let out = run(&["detect", "--hand", hand, "--dataset", ds.to_str().unwrap(), "--scene", scene, "--top", "5"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let got: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(got["grasps"], expected["top5"][hand], "{hand}");
    }
    let ds = root.join("datasets/potato");
    let out = run(&["detect", "--hand", "suction", "--dataset", ds.to_str().unwrap(), "--scene", "nope"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no scene `nope`"));
}

#[test]
fn synth_refuses_a_folder_that_holds_a_dataset_naming_out() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("dataset.toml"), "").unwrap();
    let out = dir.path().to_str().unwrap();
    let refused = run(&["synth", "--object", "nugget", "--scenes", "1", "--out", out]);
    assert_clean_failure(&refused, "already holds a dataset; remove it or choose another `--out`");
}

#[test]
fn detect_with_the_cells_bin_offers_only_what_lies_inside_the_bin() {
    // Issue 23 item 2 (`--bin FILE`): a simulated potato bin in the paper cell, no other workspace.
    // Without --bin the suction estimator sees the floor as one large flat region; with the cell's
    // bin every returned grasp lies on a potato. A cell whose camera is not the frame's is refused.
    let dir = tempfile::tempdir().unwrap();
    let ds = dir.path().join("ds");
    let out = run(&[
        "synth",
        "--object",
        "potato",
        "--scenes",
        "1",
        "--objects",
        "6",
        "--seed",
        "3",
        "--out",
        ds.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let scene = ds.join("scenes/0000");
    let depth = scene.join("depth.png");
    let cell = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper.toml");
    let ids = grasptune::dataset::InstanceMask::read_png(&scene.join("instances.png"), (640, 480)).unwrap().ids;
    let on_potatoes = |extra: &[&str]| -> (usize, usize) {
        let mut args =
            vec!["detect", "--hand", "suction", "--depth", depth.to_str().unwrap(), "--fx", "570", "--fy", "570"];
        args.extend_from_slice(&["--cx", "319.5", "--cy", "239.5", "--top", "5"]);
        args.extend_from_slice(extra);
        let out = run(&args);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let grasps = v["grasps"].as_array().unwrap();
        let on = grasps
            .iter()
            .filter(|g| {
                let (u, v) = (g["u"].as_f64().unwrap().round() as usize, g["v"].as_f64().unwrap().round() as usize);
                let id = ids[v * 640 + u];
                id >= 1 && id != grasptune::dataset::INSTANCE_NOTHING
            })
            .count();
        (on, grasps.len())
    };
    let without = on_potatoes(&[]);
    let with = on_potatoes(&["--bin", cell.to_str().unwrap()]);
    assert!(with.1 > 0 && with.0 == with.1, "with --bin: {with:?} on potatoes (without: {without:?})");
    assert!(without.0 < without.1, "without --bin some grasps lie off the potatoes: {without:?}");
    let out = run(&[
        "detect",
        "--hand",
        "suction",
        "--depth",
        depth.to_str().unwrap(),
        "--fx",
        "600",
        "--fy",
        "570",
        "--cx",
        "319.5",
        "--cy",
        "239.5",
        "--bin",
        cell.to_str().unwrap(),
    ]);
    assert_clean_failure(&out, "--bin");
}
