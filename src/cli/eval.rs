//! `grasptune eval`: score a parameter set on a dataset or on built-in synthetic scenes: top-1
//! success, bin-clearing success, failures by reason and time per frame, with a per-scene CSV.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use clap::Args;
use grasptune::config::Config;
use grasptune::fsutil::write_atomic;
use grasptune::objective::{
    end_name, evaluate_observed, ClearingTotals, EvalObserver, EvalOptions, EvalScene, HandParams, Metrics, Objective,
    SceneResult,
};
use grasptune::sim::episode::{NoGraspView, TryView};
use grasptune::sim::judge::RobotError;
use grasptune::sim::{Cell, Hand, ObjectKind, Part};
use grasptune::tuning::{build_scenes, SceneSource};
use grasptune::{Error, Result};
use indicatif::ProgressBar;

use super::progress::bar;
use super::verdict_overlays;

/// Where the scenes come from: a dataset folder, synthetic scenes of one object type or of a
/// user's part.
#[derive(Args, Debug, Clone)]
pub(super) struct SourceArgs {
    /// A dataset folder (see datasets/README.md).
    #[arg(long, value_name = "DIR", conflicts_with_all = ["object", "part"], required_unless_present_any = ["object", "part"])]
    pub dataset: Option<PathBuf>,
    /// Built-in synthetic scenes of this object type (made in memory; nothing on disk needed).
    #[arg(long, value_name = "TYPE", conflicts_with = "part")]
    pub object: Option<String>,
    /// Synthetic scenes of your own part (see parts/README.md); `tune` takes several, one study each.
    #[arg(long, value_name = "PART.toml")]
    pub part: Vec<PathBuf>,
    /// With --object / --part: number of scenes.
    #[arg(long, default_value_t = 40, value_name = "N")]
    pub scenes: usize,
    /// With --object / --part: objects per pile (default: the type's typical pile size, the
    /// part's objects_per_pile).
    #[arg(long, value_name = "N")]
    pub objects: Option<usize>,
    /// With --object / --part: seed of the scenes.
    #[arg(long = "scene-seed", default_value_t = 0, value_name = "S")]
    pub scene_seed: u64,
    /// The cell (camera, sensor, bin, hands, robot errors; see cells/README.md) the scenes are
    /// made and judged in (default: the built-in cell, cells/paper.toml). A dataset carries its own.
    #[arg(long, value_name = "CELL.toml", conflicts_with = "dataset")]
    pub cell: Option<PathBuf>,
}

impl SourceArgs {
    /// The scene source, for one object type (`all` is handled by `tune`).
    pub(super) fn source(&self, kind: Option<ObjectKind>) -> Result<SceneSource> {
        match (&self.dataset, kind) {
            (Some(dir), _) => Ok(SceneSource::Dataset(dir.clone())),
            (None, Some(kind)) => {
                Ok(SceneSource::Synthetic { kind, scenes: self.scenes, objects: self.objects, seed: self.scene_seed })
            }
            (None, None) => Err(Error::Usage("give --dataset DIR or --object TYPE".into())),
        }
    }

    /// The scene source of one part file.
    pub(super) fn part_source(&self, path: &Path) -> Result<SceneSource> {
        let part = Arc::new(Part::load(path)?);
        Ok(SceneSource::Part { part, scenes: self.scenes, objects: self.objects, seed: self.scene_seed })
    }

    /// `options` in the `--cell` file's cell (unchanged without one).
    pub(super) fn in_cell(&self, options: EvalOptions) -> Result<EvalOptions> {
        match &self.cell {
            Some(path) => Ok(options.in_cell(&Cell::load(path)?)),
            None => Ok(options),
        }
    }
}

/// Flags of `eval`.
#[derive(Args, Debug)]
pub(super) struct EvalArgs {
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
    /// Also write every clearing try's frame into this folder, as `<scene>/<try>.png`: the grasp
    /// tried, drawn on the frame the estimator saw, with its verdict; and the last frame of an episode
    /// that ended on no_grasp (`<try>-no-grasp.png`, `.npy`, `-mask.png`) to rerun `detect` on.
    #[arg(long, value_name = "DIR")]
    pub clearing_overlays: Option<PathBuf>,
    /// A JSON summary for scripts: object, hand, scenes, top-1 success, the clearing figures,
    /// failures by reason and the median time per frame.
    #[arg(long, value_name = "FILE.json")]
    pub summary: Option<PathBuf>,
    /// Execute every grasp exactly where it was planned (no robot placement or hand-eye error).
    #[arg(long)]
    pub perfect_robot: bool,
}

