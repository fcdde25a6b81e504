//! `grasptune tune`: search the estimator's parameters against simulated grasp outcomes (or a
//! dataset), per object type; export the tuned config, trials.csv, summary.csv and plots.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use clap::{Args, ValueEnum};
use grasptune::objective::{EvalOptions, Objective};
use grasptune::sim::{Hand, ObjectKind};
use grasptune::tuning::CLEARING_PILES;
use grasptune::tuning::{
    part_studies, run_tune_worker, write_summary_csv, PlannedStudy, TuneOptions, TuneProgress, TuneSummary,
};
use grasptune::{Error, Result};
use indicatif::ProgressBar;

use super::eval::SourceArgs;
use super::progress::bar;
use super::storage::StorageArgs;

/// What each scene is scored by.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub(super) enum ObjectiveArg {
    /// Success of the rank-1 grasp on each scene.
    Top1,
    /// Success rate of a bin-clearing episode per scene (slower: physics after every pick).
    Clearing,
}

/// Flags of `tune`.
#[derive(Args, Debug)]
pub(super) struct TuneArgs {
    #[command(flatten)]
    pub source: SourceArgs,
    /// The hand (default: the paper's hand for the object type / the dataset's hand).
    #[arg(long, value_name = "two-finger|suction")]
    pub hand: Option<Hand>,
    /// Configs to try per object type (pruned ones included).
    #[arg(long, default_value_t = 40, value_name = "N")]
    pub trials: usize,
    /// Optional cap on scene evaluations per object type.
    #[arg(long, value_name = "N")]
    pub max_scene_evals: Option<u64>,
    /// Sampler: default, random, sobol, tpe, cmaes, gp, nelder-mead, pso.
    #[arg(long, default_value = "default", value_name = "NAME")]
    pub sampler: String,
    /// Trials evaluated at once.
    #[arg(long, default_value_t = 2, value_name = "N")]
    pub jobs: usize,
    /// Seed of the split, the sampler and the racing (scenes have --scene-seed).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output folder (default: reports/<object>-<hand>/, or reports/ for --object all).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Continue a killed run from its journal, without re-running finished trials.
    #[arg(long)]
    pub resume: bool,
    /// What a scene is scored by.
    #[arg(long, value_enum, default_value_t = ObjectiveArg::Top1)]
    pub objective: ObjectiveArg,
    /// Optional constraint: a scene whose detection takes longer than this (ms) scores 0.
    #[arg(long, value_name = "MS")]
    pub max_ms_per_frame: Option<f64>,
    /// Evaluate every trial on every tuning scene (no racing).
    #[arg(long)]
    pub no_racing: bool,
    /// Let the sampler choose trial 0 too, instead of starting from the default config.
    #[arg(long)]
    pub no_warm_start: bool,
    /// Share of scenes held out for testing (and again for choosing the exported config).
    #[arg(long, default_value_t = 0.25, value_name = "F")]
    pub test_fraction: f64,
    /// Also run bin-clearing episodes on the test scenes for summary.csv.
    #[arg(long)]
    pub clearing_report: bool,
    /// The base of every trial, read over the type's defaults: your hand (`[two_finger.hand]`,
    /// `[suction.hand]`; never tuned) and any settings to start from.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Most piles the clearing episodes run on (the export's confirmation, the clearing report):
    /// each re-settles its pile with physics after every pick.
    #[arg(long, default_value_t = CLEARING_PILES, value_name = "N")]
    pub clearing_piles: usize,
    #[command(flatten)]
    pub storage: StorageArgs,
}

