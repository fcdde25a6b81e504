//! Datasets on disk: synthetic round trip, recorded-data layouts, and clear errors on bad files.

use std::path::Path;

use grasptune::dataset::{
    read_depth_png, synth_with, write_depth_png, Dataset, InstanceMask, SuctionLabel, SuctionLabels, SynthOptions,
    TruthKind, TruthRecord,
};
use grasptune::depth::{DepthMap, Intrinsics};
use grasptune::sim::{render, BinSpec, ObjectKind, Pile};

fn small_options(kind: ObjectKind, scenes: usize, objects: usize, seed: u64) -> SynthOptions {
    let mut o = SynthOptions::new(kind, scenes, objects, seed);
    o.bin = BinSpec { intrinsics: Intrinsics::new(200, 150, 178.0, 178.0, 99.5, 74.5).unwrap(), ..BinSpec::default() };
    o
}

fn quantised(d: &DepthMap, scale: f64) -> Vec<u16> {
    d.data().iter().map(|z| if z.is_finite() { (f64::from(*z) / scale).round() as u16 } else { 0 }).collect()
}

#[test]
fn synthetic_dataset_round_trips_and_rebuilt_scenes_render_identically() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let opts = small_options(ObjectKind::MayoPacket, 3, 6, 77);
    let calls = std::cell::Cell::new(0);
    let ds = synth_with(&opts, &out, Some(&|_| calls.set(calls.get() + 1))).unwrap();
    assert_eq!(calls.get(), 3);
    assert_eq!(ds.len(), 3);
    let again = Dataset::open(&out).unwrap();
    assert_eq!(again.meta, ds.meta);
    assert_eq!(again.meta.object, Some(ObjectKind::MayoPacket));
    assert!(again.meta.generator.as_ref().unwrap().command.contains("--seed 77"));
    for (i, entry) in again.scenes.iter().enumerate() {
        assert_eq!(entry.name, format!("{i:04}"));
        assert!(entry.has(TruthKind::Geometry) && entry.has(TruthKind::InstanceMask));
        assert!(!entry.has(TruthKind::SuctionLabels));
        let scene = again.load_scene(i).unwrap();
        let geometry = scene.truth.geometry.as_ref().unwrap();
        let pile = geometry.to_pile();
        assert!(!pile.object_ids().is_empty());
        let rendered = render(&pile.scene, &pile.camera);
        // The stored clean depth is the rebuilt scene's rendering, to the stored precision.
        let clean = scene.truth.clean_depth.as_ref().unwrap();
        let scale = again.meta.clean_depth_scale.unwrap();
        assert_eq!(quantised(&rendered.depth, scale), quantised(clean, scale));
        // ... and the rebuilt scene is bit for bit the generated one.
        let original = Pile::generate(opts.kind, opts.objects_per_scene, &opts.bin, geometry.record.pile_seed).unwrap();
        let bits = |d: &DepthMap| d.data().iter().map(|z| z.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&rendered.depth), bits(&original.render().depth));
        assert_eq!(TruthRecord::from_pile(&pile, 0, 0), TruthRecord::from_pile(&original, 0, 0));
        // The sensor depth is what the sensor model gives for the stored seed.
        let frame = original.observe(&opts.sensor, geometry.record.sensor_seed);
        assert_eq!(quantised(&scene.depth, opts.depth_scale), quantised(&frame.depth, opts.depth_scale));
        let inst = scene.truth.instances.as_ref().unwrap();
        assert_eq!(inst, &InstanceMask::from_rendered(200, 150, &rendered.instance).unwrap());
        assert_eq!(scene.intrinsics, opts.bin.intrinsics);
    }
    // A second run into the same folder is refused, not mixed in.
    let err = synth_with(&opts, &out, None).err().unwrap();
    assert!(matches!(err, grasptune::Error::AlreadyExists { ref name, .. } if name == "synth.out"), "{err}");
    assert!(err.to_string().contains("already holds a dataset"), "{err}");
}

/// A recorded-data layout: depth + intrinsics in dataset.toml, labels only.
fn write_recorded(dir: &Path, labels: Option<&SuctionLabels>, instances: Option<&InstanceMask>) {
    let toml = r#"
format_version = 1
hand = "suction"
units = "m"
depth_scale = 0.0001
description = "recorded frames"

[intrinsics]
width = 4
height = 3
fx = 600.0
fy = 600.0
cx = 1.5
cy = 1.0
"#;
    std::fs::create_dir_all(dir.join("scenes/a")).unwrap();
    std::fs::write(dir.join("dataset.toml"), toml).unwrap();
    let depth = DepthMap::new(4, 3, vec![0.7, 0.71, f32::NAN, 0.72, 0.7, 0.7, 0.7, 0.7, 0.8, 0.8, 0.8, 0.8]).unwrap();
    write_depth_png(&dir.join("scenes/a/depth.png"), &depth, 0.0001).unwrap();
    if let Some(l) = labels {
        l.write_png(&dir.join("scenes/a/suction_labels.png")).unwrap();
    }
    if let Some(m) = instances {
        m.write_png(&dir.join("scenes/a/instances.png")).unwrap();
    }
}

