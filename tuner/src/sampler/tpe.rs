//! Multivariate Tree-structured Parzen Estimator, as Optuna's `TPESampler(multivariate=True)`.
//!
//! The finished trials are split by loss into a good set (the best `gamma(n)`) and a bad set.
//! Each set becomes a Parzen estimator over the unit cube: one product kernel per trial
//! (truncated Gaussians on numeric dimensions, a smoothed one-hot on categorical ones) plus a
//! broad prior kernel. Candidates are drawn from the good estimator and the one maximising
//! `log l(x) - log g(x)` is proposed. Drawing whole candidates from one kernel (rather than
//! per dimension) is what makes it multivariate: it keeps interactions between parameters.
//!
//! In-flight trials join the bad set ("constant liar" with the worst loss), so parallel asks
//! spread out instead of proposing the same point.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::random::uniform_point;
use super::sobol::sobol_point;
use super::{SampleContext, Sampler};
use crate::error::{Result, TunerError};
use crate::space::DimKind;
use crate::stats::norm_cdf;

/// Multivariate TPE.
#[derive(Clone, Debug)]
pub struct TpeSampler {
    n_startup: usize,
    n_ei_candidates: usize,
    gamma: f64,
    gamma_cap: usize,
    max_history: usize,
    sobol_startup: bool,
}

impl Default for TpeSampler {
    fn default() -> Self {
        Self::new()
    }
}

impl TpeSampler {
    /// Optuna's defaults: 10 startup trials, 24 EI candidates, gamma = min(ceil(0.1 n), 25).
    pub fn new() -> Self {
        TpeSampler {
            n_startup: 10,
            n_ei_candidates: 24,
            gamma: 0.1,
            gamma_cap: 25,
            max_history: 1000,
            sobol_startup: true,
        }
    }

    /// Number of space-filling trials before the model is used.
    pub fn with_n_startup(mut self, n: usize) -> Result<Self> {
        self.n_startup = n;
        Ok(self)
    }

    /// Number of candidates drawn from the good estimator per ask (>= 1).
    pub fn with_n_ei_candidates(mut self, n: usize) -> Result<Self> {
        if n == 0 {
            return Err(TunerError::InvalidSetting { what: "n_ei_candidates", reason: "must be at least 1".into() });
        }
        self.n_ei_candidates = n;
        Ok(self)
    }

    /// Fraction of trials in the good set, and the cap on its size.
    pub fn with_gamma(mut self, fraction: f64, cap: usize) -> Result<Self> {
        if !(fraction > 0.0 && fraction < 1.0) || cap == 0 {
            return Err(TunerError::InvalidSetting {
                what: "gamma",
                reason: format!("need 0 < fraction < 1 and cap >= 1, got {fraction}, {cap}"),
            });
        }
        self.gamma = fraction;
        self.gamma_cap = cap;
        Ok(self)
    }

    /// Models only the most recent `n` trials (bounds the cost of an ask).
    pub fn with_max_history(mut self, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(TunerError::InvalidSetting { what: "max_history", reason: "must be at least 2".into() });
        }
        self.max_history = n;
        Ok(self)
    }

    /// Startup with Sobol points (true, default) or uniform random ones.
    pub fn with_sobol_startup(mut self, yes: bool) -> Self {
        self.sobol_startup = yes;
        self
    }
}

/// A Parzen estimator over the unit cube.
struct Parzen {
    /// Kernel centres, one row per kernel (the last is the prior).
    mus: Vec<Vec<f64>>,
    /// Per-dimension bandwidths of the numeric kernels (shared by data kernels).
    sigma: Vec<f64>,
    /// Per kernel: log-weight plus the numeric dimensions' Gaussian normalisers, so the
    /// inner loop of `log_pdf` is only the quadratic term.
    log_const: Vec<f64>,
    /// Smoothing mass for categorical kernels.
    cat_eps: f64,
}

const PRIOR_SIGMA: f64 = 1.0;

impl Parzen {
    fn new(points: &[&[f64]], kinds: &[DimKind], n_total: usize) -> Self {
        let d = kinds.len();
        let n = points.len();
        // Scott-like rule of Optuna's multivariate TPE: 0.2 * n^(-1/(d+4)), clipped.
        let s = 0.2 * (n.max(1) as f64).powf(-1.0 / (d as f64 + 4.0));
        let min_s = 1.0 / (100.0f64).min(1.0 + n as f64);
        let sigma = vec![s.clamp(min_s, 1.0); d];
        let mut mus: Vec<Vec<f64>> = points.iter().map(|p| p.to_vec()).collect();
        mus.push(vec![0.5; d]);
        let log_z: Vec<Vec<f64>> = mus
            .iter()
            .enumerate()
            .map(|(i, mu)| {
                let sg = |k: usize| if i == n { PRIOR_SIGMA } else { sigma[k] };
                (0..d)
                    .map(|k| {
                        let sgk = sg(k);
                        let z = norm_cdf((1.0 - mu[k]) / sgk) - norm_cdf((0.0 - mu[k]) / sgk);
                        z.max(1e-12).ln()
                    })
                    .collect()
            })
            .collect();
        let w = 1.0 / (n as f64 + 1.0);
        let _ = n_total;
        let log_w = vec![w.ln(); n + 1];
        let ln_sqrt_2pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let log_const = (0..=n)
            .map(|i| {
                let mut c = log_w[i];
                for (k, kind) in kinds.iter().enumerate() {
                    if *kind == DimKind::Numeric {
                        let s = if i == n { PRIOR_SIGMA } else { sigma[k] };
                        c -= s.ln() + ln_sqrt_2pi + log_z[i][k];
                    }
                }
                c
            })
            .collect();
        Parzen { mus, sigma, log_const, cat_eps: 1.0 / (n as f64 + 1.0) }
    }