/// Runs `tune`.
pub(super) fn run(args: TuneArgs) -> Result<()> {
    // One study per object type or per part file (all loaded first: a bad file fails before any work).
    let studies: Vec<PlannedStudy> = if args.source.part.is_empty() {
        let kinds: Vec<Option<ObjectKind>> = match args.source.object.as_deref() {
            Some("all") => ObjectKind::ALL.iter().map(|&k| Some(k)).collect(),
            Some(name) => vec![Some(name.parse::<ObjectKind>()?)],
            None => vec![None],
        };
        kinds
            .into_iter()
            .map(|kind| Ok(PlannedStudy::of_source(args.source.source(kind)?, kind, args.hand)))
            .collect::<Result<_>>()?
    } else {
        let s = &args.source;
        part_studies(&s.part, args.hand, s.scenes, s.objects, s.scene_seed)?
    };
    if studies.len() > 1 && args.hand.is_some() && args.source.part.is_empty() {
        return Err(Error::Usage("--object all tunes each type with its own hand; drop --hand".into()));
    }
    let all = studies.len() > 1;
    let cell_options = args.source.in_cell(EvalOptions::default())?;
    let root = args.out.clone().unwrap_or_else(|| PathBuf::from("reports"));
    let mut rows: Vec<TuneSummary> = Vec::new();
    for study in studies {
        let out = study.out(&root, all, args.out.is_some());
        let name = study.name;
        let opts = TuneOptions {
            source: study.source,
            hand: study.hand,
            trials: args.trials,
            max_scene_evals: args.max_scene_evals,
            sampler: args.sampler.clone(),
            jobs: args.jobs,
            seed: args.seed,
            out: out.clone(),
            resume: args.resume,
            racing: !args.no_racing,
            warm_start: !args.no_warm_start,
            max_ms_per_frame: args.max_ms_per_frame,
            test_fraction: args.test_fraction,
            eval: EvalOptions {
                objective: match args.objective {
                    ObjectiveArg::Top1 => Objective::Top1,
                    ObjectiveArg::Clearing => Objective::Clearing,
                },
                seed: args.seed,
                ..cell_options.clone()
            },
            clearing_report: args.clearing_report,
            base_config: args.config.clone(),
            clearing_piles: args.clearing_piles,
            storage: args.storage.shared(all.then_some(name.as_str()))?,
            cell: args.source.cell.clone(),
        };
        let pb: Arc<Mutex<Option<ProgressBar>>> = Arc::new(Mutex::new(None));
        let label = name.clone();
        let progress = {
            let pb = pb.clone();
            Arc::new(move |p: TuneProgress| {
                let mut slot = pb.lock().expect("progress lock");
                match p {
                    TuneProgress::Scenes { done, total } => {
                        let b = slot.get_or_insert_with(|| bar(total as u64, &format!("{label}: scenes")));
                        b.set_position(done as u64);
                    }
                    TuneProgress::Trials { done, total, .. } => {
                        if slot
                            .as_ref()
                            .is_some_and(|b| b.length() != Some(total as u64) || !b.message().contains("trials"))
                        {
                            slot.take().expect("checked").finish_and_clear();
                        }
                        let b = slot.get_or_insert_with(|| bar(total as u64, &format!("{label}: trials")));
                        b.set_position(done as u64);
                    }
                    TuneProgress::Reporting => {
                        if let Some(b) = slot.take() {
                            b.finish_and_clear();
                        }
                    }
                }
                ControlFlow::Continue(())
            })
        };
        let summary = run_tune_worker(&opts, progress);
        if let Some(b) = pb.lock().expect("progress lock").take() {
            b.finish_and_clear();
        }
        let Some(summary) = summary? else {
            let study = opts.storage.as_ref().map_or(String::new(), |s| s.study.clone());
            println!(
                "{name}: study `{study}` has spent its budget; another worker writes the exports (or run with --report-only)"
            );
            continue;
        };
        print_summary(&summary, &out);
        rows.push(summary);
    }
    if all {
        let path = root.join("summary.csv");
        write_summary_csv(&path, &rows)?;
        let mean = |f: fn(&TuneSummary) -> f64, hand: &str| {
            let v: Vec<f64> = rows.iter().filter(|r| r.hand == hand).map(f).collect();
            100.0 * v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        for hand in ["two-finger", "suction"] {
            println!(
                "mean top-1 success on test scenes, {hand}: default {:.1} % -> tuned {:.1} %",
                mean(|r| r.default_top1_test, hand),
                mean(|r| r.tuned_top1_test, hand)
            );
        }
        println!("summary of all studies: {}", path.display());
    }
    Ok(())
}

/// How the exported config was chosen, for the summary line.
fn selection_note(s: &TuneSummary) -> String {
    let piles = format!("+{} / -{} piles, p = {:.2}", s.confirm_piles_better, s.confirm_piles_worse, s.confirm_sign_p);
    if !s.exported_default {
        format!("; its lead held on the selection piles ({piles}; clearing episodes of simulated piles, fresh views of recorded ones)")
    } else if s.screened == 0 {
        "; no trial beat the default on the selection scenes: the default is exported".to_string()
    } else {
        format!(
            "; {} trial(s) beat the default on the selection scenes, but did not confirm it on the selection piles (best: {piles}): the default is exported",
            s.screened
        )
    }
}

fn print_summary(s: &TuneSummary, out: &std::path::Path) {
    let pct = |x: f64| format!("{:.1} %", 100.0 * x);
    let what = if s.object.is_empty() { s.hand.clone() } else { format!("{} ({})", s.object, s.hand) };
    println!(
        "{what}: test scenes ({}) default {} -> tuned {} (+{} / -{} scenes, sign test p = {:.2}); tuning scenes ({}) {} -> {}; {} trials ({} pruned), {} scene evaluations ({} without racing){}",
        s.test_scenes,
        pct(s.default_test),
        pct(s.tuned_test),
        s.test_scenes_better,
        s.test_scenes_worse,
        s.test_sign_p,
        s.tune_scenes,
        pct(s.default_tune),
        pct(s.tuned_tune),
        s.trials,
        s.pruned,
        s.scene_evals,
        s.scene_evals_unraced,
        selection_note(s)
    );
    if let (Some(d), Some(t), Some(dr), Some(tr)) =
        (s.default_clearing_test, s.tuned_clearing_test, s.default_removed_test, s.tuned_removed_test)
    {
        println!(
            "  bin clearing on the test piles: success per try {} -> {}, objects removed {} -> {}",
            pct(d),
            pct(t),
            pct(dr),
            pct(tr)
        );
    }
    println!(
        "  {:.0} s (scenes {:.0}, search {:.0}, export {:.0})  config: {}  reports: {}",
        s.seconds_scenes + s.seconds_search + s.seconds_export,
        s.seconds_scenes,
        s.seconds_search,
        s.seconds_export,
        s.config,
        out.display()
    );
}
