//! One tuning run: scenes → split → a racing study over the estimator's search space → the exported
//! config chosen on held-out scenes → reports.
//!
//! The scenes are split three ways (seeded): *tuning* scenes the study races on, *selection* scenes on
//! which the best few trials and the default are compared to choose the exported config (so the choice
//! is made on scenes it was not tuned on), and *test* scenes used only to report. Every report gives
//! the default's and the tuned config's scores on the tuning and the test scenes.
//!
//! A candidate that beats the default on the selection scenes must confirm it by a sign test over the
//! selection piles: on simulated piles, in a bin-clearing episode of each (the racing objective,
//! top-1, is the cheap proxy; clearing is what is exported for); on recorded frames without geometry,
//! on [`CONFIRMATION_OBSERVATIONS`] fresh observations of each (the scene itself). On one top-1
//! frame per pile, which of two near-equal grasps ranks first flips with the noise, so a changed
//! config re-draws a quarter of the outcomes, and a config merely lucky on those frames would be
//! exported.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use grasptune_tuner::write_trials_csv;
use grasptune_tuner::{
    param_importance, sampler_by_name, sign_test_p_value, split_scenes, Budget, CsvObserver, FinishedTrial, Observer,
    StudyView, TrialState, TunerError,
};
use rayon::prelude::*;
use serde::Serialize;

use super::scenes::{build_scenes, reobservations, SceneSet, SceneSource};
use super::shared::SharedStudy;
use super::space::apply;
use super::study::{check_jobs, check_trials, new_study, racing_config, TrialObjective};
use crate::config::Config;
use crate::dataset::scene_seed;
use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::objective::{evaluate, evaluate_scene, EvalOptions, EvalScene, HandParams, Metrics, Objective, SceneResult};
use crate::params::Tunable;
use crate::report::plots::{best_so_far_plot, importance_plot};
use crate::sim::{Hand, ObjectKind};
use crate::suction::SuctionParams;
use crate::two_finger::TwoFingerParams;

/// Everything a tuning run is told.
#[derive(Clone, Debug)]
pub struct TuneOptions {
    /// Where the scenes come from.
    pub source: SceneSource,
    /// The hand to tune (default: the scenes' hand).
    pub hand: Option<Hand>,
    /// Trials (configs tried), including pruned ones.
    pub trials: usize,
    /// Optional cap on scene evaluations (the budget racing saves).
    pub max_scene_evals: Option<u64>,
    /// Sampler name (see `grasptune_tuner::SAMPLER_NAMES`).
    pub sampler: String,
    /// Trials evaluated at once.
    pub jobs: usize,
    /// Seed of the split, the sampler and the racing order.
    pub seed: u64,
    /// Output folder (config, CSVs, plots, journal).
    pub out: PathBuf,
    /// Continue the run journaled in `out` instead of starting a new one.
    pub resume: bool,
    /// Prune configs that a paired test says are worse than the incumbent (irace-style).
    pub racing: bool,
    /// Start the study from the default config (trial 0), so its best on the tuning scenes is
    /// never below the default's and racing has a good incumbent from the start.
    pub warm_start: bool,
    /// Per-frame detection time limit (ms): a scene whose detection takes longer scores 0.
    pub max_ms_per_frame: Option<f64>,
    /// Share of scenes held out for the test report, and for the selection of the exported config.
    pub test_fraction: f64,
    /// How the scenes are scored, and the simulated robot.
    pub eval: EvalOptions,
    /// Also run bin-clearing episodes on the test scenes for the report (slower: physics).
    pub clearing_report: bool,
    /// A config read over the scenes' type defaults as the base of every trial: the user's hand
    /// (`[two_finger.hand]`, `[suction.hand]`, never tuned) and any setting to start from. `None` =
    /// the type's defaults.
    pub base_config: Option<PathBuf>,
    /// Most piles clearing episodes run on (confirmation, report); see [`CLEARING_PILES`].
    pub clearing_piles: usize,
    /// A study shared with other workers (`--storage`, `--study`) instead of the local journal.
    pub storage: Option<SharedStudy>,
}

/// What a run produced.
#[derive(Clone, Debug, Serialize)]
pub struct TuneSummary {
    /// Object type (empty for a dataset without one).
    pub object: String,
    /// Hand.
    pub hand: String,
    /// Scene counts of the split.
    pub tune_scenes: usize,
    /// Scenes the exported config was chosen on.
    pub selection_scenes: usize,
    /// Scenes only reported on.
    pub test_scenes: usize,
    /// Default params, tuning scenes: the objective.
    pub default_tune: f64,
    /// Tuned params, tuning scenes.
    pub tuned_tune: f64,
    /// Default params, test scenes.
    pub default_test: f64,
    /// Tuned params, test scenes.
    pub tuned_test: f64,
    /// Top-1 success on the test scenes, default.
    pub default_top1_test: f64,
    /// Top-1 success on the test scenes, tuned.
    pub tuned_top1_test: f64,
    /// Bin-clearing success per try on the test piles, default (empty when not run).
    pub default_clearing_test: Option<f64>,
    /// Bin-clearing success per try on the test piles, tuned.
    pub tuned_clearing_test: Option<f64>,
    /// Share of the test piles' objects the default's clearing episodes removed (empty when not run).
    pub default_removed_test: Option<f64>,
    /// Share of the test piles' objects the tuned config's clearing episodes removed.
    pub tuned_removed_test: Option<f64>,
    /// Median detection time per frame, default (ms).
    pub default_ms_per_frame: f64,
    /// Median detection time per frame, tuned (ms).
    pub tuned_ms_per_frame: f64,
    /// Trials run.
    pub trials: usize,
    /// Trials stopped early by racing.
    pub pruned: usize,
    /// Scene evaluations spent by the study.
    pub scene_evals: u64,
    /// Scene evaluations the same trials would have cost without racing.
    pub scene_evals_unraced: u64,
    /// Test scenes on which the tuned config scored higher than the default (top-1: it succeeded,
    /// the default failed). 0 when the default is exported.
    pub test_scenes_better: usize,
    /// Test scenes on which the tuned config scored lower than the default. 0 when the default is
    /// exported.
    pub test_scenes_worse: usize,
    /// Two-sided exact sign test of those two counts
    /// ([`grasptune_tuner::sign_test_p_value`]): small = the test-scene difference
    /// is more than the scenes' luck. 1 when they are equal.
    pub test_sign_p: f64,
    /// Trials among the best few that beat the default on the selection scenes (and so were checked
    /// on fresh observations of them).
    pub screened: usize,
    /// Selection piles on which the exported config (when the default is exported: the best
    /// screened trial, if any) beat the default on the fresh observations. Confirmation is raced:
    /// a refused trial's counts cover the piles judged until it could no longer pass.
    pub confirm_piles_better: usize,
    /// Selection piles on which it lost to the default there.
    pub confirm_piles_worse: usize,
    /// Two-sided exact sign test of those two counts; a trial is exported only at
    /// `p <= 0.1` (and more piles won than lost).
    pub confirm_sign_p: f64,
    /// Whether the exported config is the default: no tuned config beat it on the selection scenes,
    /// confirmed that on fresh observations of them (sign test) and beat it over the tuning and
    /// selection scenes together.
    pub exported_default: bool,
    /// The exported config file.
    pub config: String,
    /// Wall time spent making (or loading) the scenes (s).
    pub seconds_scenes: f64,
    /// Wall time of the study's trials in this process (s; a resumed run counts only its own).
    pub seconds_search: f64,
    /// Wall time of choosing the exported config and scoring it on the test scenes (s).
    pub seconds_export: f64,
}

