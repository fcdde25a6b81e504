//! Gaussian-process Bayesian optimisation with expected improvement.
//!
//! Model: zero-mean GP on warped, standardised losses, Matern-5/2 kernel with one length
//! scale per dimension (ARD) and a noise term. Hyper-parameters maximise the log marginal
//! likelihood (plus a weak log-normal prior on length scales, which keeps the fit sane with
//! few points): first an isotropic grid over (length scale, noise), then two coordinate sweeps
//! on the per-dimension scales. The warp (robust standardisation, then `ln(1 + y)` above the
//! median) stops a few huge losses, such as Rosenbrock's corners, from flattening the model
//! near the optimum; it keeps the order of losses, so the optimum is unchanged.
//!
//! Expected improvement is maximised over random points, Gaussian clouds around the best
//! observations and a short hill climb from the best candidates. In-flight points are added
//! with the mean loss as a "constant liar", which collapses the variance there so parallel
//! asks spread out.
//!
//! Cost per ask is O(n^3) in the number of modelled points, so the model uses at most
//! `max_points` trials (the best half and the most recent ones); the default sampler hands
//! over to CMA-ES after its GP phase.

use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::random::uniform_point;
use super::sobol::sobol_point;
use super::{clamp_point, SampleContext, Sampler};
use crate::error::{Result, TunerError};
use crate::stats::{cholesky, norm_cdf, norm_pdf, solve_lower, solve_upper_t};

/// GP-EI Bayesian optimisation.
#[derive(Clone, Debug)]
pub struct GpSampler {
    n_startup: usize,
    max_points: usize,
    n_candidates: usize,
    xi: f64,
    n_local: usize,
}

impl Default for GpSampler {
    fn default() -> Self {
        Self::new()
    }
}

impl GpSampler {
    /// 10 Sobol startup trials, at most 120 modelled points, 1000 random EI candidates.
    pub fn new() -> Self {
        GpSampler { n_startup: 10, max_points: 120, n_candidates: 1000, xi: 0.0, n_local: 5 }
    }

