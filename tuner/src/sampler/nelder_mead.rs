//! argmin's Nelder-Mead as a local refiner, driven by replay (see `argmin_replay`).
//!
//! After `n_startup` Sobol trials the simplex is built around the best of them (or the centre
//! of the cube), with edge `step` along each axis. When argmin's own test says the simplex
//! has converged (standard deviation of its costs below `sd_tolerance`) or `max_iters` is
//! reached, a new simplex is started around the best point found. While the point the simplex
//! needs is still in flight, asks get a small Gaussian perturbation of the best point.

use argmin::core::{IterState, Problem, Solver, State};
use argmin::solver::neldermead::NelderMead;
use rand_chacha::ChaCha8Rng;

use super::argmin_replay::{judge, penalty_scale, ReplayCost, StepResult};
use super::sobol::sobol_point;
use super::{best_before, clamp_point, perturb_best, Memo, SampleContext, Sampler};
use crate::error::{Result, TunerError};

/// Nelder-Mead (argmin) with restarts.
#[derive(Clone, Debug)]
pub struct NelderMeadSampler {
    n_startup: usize,
    step: f64,
    sd_tolerance: f64,
    max_iters: usize,
    max_restarts: usize,
}

impl Default for NelderMeadSampler {
    fn default() -> Self {
        Self::new()
    }
}

type NmState = IterState<Vec<f64>, (), (), (), (), f64>;

impl NelderMeadSampler {
    /// 8 Sobol startup trials, simplex edge 0.15, sd tolerance 1e-8.
    pub fn new() -> Self {
        NelderMeadSampler { n_startup: 8, step: 0.15, sd_tolerance: 1e-8, max_iters: 400, max_restarts: 20 }
    }

    /// Number of Sobol trials before the simplex starts (at the best of them).
    pub fn with_n_startup(mut self, n: usize) -> Result<Self> {
        self.n_startup = n;
        Ok(self)
    }

    /// Initial simplex edge in unit-cube coordinates (0 < step <= 0.5).
    pub fn with_step(mut self, step: f64) -> Result<Self> {
        if !(step > 0.0 && step <= 0.5) {
            return Err(TunerError::InvalidSetting {
                what: "step",
                reason: format!("need 0 < step <= 0.5, got {step}"),
            });
        }
        self.step = step;
        Ok(self)
    }

    /// Convergence tolerance on the standard deviation of the simplex costs (> 0).
    pub fn with_sd_tolerance(mut self, tol: f64) -> Result<Self> {
        if tol.is_nan() || tol <= 0.0 {
            return Err(TunerError::InvalidSetting { what: "sd_tolerance", reason: "must be positive".into() });
        }
        self.sd_tolerance = tol;
        Ok(self)
    }

    fn simplex(&self, center: &[f64]) -> Vec<Vec<f64>> {
        let c = clamp_point(center);
        let mut out = vec![c.clone()];
        for i in 0..c.len() {
            let mut v = c.clone();
            // Step inwards when the outward step would leave the cube.
            v[i] = if c[i] + self.step <= 1.0 { c[i] + self.step } else { c[i] - self.step };
            out.push(v);
        }
        out
    }

    pub(crate) fn propose_from(&self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng, start: Vec<f64>) -> Vec<f64> {
        let memo = Memo::new(ctx.history, ctx.pending);
        let cost = ReplayCost::new(&memo, penalty_scale(ctx.history.iter().map(|o| o.loss)));
        let mut problem = Problem::new(cost);
        let mut center = start;
        for _restart in 0..=self.max_restarts {
            let nm = NelderMead::new(self.simplex(&center)).with_sd_tolerance(self.sd_tolerance);
            let Ok(mut nm) = nm else { break };
            let Ok((mut state, _)) = nm.init(&mut problem, NmState::new()) else {
                break;
            };
            match judge(take(&problem), true) {
                StepResult::Continue => {}
                StepResult::Propose(c) => return c,
                StepResult::Blocked => return perturb_best(ctx, rng, 0.05),
            }
            for _ in 0..self.max_iters {
                if Solver::<ReplayCost, NmState>::terminate(&mut nm, &state).terminated() {
                    break;
                }
                let Ok((s, _)) = nm.next_iter(&mut problem, state) else {
                    return perturb_best(ctx, rng, 0.05);
                };
                state = s;
                match judge(take(&problem), false) {
                    StepResult::Continue => {}
                    StepResult::Propose(c) => return c,
                    StepResult::Blocked => return perturb_best(ctx, rng, 0.05),
                }
            }
            center = state.get_param().cloned().unwrap_or(center);
        }
        perturb_best(ctx, rng, 0.05)
    }
}

fn take(problem: &Problem<ReplayCost<'_>>) -> Vec<(Vec<f64>, bool)> {
    problem.problem.as_ref().map(|c| c.take_unknown()).unwrap_or_default()
}

impl Sampler for NelderMeadSampler {
    fn name(&self) -> &'static str {
        "nelder-mead"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let n0 = self.n_startup as u64;
        if ctx.trial_id < n0 {
            return sobol_point(ctx.trial_id, ctx.dim(), ctx.seed);
        }
        let start = match best_before(ctx.history, n0) {
            Some(o) if n0 > 0 => o.unit.clone(),
            _ => vec![0.5; ctx.dim()],
        };
        self.propose_from(ctx, rng, start)
    }
}