/// Progress events for a front end's progress bar.
#[derive(Clone, Copy, Debug)]
pub enum TuneProgress {
    /// `done` of `total` scenes made.
    Scenes {
        /// Scenes made so far.
        done: usize,
        /// Scenes to make.
        total: usize,
    },
    /// `done` of `total` trials finished.
    Trials {
        /// Trials finished so far (resumed ones included).
        done: usize,
        /// Trials to run (the run may end sooner when a scene-evaluation cap is reached).
        total: usize,
        /// The best complete trial's score on the tuning scenes so far (`None` before the first).
        best: Option<f64>,
    },
    /// Final evaluations on the held-out scenes.
    Reporting,
}

/// A progress callback, shared with the tuner's observer (hence `Arc` and `'static`).
///
/// Returning `ControlFlow::Break(())` stops the run: right after the scenes are built (scene
/// events may come from worker threads), after the trial just finished (it is journaled, so
/// `resume` continues from there), or before the final report; [`run_tune`] then returns
/// [`Error::Usage`] saying so.
pub type ProgressFn = std::sync::Arc<dyn Fn(TuneProgress) -> ControlFlow<()> + Send + Sync>;

/// The message of a run stopped by its progress callback.
fn stopped(out: &Path) -> Error {
    Error::Usage(format!(
        "tuning stopped by the progress callback; the trials finished so far are journaled in {} (resume to continue)",
        out.display()
    ))
}

/// Forwards every finished trial to the progress callback; a `Break` stops the study.
struct CallbackObserver {
    progress: ProgressFn,
    total: usize,
}

impl Observer for CallbackObserver {
    fn on_trial(&mut self, view: &StudyView<'_>, _: &FinishedTrial) -> grasptune_tuner::Result<()> {
        let best = view.best.and_then(FinishedTrial::value);
        match (self.progress)(TuneProgress::Trials { done: view.trials.len(), total: self.total, best }) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(TunerError::Stopped { by: "the progress callback".into() }),
        }
    }
}

/// The estimator-specific part of a run, so that the rest is written once for both hands.
trait HandOps: Tunable + Send + Sync + 'static {
    fn wrap(self) -> HandParams;
    fn into_config(self) -> Config;
    /// This estimator's table of `config`.
    fn of(config: Config) -> Self;
}

impl HandOps for TwoFingerParams {
    fn wrap(self) -> HandParams {
        HandParams::TwoFinger(self)
    }
    fn into_config(self) -> Config {
        Config { two_finger: self, ..Config::default() }
    }
    fn of(config: Config) -> Self {
        config.two_finger
    }
}

impl HandOps for SuctionParams {
    fn wrap(self) -> HandParams {
        HandParams::Suction(self)
    }
    fn into_config(self) -> Config {
        Config { suction: self, ..Config::default() }
    }
    fn of(config: Config) -> Self {
        config.suction
    }
}

/// One scene's score for a trial's parameters, as the tuner races on it. A sampled combination that
/// breaks a relation between parameters (say min_opening above max_opening) is a config that cannot
/// run: it scores 0 like a failed grasp, as does a scene that cannot be scored or (with `max_ms`) a
/// detection slower than `max_ms` milliseconds per frame.
pub fn trial_scene_score(params: &HandParams, scene: &EvalScene, eval: &EvalOptions, max_ms: Option<f64>) -> f64 {
    if params.validate().is_err() {
        return 0.0;
    }
    match evaluate_scene(scene, params, eval) {
        Ok(r) if r.counted => {
            let slow = max_ms.is_some_and(|max| r.detect_ms.iter().any(|&ms| ms > max));
            if slow {
                0.0
            } else {
                r.score
            }
        }
        _ => 0.0,
    }
}

/// Runs a tuning run per `opts`, writing into `opts.out`; see the module docs. With a shared study
/// ([`TuneOptions::storage`]) this is one worker of it, and an error if another worker writes the
/// exports: see [`run_tune_worker`].
pub fn run_tune(opts: &TuneOptions, progress: ProgressFn) -> Result<TuneSummary> {
    run_tune_worker(opts, progress)?.ok_or_else(|| {
        Error::Usage(format!(
            "study `{}`: its budget is spent and another worker writes the exports; run with --report-only to write them here",
            opts.storage.as_ref().map_or("", |s| s.study.as_str())
        ))
    })
}