    /// Number of Sobol trials before the model is used (>= 2).
    pub fn with_n_startup(mut self, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(TunerError::InvalidSetting {
                what: "n_startup",
                reason: "the GP needs at least 2 points".into(),
            });
        }
        self.n_startup = n;
        Ok(self)
    }

    /// Most trials the model uses (>= 4).
    pub fn with_max_points(mut self, n: usize) -> Result<Self> {
        if n < 4 {
            return Err(TunerError::InvalidSetting { what: "max_points", reason: "must be at least 4".into() });
        }
        self.max_points = n;
        Ok(self)
    }

    /// Number of uniform random EI candidates per ask (>= 1).
    pub fn with_n_candidates(mut self, n: usize) -> Result<Self> {
        if n == 0 {
            return Err(TunerError::InvalidSetting { what: "n_candidates", reason: "must be at least 1".into() });
        }
        self.n_candidates = n;
        Ok(self)
    }

    /// Exploration margin of expected improvement, in standardised loss units (>= 0).
    pub fn with_xi(mut self, xi: f64) -> Result<Self> {
        if !(xi >= 0.0 && xi.is_finite()) {
            return Err(TunerError::InvalidSetting { what: "xi", reason: format!("need a finite xi >= 0, got {xi}") });
        }
        self.xi = xi;
        Ok(self)
    }

    pub(crate) fn n_startup(&self) -> usize {
        self.n_startup
    }

    /// A GP-EI proposal from the given history.
    pub(crate) fn propose(&self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let d = ctx.dim();
        if ctx.history.len() < 2 {
            return uniform_point(d, rng);
        }
        // Choose the modelled trials: all, or the best half plus the most recent.
        let hist = ctx.history;
        let chosen: Vec<usize> = if hist.len() <= self.max_points {
            (0..hist.len()).collect()
        } else {
            let mut by_loss: Vec<usize> = (0..hist.len()).collect();
            by_loss.sort_by(|&a, &b| hist[a].loss.total_cmp(&hist[b].loss).then(a.cmp(&b)));
            let mut keep = vec![false; hist.len()];
            for &i in &by_loss[..self.max_points / 2] {
                keep[i] = true;
            }
            let mut left = self.max_points - self.max_points / 2;
            for i in (0..hist.len()).rev() {
                if left == 0 {
                    break;
                }
                if !keep[i] {
                    keep[i] = true;
                    left -= 1;
                }
            }
            (0..hist.len()).filter(|&i| keep[i]).collect()
        };
        let mut xs: Vec<Vec<f64>> = chosen.iter().map(|&i| hist[i].unit.clone()).collect();
        let raw: Vec<f64> = chosen.iter().map(|&i| hist[i].loss).collect();
        let mut ys = warp(&raw);
        let y_best = ys.iter().cloned().fold(f64::INFINITY, f64::min);
        // Constant liar: pending points take the mean (0 after standardising).
        for p in ctx.pending {
            xs.push(p.clone());
            ys.push(0.0);
        }
        // Past 60 points the fit is already well determined and each likelihood costs O(n^3):
        // one sweep and half the random candidates keep long runs affordable.
        let heavy = xs.len() <= 60;
        let Some(gp) = Gp::fit(&xs, &ys, d, if heavy { 2 } else { 1 }) else {
            return uniform_point(d, rng);
        };

        let xi = self.xi;
        let ei = |x: &[f64]| -> f64 {
            let (m, v) = gp.predict(x);
            let s = v.max(1e-12).sqrt();
            let imp = y_best - m - xi;
            let z = imp / s;
            imp * norm_cdf(z) + s * norm_pdf(z)
        };
        let mut cands: Vec<(f64, Vec<f64>)> = Vec::with_capacity(self.n_candidates + 400);
        let n_random = if heavy { self.n_candidates } else { self.n_candidates.div_ceil(2) };
        for _ in 0..n_random {
            let x = uniform_point(d, rng);
            cands.push((ei(&x), x));
        }
        let mut order: Vec<usize> = (0..raw.len()).collect();
        order.sort_by(|&a, &b| raw[a].total_cmp(&raw[b]).then(a.cmp(&b)));
        for &i in order.iter().take(self.n_local) {
            for (j, &sg) in [0.02, 0.06, 0.15].iter().enumerate() {
                let n = if j == 1 { 50 } else { 30 };
                for _ in 0..n {
                    let x: Vec<f64> = xs[i]
                        .iter()
                        .zip(&gp.ls)
                        .map(|(v, l)| {
                            let z: f64 = StandardNormal.sample(rng);
                            v + sg * l.min(1.0) / 0.3 * z
                        })
                        .collect();
                    let x = clamp_point(&x);
                    cands.push((ei(&x), x));
                }
            }
        }
        cands.sort_by(|a, b| b.0.total_cmp(&a.0));
        cands.truncate(3);
        // Short hill climb with shrinking steps from the best candidates.
        let mut best = cands[0].clone();
        for (mut val, mut x) in cands {
            let mut step = 0.05;
            for _ in 0..40 {
                let y: Vec<f64> = x
                    .iter()
                    .map(|v| {
                        let z: f64 = StandardNormal.sample(rng);
                        v + step * z
                    })
                    .collect();
                let y = clamp_point(&y);
                let e = ei(&y);
                if e > val {
                    val = e;
                    x = y;
                } else {
                    step *= 0.9;
                }
            }
            if val > best.0 {
                best = (val, x);
            }
        }
        if best.0 <= 0.0 {
            // No expected improvement anywhere (the model is certain): explore instead.
            return uniform_point(d, rng);
        }
        best.1
    }
}

/// Robust standardisation, log-compression above the median, then standardisation.
fn warp(y: &[f64]) -> Vec<f64> {
    let mut s = y.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    let med = q(0.5);
    let iqr = (q(0.75) - q(0.25)).max(1e-12 * (1.0 + med.abs()));
    let w: Vec<f64> = y
        .iter()
        .map(|v| {
            let z = (v - med) / iqr;
            if z > 0.0 {
                z.ln_1p()
            } else {
                z
            }
        })
        .collect();
    let mean = w.iter().sum::<f64>() / w.len() as f64;
    let var = w.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / w.len() as f64;
    let sd = var.sqrt().max(1e-12);
    w.iter().map(|v| (v - mean) / sd).collect()
}

