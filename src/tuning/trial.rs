//! The objective adapter: how the generic tuner's trial (a set of named parameter values) becomes
//! one scene's score. The tuner knows nothing of grasping; this is the only place that decides
//! what a trial that cannot run, a scene that cannot be scored or a too slow detection is worth.

use grasptune_tuner::{Params, SceneObjective};

use super::space::apply;
use crate::error::Result;
use crate::objective::{evaluate_scene, EvalOptions, EvalScene, HandParams};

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

/// `base` with a trial's parameters set by name.
pub(super) fn apply_trial(base: &HandParams, params: &Params) -> Result<HandParams> {
    Ok(match base {
        HandParams::TwoFinger(p) => HandParams::TwoFinger(apply(p, params)?),
        HandParams::Suction(p) => HandParams::Suction(apply(p, params)?),
    })
}

/// The tuner's view of the scenes: one scene's score ([`trial_scene_score`]) for one trial's
/// parameters set over `base`; parameters that do not apply score 0.
pub struct TrialObjective<'a> {
    /// The scenes, indexed as the study's scene indices.
    pub scenes: &'a [EvalScene],
    /// What every trial's parameters are set over.
    pub base: HandParams,
    /// How a scene is scored.
    pub eval: &'a EvalOptions,
    /// A detection slower than this (ms per frame) scores 0.
    pub max_ms: Option<f64>,
}

impl SceneObjective for TrialObjective<'_> {
    fn n_scenes(&self) -> usize {
        self.scenes.len()
    }

    fn evaluate_scene(&self, params: &Params, scene: usize) -> f64 {
        // A trial whose parameters do not fit the base's estimator cannot run: 0, not an error,
        // so that one bad trial never ends the study.
        apply_trial(&self.base, params)
            .map_or(0.0, |p| trial_scene_score(&p, &self.scenes[scene], self.eval, self.max_ms))
    }
}
