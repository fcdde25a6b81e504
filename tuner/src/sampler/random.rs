//! Uniform random search: the baseline every model-based sampler must beat.

use rand::Rng;
use rand_chacha::ChaCha8Rng;

use super::{SampleContext, Sampler};

/// Independent uniform points of the unit cube.
#[derive(Clone, Debug, Default)]
pub struct RandomSampler;

impl RandomSampler {
    /// A random sampler.
    pub fn new() -> Self {
        RandomSampler
    }
}

pub(crate) fn uniform_point(d: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    (0..d).map(|_| rng.random::<f64>()).collect()
}

impl Sampler for RandomSampler {
    fn name(&self) -> &'static str {
        "random"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        uniform_point(ctx.dim(), rng)
    }
}