/// As [`run_tune`]; with a shared study, `None` when the budget is spent and another worker (the
/// first to see the study finished) writes the exports.
pub fn run_tune_worker(opts: &TuneOptions, progress: ProgressFn) -> Result<Option<TuneSummary>> {
    validate(opts)?;
    let journal = opts.out.join("journal.jsonl");
    if let Some(shared) = &opts.storage {
        shared.validate()?;
        if opts.resume {
            return Err(Error::Usage(
                "--resume continues a local journal; a --storage study is continued by starting a worker".into(),
            ));
        }
    } else if journal.exists() && !opts.resume {
        return Err(Error::Usage(format!(
            "{} holds a tuning journal: pass --resume to continue that run, or choose another --out",
            opts.out.display()
        )));
    }
    std::fs::create_dir_all(&opts.out).map_err(|e| Error::io(&opts.out, e))?;
    let total = opts.source.planned_scenes();
    let stop = AtomicBool::new(false);
    let started = Instant::now();
    let set = build_scenes(&opts.source, &opts.eval, &|done| {
        if progress(TuneProgress::Scenes { done, total }).is_break() {
            stop.store(true, Ordering::Relaxed);
        }
    })?;
    if stop.load(Ordering::Relaxed) {
        return Err(stopped(&opts.out));
    }
    let scenes_seconds = started.elapsed().as_secs_f64();
    match opts.hand.unwrap_or(set.hand) {
        Hand::TwoFinger => run_hand::<TwoFingerParams>(opts, &set, &journal, scenes_seconds, progress),
        Hand::Suction => run_hand::<SuctionParams>(opts, &set, &journal, scenes_seconds, progress),
        // (each returns None for a shared study's worker that does not export)
    }
}

fn validate(opts: &TuneOptions) -> Result<()> {
    check_trials(opts.trials)?;
    check_jobs(opts.jobs)?;
    if !(opts.test_fraction > 0.0 && opts.test_fraction < 0.8) {
        return Err(Error::param("--test-fraction", format!("must be in (0, 0.8), got {}", opts.test_fraction)));
    }
    if let Some(ms) = opts.max_ms_per_frame {
        if !(ms.is_finite() && ms > 0.0) {
            return Err(Error::param("--max-ms-per-frame", format!("must be finite and > 0, got {ms}")));
        }
    }
    sampler_by_name(&opts.sampler).map_err(|e| Error::param("--sampler", e.to_string()))?;
    if opts.clearing_piles == 0 || opts.clearing_piles > 100_000 {
        return Err(Error::param("--clearing-piles", format!("must be in 1..=100000, got {}", opts.clearing_piles)));
    }
    if let Some(path) = &opts.base_config {
        // Checked before the scenes are made (it is read again over the scenes' type defaults).
        Config::load(path)?;
    }
    opts.eval.validate()
}

/// Fresh observations of each selection pile on which a candidate confirms its lead.
pub const CONFIRMATION_OBSERVATIONS: usize = 2;

/// The default of [`TuneOptions::clearing_piles`]: most piles a clearing episode is run on, for the
/// export's confirmation (the first selection piles) and for the clearing report (the first test
/// piles). An episode re-settles the pile with physics
/// after every pick: a good config clears a 30-nugget pile in 30-40 tries, and 80 piles of it for
/// each of several candidates made the full run's export ten times its search. 24 piles still pass
/// the sign test's bar (5 piles won, none lost, p = 0.0625) with room to lose a few.
pub const CLEARING_PILES: usize = 24;

/// How many of the best complete trials are compared with the default on the selection piles.
const EXPORT_CANDIDATES: usize = 5;

/// The two-sided sign-test p-value over the selection piles' confirmation frames (piles won against
/// piles lost) a candidate must reach to replace the default. With one frame per pile and a
/// two-scene margin instead, one of the demo's nine types exported a config that had won its
/// selection scenes by three and lost its test scenes 5 to 6: a changed config re-draws a quarter of
/// the outcomes, and a few scenes' lead is that noise. The least that passes is 5 piles won and none
/// lost (p = 0.0625).
const SELECTION_ALPHA: f64 = 0.1;

/// A candidate's scores on the tuning and the selection scenes, and the selection piles on which it
/// beat the default and lost to it on the confirmation frames (per-pile means over the pile's fresh
/// observations).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ExportScores {
    tune: f64,
    select: f64,
    better: usize,
    worse: usize,
}

/// Which candidate to export instead of the default, if any: among those that beat the default on
/// the selection scenes and, on their confirmation frames, on more selection piles than they lose
/// (sign test over those piles at [`SELECTION_ALPHA`]), the best over tuning and selection scenes
/// pooled (weighted by their scene counts), when it beats the default's pooled score. Ties keep the
/// earlier candidate.
fn choose_export(default: ExportScores, candidates: &[ExportScores], n_tune: usize, n_select: usize) -> Option<usize> {
    let pooled = |s: &ExportScores| pooled_score(s, n_tune, n_select);
    let mut best = (pooled(&default), None);
    for (i, c) in candidates.iter().enumerate() {
        let significant = c.better > c.worse && sign_test_p_value(c.better, c.worse) <= SELECTION_ALPHA;
        if significant && c.select > default.select && pooled(c) > best.0 {
            best = (pooled(c), Some(i));
        }
    }
    best.1
}

/// The mean over the tuning and the selection scenes together.
fn pooled_score(s: &ExportScores, n_tune: usize, n_select: usize) -> f64 {
    let (a, b) = (n_tune as f64, n_select as f64);
    (s.tune * a + s.select * b) / (a + b).max(1.0)
}