struct Gp {
    xs: Vec<Vec<f64>>,
    ls: Vec<f64>,
    chol: Vec<f64>,
    alpha: Vec<f64>,
    n: usize,
}

fn matern52(a: &[f64], b: &[f64], ls: &[f64]) -> f64 {
    let r2: f64 = a
        .iter()
        .zip(b)
        .zip(ls)
        .map(|((x, y), l)| {
            let t = (x - y) / l;
            t * t
        })
        .sum();
    let r = (5.0 * r2).sqrt();
    (1.0 + r + 5.0 / 3.0 * r2) * (-r).exp()
}

/// Log marginal likelihood (plus prior), and the fitted factors.
fn lml(xs: &[Vec<f64>], y: &[f64], ls: &[f64], noise: f64) -> Option<(f64, Vec<f64>, Vec<f64>)> {
    let n = xs.len();
    let mut k = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..i {
            let v = matern52(&xs[i], &xs[j], ls);
            k[i * n + j] = v;
            k[j * n + i] = v;
        }
        k[i * n + i] = 1.0 + noise;
    }
    if !cholesky(&mut k, n) {
        return None;
    }
    let mut alpha = y.to_vec();
    solve_lower(&k, n, &mut alpha);
    let quad: f64 = alpha.iter().map(|v| v * v).sum();
    let logdet: f64 = (0..n).map(|i| k[i * n + i].ln()).sum::<f64>() * 2.0;
    solve_upper_t(&k, n, &mut alpha);
    let prior: f64 = ls
        .iter()
        .map(|l| {
            let t = (l.ln() - 0.35f64.ln()) / 1.2;
            -0.5 * t * t
        })
        .sum();
    Some((-0.5 * quad - 0.5 * logdet + prior, k, alpha))
}

impl Gp {
    fn fit(xs: &[Vec<f64>], y: &[f64], d: usize, sweeps: usize) -> Option<Gp> {
        let mut best: Option<(f64, Vec<f64>, f64)> = None;
        for &l in &[0.06, 0.1, 0.16, 0.25, 0.4, 0.65, 1.0, 1.6] {
            for &noise in &[1e-6, 1e-3, 1e-2, 0.1] {
                let ls = vec![l; d];
                if let Some((v, _, _)) = lml(xs, y, &ls, noise) {
                    if best.as_ref().is_none_or(|b| v > b.0) {
                        best = Some((v, ls, noise));
                    }
                }
            }
        }
        let (mut bv, mut ls, noise) = best?;
        if d > 1 {
            for _sweep in 0..sweeps {
                for k in 0..d {
                    for &f in &[0.4, 0.65, 1.5, 2.5] {
                        let mut t = ls.clone();
                        t[k] = (t[k] * f).clamp(0.02, 5.0);
                        if let Some((v, _, _)) = lml(xs, y, &t, noise) {
                            if v > bv {
                                bv = v;
                                ls = t;
                            }
                        }
                    }
                }
            }
        }
        let (_, chol, alpha) = lml(xs, y, &ls, noise)?;
        Some(Gp { xs: xs.to_vec(), ls, chol, alpha, n: xs.len() })
    }

    fn predict(&self, x: &[f64]) -> (f64, f64) {
        let mut kx: Vec<f64> = self.xs.iter().map(|xi| matern52(xi, x, &self.ls)).collect();
        let mean: f64 = kx.iter().zip(&self.alpha).map(|(a, b)| a * b).sum();
        solve_lower(&self.chol, self.n, &mut kx);
        let var = 1.0 - kx.iter().map(|v| v * v).sum::<f64>();
        (mean, var.max(0.0))
    }
}

impl Sampler for GpSampler {
    fn name(&self) -> &'static str {
        "gp"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        if (ctx.trial_id as usize) < self.n_startup || ctx.history.len() < 2 {
            return sobol_point(ctx.trial_id, ctx.dim(), ctx.seed);
        }
        self.propose(ctx, rng)
    }
}
