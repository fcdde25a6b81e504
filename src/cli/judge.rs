//! `grasptune judge`: score grasps made by any detector (the contract's JSON, one file per scene)
//! against a dataset's truth, so that the simulator doubles as a benchmark.

use std::path::{Path, PathBuf};

use clap::Args;
use grasptune::config::Config;
use grasptune::dataset::Dataset;
use grasptune::fsutil::write_atomic;
use grasptune::grasp::{SuctionGrasp, TwoFingerGrasp};
use grasptune::objective::{judge_candidate, EvalOptions, EvalScene};
use grasptune::report::output::read_output;
use grasptune::sim::episode::Candidate;
use grasptune::sim::judge::{FailureReason, JudgeParams, RobotError};
use grasptune::sim::Hand;
use grasptune::{Error, Result};

/// Flags of `judge`.
#[derive(Args, Debug)]
pub(super) struct JudgeArgs {
    /// The dataset whose truth decides.
    #[arg(long, value_name = "DIR")]
    pub dataset: PathBuf,
    /// A folder of `<scene>.json` files (the `detect` output contract), or one JSON file for a dataset
    /// of one scene.
    #[arg(long, value_name = "DIR|FILE.json")]
    pub grasps: PathBuf,
    /// Per-scene CSV report.
    #[arg(long, value_name = "FILE.csv")]
    pub report: Option<PathBuf>,
    /// The config whose hand (`[two_finger.hand]`, `[suction.hand]`) the grasps were planned for
    /// (default: the built-in hands, with the cup of the dataset's object type).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Execute every grasp exactly where it was planned (no robot placement or hand-eye error).
    #[arg(long)]
    pub perfect_robot: bool,
}

/// The hand a detect JSON file is for.
fn hand_of(path: &Path) -> Result<Hand> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| Error::format(path, format!("not JSON: {e}")))?;
    v.get("hand")
        .and_then(|h| h.as_str())
        .ok_or_else(|| Error::format(path, "no `hand` field: not a grasptune detect output"))?
        .parse()
        .map_err(|e: Error| Error::format(path, e.to_string()))
}

/// The rank-1 grasp of a detect JSON file, or `None` when it holds no grasp.
fn best_grasp(path: &Path) -> Result<Option<Candidate>> {
    let mut c: Vec<Candidate> = match hand_of(path)? {
        Hand::TwoFinger => {
            read_output::<TwoFingerGrasp>(path, Hand::TwoFinger)?.grasps.into_iter().map(Candidate::TwoFinger).collect()
        }
        Hand::Suction => {
            read_output::<SuctionGrasp>(path, Hand::Suction)?.grasps.into_iter().map(Candidate::Suction).collect()
        }
    };
    c.sort_by_key(|g| g.rank());
    Ok(c.into_iter().next())
}

/// Runs `judge`.
pub(super) fn run(args: JudgeArgs) -> Result<()> {
    let ds = Dataset::open(&args.dataset)?;
    let single = args.grasps.is_file();
    if single && ds.len() != 1 {
        return Err(Error::Usage(format!(
            "--grasps {} is one file but the dataset has {} scenes: give a folder of <scene>.json files",
            args.grasps.display(),
            ds.len()
        )));
    }
    if !single && !args.grasps.is_dir() {
        return Err(Error::io(&args.grasps, std::io::Error::from(std::io::ErrorKind::NotFound)));
    }
    let robot = if args.perfect_robot { RobotError::perfect() } else { RobotError::default() };
    let options = EvalOptions { robot, ..EvalOptions::default() };
    // The hands of the config (the grasps files do not say which hand they were planned for).
    let config = Config::load_for(args.config.as_deref(), ds.meta.object)?;
    let judge = JudgeParams {
        two_finger: config.two_finger.hand.clone(),
        suction: config.suction.hand.clone(),
        ..options.judge.clone()
    };
    let (mut tries, mut successes, mut missing) = (0usize, 0usize, 0usize);
    let mut failures: std::collections::BTreeMap<&'static str, usize> = Default::default();
    let mut rows = vec![["scene".to_string(), "success".into(), "reason".into()]];
    for i in 0..ds.len() {
        let scene = ds.load_scene(i)?;
        let file = if single { args.grasps.clone() } else { args.grasps.join(format!("{}.json", scene.name)) };
        if !file.exists() {
            missing += 1;
            continue;
        }
        let eval = EvalScene::from_loaded(&scene, &options);
        // The rank-1 grasp, placed as `eval` places its rank-1 grasps.
        let placement = options.placement(&eval, 0);
        let verdict = match best_grasp(&file)? {
            Some(c) => judge_candidate(&eval, &c, &judge, &placement)?,
            None => Some(grasptune::sim::judge::Verdict::failure(FailureReason::NoGrasp, None)),
        };
        let Some(v) = verdict else {
            rows.push([scene.name.clone(), "unknown".into(), String::new()]);
            continue;
        };
        tries += 1;
        successes += v.success as usize;
        let reason = v.reason.map(|r| r.name()).unwrap_or("");
        if let Some(r) = v.reason {
            *failures.entry(r.name()).or_default() += 1;
        }
        rows.push([scene.name.clone(), v.success.to_string(), reason.to_string()]);
    }
    if tries == 0 {
        return Err(Error::Usage(format!(
            "no scene of {} has a grasps file in {}",
            ds.root.display(),
            args.grasps.display()
        )));
    }
    println!(
        "judge {}: top-1 success {successes}/{tries} = {:.1} %{}",
        ds.root.display(),
        100.0 * successes as f64 / tries as f64,
        if missing > 0 { format!(" ({missing} scenes without a grasps file skipped)") } else { String::new() }
    );
    let f: Vec<String> = failures.iter().map(|(k, n)| format!("{k} {n}")).collect();
    println!("  failures: {}", if f.is_empty() { "none".into() } else { f.join(", ") });
    if let Some(p) = &args.report {
        let mut w = csv::Writer::from_writer(Vec::new());
        for r in &rows {
            w.write_record(r).map_err(|e| Error::Usage(format!("report CSV: {e}")))?;
        }
        write_atomic(p, &w.into_inner().map_err(|e| Error::Usage(format!("report CSV: {e}")))?)?;
        println!("  per-scene report: {}", p.display());
    }
    Ok(())
}