/// Confirms candidates one at a time, best pooled score first (the earlier on ties), and stops as
/// soon as one is exported or none of the rest could be: the same choice as confirming every
/// candidate and then calling [`choose_export`], for fewer evaluations (confirming is the costly part
/// of the choice: each candidate is judged on every fresh frame). `confirm(i)` returns candidate
/// `i`'s (piles won, piles lost); candidates left unconfirmed keep (0, 0). The best pooled candidate
/// is always confirmed, since a kept default reports its confirmation.
fn confirm_lazily(
    default: ExportScores,
    candidates: &mut [ExportScores],
    n_tune: usize,
    n_select: usize,
    mut confirm: impl FnMut(usize) -> Result<(usize, usize)>,
) -> Result<Option<usize>> {
    let pooled = |s: &ExportScores| pooled_score(s, n_tune, n_select);
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    order.sort_by(|&a, &b| pooled(&candidates[b]).total_cmp(&pooled(&candidates[a])));
    for (k, &i) in order.iter().enumerate() {
        // Below the default's pooled score a candidate cannot be exported, nor can any after it.
        if k > 0 && pooled(&candidates[i]) <= pooled(&default) {
            break;
        }
        (candidates[i].better, candidates[i].worse) = confirm(i)?;
        if choose_export(default, std::slice::from_ref(&candidates[i]), n_tune, n_select).is_some() {
            break;
        }
    }
    Ok(choose_export(default, candidates, n_tune, n_select))
}

/// Piles judged at a time while confirming a candidate: each block is one parallel evaluation, and
/// after each the confirmation stops if the candidate can no longer pass.
const CONFIRMATION_BLOCK: usize = 8;

/// Whether a candidate that has won `better` and lost `worse` piles could still pass the sign test of
/// [`choose_export`] if it won every one of the `remaining` piles (more wins and fewer losses only
/// lower the p-value, so this is its best case).
fn can_still_pass(better: usize, worse: usize, remaining: usize) -> bool {
    let best = better + remaining;
    best > worse && sign_test_p_value(best, worse) <= SELECTION_ALPHA
}

/// A candidate's (piles won, piles lost) over `n_piles` piles, judged `block` piles at a time by
/// `judge(range)`, stopping as soon as [`can_still_pass`] says the rest cannot make it pass: racing,
/// as the study's trials are raced, applied to the confirmation. The verdict of [`choose_export`] is
/// the same as with every pile judged; a stopped candidate's counts are those of the piles judged.
fn race_piles(
    n_piles: usize,
    block: usize,
    mut judge: impl FnMut(std::ops::Range<usize>) -> Result<(usize, usize)>,
) -> Result<(usize, usize)> {
    let (mut better, mut worse) = (0, 0);
    let mut start = 0;
    while start < n_piles {
        let end = (start + block.max(1)).min(n_piles);
        let (b, w) = judge(start..end)?;
        (better, worse) = (better + b, worse + w);
        start = end;
        if !can_still_pass(better, worse, n_piles - start) {
            break;
        }
    }
    Ok((better, worse))
}

/// The candidate with the best pooled score (the earlier on ties), if any.
fn best_pooled(candidates: &[ExportScores], n_tune: usize, n_select: usize) -> Option<usize> {
    let pooled = |i: usize| pooled_score(&candidates[i], n_tune, n_select);
    (0..candidates.len()).reduce(|best, i| if pooled(i) > pooled(best) { i } else { best })
}

/// Per-pile mean score over consecutive groups of frames (`piles[k]` frames for pile `k`), counting
/// only the frames that were scored; `None` for a pile with none.
fn pile_scores(frames: &[SceneResult], piles: &[usize]) -> Vec<Option<f64>> {
    let mut rest = frames;
    piles
        .iter()
        .map(|&n| {
            let (pile, tail) = rest.split_at(n);
            rest = tail;
            let counted: Vec<f64> = pile.iter().filter(|r| r.counted).map(|r| r.score).collect();
            (!counted.is_empty()).then(|| counted.iter().sum::<f64>() / counted.len() as f64)
        })
        .collect()
}

/// Piles (or scenes; scored by both) on which `tuned` scored higher than `default`, and lower.
fn paired_pile_counts(default: &[Option<f64>], tuned: &[Option<f64>]) -> (usize, usize) {
    default.iter().zip(tuned).fold((0, 0), |(better, worse), pair| match pair {
        (Some(d), Some(t)) => (better + usize::from(t > d), worse + usize::from(t < d)),
        _ => (better, worse),
    })
}

/// Scenes (counted by both) on which `tuned` scored higher than `default`, and lower: the two are
/// [`evaluate`]'s per-scene results on the same scenes, which come in scene order.
fn paired_counts(default: &[SceneResult], tuned: &[SceneResult]) -> (usize, usize) {
    debug_assert!(default.iter().zip(tuned).all(|(d, t)| d.name == t.name), "per-scene results out of step");
    let scores = |r: &[SceneResult]| r.iter().map(|s| s.counted.then_some(s.score)).collect::<Vec<_>>();
    paired_pile_counts(&scores(default), &scores(tuned))
}

/// Three seeded, disjoint index sets: tune, selection, test.
fn split3(n: usize, fraction: f64, seed: u64) -> Result<(Vec<usize>, Vec<usize>, Vec<usize>)> {
    if n < 6 {
        return Err(Error::param(
            "--scenes",
            format!("{n} scenes are too few to split into tuning, selection and test sets (need >= 6)"),
        ));
    }
    let tuner_err = |e: grasptune_tuner::TunerError| Error::Usage(format!("scene split: {e}"));
    let first = split_scenes::<u8>(n, fraction, None, seed).map_err(tuner_err)?;
    let test = first.test;
    let rest = first.tune;
    let second =
        split_scenes::<u8>(rest.len(), fraction / (1.0 - fraction), None, seed ^ 0x5e1ec7).map_err(tuner_err)?;
    let selection: Vec<usize> = second.test.iter().map(|&i| rest[i]).collect();
    let tune: Vec<usize> = second.tune.iter().map(|&i| rest[i]).collect();
    Ok((tune, selection, test))
}

