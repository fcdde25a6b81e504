//! `grasptune eval`: score a parameter set on a dataset or on built-in synthetic scenes: top-1
//! success, bin-clearing success, failures by reason and time per frame, with a per-scene CSV.

use std::path::PathBuf;

use clap::Args;
use grasptune::config::Config;
use grasptune::fsutil::write_atomic;
use grasptune::objective::{evaluate, EvalOptions, HandParams, Metrics, Objective};
use grasptune::sim::{Hand, ObjectKind};
use grasptune::tuning::{build_scenes, SceneSource};
use grasptune::{Error, Result};

use super::progress::bar;
use super::verdict_overlays;

/// Where the scenes come from: a dataset folder or synthetic scenes of one object type.
#[derive(Args, Debug, Clone)]
pub struct SourceArgs {
    /// A dataset folder (see datasets/README.md).
    #[arg(long, value_name = "DIR", conflicts_with = "object", required_unless_present = "object")]
    pub dataset: Option<PathBuf>,
    /// Built-in synthetic scenes of this object type (made in memory; nothing on disk needed).
    #[arg(long, value_name = "TYPE")]
    pub object: Option<String>,
    /// With --object: number of scenes.
    #[arg(long, default_value_t = 40, value_name = "N")]
    pub scenes: usize,
    /// With --object: objects per pile (default: the type's typical pile size).
    #[arg(long, value_name = "N")]
    pub objects: Option<usize>,
    /// With --object: seed of the scenes.
    #[arg(long = "scene-seed", default_value_t = 0, value_name = "S")]
    pub scene_seed: u64,
}

impl SourceArgs {
    /// The scene source, for one object type (`all` is handled by `tune`).
    pub fn source(&self, kind: Option<ObjectKind>) -> Result<SceneSource> {
        match (&self.dataset, kind) {
            (Some(dir), _) => Ok(SceneSource::Dataset(dir.clone())),
            (None, Some(kind)) => {
                Ok(SceneSource::Synthetic { kind, scenes: self.scenes, objects: self.objects, seed: self.scene_seed })
            }
            (None, None) => Err(Error::Usage("give --dataset DIR or --object TYPE".into())),
        }
    }
}

/// Flags of `eval`.
#[derive(Args, Debug)]
pub struct EvalArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// The hand (default: the hand the paper used for the object type / the dataset's hand).
    #[arg(long, value_name = "two-finger|suction")]
    pub hand: Option<Hand>,
    /// Parameter file (default: the built-in defaults).
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Per-scene CSV report.
    #[arg(long, value_name = "FILE.csv")]
    pub report: Option<PathBuf>,
    /// Skip the bin-clearing episodes (physics re-settling after every pick; slower than top-1).
    #[arg(long)]
    pub no_clearing: bool,
    /// Seed of the clearing episodes' sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write one overlay PNG per scene into this folder: the top 5 grasps with the judge's
    /// verdict (`ok` or the failure reason) beside each.
    #[arg(long, value_name = "DIR")]
    pub overlays: Option<PathBuf>,
}

