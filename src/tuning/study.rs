//! The study of a tuning run, set up in one place for `grasptune tune` ([`super::run`]) and the
//! Python `Evaluator.tune`: the hand's search space, maximised, seeded, with the chosen sampler and
//! (warm start) the base parameters as trial 0; and the bounds on its budget and parallelism. The
//! objective it races on is `trial.rs`'s.

use grasptune_tuner::{Direction, RacingConfig, Sampler, SearchSpace, Study};

use super::space::{as_tuner_params, search_space};
use crate::error::{Error, Result};
use crate::objective::HandParams;

/// Most trials one study may be given.
pub const MAX_TRIALS: usize = 100_000;

/// Most trials evaluated at once.
pub const MAX_JOBS: usize = 256;

/// Checks a trial budget against `1..=`[`MAX_TRIALS`]; the error names `tune.trials`.
pub fn check_trials(trials: usize) -> Result<()> {
    if trials == 0 || trials > MAX_TRIALS {
        return Err(Error::param("tune.trials", format!("must be in 1..={MAX_TRIALS}, got {trials}")));
    }
    Ok(())
}

/// Checks a number of parallel trials against `1..=`[`MAX_JOBS`]; the error names `tune.jobs`.
pub fn check_jobs(jobs: usize) -> Result<()> {
    if jobs == 0 || jobs > MAX_JOBS {
        return Err(Error::param("tune.jobs", format!("must be in 1..={MAX_JOBS}, got {jobs}")));
    }
    Ok(())
}

/// The tuner's search space of `base`'s estimator (every searchable parameter, none pinned).
pub(super) fn hand_search_space(base: &HandParams) -> Result<SearchSpace> {
    match base {
        HandParams::TwoFinger(_) => search_space::<crate::two_finger::TwoFingerParams>(&[]),
        HandParams::Suction(_) => search_space::<crate::suction::SuctionParams>(&[]),
    }
}

/// A study maximising the mean scene score over `base`'s search space, seeded by `seed`, sampled
/// by `sampler`; with `warm_start`, trial 0 is `base` itself (so the study's best on its scenes is
/// never below it). Observers, a journal or a shared storage are the caller's to add.
pub fn new_study(base: &HandParams, sampler: Box<dyn Sampler>, seed: u64, warm_start: bool) -> Result<Study> {
    let tuner_err = |error| Error::Tuner { during: "tuner", error };
    let mut study =
        Study::new(hand_search_space(base)?).with_direction(Direction::Maximize).with_seed(seed).with_sampler(sampler);
    if warm_start {
        let default = match base {
            HandParams::TwoFinger(p) => as_tuner_params(p)?,
            HandParams::Suction(p) => as_tuner_params(p)?,
        };
        study = study.with_enqueued(&default).map_err(tuner_err)?;
    }
    Ok(study)
}

/// The racing settings of a study: irace-style pruning, or every trial on every scene.
pub fn racing_config(racing: bool) -> RacingConfig {
    if racing {
        RacingConfig::new()
    } else {
        RacingConfig::disabled()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;
    use crate::objective::EvalOptions;
    use crate::sim::Hand;
    use crate::tuning::trial::{apply_trial, TrialObjective};
    use crate::tuning::{build_scenes, SceneSource};
    use grasptune_tuner::SceneObjective;

    #[test]
    fn bounds_name_their_fields() {
        assert!(check_trials(1).is_ok() && check_trials(MAX_TRIALS).is_ok());
        assert!(check_trials(0).unwrap_err().to_string().contains("`tune.trials`"));
        assert!(check_trials(MAX_TRIALS + 1).is_err());
        assert!(check_jobs(1).is_ok() && check_jobs(MAX_JOBS).is_ok());
        assert!(check_jobs(0).unwrap_err().to_string().contains("`tune.jobs`"));
        assert!(check_jobs(MAX_JOBS + 1).is_err());
    }

    #[test]
    fn a_warm_started_study_proposes_the_base_first_and_scores_it_as_evaluate_scene_does() {
        let eval = EvalOptions::default();
        let source =
            SceneSource::Synthetic { kind: crate::sim::ObjectKind::Hinge, scenes: 2, objects: Some(4), seed: 1 };
        let set = build_scenes(&source, &eval, &|_| ()).unwrap();
        let base = HandParams::of(&Config::default(), Hand::Suction);
        let mut study = new_study(&base, grasptune_tuner::sampler_by_name("random").unwrap(), 3, true).unwrap();
        let first = study.ask().unwrap();
        assert_eq!(apply_trial(&base, &first.params).unwrap(), base, "trial 0 is the base");
        let objective = TrialObjective { scenes: &set.scenes, base: base.clone(), eval: &eval, max_ms: None };
        for (i, scene) in set.scenes.iter().enumerate() {
            let r = crate::objective::evaluate_scene(scene, &base, &eval).unwrap();
            let want = if r.counted { r.score } else { 0.0 };
            assert_eq!(objective.evaluate_scene(&first.params, i), want);
        }
        // Parameters of the other estimator do not apply to this base: 0, not a panic.
        let two_finger = HandParams::of(&Config::default(), Hand::TwoFinger);
        let wrong = TrialObjective { scenes: &set.scenes, base: two_finger, eval: &eval, max_ms: None };
        assert_eq!(wrong.evaluate_scene(&first.params, 0), 0.0);
    }
}