fn subset(scenes: &[EvalScene], idx: &[usize]) -> Vec<EvalScene> {
    idx.iter().map(|&i| scenes[i].clone()).collect()
}

/// What a shared study's scores depend on besides the header's settings (joining workers must
/// agree): the scenes, the hand, the objective and the robot, the split, racing, the time limit.
fn run_context(opts: &TuneOptions, hand: &str) -> Result<serde_json::Value> {
    let source = match &opts.source {
        // The folder's name: workers on several machines keep their copy where they like.
        SceneSource::Dataset(p) => format!("dataset:{}", p.file_name().unwrap_or(p.as_os_str()).to_string_lossy()),
        other => other.describe(),
    };
    let eval = serde_json::to_value(&opts.eval).map_err(|e| Error::Usage(format!("evaluation options: {e}")))?;
    Ok(serde_json::json!({
        "source": source,
        "hand": hand,
        "eval": eval,
        "seed": opts.seed,
        "test_fraction": opts.test_fraction,
        "racing": opts.racing,
        "max_ms_per_frame": opts.max_ms_per_frame,
    }))
}

fn run_hand<P: HandOps>(
    opts: &TuneOptions,
    set: &SceneSet,
    journal: &Path,
    scenes_seconds: f64,
    progress: ProgressFn,
) -> Result<Option<TuneSummary>> {
    let tuner_err = |e: grasptune_tuner::TunerError| Error::Usage(format!("tuner: {e}"));
    let (tune_idx, select_idx, test_idx) = split3(set.scenes.len(), opts.test_fraction, opts.seed)?;
    let trials_csv = opts.out.join("trials.csv");
    let total = opts.trials;
    let sampler = sampler_by_name(&opts.sampler).map_err(tuner_err)?;
    // The base of every trial (trial 0 with the warm start): the type's defaults, or the user's
    // config over them.
    let base = P::of(Config::load_in_cell(opts.base_config.as_deref(), set.kind, &opts.eval.hands)?);
    let mut study = new_study(&base.clone().wrap(), sampler, opts.seed, opts.warm_start)?
        .with_observer(Box::new(CsvObserver::new(&trials_csv)))
        .with_observer(Box::new(CallbackObserver { progress: progress.clone(), total }));
    let objective = TrialObjective {
        scenes: &set.scenes,
        base: base.clone().wrap(),
        eval: &opts.eval,
        max_ms: opts.max_ms_per_frame,
    };
    let racing = racing_config(opts.racing);
    let mut budget = Budget::trials(opts.trials);
    if let Some(n) = opts.max_scene_evals {
        budget = budget.with_max_scene_evals(n);
    }
    let search_started = Instant::now();
    match &opts.storage {
        None => {
            study = if opts.resume { study.resume_journal(journal) } else { study.with_journal(journal) }
                .map_err(tuner_err)?;
            match study.optimize_racing(&objective, &tune_idx, &racing, budget, opts.jobs) {
                Err(TunerError::Stopped { .. }) => return Err(stopped(&opts.out)),
                r => r.map_err(tuner_err)?,
            }
        }
        Some(shared) => {
            let storage_err = |e: TunerError| Error::Usage(e.to_string());
            let mut storage = shared.open(study.space(), run_context(opts, P::TABLE)?)?;
            study.attach_shared(storage.as_mut(), !shared.report_only).map_err(storage_err)?;
            if shared.report_only {
                write_trials_csv(&trials_csv, study.space(), study.trials(), true).map_err(tuner_err)?;
            } else {
                let exports = match study.optimize_racing_shared(
                    storage.as_mut(),
                    &objective,
                    &tune_idx,
                    &racing,
                    budget,
                    opts.jobs,
                    shared.poll(),
                ) {
                    Err(TunerError::Stopped { .. }) => return Err(stopped(&opts.out)),
                    r => r.map_err(storage_err)?,
                };
                if !exports {
                    return Ok(None);
                }
            }
        }
    }
    let search_seconds = search_started.elapsed().as_secs_f64();
    let export_started = Instant::now();
    if progress(TuneProgress::Reporting).is_break() {
        return Err(stopped(&opts.out));
    }

    // Choose the exported config among the best complete trials and the default. A trial's tuning
    // score is biased upward (it is the best of many on those scenes), so a candidate must do at least
    // as well as the default on the selection scenes, which it was not tuned on, and better than it
    // over tuning and selection scenes together: with a few dozen binary outcomes a lucky streak on
    // the selection scenes alone would otherwise export a config worse than the default.
    let select = subset(&set.scenes, &select_idx);
    let tune_scenes = subset(&set.scenes, &tune_idx);
    let mut complete: Vec<&FinishedTrial> =
        study.trials().iter().filter(|t| t.state() == TrialState::Complete && t.value().is_some()).collect();
    complete.sort_by(|a, b| b.value().unwrap().total_cmp(&a.value().unwrap()).then(a.id.cmp(&b.id)));
    let default_select = evaluate(&select, &base.clone().wrap(), &opts.eval, true)?.score;
    // The default's tuning-scene metrics are reported below as well: evaluated once.
    let d_tune = evaluate(&tune_scenes, &base.clone().wrap(), &opts.eval, true)?;
    // Screening: the best few trials that beat the default on the selection scenes. Their scores
    // (confirmed below) and their trial ids and parameters, index for index.
    let mut scores: Vec<ExportScores> = Vec::new();
    let mut candidates: Vec<(u64, P)> = Vec::new();
    for t in complete.iter().take(EXPORT_CANDIDATES) {
        let p = apply(&base, &t.params)?;
        let hp = p.clone().wrap();
        if hp.validate().is_err() {
            continue;
        }
        let select_score = evaluate(&select, &hp, &opts.eval, true)?.score;
        if select_score > default_select {
            scores.push(ExportScores { tune: t.value().unwrap(), select: select_score, better: 0, worse: 0 });
            candidates.push((t.id, p));
        }
    }
    // Confirmation, made only when a candidate survived: on scenes with geometry, a bin-clearing
    // episode of each selection pile (what a cell lives on: the racing objective is its cheap
    // proxy); on recorded frames, fresh observations of each under the run's own objective.
    let clearing_confirms = select.iter().all(|s| s.pile.is_some());
    let confirm_eval = if clearing_confirms {
        EvalOptions { objective: Objective::Clearing, ..opts.eval.clone() }
    } else {
        opts.eval.clone()
    };
    let default_scores = ExportScores { tune: d_tune.score, select: default_select, better: 0, worse: 0 };
    let chosen = if candidates.is_empty() {
        None
    } else {
        let frames: Vec<Vec<EvalScene>> = if clearing_confirms {
            // One clearing episode per pile (it observes the pile afresh before every try), on the
            // first `clearing_piles` piles.
            select.iter().take(opts.clearing_piles).map(|scene| vec![scene.clone()]).collect()
        } else {
            select
                .par_iter()
                .zip(&select_idx)
                .map(|(scene, &i)| {
                    let fresh =
                        reobservations(scene, CONFIRMATION_OBSERVATIONS, scene_seed(opts.seed, i, 3), &opts.eval);
                    if fresh.is_empty() {
                        vec![scene.clone()]
                    } else {
                        fresh
                    }
                })
                .collect()
        };
        let piles: Vec<usize> = frames.iter().map(Vec::len).collect();
        let frames: Vec<EvalScene> = frames.into_iter().flatten().collect();
        let d_piles = pile_scores(&evaluate(&frames, &base.clone().wrap(), &confirm_eval, true)?.per_scene, &piles);
        // Frame offsets of the piles: pile k's frames are frames[starts[k]..starts[k + 1]].
        let starts: Vec<usize> = std::iter::once(0)
            .chain(piles.iter().scan(0, |end, &n| {
                *end += n;
                Some(*end)
            }))
            .collect();
        confirm_lazily(default_scores, &mut scores, tune_idx.len(), select_idx.len(), |i| {
            let params = candidates[i].1.clone().wrap();
            race_piles(piles.len(), CONFIRMATION_BLOCK, |block| {
                let m = evaluate(&frames[starts[block.start]..starts[block.end]], &params, &confirm_eval, true)?;
                Ok(paired_pile_counts(&d_piles[block.clone()], &pile_scores(&m.per_scene, &piles[block])))
            })
        })?
    };
    // The exported config's score on the selection scenes (written to its provenance).
    let selection_score = chosen.map_or(default_select, |i| scores[i].select);
    // What the confirmation said of the exported trial, or of the best screened one it refused.
    let confirmed = chosen.or_else(|| best_pooled(&scores, tune_idx.len(), select_idx.len())).map(|i| scores[i]);
    let (confirm_better, confirm_worse) = confirmed.map_or((0, 0), |c| (c.better, c.worse));
    let screened = scores.len();
    let (exported_default, tuned, tuned_id) = match chosen {
        Some(i) => {
            let (id, p) = candidates.swap_remove(i);
            (false, p, Some(id))
        }
        None => (true, base.clone(), None),
    };

    let test = subset(&set.scenes, &test_idx);
    let m = |p: &P, scenes: &[EvalScene]| evaluate(scenes, &p.clone().wrap(), &opts.eval, true);
    let tuned_tune = if exported_default { d_tune.score } else { m(&tuned, &tune_scenes)?.score };
    let d_test = m(&base, &test)?;
    // A kept default is the same config: its test metrics are the default's, not worth a second run.
    let t_test = if exported_default { d_test.clone() } else { m(&tuned, &test)? };
    let top1 = |x: &Metrics| if opts.eval.objective == Objective::Top1 { x.score } else { x.top1_success };
    // (success per try, objects removed) of clearing episodes on the test piles.
    let figures = |m: &Metrics| m.clearing.as_ref().map(|c| (c.success_per_try, c.objects_removed_share));
    let clearing = |p: &P| -> Result<Option<(f64, f64)>> {
        if !opts.clearing_report || test.iter().any(|s| s.pile.is_none()) {
            return Ok(None);
        }
        let eval = EvalOptions { objective: Objective::Clearing, ..opts.eval.clone() };
        let piles = &test[..test.len().min(opts.clearing_piles)];
        Ok(figures(&evaluate(piles, &p.clone().wrap(), &eval, true)?))
    };
    let (d_clear, t_clear) = if opts.eval.objective == Objective::Clearing {
        (figures(&d_test), figures(&t_test))
    } else {
        let d_clear = clearing(&base)?;
        (d_clear, if exported_default { d_clear } else { clearing(&tuned)? })
    };

    let (better, worse) = paired_counts(&d_test.per_scene, &t_test.per_scene);
    let pruned = study.trials().iter().filter(|t| t.state() == TrialState::Pruned).count();
    let object = match &opts.source {
        SceneSource::Part { part, .. } => part.name.clone(),
        _ => set.kind.map(ObjectKind::name).unwrap_or("").to_string(),
    };
    let config_path = opts.out.join("config.toml");
    let summary = TuneSummary {
        object: object.clone(),
        hand: P::TABLE.replace('_', "-"),
        tune_scenes: tune_idx.len(),
        selection_scenes: select_idx.len(),
        test_scenes: test_idx.len(),
        default_tune: d_tune.score,
        tuned_tune,
        default_test: d_test.score,
        tuned_test: t_test.score,
        default_top1_test: top1(&d_test),
        tuned_top1_test: top1(&t_test),
        default_clearing_test: d_clear.map(|c| c.0),
        tuned_clearing_test: t_clear.map(|c| c.0),
        default_removed_test: d_clear.map(|c| c.1),
        tuned_removed_test: t_clear.map(|c| c.1),
        default_ms_per_frame: d_test.ms_per_frame,
        tuned_ms_per_frame: t_test.ms_per_frame,
        trials: study.trials().len(),
        pruned,
        scene_evals: study.scene_evals(),
        scene_evals_unraced: (study.trials().len() * tune_idx.len()) as u64,
        test_scenes_better: better,
        test_scenes_worse: worse,
        test_sign_p: sign_test_p_value(better, worse),
        screened,
        confirm_piles_better: confirm_better,
        confirm_piles_worse: confirm_worse,
        confirm_sign_p: sign_test_p_value(confirm_better, confirm_worse),
        exported_default,
        config: config_path.display().to_string(),
        seconds_scenes: scenes_seconds,
        seconds_search: search_seconds,
        seconds_export: export_started.elapsed().as_secs_f64(),
    };

    write_config(&config_path, tuned, opts, &summary, tuned_id, [default_select, selection_score])?;
    write_summary_csv(&opts.out.join("summary.csv"), std::slice::from_ref(&summary))?;
    let values: Vec<f64> = study
        .trials()
        .iter()
        .map(|t| if t.state() == TrialState::Complete { t.value().unwrap_or(f64::NAN) } else { f64::NAN })
        .collect();
    let hand = P::TABLE.replace('_', "-");
    let title = if object.is_empty() { hand } else { format!("{object} / {hand}") };
    best_so_far_plot(
        &opts.out.join("best_so_far.png"),
        &format!("{title}: best so far on the tuning scenes"),
        &[(format!("sampler: {}", opts.sampler), values)],
        true,
        "mean scene score",
    )?;
    importance_plot(
        &opts.out.join("importance.png"),
        &format!("{title}: parameter importance"),
        &param_importance(study.space(), study.trials()),
    )?;
    Ok(Some(summary))
}

