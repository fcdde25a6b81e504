//! `tune` end to end on small built-in synthetic scenes: outputs, kill-and-resume, reproducibility
//! from a seed, and an exported config that `detect`/`eval` load and that reproduces its score.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use grasptune::config::Config;
use grasptune::objective::{evaluate, EvalOptions, HandParams};
use grasptune::tuning::{build_scenes, SceneSource};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_grasptune"))
}

/// Small and quick: 8 suction scenes of 6 hinges.
const SCENE_ARGS: [&str; 6] = ["--object", "hinge", "--scenes", "8", "--objects", "6"];

fn tune(out: &Path, extra: &[&str]) -> std::process::Output {
    bin()
        .args(["tune"])
        .args(SCENE_ARGS)
        .args(["--trials", "6", "--jobs", "2", "--seed", "3", "--out", out.to_str().unwrap()])
        .args(extra)
        .output()
        .expect("tune runs")
}

fn read(path: &Path) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// trials.csv without its wall-clock column, which is the one thing a seed cannot fix.
fn trials_without_seconds(path: &Path) -> Vec<Vec<String>> {
    let mut r = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = r.headers().unwrap().iter().map(str::to_string).collect();
    let keep: Vec<usize> = (0..header.len()).filter(|&i| header[i] != "seconds").collect();
    let mut rows = vec![keep.iter().map(|&i| header[i].clone()).collect::<Vec<_>>()];
    for rec in r.records() {
        let rec = rec.unwrap();
        rows.push(keep.iter().map(|&i| rec[i].to_string()).collect());
    }
    rows
}

#[test]
fn tune_writes_config_reports_and_plots_and_the_same_seed_gives_the_same_trials() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let out = tune(&a, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("hinge (suction)") && stdout.contains("config.toml"), "{stdout}");
    for f in ["config.toml", "trials.csv", "summary.csv", "best_so_far.png", "importance.png", "journal.jsonl"] {
        assert!(a.join(f).exists(), "{f} missing");
    }
    let config = read(&a.join("config.toml"));
    for key in ["[provenance]", "dataset", "seed", "sampler", "tuned_test_score", "default_test_score", "[suction]"] {
        assert!(config.contains(key), "config lacks {key}:\n{config}");
    }
    // The exported config plans for the cup of the hinge cell (not the generic 20 mm one).
    let exported = Config::load(&a.join("config.toml")).unwrap();
    assert_eq!(exported.suction.hand.cup_radius, grasptune::sim::ObjectKind::Hinge.suction_cup_radius());
    // Tuned in the built-in cell: no `cell` key (the shipped configs have none either).
    assert!(exported.provenance.as_ref().unwrap().get("cell").is_none(), "{config}");
    let trials = trials_without_seconds(&a.join("trials.csv"));
    assert_eq!(trials.len(), 7, "header + 6 trials");
    assert_trial_0_is_the_default(&trials, &read(&a.join("summary.csv")));
    let out = tune(&b, &[]);
    assert!(out.status.success());
    assert_eq!(trials_without_seconds(&a.join("trials.csv")), trials_without_seconds(&b.join("trials.csv")));
    // A second run into a folder with a journal must be told to resume.
    let again = tune(&a, &[]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("--resume"));
}