#[test]
fn recorded_scenes_report_the_truth_they_carry() {
    let tmp = tempfile::tempdir().unwrap();
    use SuctionLabel::*;
    let labels = SuctionLabels {
        width: 4,
        height: 3,
        labels: vec![Good, Good, Unknown, Bad, Good, Good, Bad, Bad, Unknown, Unknown, Unknown, Unknown],
    };
    let mask = InstanceMask { width: 4, height: 3, ids: vec![1, 1, 65535, 2, 1, 1, 2, 2, 0, 0, 0, 0] };
    write_recorded(tmp.path(), Some(&labels), Some(&mask));
    let ds = Dataset::open(tmp.path()).unwrap();
    assert_eq!(ds.scenes[0].truth, vec![TruthKind::InstanceMask, TruthKind::SuctionLabels]);
    let scene = ds.load_scene(0).unwrap();
    assert!(scene.truth.geometry.is_none() && scene.truth.clean_depth.is_none());
    assert_eq!(scene.truth.suction_labels.as_ref(), Some(&labels));
    assert_eq!(scene.truth.instances.as_ref(), Some(&mask));
    assert!((scene.depth.at(1, 0) - 0.71).abs() < 1e-6);
    assert!(scene.depth.at(2, 0).is_nan(), "0 reads as no reading");
    assert!(ds.load_scene(1).is_err(), "index out of range is an error");
}

fn open_err(dir: &Path) -> String {
    match Dataset::open(dir) {
        Ok(_) => panic!("open must fail"),
        Err(e) => e.to_string(),
    }
}

fn load_err(dir: &Path) -> String {
    match Dataset::open(dir).unwrap().load_scene(0) {
        Ok(_) => panic!("load must fail"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_dataset_files_give_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path();
    // Missing dataset.toml.
    let err = open_err(d);
    assert!(err.contains("dataset.toml"), "{err}");
    write_recorded(d, None, None);
    let toml_path = d.join("dataset.toml");
    let good = std::fs::read_to_string(&toml_path).unwrap();
    // Corrupt TOML, unknown key, unknown object type, unsupported units, a hand that does not fit.
    for (text, needle) in [
        ("format_version = [".to_string(), "dataset.toml"),
        (good.replace("units = \"m\"", "units = \"m\"\ncolour = 3"), "colour"),
        (format!("object = \"brick\"\n{good}"), "brick"),
        (good.replace("units = \"m\"", "units = \"mm\""), "units"),
        (format!("object = \"banana\"\n{good}"), "banana"),
        (good.replace("fx = 600.0", "fx = -1.0"), "fx"),
    ] {
        std::fs::write(&toml_path, &text).unwrap();
        let err = open_err(d);
        assert!(err.contains("dataset.toml") && err.contains(needle), "{needle}: {err}");
    }
    std::fs::write(&toml_path, &good).unwrap();
    // Wrong-size depth.
    let depth_path = d.join("scenes/a/depth.png");
    write_depth_png(&depth_path, &DepthMap::filled(5, 3, 0.7).unwrap(), 0.0001).unwrap();
    let err = load_err(d);
    assert!(err.contains("depth.png") && err.contains("4x3") && err.contains("5x3"), "{err}");
    // 8-bit depth, and a file that is not a PNG at all.
    image::GrayImage::new(4, 3).save(&depth_path).unwrap();
    let err = load_err(d);
    assert!(err.contains("depth.png") && err.contains("16-bit"), "{err}");
    std::fs::write(&depth_path, b"not a png").unwrap();
    let err = load_err(d);
    assert!(err.contains("depth.png"), "{err}");
    // Missing depth.png.
    std::fs::remove_file(&depth_path).unwrap();
    let err = open_err(d);
    assert!(err.contains("depth.png"), "{err}");
    write_depth_png(&depth_path, &DepthMap::filled(4, 3, 0.7).unwrap(), 0.0001).unwrap();
    // A label value outside the convention.
    let mut img = image::GrayImage::new(4, 3);
    img.put_pixel(1, 1, image::Luma([77]));
    img.save(d.join("scenes/a/suction_labels.png")).unwrap();
    let err = load_err(d);
    assert!(err.contains("suction_labels.png") && err.contains("77"), "{err}");
    std::fs::remove_file(d.join("scenes/a/suction_labels.png")).unwrap();
    // A clean depth without a clean_depth_scale.
    write_depth_png(&d.join("scenes/a/clean_depth.png"), &DepthMap::filled(4, 3, 0.7).unwrap(), 0.0001).unwrap();
    let err = load_err(d);
    assert!(err.contains("clean_depth"), "{err}");
}

#[test]
fn bad_truth_files_give_errors_naming_the_file() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let opts = small_options(ObjectKind::Hinge, 1, 3, 5);
    synth_with(&opts, &out, None).unwrap();
    let truth_path = out.join("scenes/0000/truth.json");
    let good = std::fs::read_to_string(&truth_path).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&good).unwrap();
    value["objects"][0]["colour"] = serde_json::json!("red");
    let unknown_key = serde_json::to_string(&value).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&good).unwrap();
    value["objects"][0]["kind"] = serde_json::json!("brick");
    let unknown_kind = serde_json::to_string(&value).unwrap();
    let mut value: serde_json::Value = serde_json::from_str(&good).unwrap();
    value["objects"][0]["shape"] = serde_json::json!({"type": "cuboid", "half_extents": [0.01, -0.01, 0.01]});
    let bad_shape = serde_json::to_string(&value).unwrap();
    for (text, needle) in [
        (good[..good.len() / 2].to_string(), "truth"),
        (unknown_key, "colour"),
        (unknown_kind, "brick"),
        (bad_shape, "half_extents"),
    ] {
        std::fs::write(&truth_path, text).unwrap();
        let err = load_err(&out);
        assert!(err.contains("truth.json") && err.contains(needle), "{needle}: {err}");
    }
    std::fs::write(&truth_path, &good).unwrap();
    // Instances of the wrong size.
    let inst = out.join("scenes/0000/instances.png");
    InstanceMask { width: 2, height: 2, ids: vec![0; 4] }.write_png(&inst).unwrap();
    let err = load_err(&out);
    assert!(err.contains("instances.png"), "{err}");
    // Depth decodes at the stored scale.
    let d = read_depth_png(&out.join("scenes/0000/depth.png"), 0.001, (200, 150)).unwrap();
    assert!(d.valid_count() > 100);
}

