//! The default sampler: Sobol startup, then GP-EI, then CMA-ES around the incumbent.
//!
//! Why this mix: for the 10-15 parameter, 50-200 trial budgets this crate is built for, a
//! Gaussian process extracts the most from each (costly) trial, which is what reaches a good
//! basin within ~50 trials; its O(n^3) cost then becomes the sampler's overhead, and by then
//! the search is local anyway, so CMA-ES takes over from the best point with a small step and
//! keeps refining (with IPOP restarts for the rest of a long run) at microseconds per ask.
//! Its step starts small (0.02 of each range): the GP has already found the basin, and
//! on the benchmarks 0.02 beat 0.04, 0.08 and 0.15 at 100 and 200 trials.

use rand_chacha::ChaCha8Rng;

use super::sobol::sobol_point;
use super::{best_before, CmaEsSampler, GpSampler, SampleContext, Sampler};
use crate::error::{Result, TunerError};

/// Sobol -> GP-EI -> CMA-ES.
#[derive(Clone, Debug)]
pub struct DefaultSampler {
    gp: GpSampler,
    cma: CmaEsSampler,
    gp_until: usize,
}

impl Default for DefaultSampler {
    fn default() -> Self {
        Self::new()
    }
}

impl DefaultSampler {
    /// 10 Sobol trials, GP-EI until trial 50, then CMA-ES with sigma 0.02.
    pub fn new() -> Self {
        DefaultSampler {
            gp: GpSampler::new(),
            cma: CmaEsSampler::new().with_sigma0(0.02).expect("valid constant"),
            gp_until: 50,
        }
    }

    /// Trial id at which CMA-ES takes over from the GP (> the GP's startup).
    pub fn with_gp_until(mut self, n: usize) -> Result<Self> {
        if n <= self.gp.n_startup() {
            return Err(TunerError::InvalidSetting {
                what: "gp_until",
                reason: format!("must exceed the {} startup trials", self.gp.n_startup()),
            });
        }
        self.gp_until = n;
        Ok(self)
    }

    /// Replaces the GP stage's settings.
    pub fn with_gp(mut self, gp: GpSampler) -> Self {
        self.gp = gp;
        self
    }

    /// Replaces the CMA-ES stage's settings.
    pub fn with_cmaes(mut self, cma: CmaEsSampler) -> Self {
        self.cma = cma;
        self
    }
}

impl Sampler for DefaultSampler {
    fn name(&self) -> &'static str {
        "default"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let t = ctx.trial_id as usize;
        if t < self.gp.n_startup() || ctx.history.len() < 2 {
            return sobol_point(ctx.trial_id, ctx.dim(), ctx.seed);
        }
        if t < self.gp_until {
            return self.gp.propose(ctx, rng);
        }
        // CMA-ES starts from the incumbent at hand-over; it is a pure function of the
        // history, so the replay finds the same start on every ask.
        let start = best_before(ctx.history, self.gp_until as u64)
            .map(|o| o.unit.clone())
            .unwrap_or_else(|| vec![0.5; ctx.dim()]);
        self.cma.propose_from(ctx, rng, start)
    }
}