/// Runs `eval`.
pub(super) fn run(args: EvalArgs) -> Result<()> {
    let kind = args.source.object.as_deref().map(str::parse::<ObjectKind>).transpose()?;
    let source = match args.source.part.as_slice() {
        [] => args.source.source(kind)?,
        [one] => args.source.part_source(one)?,
        _ => return Err(Error::Usage("eval takes one --part; tune takes several".into())),
    };
    // Checked before the scenes are made; read again below over the scenes' object type.
    if let Some(p) = &args.config {
        Config::load(p)?;
    }
    if let Some(p) = &args.report {
        if p.extension().and_then(|e| e.to_str()) != Some("csv") {
            return Err(Error::param("--report", format!("{}: expected a .csv file", p.display())));
        }
    }
    if let Some(p) = &args.summary {
        if p.extension().and_then(|e| e.to_str()) != Some("json") {
            return Err(Error::param("--summary", format!("{}: expected a .json file", p.display())));
        }
    }
    let mut options = args.source.in_cell(EvalOptions { seed: args.seed, ..EvalOptions::default() })?;
    if args.perfect_robot {
        options.robot = RobotError::perfect();
    }
    let total = source.planned_scenes() as u64;
    let pb = bar(total, "making scenes");
    let set = build_scenes(&source, &options, &|d| pb.set_position(d as u64))?;
    pb.finish_and_clear();
    let hand = args.hand.unwrap_or(set.hand);
    let config = Config::load_in_cell(args.config.as_deref(), set.kind, &options.hands)?;
    let params = HandParams::of(&config, hand);
    let pb = bar(set.scenes.len() as u64, "top-1 scenes");
    let top1 =
        evaluate_observed(&set.scenes, &params, &options, true, &ProgressObserver::new(&pb, &params, &options, None))?;
    pb.finish_and_clear();
    let geometry = set.scenes.iter().all(|s| s.pile.is_some());
    let clearing = if args.no_clearing || !geometry {
        None
    } else {
        let pb = bar(set.scenes.len() as u64, "bin-clearing episodes");
        let clearing_options = EvalOptions { objective: Objective::Clearing, ..options.clone() };
        let observer = ProgressObserver::new(&pb, &params, &clearing_options, args.clearing_overlays.as_deref());
        let m = evaluate_observed(&set.scenes, &params, &clearing_options, true, &observer)?;
        pb.finish_and_clear();
        observer.finish()?;
        Some(m)
    };

    println!("eval {} ({hand}), {} scenes, config: {}", source.describe(), set.scenes.len(), config_name(&args.config));
    println!("  top-1 success      {}", rate(top1.top1_success, top1.top1_tries));
    match clearing.as_ref().and_then(|c| c.clearing.as_ref()) {
        Some(c) => {
            println!(
                "  bin-clearing       success per try {}/{} = {:.1} %, objects removed {}/{} = {:.1} %",
                c.successes,
                c.tries,
                100.0 * c.success_per_try,
                c.objects_removed,
                c.objects,
                100.0 * c.objects_removed_share
            );
            let ends: Vec<String> = c.ends.iter().map(|(k, n)| format!("{k} {n}")).collect();
            println!("  episodes           {} ({})", c.episodes, ends.join(", "));
        }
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
    if let Some(dir) = &args.clearing_overlays {
        if clearing.is_some() {
            println!("  clearing overlays  {}/<scene>/<try>.png", dir.display());
        }
    }
    if let Some(p) = &args.report {
        write_atomic(p, &per_scene_csv(&top1, clearing.as_ref())?)?;
        println!("  per-scene report   {}", p.display());
    }
    if let Some(p) = &args.summary {
        let object = match &source {
            SceneSource::Part { part, .. } => Some(part.name.clone()),
            _ => set.kind.map(|k| k.name().to_string()),
        };
        let summary = EvalSummary::new(object, hand, &top1, clearing.as_ref());
        let text = serde_json::to_string_pretty(&summary).expect("a summary serialises") + "\n";
        write_atomic(p, text.as_bytes())?;
        println!("  summary            {}", p.display());
    }
    Ok(())
}

/// `--summary FILE.json`: the figures a script or a bar chart reads (fractions in 0..1).
#[derive(serde::Serialize)]
struct EvalSummary {
    object: Option<String>,
    hand: String,
    scenes: usize,
    top1_success: f64,
    clearing: Option<ClearingSummary>,
    failures: BTreeMap<String, usize>,
    ms_per_frame_median: f64,
}

/// The clearing block: the episodes' totals as the library counts them, and their failures.
#[derive(serde::Serialize)]
struct ClearingSummary {
    #[serde(flatten)]
    totals: ClearingTotals,
    failures: BTreeMap<String, usize>,
}

impl EvalSummary {
    fn new(object: Option<String>, hand: Hand, top1: &Metrics, clearing: Option<&Metrics>) -> EvalSummary {
        EvalSummary {
            object,
            hand: hand.to_string(),
            scenes: top1.per_scene.len(),
            top1_success: top1.top1_success,
            clearing: clearing.and_then(|m| {
                m.clearing.as_ref().map(|c| ClearingSummary { totals: c.clone(), failures: m.failures.clone() })
            }),
            failures: top1.failures.clone(),
            ms_per_frame_median: top1.ms_per_frame,
        }
    }
}

/// Moves the progress bar as scenes finish and counts the clearing tries in its message; with a
/// folder, also draws every clearing try's frame there, and the frame that ended an episode on
/// `no_grasp`.
struct ProgressObserver<'a> {
    bar: &'a ProgressBar,
    params: &'a HandParams,
    options: &'a EvalOptions,
    tries: AtomicUsize,
    overlays: Option<&'a Path>,
    first_error: Mutex<Option<Error>>,
}