/// Every file under `dir`, by relative path, with its bytes.
fn files_of(dir: &Path) -> std::collections::BTreeMap<String, Vec<u8>> {
    let mut out = std::collections::BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                out.insert(p.strip_prefix(dir).unwrap().display().to_string(), std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn same_options_give_the_same_dataset_byte_for_byte() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    let mut opts = small_options(ObjectKind::Hinge, 2, 5, 5);
    opts.command = Some("same command".into());
    synth_with(&opts, &a, None).unwrap();
    synth_with(&opts, &b, None).unwrap();
    let (fa, fb) = (files_of(&a), files_of(&b));
    assert_eq!(fa.len(), 1 + 2 * 4, "{:?}", fa.keys());
    for (name, bytes) in &fa {
        assert!(fb.get(name) == Some(bytes), "{name} differs");
    }
}

#[test]
fn depth_scale_round_trips_exactly_and_reads_like_the_cli() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let ds = synth_with(&small_options(ObjectKind::Nugget, 1, 4, 3), &out, None).unwrap();
    assert_eq!(ds.meta.depth_scale, 0.001);
    assert_eq!(ds.meta.clean_depth_scale, Some(0.0001));
    let text = std::fs::read_to_string(out.join("dataset.toml")).unwrap();
    assert!(text.contains("depth_scale = 0.001\n") && text.contains("clean_depth_scale = 0.0001\n"), "{text}");
    // The dataset loader and `detect --depth-scale 0.001` give the same metres, bit for bit.
    let loaded = ds.load_scene(0).unwrap().depth;
    let opts = grasptune::depth::ReadOptions { depth_scale: 0.001, ..Default::default() };
    let cli = grasptune::depth::read_depth(&out.join("scenes/0000/depth.png"), &opts).unwrap();
    let bits = |d: &DepthMap| d.data().iter().map(|z| z.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&loaded), bits(&cli));
    // A file written when the scales were f32 holds their widened values: they read as 0.001 again.
    let legacy = text
        .replace("depth_scale = 0.001\n", "depth_scale = 0.0010000000474974513\n")
        .replace("clean_depth_scale = 0.0001\n", "clean_depth_scale = 0.00009999999747378752\n");
    assert_ne!(legacy, text);
    std::fs::write(out.join("dataset.toml"), legacy).unwrap();
    let old = Dataset::open(&out).unwrap();
    assert_eq!(old.meta.depth_scale, 0.001);
    assert_eq!(old.meta.clean_depth_scale, Some(0.0001));
    // A scale that is not an f32's value is kept as written.
    let odd = text.replace("depth_scale = 0.001\n", "depth_scale = 0.00123456789\n");
    std::fs::write(out.join("dataset.toml"), odd).unwrap();
    assert_eq!(Dataset::open(&out).unwrap().meta.depth_scale, 0.00123456789);
}

