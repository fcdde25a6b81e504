//! Samplers: strategies that propose the next point of the unit cube.
//!
//! Every sampler is a *function of the history*: it gets the finished trials
//! ([`Observation`]s, already turned into losses to minimise), the points still in flight,
//! the trial id and an RNG seeded from `(study seed, trial id)`, and returns one point.
//! Samplers may cache, but nothing they return may depend on state that the history does
//! not determine. That is what makes a resumed study (history read back from the journal)
//! propose exactly what an uninterrupted one would, and why there is no `tell` on the trait.
//!
//! Sequential methods (CMA-ES, argmin's Nelder-Mead and particle swarm) are fitted into
//! this by *replay*: on every ask the method is re-run from its deterministic start, and each
//! cost it asks for is looked up in the history by the exact unit point (see `Memo`).
//! The first point that has no value yet is the proposal. Replays are cheap next to a
//! scene evaluation (a few thousand lookups), need no threads or channels, survive a
//! resume untouched, and cope with several trials in flight.

mod argmin_replay;
mod cmaes;
mod default;
mod gp;
mod nelder_mead;
mod pso;
mod random;
mod sobol;
mod tpe;

use std::collections::{HashMap, HashSet};

use rand_chacha::ChaCha8Rng;

pub use cmaes::CmaEsSampler;
pub use default::DefaultSampler;
pub use gp::GpSampler;
pub use nelder_mead::NelderMeadSampler;
pub use pso::PsoSampler;
pub use random::RandomSampler;
pub use sobol::SobolSampler;
pub use tpe::TpeSampler;

use crate::error::{Result, TunerError};
use crate::space::{DimKind, SearchSpace};
use crate::trial::TrialState;

/// One finished trial as a sampler sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct Observation {
    /// Trial id.
    pub id: u64,
    /// The unit-cube point that was evaluated.
    pub unit: Vec<f64>,
    /// The value to minimise (the study negates values of maximising studies, and gives
    /// failed trials the worst loss seen so they repel the search).
    pub loss: f64,
    /// Trial state.
    pub state: TrialState,
}

/// Everything a sampler may base its proposal on.
#[derive(Clone, Copy, Debug)]
pub struct SampleContext<'a> {
    /// The space (for parameter kinds; samplers work on the unit cube).
    pub space: &'a SearchSpace,
    /// Kind of each searched dimension.
    pub kinds: &'a [DimKind],
    /// The id the proposal will get.
    pub trial_id: u64,
    /// The study seed (for samplers that derive their own deterministic streams).
    pub seed: u64,
    /// Finished trials visible to this ask, sorted by id.
    pub history: &'a [Observation],
    /// Unit points asked but not yet told, in ask order.
    pub pending: &'a [Vec<f64>],
}

impl SampleContext<'_> {
    /// Number of searched dimensions.
    pub fn dim(&self) -> usize {
        self.kinds.len()
    }
}

/// A strategy proposing unit-cube points.
pub trait Sampler: Send {
    /// Stable name, written to the journal header (a resume must use the same sampler).
    fn name(&self) -> &'static str;

    /// Proposes the point for trial `ctx.trial_id`, each coordinate in `[0, 1]`.
    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64>;
}

/// Names accepted by [`sampler_by_name`].
pub const SAMPLER_NAMES: [&str; 8] = ["default", "random", "sobol", "tpe", "cmaes", "gp", "nelder-mead", "pso"];

/// A sampler with default settings, by CLI name.
pub fn sampler_by_name(name: &str) -> Result<Box<dyn Sampler>> {
    Ok(match name {
        "default" => Box::new(DefaultSampler::new()),
        "random" => Box::new(RandomSampler::new()),
        "sobol" => Box::new(SobolSampler::new()),
        "tpe" => Box::new(TpeSampler::new()),
        "cmaes" => Box::new(CmaEsSampler::new()),
        "gp" => Box::new(GpSampler::new()),
        "nelder-mead" => Box::new(NelderMeadSampler::new()),
        "pso" => Box::new(PsoSampler::new()),
        _ => return Err(TunerError::UnknownSampler { name: name.to_string(), valid: SAMPLER_NAMES.join(", ") }),
    })
}

/// Bit-exact key of a unit point.
fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

/// What the history knows about a point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Lookup {
    /// Told, with this loss.
    Known(f64),
    /// Asked, not told yet.
    Pending,
    /// Never asked.
    Missing,
}

/// Exact-point index over the history, used by replaying samplers.
///
/// Keys are bit patterns: the study stores the sampler's point untouched and the journal
/// round-trips floats exactly, so equality is exact, not approximate.
pub(crate) struct Memo {
    known: HashMap<Vec<u64>, f64>,
    pending: HashSet<Vec<u64>>,
}

impl Memo {
    pub(crate) fn new(history: &[Observation], pending: &[Vec<f64>]) -> Self {
        Self::from_iter(history.iter(), pending)
    }

    pub(crate) fn from_iter<'a>(history: impl Iterator<Item = &'a Observation>, pending: &[Vec<f64>]) -> Self {
        let mut known = HashMap::new();
        for o in history {
            known.entry(key(&o.unit)).or_insert(o.loss);
        }
        Memo { known, pending: pending.iter().map(|p| key(p)).collect() }
    }

    pub(crate) fn lookup(&self, x: &[f64]) -> Lookup {
        let k = key(x);
        if let Some(v) = self.known.get(&k) {
            Lookup::Known(*v)
        } else if self.pending.contains(&k) {
            Lookup::Pending
        } else {
            Lookup::Missing
        }
    }
}

/// Clamps every coordinate into the cube (NaN to the centre).
pub(crate) fn clamp_point(x: &[f64]) -> Vec<f64> {
    x.iter().map(|v| if v.is_nan() { 0.5 } else { v.clamp(0.0, 1.0) }).collect()
}

/// Squared distance from `x` to the cube, the penalty for infeasible points.
pub(crate) fn outside_sq(x: &[f64]) -> f64 {
    x.iter()
        .map(|v| {
            let c = v.clamp(0.0, 1.0);
            (v - c) * (v - c)
        })
        .sum()
}

/// Gaussian perturbation of the best observed point; the fallback when a sequential
/// method is blocked because every point it needs is still in flight.
pub(crate) fn perturb_best(ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng, sigma: f64) -> Vec<f64> {
    use rand_distr::{Distribution, StandardNormal};
    let best = ctx.history.iter().min_by(|a, b| a.loss.total_cmp(&b.loss));
    match best {
        Some(b) => {
            let x: Vec<f64> = b
                .unit
                .iter()
                .map(|v| {
                    let z: f64 = StandardNormal.sample(rng);
                    v + sigma * z
                })
                .collect();
            clamp_point(&x)
        }
        None => random::uniform_point(ctx.dim(), rng),
    }
}

/// The best observation among those with id < `before`.
pub(crate) fn best_before(history: &[Observation], before: u64) -> Option<&Observation> {
    history.iter().filter(|o| o.id < before).min_by(|a, b| a.loss.total_cmp(&b.loss).then(a.id.cmp(&b.id)))
}