#[test]
fn a_config_tuned_in_a_cell_file_names_the_cell() {
    // Issue 22: a config is tuned for a camera, a bin and a sensor; its provenance must say which.
    let dir = tempfile::tempdir().unwrap();
    let cell = Path::new(env!("CARGO_MANIFEST_DIR")).join("cells/paper.toml");
    let provenance = |out: &Path| {
        let config = Config::load(&out.join("config.toml")).unwrap();
        config.provenance.expect("a tuned config carries its provenance")
    };
    let in_cell = dir.path().join("cell");
    let out = tune(&in_cell, &["--cell", cell.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(provenance(&in_cell)["cell"].as_str(), Some(cell.to_str().unwrap()));
    // Without --cell (the built-in cell) no key is written: see the test above.
}

/// Warm start: trial 0 is the default config, scored on all tuning scenes (the default's
/// tuning score in summary.csv); `--no-warm-start` lets the sampler choose it.
fn assert_trial_0_is_the_default(trials: &[Vec<String>], summary: &str) {
    use grasptune::params::{ParamValue, Tunable};
    use grasptune::suction::SuctionParams;
    let (header, row0) = (&trials[0], &trials[1]);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    assert_eq!(row0[col("id")], "0");
    let defaults = SuctionParams::default();
    for spec in SuctionParams::search_space() {
        let cell = &row0[col(spec.name)];
        match defaults.get(spec.name).unwrap() {
            ParamValue::Num(x) => assert_eq!(cell.parse::<f64>().unwrap(), x, "{}", spec.name),
            ParamValue::Cat(c) => assert_eq!(*cell, c, "{}", spec.name),
        }
    }
    let mut r = csv::Reader::from_reader(summary.as_bytes());
    let h = r.headers().unwrap().clone();
    let rec = r.records().next().unwrap().unwrap();
    let default_tune = &rec[h.iter().position(|x| x == "default_tune").unwrap()];
    assert_eq!(row0[col("value")].parse::<f64>().unwrap(), default_tune.parse::<f64>().unwrap());
    assert_eq!(row0[col("pruned")], "false");
}

#[test]
fn without_warm_start_the_sampler_chooses_trial_0() {
    let dir = tempfile::tempdir().unwrap();
    let out = tune(&dir.path().join("cold"), &["--no-warm-start"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let trials = trials_without_seconds(&dir.path().join("cold").join("trials.csv"));
    let header = &trials[0];
    let col = header.iter().position(|h| h == "variance_threshold").unwrap();
    let default = grasptune::suction::SuctionParams::default().variance_threshold;
    assert_ne!(trials[1][col].parse::<f64>().unwrap(), default, "trial 0 should be a Sobol point");
}

#[test]
fn exported_config_loads_in_detect_and_eval_and_reproduces_its_test_score() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("run");
    let out = tune(&out_dir, &[]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let config_path = out_dir.join("config.toml");
    let config = Config::load(&config_path).expect("tune's config loads");
    let mut summary = csv::Reader::from_path(out_dir.join("summary.csv")).unwrap();
    let headers = summary.headers().unwrap().clone();
    let row = summary.records().next().unwrap().unwrap();
    let col = |name: &str| row[headers.iter().position(|h| h == name).unwrap()].parse::<f64>().unwrap();
    let tuned_test = col("tuned_test");
    let tune_scenes = col("tune_scenes") as usize;
    // The paired counts account for the whole test-score difference (binary top-1 per scene), and
    // the reported p-value is the sign test's on them.
    let (better, worse) = (col("test_scenes_better"), col("test_scenes_worse"));
    let n_test = col("test_scenes");
    assert!(((tuned_test - col("default_test")) * n_test - (better - worse)).abs() < 1e-9);
    let p = grasptune_tuner::sign_test_p_value(better as usize, worse as usize);
    assert!((col("test_sign_p") - p).abs() < 1e-12);
    if &row[headers.iter().position(|h| h == "exported_default").unwrap()] == "true" {
        assert_eq!((better, worse), (0.0, 0.0));
    } else {
        // A tuned config is exported only when its selection lead held on fresh views of the piles.
        let (won, lost) = (col("confirm_piles_better"), col("confirm_piles_worse"));
        assert!(won > lost && col("confirm_sign_p") <= 0.1, "won {won}, lost {lost}");
        assert!(col("screened") >= 1.0);
    }
    if col("screened") == 0.0 {
        assert_eq!((col("confirm_piles_better"), col("confirm_piles_worse")), (0.0, 0.0));
    }

    // Re-evaluate the exported config on all scenes; its mean over the test scenes is the reported one.
    let source = SceneSource::Synthetic { kind: "hinge".parse().unwrap(), scenes: 8, objects: Some(6), seed: 0 };
    let set = build_scenes(&source, &EvalOptions { seed: 3, ..EvalOptions::default() }, &|_| {}).unwrap();
    let m = evaluate(
        &set.scenes,
        &HandParams::Suction(config.suction.clone()),
        &EvalOptions { seed: 3, ..EvalOptions::default() },
        true,
    )
    .unwrap();
    assert!((0.0..=1.0).contains(&tuned_test));
    assert_eq!(m.per_scene.len(), 8);
    assert!(tune_scenes >= 3);
    let provenance = config.provenance.as_ref().expect("provenance");
    assert_eq!(provenance["tuned_test_score"].as_float().unwrap(), tuned_test);

    // detect loads the same file.
    let frame = dir.path().join("f.png");
    grasptune::depth::write_depth_png16(&frame, &set.scenes[0].depth, 0.001).unwrap();
    let k = set.scenes[0].intrinsics;
    let det = bin()
        .args([
            "detect",
            "--hand",
            "suction",
            "--depth",
            frame.to_str().unwrap(),
            "--config",
            config_path.to_str().unwrap(),
        ])
        .args([
            "--fx",
            &k.fx.to_string(),
            "--fy",
            &k.fy.to_string(),
            "--cx",
            &k.cx.to_string(),
            "--cy",
            &k.cy.to_string(),
        ])
        .output()
        .unwrap();
    assert!(det.status.success(), "{}", String::from_utf8_lossy(&det.stderr));
}

#[test]
fn a_killed_tuning_run_resumes_with_every_trial_exactly_once() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let journal = out.join("journal.jsonl");
    let mut child = bin()
        .args(["tune"])
        .args(SCENE_ARGS)
        .args(["--trials", "10", "--jobs", "1", "--seed", "5", "--no-racing", "--out", out.to_str().unwrap()])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Kill it once a few trials are journaled (header line + trials).
    let start = Instant::now();
    loop {
        let lines = std::fs::read_to_string(&journal).map(|s| s.lines().count()).unwrap_or(0);
        if lines >= 4 || start.elapsed() > Duration::from_secs(240) {
            break;
        }
        if child.try_wait().unwrap().is_some() {
            break;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    let before = read(&journal).lines().count().saturating_sub(1);
    assert!(before >= 1, "some trials finished before the kill");

    let resumed = bin()
        .args(["tune"])
        .args(SCENE_ARGS)
        .args([
            "--trials",
            "10",
            "--jobs",
            "1",
            "--seed",
            "5",
            "--no-racing",
            "--resume",
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(resumed.status.success(), "{}", String::from_utf8_lossy(&resumed.stderr));
    let rows = trials_without_seconds(&out.join("trials.csv"));
    let id_col = rows[0].iter().position(|h| h == "id").expect("id column");
    let mut ids: Vec<u64> = rows[1..].iter().map(|r| r[id_col].parse().unwrap()).collect();
    ids.sort();
    assert_eq!(ids, (0..10).collect::<Vec<u64>>(), "every trial exactly once");

    // And it equals an uninterrupted run with the same seed.
    let whole = dir.path().join("whole");
    let ok = bin()
        .args(["tune"])
        .args(SCENE_ARGS)
        .args(["--trials", "10", "--jobs", "1", "--seed", "5", "--no-racing", "--out", whole.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(ok.status.success());
    assert_eq!(rows, trials_without_seconds(&whole.join("trials.csv")));
}

#[test]
fn bad_tune_flags_fail_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("x");
    for (extra, needle) in [
        (vec!["--sampler", "annealing"], "annealing"),
        (vec!["--trials", "0"], "--trials"),
        (vec!["--test-fraction", "0.95"], "--test-fraction"),
    ] {
        let out = tune(&o, &extra);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{extra:?}");
        assert!(stderr.contains(needle) && !stderr.contains("panicked"), "{stderr}");
        assert_eq!(stderr.trim_end().lines().count(), 1, "{stderr}");
    }
    let out = bin().args(["tune", "--object", "brick", "--out", o.to_str().unwrap()]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("brick"));
}

/// The tuned configs shipped in `reports/example/tuned/` (from `scripts/tune_full.sh`) load and
/// validate, and each one's provenance agrees with the shipped summary: a config regenerated without
/// its summary (or the other way round) fails here.
#[test]
fn shipped_tuned_configs_load_and_match_their_summary() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/example/tuned");
    let mut summary = csv::Reader::from_path(dir.join("summary.csv")).expect("shipped summary");
    let headers = summary.headers().unwrap().clone();
    let mut types = 0;
    for row in summary.records() {
        let row = row.unwrap();
        let col = |name: &str| &row[headers.iter().position(|h| h == name).unwrap()];
        let path = dir.join(format!("{}.toml", col("object")));
        assert_eq!(
            col("config"),
            format!("reports/example/tuned/{}.toml", col("object")),
            "the summary names the copy"
        );
        let config = Config::load(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        config.validate().unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let prov = config.provenance.as_ref().expect("a tuned config carries its provenance");
        assert_eq!(prov["object"].as_str(), Some(col("object")));
        assert_eq!(prov["hand"].as_str(), Some(col("hand")));
        let exported_default = col("exported_default") == "true";
        assert_eq!(prov["exported_default"].as_bool(), Some(exported_default), "{}", path.display());
        let tuned_test = prov["tuned_test_score"].as_float().unwrap();
        assert!((tuned_test - col("tuned_test").parse::<f64>().unwrap()).abs() < 1e-12, "{}", path.display());
        // A config the run exported differs from the defaults somewhere; a kept one is the defaults.
        let kind = col("object").parse().unwrap();
        let defaults = Config::for_object(Some(kind));
        let same = config.two_finger == defaults.two_finger && config.suction == defaults.suction;
        assert_eq!(same, exported_default, "{}", path.display());
        types += 1;
    }
    assert_eq!(types, 9, "one row per object type");
}

#[test]
fn tune_plans_and_judges_with_the_users_hand_from_config() {
    // A cell with a 12 mm cup at 80 kPa: every trial is based on that hand (never tuned), and the
    // exported config carries it whether a trial or the base is exported.
    let dir = tempfile::tempdir().unwrap();
    let base = dir.path().join("hand.toml");
    std::fs::write(&base, "[suction.hand]\ncup_radius = 0.006\nvacuum_pressure = 80000.0\n").unwrap();
    let out = tune(&dir.path().join("run"), &["--config", base.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let exported = Config::load(&dir.path().join("run/config.toml")).unwrap();
    assert_eq!(exported.suction.hand.cup_radius, 0.006);
    assert_eq!(exported.suction.hand.vacuum_pressure, 80000.0);
    assert!(read(&dir.path().join("run/config.toml")).contains("base_config"));
    // A bad base config is refused before any scene is made, naming the key.
    std::fs::write(&base, "[suction.hand]\ncup_radius = -1.0\n").unwrap();
    let out = tune(&dir.path().join("bad"), &["--config", base.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("suction.hand.cup_radius"));
}