impl<'a> ProgressObserver<'a> {
    fn new(bar: &'a ProgressBar, params: &'a HandParams, options: &'a EvalOptions, overlays: Option<&'a Path>) -> Self {
        ProgressObserver { bar, params, options, tries: AtomicUsize::new(0), overlays, first_error: Mutex::new(None) }
    }

    fn keep_first_error(&self, e: Error) {
        self.first_error.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(e);
    }

    /// The first error met while writing overlays, if any.
    fn finish(self) -> Result<()> {
        match self.first_error.into_inner().unwrap_or_else(|e| e.into_inner()) {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

impl EvalObserver for ProgressObserver<'_> {
    fn on_try(&self, scene: &EvalScene, t: &TryView<'_>) {
        let tries = self.tries.fetch_add(1, Ordering::Relaxed) + 1;
        self.bar.set_message(format!("bin-clearing episodes ({tries} tries)"));
        if let Some(dir) = self.overlays {
            if let Err(e) = verdict_overlays::write_try(scene, t, self.params, &dir.join(&scene.name)) {
                self.keep_first_error(e);
            }
        }
    }

    fn on_no_grasp(&self, scene: &EvalScene, f: &NoGraspView<'_>) {
        if let Some(dir) = self.overlays {
            let written = verdict_overlays::write_no_grasp(scene, f, self.params, self.options, &dir.join(&scene.name));
            if let Err(e) = written {
                self.keep_first_error(e);
            }
        }
    }

    fn on_scene(&self, _: &SceneResult) {
        self.bar.inc(1);
    }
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
                c.episode.map(|(_, e)| end_name(e).to_string()).unwrap_or_default(),
            ),
            None => (String::new(), String::new(), String::new()),
        };
        let success = if s.counted { (s.score > 0.5).to_string() } else { "unknown".into() };
        w.write_record([s.name.as_str(), &success, reason, &s.grasps_found.to_string(), &ms, &tries, &succ, &end])
            .map_err(err)?;
    }
    w.into_inner().map_err(|e| Error::Usage(format!("per-scene CSV: {e}")))
}