fn write_config<P: HandOps>(
    path: &Path,
    tuned: P,
    opts: &TuneOptions,
    s: &TuneSummary,
    trial: Option<u64>,
    [default_selection, selection_score]: [f64; 2],
) -> Result<()> {
    let mut prov = toml::Table::new();
    let mut put = |k: &str, v: toml::Value| {
        prov.insert(k.to_string(), v);
    };
    put("tool", format!("grasptune {}", env!("CARGO_PKG_VERSION")).into());
    put("dataset", opts.source.describe().into());
    put("object", s.object.clone().into());
    put("hand", s.hand.clone().into());
    put("objective", format!("{:?}", opts.eval.objective).to_lowercase().into());
    put("seed", (opts.seed as i64).into());
    put("sampler", opts.sampler.clone().into());
    put("racing", opts.racing.into());
    put("warm_start", opts.warm_start.into());
    put("trials", (s.trials as i64).into());
    put("scene_evals", (s.scene_evals as i64).into());
    put(
        "split",
        format!("tune={} selection={} test={} (seeded by `seed`)", s.tune_scenes, s.selection_scenes, s.test_scenes)
            .into(),
    );
    put("trial", trial.map(|t| t as i64).unwrap_or(-1).into());
    put("exported_default", s.exported_default.into());
    put("selection_score", selection_score.into());
    put("default_selection_score", default_selection.into());
    // As in summary.csv: of the exported trial, or (default exported) of the best screened one.
    put("confirmation_observations", (CONFIRMATION_OBSERVATIONS as i64).into());
    put("clearing_piles", (opts.clearing_piles as i64).into());
    if let Some(base) = &opts.base_config {
        put("base_config", base.display().to_string().into());
    }
    put("screened", (s.screened as i64).into());
    put("confirm_piles_better", (s.confirm_piles_better as i64).into());
    put("confirm_piles_worse", (s.confirm_piles_worse as i64).into());
    put("confirm_sign_p", s.confirm_sign_p.into());
    put("default_tune_score", s.default_tune.into());
    put("tuned_tune_score", s.tuned_tune.into());
    put("default_test_score", s.default_test.into());
    put("tuned_test_score", s.tuned_test.into());
    let mut config = tuned.into_config();
    config.provenance = Some(prov);
    let text = format!(
        "# Tuned by `grasptune tune` ({}). Load with `grasptune detect --config {}`.\n{}",
        opts.source.describe(),
        path.display(),
        config.to_toml()
    );
    write_atomic(path, text.as_bytes())
}

