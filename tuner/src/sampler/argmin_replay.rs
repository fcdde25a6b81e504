//! The adapter that runs argmin 0.11 solvers inside ask/tell.
//!
//! argmin's solvers pull costs synchronously from a `CostFunction`. Here the cost function
//! answers from the history (`Memo`): a told point returns its loss (plus a penalty for the
//! distance outside the cube, since argmin's Nelder-Mead is unbounded), an unknown point is
//! *recorded* and answered with `+inf`. The driver steps the solver with `Solver::init` /
//! `Solver::next_iter` (no `Executor`) and, after each step, looks at what was recorded:
//! the first unknown point is what the solver genuinely needs next, so it is the proposal, and
//! the step's (poisoned) result is thrown away. Because the whole run is replayed from the
//! same deterministic start on every ask, the solver ends up walking exactly the trajectory
//! it would have walked with a real cost function.
//!
//! `+inf` rather than an error: Nelder-Mead's `init` unwraps its cost calls, so an error would
//! panic. Within one step, points evaluated after the first unknown one may depend on the
//! `+inf`; only steps whose evaluations are mutually independent (Nelder-Mead's initial
//! simplex, a particle-swarm generation) may hand out several unknown points at once, which is
//! what lets those solvers keep several trials in flight.

use std::sync::Mutex;

use argmin::core::{CostFunction, Error as ArgminError};

use super::{clamp_point, outside_sq, Lookup, Memo};

/// A cost lookup that records what it could not answer.
pub(crate) struct ReplayCost<'a> {
    memo: &'a Memo,
    pen_scale: f64,
    unknown: Mutex<Vec<(Vec<f64>, bool)>>,
}

impl<'a> ReplayCost<'a> {
    pub(crate) fn new(memo: &'a Memo, pen_scale: f64) -> Self {
        ReplayCost { memo, pen_scale, unknown: Mutex::new(Vec::new()) }
    }

    /// Unknown points recorded since the last call, in request order, each with a flag
    /// telling whether it is already in flight.
    pub(crate) fn take_unknown(&self) -> Vec<(Vec<f64>, bool)> {
        std::mem::take(&mut *self.unknown.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl CostFunction for ReplayCost<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, x: &Self::Param) -> Result<Self::Output, ArgminError> {
        let c = clamp_point(x);
        match self.memo.lookup(&c) {
            Lookup::Known(v) => Ok(v + self.pen_scale * outside_sq(x)),
            Lookup::Pending => {
                self.record(c, true);
                Ok(f64::INFINITY)
            }
            Lookup::Missing => {
                self.record(c, false);
                Ok(f64::INFINITY)
            }
        }
    }
}

impl ReplayCost<'_> {
    fn record(&self, c: Vec<f64>, pending: bool) {
        self.unknown.lock().unwrap_or_else(|e| e.into_inner()).push((c, pending));
    }
}

/// What a replay step's recorded unknown points mean for the ask.
pub(crate) enum StepResult {
    /// Everything was known: the solver may step again.
    Continue,
    /// This point is the proposal.
    Propose(Vec<f64>),
    /// The solver needs a point that is in flight: it cannot advance yet.
    Blocked,
}

/// Decides the outcome of a step. `independent` says whether all points requested in the
/// step were independent of each other (so any unknown one is a valid proposal).
pub(crate) fn judge(unknown: Vec<(Vec<f64>, bool)>, independent: bool) -> StepResult {
    if unknown.is_empty() {
        return StepResult::Continue;
    }
    if independent {
        match unknown.into_iter().find(|(_, pending)| !pending) {
            Some((c, _)) => StepResult::Propose(c),
            None => StepResult::Blocked,
        }
    } else {
        let (c, pending) = unknown.into_iter().next().expect("non-empty");
        if pending {
            StepResult::Blocked
        } else {
            StepResult::Propose(c)
        }
    }
}

/// A penalty scale for infeasible points: ten times the spread of the losses seen, so a
/// point outside the cube never looks better than the clamped one by much.
pub(crate) fn penalty_scale(memo_losses: impl Iterator<Item = f64>) -> f64 {
    let (lo, hi) = memo_losses.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| (lo.min(v), hi.max(v)));
    if lo.is_finite() && hi.is_finite() {
        10.0 * (hi - lo).max(1e-9)
    } else {
        1.0
    }
}