/// Runs `eval`.
pub fn run(args: EvalArgs) -> Result<()> {
    let kind = args.source.object.as_deref().map(str::parse::<ObjectKind>).transpose()?;
    let source = args.source.source(kind)?;
    // Checked before the scenes are made; read again below over the scenes' object type.
    if let Some(p) = &args.config {
        Config::load(p)?;
    }
    if let Some(p) = &args.report {
        if p.extension().and_then(|e| e.to_str()) != Some("csv") {
            return Err(Error::param("--report", format!("{}: expected a .csv file", p.display())));
        }
    }
    let options = EvalOptions { seed: args.seed, ..EvalOptions::default() };
    let total = match &source {
        SceneSource::Synthetic { scenes, .. } => *scenes as u64,
        SceneSource::Dataset(_) => 0,
    };
    let pb = bar(total, "making scenes");
    let set = build_scenes(&source, &options, &|d| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    let hand = args.hand.unwrap_or(set.hand);
    let config = Config::load_for(args.config.as_deref(), set.kind)?;
    let params = match hand {
        Hand::TwoFinger => HandParams::TwoFinger(config.two_finger.clone()),
        Hand::Suction => HandParams::Suction(config.suction.clone()),
    };
    let top1 = evaluate(&set.scenes, &params, &options, true)?;
    let geometry = set.scenes.iter().all(|s| s.pile.is_some());
    let clearing = if args.no_clearing || !geometry {
        None
    } else {
        let pb = bar(1, "bin-clearing episodes");
        let m =
            evaluate(&set.scenes, &params, &EvalOptions { objective: Objective::Clearing, ..options.clone() }, true)?;
        pb.finish_and_clear();
        Some(m)
    };

    println!("eval {} ({hand}), {} scenes, config: {}", source.describe(), set.scenes.len(), config_name(&args.config));
    println!("  top-1 success      {}", rate(top1.top1_success, top1.top1_tries));
    match &clearing {
        Some(c) => println!(
            "  bin-clearing       {}  over {} episodes",
            rate(c.clearing_success.unwrap_or(0.0), c.clearing_tries),
            c.per_scene.len()
        ),
        None if !geometry => println!("  bin-clearing       n/a (scenes without geometry)"),
        None => println!("  bin-clearing       skipped (--no-clearing)"),
    }
    println!("  top-1 failures     {}", failures(&top1));
    if let Some(c) = &clearing {
        println!("  clearing failures  {}", failures(c));
    }
    println!("  time per frame     {:.1} ms (median)", top1.ms_per_frame);
    if let Some(dir) = &args.overlays {
        verdict_overlays::write(&set.scenes, &params, &options, dir)?;
        println!("  overlays           {}/<scene>.png", dir.display());
    }
    if let Some(p) = &args.report {
        write_atomic(p, &per_scene_csv(&top1, clearing.as_ref())?)?;
        println!("  per-scene report   {}", p.display());
    }
    Ok(())
}

fn config_name(p: &Option<PathBuf>) -> String {
    p.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "defaults".into())
}

fn rate(r: f64, tries: usize) -> String {
    let successes = (r * tries as f64).round() as usize;
    format!("{successes}/{tries} = {:.1} %", 100.0 * r)
}

fn failures(m: &Metrics) -> String {
    if m.failures.is_empty() {
        return "none".into();
    }
    let mut v: Vec<(&String, &usize)> = m.failures.iter().collect();
    v.sort_by(|a, b| b.1.cmp(a.1).then(a.0.cmp(b.0)));
    v.iter().map(|(k, n)| format!("{k} {n}")).collect::<Vec<_>>().join(", ")
}

fn per_scene_csv(top1: &Metrics, clearing: Option<&Metrics>) -> Result<Vec<u8>> {
    let err = |e: csv::Error| Error::Usage(format!("per-scene CSV: {e}"));
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record([
        "scene",
        "top1_success",
        "top1_reason",
        "grasps_found",
        "detect_ms",
        "clearing_tries",
        "clearing_successes",
        "clearing_end",
    ])
    .map_err(err)?;
    for (i, s) in top1.per_scene.iter().enumerate() {
        let v = s.verdicts.first();
        let reason = v.and_then(|v| v.reason).map(|r| r.name()).unwrap_or("");
        let ms = s.detect_ms.first().map(|m| format!("{m:.3}")).unwrap_or_default();
        let c = clearing.and_then(|c| c.per_scene.get(i));
        let (tries, succ, end) = match c {
            Some(c) => (
                c.tries.to_string(),
                c.successes.to_string(),
                c.episode.as_ref().map(|(_, e)| format!("{e:?}").to_lowercase()).unwrap_or_default(),
            ),
            None => (String::new(), String::new(), String::new()),
        };
        let success = if s.counted { (s.score > 0.5).to_string() } else { "unknown".into() };
        w.write_record([s.name.as_str(), &success, reason, &s.grasps_found.to_string(), &ms, &tries, &succ, &end])
            .map_err(err)?;
    }
    w.into_inner().map_err(|e| Error::Usage(format!("per-scene CSV: {e}")))
}
