//! One tuning run, start to end: checks, scenes, split, the study (local journal or a shared
//! storage), the export rule, the test-scene report and the files. The steps are each another
//! module's; this one only orders them, so that what a run does can be read top to bottom.
//!
//! The scenes are split three ways (seeded, [`super::split`]): *tuning* scenes the study races on,
//! *selection* scenes on which the best few trials and the default are compared to choose the
//! exported config ([`super::export`]: the choice is made on scenes it was not tuned on), and *test*
//! scenes used only to report. Every report gives the default's and the tuned config's scores on
//! the tuning and the test scenes ([`super::report`]).

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use grasptune_tuner::{
    sampler_by_name, sign_test_p_value, write_trials_csv, Budget, CsvObserver, TrialState, TunerError,
};

use super::export::{choose_exported, paired_counts};
use super::hand::HandOps;
use super::options::validate;
use super::options::TuneOptions;
use super::progress::CallbackObserver;
use super::progress::{ProgressFn, TuneProgress};
use super::report::{write_config, write_plots, Provenance};
use super::report::{write_summary_csv, TuneSummary};
use super::scenes::{build_scenes, SceneSet, SceneSource};
use super::split::{split3, subset};
use super::study::{new_study, racing_config};
use super::trial::TrialObjective;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::objective::{evaluate, EvalOptions, EvalScene, Metrics, Objective};
use crate::sim::{Hand, ObjectKind};
use crate::suction::SuctionParams;
use crate::two_finger::TwoFingerParams;

/// Runs a tuning run per `opts`, writing into `opts.out`; see the module docs. With a shared study
/// ([`TuneOptions::storage`]) this is one worker of it, and an error if another worker writes the
/// exports: see [`run_tune_worker`].
pub fn run_tune(opts: &TuneOptions, progress: ProgressFn) -> Result<TuneSummary> {
    run_tune_worker(opts, progress)?
        .ok_or_else(|| Error::exported_elsewhere(opts.storage.as_ref().map_or(String::new(), |s| s.study.clone())))
}

/// As [`run_tune`]; with a shared study, `None` when the budget is spent and another worker (the
/// first to see the study finished) writes the exports.
pub fn run_tune_worker(opts: &TuneOptions, progress: ProgressFn) -> Result<Option<TuneSummary>> {
    validate(opts)?;
    let journal = opts.out.join("journal.jsonl");
    if let Some(shared) = &opts.storage {
        shared.validate()?;
        if opts.resume {
            return Err(Error::resume_shared());
        }
    } else if journal.exists() && !opts.resume {
        return Err(Error::journal_exists(opts.out.clone()));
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
        return Err(Error::TuningStopped { out: opts.out.clone() });
    }
    let scenes_seconds = started.elapsed().as_secs_f64();
    match opts.hand.unwrap_or(set.hand) {
        Hand::TwoFinger => run_hand::<TwoFingerParams>(opts, &set, &journal, scenes_seconds, progress),
        Hand::Suction => run_hand::<SuctionParams>(opts, &set, &journal, scenes_seconds, progress),
        // (each returns None for a shared study's worker that does not export)
    }
}

/// What a shared study's scores depend on besides the header's settings (joining workers must
/// agree): the scenes, the hand, the objective and the robot, the split, racing, the time limit.
fn run_context(opts: &TuneOptions, hand: &str) -> Result<serde_json::Value> {
    let source = match &opts.source {
        // The folder's name: workers on several machines keep their copy where they like.
        SceneSource::Dataset(p) => format!("dataset:{}", p.file_name().unwrap_or(p.as_os_str()).to_string_lossy()),
        other => other.describe(),
    };
    // EvalOptions is plain data: this cannot fail, but an error beats a panic in a worker.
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

/// The run for one estimator's parameters `P`, from the split to the files; `None` for a shared
/// study's worker that does not write the exports.
fn run_hand<P: HandOps>(
    opts: &TuneOptions,
    set: &SceneSet,
    journal: &Path,
    scenes_seconds: f64,
    progress: ProgressFn,
) -> Result<Option<TuneSummary>> {
    let tuner_err = |error| Error::Tuner { during: "tuner", error };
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
    let stopped = || Error::TuningStopped { out: opts.out.clone() };
    let search_started = Instant::now();
    match &opts.storage {
        None => {
            study = if opts.resume { study.resume_journal(journal) } else { study.with_journal(journal) }
                .map_err(tuner_err)?;
            match study.optimize_racing(&objective, &tune_idx, &racing, budget, opts.jobs) {
                Err(TunerError::Stopped { .. }) => return Err(stopped()),
                r => r.map_err(tuner_err)?,
            }
        }
        Some(shared) => {
            let storage_err = |error| Error::SharedStudy { error };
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
                    Err(TunerError::Stopped { .. }) => return Err(stopped()),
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
        return Err(stopped());
    }

    let select = subset(&set.scenes, &select_idx);
    let tune_scenes = subset(&set.scenes, &tune_idx);
    let exported = choose_exported(study.trials(), &base, &tune_scenes, &select, &select_idx, opts)?;
    let exported_default = exported.is_default();
    let (d_tune, tuned) = (&exported.default_tune, &exported.tuned);

    // The test report: both configs on the scenes neither the study nor the rule has seen.
    let test = subset(&set.scenes, &test_idx);
    let m = |p: &P, scenes: &[EvalScene]| evaluate(scenes, &p.clone().wrap(), &opts.eval, true);
    let tuned_tune = if exported_default { d_tune.score } else { m(tuned, &tune_scenes)?.score };
    let d_test = m(&base, &test)?;
    // A kept default is the same config: its test metrics are the default's, not worth a second run.
    let t_test = if exported_default { d_test.clone() } else { m(tuned, &test)? };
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
        (d_clear, if exported_default { d_clear } else { clearing(tuned)? })
    };

    let (better, worse) = paired_counts(&d_test.per_scene, &t_test.per_scene);
    let pruned = study.trials().iter().filter(|t| t.state() == TrialState::Pruned).count();
    let object = match &opts.source {
        SceneSource::Part { part, .. } => part.name.clone(),
        _ => set.kind.map(ObjectKind::name).unwrap_or("").to_string(),
    };
    let hand = P::TABLE.replace('_', "-");
    let config_path = opts.out.join("config.toml");
    let summary = TuneSummary {
        object: object.clone(),
        hand: hand.clone(),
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
        screened: exported.screened,
        confirm_piles_better: exported.confirm_piles_better,
        confirm_piles_worse: exported.confirm_piles_worse,
        confirm_sign_p: sign_test_p_value(exported.confirm_piles_better, exported.confirm_piles_worse),
        exported_default,
        config: config_path.display().to_string(),
        seconds_scenes: scenes_seconds,
        seconds_search: search_seconds,
        seconds_export: export_started.elapsed().as_secs_f64(),
    };

    let prov =
        Provenance::new(opts, &summary, exported.trial, exported.default_selection_score, exported.selection_score);
    write_config(&config_path, exported.tuned, opts, &prov)?;
    write_summary_csv(&opts.out.join("summary.csv"), std::slice::from_ref(&summary))?;
    write_plots(&opts.out, &object, &hand, &opts.sampler, &study)?;
    Ok(Some(summary))
}