    fn n_kernels(&self) -> usize {
        self.mus.len()
    }

    fn sigma_of(&self, kernel: usize, k: usize) -> f64 {
        if kernel + 1 == self.mus.len() {
            PRIOR_SIGMA
        } else {
            self.sigma[k]
        }
    }

    fn sample(&self, kinds: &[DimKind], rng: &mut ChaCha8Rng) -> Vec<f64> {
        let i = rng.random_range(0..self.n_kernels());
        let mu = &self.mus[i];
        kinds
            .iter()
            .enumerate()
            .map(|(k, kind)| match kind {
                DimKind::Categorical(nc) => {
                    let nc = *nc;
                    let is_prior = i + 1 == self.mus.len();
                    let own = bin(mu[k], nc);
                    // Smoothed one-hot: the kernel's own choice with weight 1, every choice
                    // with weight eps (the prior kernel is uniform).
                    let c = if is_prior
                        || rng.random::<f64>() < self.cat_eps * nc as f64 / (1.0 + self.cat_eps * nc as f64)
                    {
                        rng.random_range(0..nc)
                    } else {
                        own
                    };
                    (c as f64 + 0.5) / nc as f64
                }
                DimKind::Numeric => {
                    let s = self.sigma_of(i, k);
                    // Rejection sampling of the truncated Gaussian; the fallback keeps it
                    // bounded when the mass inside the cube is tiny.
                    for _ in 0..100 {
                        let z: f64 = StandardNormal.sample(rng);
                        let x = mu[k] + s * z;
                        if (0.0..=1.0).contains(&x) {
                            return x;
                        }
                    }
                    rng.random::<f64>()
                }
            })
            .collect()
    }

    fn log_pdf(&self, x: &[f64], kinds: &[DimKind]) -> f64 {
        let mut terms = Vec::with_capacity(self.n_kernels());
        for (i, mu) in self.mus.iter().enumerate() {
            let mut lp = self.log_const[i];
            let is_prior = i + 1 == self.mus.len();
            for (k, kind) in kinds.iter().enumerate() {
                match kind {
                    DimKind::Categorical(nc) => {
                        let nc = *nc;
                        let p = if is_prior {
                            1.0 / nc as f64
                        } else {
                            let own = (bin(mu[k], nc) == bin(x[k], nc)) as u8 as f64;
                            (own + self.cat_eps) / (1.0 + self.cat_eps * nc as f64)
                        };
                        lp += p.ln();
                    }
                    DimKind::Numeric => {
                        let z = (x[k] - mu[k]) / self.sigma_of(i, k);
                        lp -= 0.5 * z * z;
                    }
                }
            }
            terms.push(lp);
        }
        log_sum_exp(&terms)
    }
}

fn bin(u: f64, n: usize) -> usize {
    ((u * n as f64).floor() as usize).min(n - 1)
}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

impl TpeSampler {
    /// One TPE proposal from the given history (without startup logic).
    pub(crate) fn propose(&self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let d = ctx.dim();
        let start = ctx.history.len().saturating_sub(self.max_history);
        let hist = &ctx.history[start..];
        let mut order: Vec<usize> = (0..hist.len()).collect();
        order.sort_by(|&a, &b| hist[a].loss.total_cmp(&hist[b].loss).then(a.cmp(&b)));
        let n = hist.len();
        let n_good = ((self.gamma * n as f64).ceil() as usize).min(self.gamma_cap).clamp(1, n.max(1));
        let good: Vec<&[f64]> = order[..n_good.min(n)].iter().map(|&i| hist[i].unit.as_slice()).collect();
        // Pending points are lies with the worst loss: they belong to the bad set.
        let bad: Vec<&[f64]> = order[n_good.min(n)..]
            .iter()
            .map(|&i| hist[i].unit.as_slice())
            .chain(ctx.pending.iter().map(|p| p.as_slice()))
            .collect();
        if good.is_empty() {
            return uniform_point(d, rng);
        }
        let l = Parzen::new(&good, ctx.kinds, n);
        let g = Parzen::new(&bad, ctx.kinds, n);
        let mut best: Option<(f64, Vec<f64>)> = None;
        for _ in 0..self.n_ei_candidates {
            let x = l.sample(ctx.kinds, rng);
            let score = l.log_pdf(&x, ctx.kinds) - g.log_pdf(&x, ctx.kinds);
            if best.as_ref().is_none_or(|(s, _)| score > *s) {
                best = Some((score, x));
            }
        }
        best.map(|b| b.1).unwrap_or_else(|| uniform_point(d, rng))
    }
}

impl Sampler for TpeSampler {
    fn name(&self) -> &'static str {
        "tpe"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        if ctx.history.len() < self.n_startup {
            if self.sobol_startup {
                return sobol_point(ctx.trial_id, ctx.dim(), ctx.seed);
            }
            return uniform_point(ctx.dim(), rng);
        }
        self.propose(ctx, rng)
    }
}