/// Writes summary rows (one per object type) as CSV, atomically.
pub fn write_summary_csv(path: &Path, rows: &[TuneSummary]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| Error::Usage(format!("summary CSV: {e}")))?;
    }
    let bytes = w.into_inner().map_err(|e| Error::Usage(format!("summary CSV: {e}")))?;
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(tune: f64, select: f64, better: usize, worse: usize) -> ExportScores {
        ExportScores { tune, select, better, worse }
    }

    #[test]
    fn export_needs_a_significant_selection_lead_and_the_pooled_score_to_agree() {
        let default = s(0.50, 0.50, 0, 0);
        // Better on both, winning 8 selection piles of 8 (sign test p = 0.008): exported.
        assert_eq!(choose_export(default, &[s(0.70, 0.75, 8, 0)], 16, 8), Some(0));
        // Winning 5 piles and losing 1 (p = 0.22): noise, the default stays.
        assert_eq!(choose_export(default, &[s(0.90, 0.625, 5, 1)], 16, 8), None);
        // A significant streak on the selection piles but worse over all 24 scenes: the default stays.
        assert_eq!(choose_export(default, &[s(0.30, 0.875, 8, 0)], 16, 8), None);
        // Great on its own tuning scenes but worse on the selection piles: the default stays.
        assert_eq!(choose_export(default, &[s(0.95, 0.375, 0, 6)], 16, 8), None);
        // Equal everywhere: no reason to change.
        assert_eq!(choose_export(default, &[s(0.50, 0.50, 0, 0)], 16, 8), None);
        // Of two admissible candidates the better pooled one wins; ties keep the earlier.
        assert_eq!(choose_export(default, &[s(0.60, 0.75, 7, 0), s(0.80, 0.875, 8, 0)], 16, 8), Some(1));
        assert_eq!(choose_export(default, &[s(0.80, 0.75, 7, 0), s(0.80, 0.75, 7, 0)], 16, 8), Some(0));
        assert_eq!(choose_export(default, &[], 16, 8), None);
    }

    proptest::proptest! {
        /// Confirming lazily exports what confirming every candidate would, reports the same
        /// confirmation for a kept default, and never confirms more.
        #[test]
        fn lazy_confirmation_chooses_as_confirming_every_candidate(
            raw in proptest::collection::vec((0u8..9, 0u8..9, 0usize..12, 0usize..12), 0..6),
        ) {
            let default = s(0.5, 0.5, 0, 0);
            // Coarse scores, so that ties in the pooled score are common.
            let piles: Vec<(usize, usize)> = raw.iter().map(|r| (r.2, r.3)).collect();
            let unconfirmed: Vec<ExportScores> =
                raw.iter().map(|r| s(r.0 as f64 / 8.0, r.1 as f64 / 8.0, 0, 0)).collect();
            let eager: Vec<ExportScores> =
                unconfirmed.iter().zip(&piles).map(|(c, p)| s(c.tune, c.select, p.0, p.1)).collect();
            let expected = choose_export(default, &eager, 16, 8);
            let mut lazy = unconfirmed.clone();
            let mut calls = 0;
            let chosen = confirm_lazily(default, &mut lazy, 16, 8, |i| {
                calls += 1;
                Ok(piles[i])
            })
            .unwrap();
            proptest::prop_assert_eq!(chosen, expected);
            proptest::prop_assert!(calls <= eager.len());
            let report = |scores: &[ExportScores]| {
                chosen.or_else(|| best_pooled(scores, 16, 8)).map(|i| (scores[i].better, scores[i].worse))
            };
            proptest::prop_assert_eq!(report(&lazy), report(&eager));
        }
    }

    #[test]
    fn lazy_confirmation_stops_at_the_first_exported_candidate() {
        let default = s(0.5, 0.5, 0, 0);
        let mut scores = [s(0.6, 0.75, 0, 0), s(0.9, 0.875, 0, 0), s(0.7, 0.75, 0, 0)];
        let mut confirmed = Vec::new();
        let chosen = confirm_lazily(default, &mut scores, 16, 8, |i| {
            confirmed.push(i);
            Ok((8, 0))
        })
        .unwrap();
        assert_eq!(chosen, Some(1));
        assert_eq!(confirmed, vec![1], "the best pooled passes: the others are not confirmed");
    }

    fn result(name: &str, score: f64, counted: bool) -> SceneResult {
        SceneResult {
            name: name.into(),
            score,
            counted,
            tries: 1,
            successes: score as usize,
            grasps_found: 1,
            no_grasp_frames: 0,
            verdicts: Vec::new(),
            detect_ms: Vec::new(),
            episode: None,
            objects: 0,
        }
    }

    proptest::proptest! {
        /// Racing the confirmation passes exactly the candidates that judging every pile passes.
        #[test]
        fn raced_confirmation_passes_what_full_confirmation_passes(
            outcomes in proptest::collection::vec(-1i8..=1, 0..60),
            block in 1usize..12,
        ) {
            let count = |range: std::ops::Range<usize>| {
                let o = &outcomes[range];
                (o.iter().filter(|&&x| x > 0).count(), o.iter().filter(|&&x| x < 0).count())
            };
            let full = count(0..outcomes.len());
            let mut judged = 0;
            let raced = race_piles(outcomes.len(), block, |r| {
                judged += r.len();
                Ok(count(r))
            })
            .unwrap();
            let passes = |(b, w): (usize, usize)| b > w && sign_test_p_value(b, w) <= SELECTION_ALPHA;
            proptest::prop_assert_eq!(passes(raced), passes(full));
            if passes(full) {
                proptest::prop_assert_eq!(raced, full);
                proptest::prop_assert_eq!(judged, outcomes.len());
            }
        }
    }

    #[test]
    fn confirmation_stops_once_the_rest_cannot_make_a_candidate_pass() {
        // Eight losses in the first block: winning all 12 piles left would give 12 / 8, p = 0.5.
        let outcomes: Vec<i8> = [vec![-1; 8], vec![1; 12]].concat();
        let mut calls = 0;
        let (b, w) = race_piles(outcomes.len(), 8, |r| {
            calls += 1;
            let o = &outcomes[r];
            Ok((o.iter().filter(|&&x| x > 0).count(), o.iter().filter(|&&x| x < 0).count()))
        })
        .unwrap();
        assert_eq!((b, w, calls), (0, 8, 1));
        assert!(can_still_pass(0, 0, 10) && !can_still_pass(0, 8, 12) && !can_still_pass(5, 5, 0));
    }

    #[test]
    fn piles_average_their_counted_frames_and_pair_up() {
        let frames = [
            result("a", 1.0, true),
            result("a~1", 0.0, true),
            result("a~2", 1.0, true),
            result("b", 1.0, false),
            result("c", 0.0, false),
            result("c~1", 0.0, true),
        ];
        let piles = pile_scores(&frames, &[3, 1, 2]);
        assert_eq!(piles, vec![Some(2.0 / 3.0), None, Some(0.0)]);
        let tuned = [Some(1.0), Some(1.0), Some(0.0)];
        // Pile a: better; b: not scored by the default; c: tied.
        assert_eq!(paired_pile_counts(&piles, &tuned), (1, 0));
        assert_eq!(paired_pile_counts(&tuned, &piles), (0, 1));
    }
}
