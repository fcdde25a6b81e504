//! Owen-scrambled Sobol points (via `sobol_burley`): space-filling startup designs.

use rand_chacha::ChaCha8Rng;

use super::{SampleContext, Sampler};

/// The `trial_id`-th point of an Owen-scrambled Sobol sequence, scrambled by the study seed.
///
/// Indexing by trial id (not by a counter) keeps the design identical after a resume.
/// `sobol_burley` gives f32 coordinates (24 bits), plenty for a startup design.
#[derive(Clone, Debug, Default)]
pub struct SobolSampler;

impl SobolSampler {
    /// A Sobol sampler.
    pub fn new() -> Self {
        SobolSampler
    }
}

/// Sobol point `index` in `d` dimensions with scramble seed `seed`.
pub(crate) fn sobol_point(index: u64, d: usize, seed: u64) -> Vec<f64> {
    let s = (seed ^ (seed >> 32)) as u32;
    // The sequence has 2^32 points and 256 dimensions; beyond that wrap with a new
    // scramble rather than fail.
    let idx = (index & 0xffff_ffff) as u32;
    let wrap = (index >> 32) as u32;
    (0..d)
        .map(|k| {
            let dim = (k % 256) as u32;
            let extra = (k / 256) as u32;
            let seed = s.wrapping_add(wrap.wrapping_mul(0x9e37_79b9)).wrapping_add(extra.wrapping_mul(0x85eb_ca6b));
            sobol_burley::sample(idx, dim, seed) as f64
        })
        .collect()
}

impl Sampler for SobolSampler {
    fn name(&self) -> &'static str {
        "sobol"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, _rng: &mut ChaCha8Rng) -> Vec<f64> {
        sobol_point(ctx.trial_id, ctx.dim(), ctx.seed)
    }
}