#[test]
fn a_recorded_dataset_carries_its_workspace_and_eval_measures_the_objects() {
    // Issue 23 item 2: a potato dataset with its geometry removed (instance masks only, as a
    // recorded dataset has) offered the estimator every reading, walls and rim included. Its
    // dataset.toml [workspace] (the bin's inside as an ROI, the floor removed) makes eval apply the
    // workspace a cell would: every top-1 grasp succeeds by the instance-mask judge.
    use grasptune::config::Config;
    use grasptune::objective::{evaluate_scene, EvalOptions, EvalScene, HandParams};
    use grasptune::sim::Hand;
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("ds");
    let opts = small_options(ObjectKind::Potato, 4, 8, 5);
    synth_with(&opts, &out, None).unwrap();
    for entry in std::fs::read_dir(out.join("scenes")).unwrap() {
        let dir = entry.unwrap().path();
        std::fs::remove_file(dir.join("truth.json")).unwrap();
        let _ = std::fs::remove_file(dir.join("clean_depth.png"));
    }
    let params = HandParams::of(&Config::default(), Hand::TwoFinger);
    let options = EvalOptions::default();
    // Scenes whose top-1 grasp acts on a potato by the instance-mask judge (the truth a recorded
    // dataset has; it may still fail, e.g. with the floor between the fingers), and scenes.
    let on_objects = |ds: &Dataset| -> (usize, usize) {
        let mut on = 0;
        for i in 0..ds.len() {
            let scene = EvalScene::from_loaded(&ds.load_scene(i).unwrap(), &options);
            let result = evaluate_scene(&scene, &params, &options).unwrap();
            on += result.verdicts.first().is_some_and(|v| v.object.is_some()) as usize;
        }
        (on, ds.len())
    };
    let without = on_objects(&Dataset::open(&out).unwrap());
    // The bin's inside at floor level (0.40 x 0.30 m, 0.8 m from the camera), 4 px in: above the
    // floor the walls' inner faces project outside it.
    let k = opts.bin.intrinsics;
    let (hx, hy) = (0.20 * k.fx / 0.8, 0.15 * k.fy / 0.8);
    let roi = [(k.cx - hx) as usize + 4, (k.cy - hy) as usize + 4, (k.cx + hx) as usize - 4, (k.cy + hy) as usize - 4];
    let meta = out.join("dataset.toml");
    let text = std::fs::read_to_string(&meta).unwrap();
    let text =
        format!("{text}\n[workspace]\nroi = [{}, {}, {}, {}]\nremove_floor = 0.006\n", roi[0], roi[1], roi[2], roi[3]);
    std::fs::write(&meta, text).unwrap();
    let ds = Dataset::open(&out).unwrap();
    assert!(ds.meta.workspace.as_ref().is_some_and(|w| w.roi == Some(roi)));
    let with = on_objects(&ds);
    // On 2026-12-22: 0 of 4 without the workspace (every top-1 grasp missed), 4 of 4 with it.
    assert_eq!(with.0, with.1, "every top-1 grasp on a potato with the workspace ({without:?} without it)");
    assert!(without.0 < with.0, "without the workspace: {without:?}");
    // `bin = "auto"` instead of the ROI and the floor: the tote found in each frame does as well.
    let auto = std::fs::read_to_string(&meta).unwrap().replace(
        &format!("roi = [{}, {}, {}, {}]\nremove_floor = 0.006\n", roi[0], roi[1], roi[2], roi[3]),
        "bin = \"auto\"\n",
    );
    std::fs::write(&meta, &auto).unwrap();
    let ds = Dataset::open(&out).unwrap();
    assert!(ds.meta.workspace.as_ref().is_some_and(|w| w.bin.as_deref() == Some("auto") && w.roi.is_none()));
    let auto_result = on_objects(&ds);
    assert_eq!(auto_result.0, auto_result.1, "every top-1 grasp on a potato with bin = \"auto\"");
    // An unknown key is refused naming it.
    let bad = auto + "bins = \"auto\"\n";
    std::fs::write(&meta, bad).unwrap();
    let err = Dataset::open(&out).unwrap_err().to_string();
    assert!(err.contains("bins") && err.contains("dataset.toml"), "{err}");
}
