//! argmin's particle swarm, driven by replay (see `argmin_replay`).
//!
//! The swarm lives in the unit cube (argmin clamps particles to the bounds), its RNG is
//! seeded from the study seed, and a whole generation's positions are computed before any is
//! evaluated, so every particle of a generation may be in flight at once.

use argmin::core::{PopulationState, Problem, Solver, State};
use argmin::solver::particleswarm::{Particle, ParticleSwarm};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use super::argmin_replay::{judge, penalty_scale, ReplayCost, StepResult};
use super::{perturb_best, Memo, SampleContext, Sampler};
use crate::error::{Result, TunerError};

/// Particle swarm optimisation (argmin).
#[derive(Clone, Debug)]
pub struct PsoSampler {
    n_particles: usize,
    max_generations: usize,
}

impl Default for PsoSampler {
    fn default() -> Self {
        Self::new()
    }
}

type PsoState = PopulationState<Particle<Vec<f64>, f64>, f64>;

impl PsoSampler {
    /// 16 particles, argmin's default inertia and pull factors.
    pub fn new() -> Self {
        PsoSampler { n_particles: 16, max_generations: 10_000 }
    }

    /// Swarm size (>= 2).
    pub fn with_n_particles(mut self, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(TunerError::InvalidSetting { what: "n_particles", reason: "must be at least 2".into() });
        }
        self.n_particles = n;
        Ok(self)
    }
}

fn take(problem: &Problem<ReplayCost<'_>>) -> Vec<(Vec<f64>, bool)> {
    problem.problem.as_ref().map(|c| c.take_unknown()).unwrap_or_default()
}

impl Sampler for PsoSampler {
    fn name(&self) -> &'static str {
        "pso"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let d = ctx.dim();
        let memo = Memo::new(ctx.history, ctx.pending);
        let cost = ReplayCost::new(&memo, penalty_scale(ctx.history.iter().map(|o| o.loss)));
        let mut problem = Problem::new(cost);
        let mut pso = ParticleSwarm::new((vec![0.0; d], vec![1.0; d]), self.n_particles)
            .with_rng_generator(ChaCha8Rng::seed_from_u64(ctx.seed ^ 0x9a55_0000_1234));
        let Ok((mut state, _)) = pso.init(&mut problem, PsoState::new()) else {
            return perturb_best(ctx, rng, 0.05);
        };
        match judge(take(&problem), true) {
            StepResult::Continue => {}
            StepResult::Propose(c) => return c,
            StepResult::Blocked => return perturb_best(ctx, rng, 0.05),
        }
        for _ in 0..self.max_generations {
            let Ok((s, _)) = pso.next_iter(&mut problem, state) else {
                break;
            };
            state = s;
            match judge(take(&problem), true) {
                StepResult::Continue => {}
                StepResult::Propose(c) => return c,
                StepResult::Blocked => return perturb_best(ctx, rng, 0.05),
            }
        }
        perturb_best(ctx, rng, 0.05)
    }
}
