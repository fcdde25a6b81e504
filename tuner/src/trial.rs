//! Trials: what `ask` hands out, what `tell` takes back, and what the history keeps.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::space::Params;

/// A configuration handed out by [`crate::Study::ask`], to be evaluated and told back.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Study-wide id, consecutive from 0 in ask order.
    pub id: u64,
    /// The parameters to evaluate.
    pub params: Params,
    /// The unit-cube point the sampler proposed (kept so model-based samplers can recognise
    /// their own proposals exactly, including after a resume).
    pub unit: Vec<f64>,
}

/// The result of evaluating a trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialOutcome {
    /// Evaluated on every scene (or as a plain objective).
    Complete {
        /// Objective value, in the study's direction.
        value: f64,
        /// Extra numbers to report (not optimised).
        #[serde(default)]
        metrics: BTreeMap<String, f64>,
        /// Scene evaluations spent.
        #[serde(default)]
        scenes_evaluated: u64,
        /// Wall-clock seconds spent.
        #[serde(default)]
        seconds: f64,
        /// Per-scene scores, in evaluation order (racing keeps these for the incumbent).
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        scene_scores: Vec<f64>,
    },
    /// Stopped early (racing) because it was judged worse than the incumbent.
    Pruned {
        /// Mean score over the scenes evaluated before stopping.
        value_so_far: f64,
        /// Extra numbers to report.
        #[serde(default)]
        metrics: BTreeMap<String, f64>,
        /// Scene evaluations spent.
        #[serde(default)]
        scenes_evaluated: u64,
        /// Wall-clock seconds spent.
        #[serde(default)]
        seconds: f64,
        /// Per-scene scores seen before stopping.
        #[serde(default, skip_serializing_if = "Vec::is_empty")]
        scene_scores: Vec<f64>,
    },
    /// The evaluation failed; the sampler treats it as the worst value seen.
    Failed {
        /// Why.
        reason: String,
        /// Wall-clock seconds spent.
        #[serde(default)]
        seconds: f64,
    },
}

impl TrialOutcome {
    /// A complete outcome with only a value.
    pub fn complete(value: f64) -> Self {
        TrialOutcome::Complete {
            value,
            metrics: BTreeMap::new(),
            scenes_evaluated: 0,
            seconds: 0.0,
            scene_scores: Vec::new(),
        }
    }

    /// The state this outcome puts a trial in.
    pub fn state(&self) -> TrialState {
        match self {
            TrialOutcome::Complete { .. } => TrialState::Complete,
            TrialOutcome::Pruned { .. } => TrialState::Pruned,
            TrialOutcome::Failed { .. } => TrialState::Failed,
        }
    }

    /// The objective value (the partial mean for a pruned trial), if any.
    pub fn value(&self) -> Option<f64> {
        match self {
            TrialOutcome::Complete { value, .. } => Some(*value),
            TrialOutcome::Pruned { value_so_far, .. } => Some(*value_so_far),
            TrialOutcome::Failed { .. } => None,
        }
    }

    /// Reported metrics (empty for failed trials).
    pub fn metrics(&self) -> Option<&BTreeMap<String, f64>> {
        match self {
            TrialOutcome::Complete { metrics, .. } | TrialOutcome::Pruned { metrics, .. } => Some(metrics),
            TrialOutcome::Failed { .. } => None,
        }
    }

    /// Scene evaluations spent.
    pub fn scenes_evaluated(&self) -> u64 {
        match self {
            TrialOutcome::Complete { scenes_evaluated, .. } | TrialOutcome::Pruned { scenes_evaluated, .. } => {
                *scenes_evaluated
            }
            TrialOutcome::Failed { .. } => 0,
        }
    }

    /// Per-scene scores (empty when not evaluated scene by scene).
    pub fn scene_scores(&self) -> &[f64] {
        match self {
            TrialOutcome::Complete { scene_scores, .. } | TrialOutcome::Pruned { scene_scores, .. } => scene_scores,
            TrialOutcome::Failed { .. } => &[],
        }
    }

    /// Wall-clock seconds spent.
    pub fn seconds(&self) -> f64 {
        match self {
            TrialOutcome::Complete { seconds, .. }
            | TrialOutcome::Pruned { seconds, .. }
            | TrialOutcome::Failed { seconds, .. } => *seconds,
        }
    }

    pub(crate) fn set_seconds(&mut self, s: f64) {
        match self {
            TrialOutcome::Complete { seconds, .. }
            | TrialOutcome::Pruned { seconds, .. }
            | TrialOutcome::Failed { seconds, .. } => *seconds = s,
        }
    }
}

/// The state of a finished trial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialState {
    /// Evaluated fully.
    Complete,
    /// Stopped early by racing.
    Pruned,
    /// Evaluation failed.
    Failed,
}

impl TrialState {
    /// Lower-case name, as written to CSV.
    pub fn as_str(&self) -> &'static str {
        match self {
            TrialState::Complete => "complete",
            TrialState::Pruned => "pruned",
            TrialState::Failed => "failed",
        }
    }
}

/// A told trial, as kept in the history and the journal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FinishedTrial {
    /// Trial id.
    pub id: u64,
    /// Evaluated parameters.
    pub params: Params,
    /// The sampler's unit-cube point.
    pub unit: Vec<f64>,
    /// The outcome.
    pub outcome: TrialOutcome,
}

impl FinishedTrial {
    /// The trial's state.
    pub fn state(&self) -> TrialState {
        self.outcome.state()
    }

    /// The objective value, if any (partial for pruned trials).
    pub fn value(&self) -> Option<f64> {
        self.outcome.value()
    }
}
