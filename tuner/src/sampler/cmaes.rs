//! CMA-ES on the unit cube, with IPOP restarts, fitted to ask/tell by replay.
//!
//! Each ask re-runs the evolution strategy from its start. Generation `g` of restart `r`
//! draws its `lambda` offspring from an RNG seeded by `(study seed, r, g)`, so the offspring
//! are a pure function of the earlier generations' losses. Offspring are clamped into the cube
//! (that is the point evaluated and looked up); the strategy itself ranks them by loss plus a
//! penalty on the distance the raw sample lay outside, which pulls the mean back inside.
//! A generation whose losses are all known updates the distribution; the first offspring with
//! no value and not in flight is the proposal. If every missing offspring is in flight (more
//! workers than `lambda`), an extra sample of the current distribution is proposed instead.
//!
//! A restart (IPOP: population doubled, mean at a fresh uniform point) happens when the
//! step size falls below `tol_x` or the best loss stops changing.

// Index loops mirror the textbook update equations; iterator chains would obscure them.
#![allow(clippy::needless_range_loop)]

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

use super::sobol::sobol_point;
use super::{best_before, clamp_point, outside_sq, Lookup, Memo, SampleContext, Sampler};
use crate::error::{Result, TunerError};
use crate::stats::sym_eigen;

/// CMA-ES with restarts.
#[derive(Clone, Debug)]
pub struct CmaEsSampler {
    n_startup: usize,
    sigma0: f64,
    popsize: Option<usize>,
    tol_x: f64,
    max_restarts: usize,
    /// Where the last replay stopped. Only a shortcut: it is used when every point it
    /// consumed is still in the history with the same loss, so results equal a full replay.
    cache: Option<Checkpoint>,
}

#[derive(Clone, Debug)]
struct Checkpoint {
    key: Vec<u64>,
    restart: usize,
    es: Es,
    consumed: Vec<(Vec<f64>, f64)>,
}

impl Default for CmaEsSampler {
    fn default() -> Self {
        Self::new()
    }
}

impl CmaEsSampler {
    /// Starts at the cube's centre with sigma 0.3 and the default population `4 + 3 ln d`.
    pub fn new() -> Self {
        CmaEsSampler { n_startup: 0, sigma0: 0.3, popsize: None, tol_x: 1e-5, max_restarts: 9, cache: None }
    }

    /// Number of Sobol trials before the strategy starts; it then starts at the best of them.
    pub fn with_n_startup(mut self, n: usize) -> Result<Self> {
        self.n_startup = n;
        Ok(self)
    }

    /// Initial step size in unit-cube coordinates (0 < sigma <= 1).
    pub fn with_sigma0(mut self, sigma: f64) -> Result<Self> {
        if !(sigma > 0.0 && sigma <= 1.0) {
            return Err(TunerError::InvalidSetting {
                what: "sigma0",
                reason: format!("need 0 < sigma0 <= 1, got {sigma}"),
            });
        }
        self.sigma0 = sigma;
        Ok(self)
    }

    /// Population size of the first run (>= 2).
    pub fn with_popsize(mut self, n: usize) -> Result<Self> {
        if n < 2 {
            return Err(TunerError::InvalidSetting { what: "popsize", reason: "must be at least 2".into() });
        }
        self.popsize = Some(n);
        Ok(self)
    }

    /// Number of IPOP restarts allowed.
    pub fn with_max_restarts(mut self, n: usize) -> Self {
        self.max_restarts = n;
        self
    }

    /// Replays the strategy from `mean0` and returns the next point.
    pub(crate) fn propose_from(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng, mean0: Vec<f64>) -> Vec<f64> {
        let d = ctx.dim();
        if d == 0 {
            return Vec::new();
        }
        let memo = Memo::new(ctx.history, ctx.pending);
        let base_lambda = self.popsize.unwrap_or(4 + (3.0 * (d as f64).ln()).floor() as usize);
        let mut key: Vec<u64> = vec![ctx.seed, self.sigma0.to_bits(), base_lambda as u64];
        key.extend(mean0.iter().map(|v| v.to_bits()));
        let mut restart = 0usize;
        let mut es = Es::new(mean0, self.sigma0, base_lambda, d);
        let mut consumed: Vec<(Vec<f64>, f64)> = Vec::new();
        if let Some(cp) = self.cache.take() {
            if cp.key == key && cp.consumed.iter().all(|(x, l)| memo.lookup(x) == Lookup::Known(*l)) {
                restart = cp.restart;
                es = cp.es;
                consumed = cp.consumed;
            }
        }
        let mut guard = 0usize;
        let max_gens = 10 * (ctx.history.len() + 10) + 100;
        loop {
            guard += 1;
            if guard > max_gens {
                return super::perturb_best(ctx, rng, 0.05);
            }
            let mut grng = ChaCha8Rng::seed_from_u64(ctx.seed ^ 0x00c3_a5e5_0000_0000);
            grng.set_stream(((restart as u64) << 32) | es.gen as u64);
            let (raw, zs) = es.offspring(&mut grng);
            let mut losses = Vec::with_capacity(es.lambda);
            let mut clamped = Vec::with_capacity(es.lambda);
            let mut first_missing = None;
            let mut blocked = false;
            for x in &raw {
                let c = clamp_point(x);
                match memo.lookup(&c) {
                    Lookup::Known(v) => {
                        losses.push(v);
                        clamped.push(c);
                    }
                    Lookup::Pending => blocked = true,
                    Lookup::Missing => {
                        if first_missing.is_none() {
                            first_missing = Some(c);
                        }
                    }
                }
            }
            if first_missing.is_some() || blocked {
                self.cache = Some(Checkpoint { key, restart, es: es.clone(), consumed });
                if let Some(c) = first_missing {
                    return c;
                }
                // All missing offspring are in flight: sample the distribution once more
                // with the trial's own RNG (useful, but not part of the replayed run).
                let z: Vec<f64> = (0..d).map(|_| StandardNormal.sample(rng)).collect();
                return clamp_point(&es.point(&z));
            }
            let pen_scale = {
                let lo = losses.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = losses.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                (hi - lo).max(1e-12) * 10.0
            };
            let fit: Vec<f64> = raw.iter().zip(&losses).map(|(x, l)| l + pen_scale * outside_sq(x)).collect();
            let best_loss = losses.iter().cloned().fold(f64::INFINITY, f64::min);
            es.update(&zs, &fit, best_loss);
            consumed.extend(clamped.into_iter().zip(losses));
            if es.should_restart(self.tol_x) && restart < self.max_restarts {
                restart += 1;
                let mut rrng = ChaCha8Rng::seed_from_u64(ctx.seed ^ 0x005e_ed0f_c3a5);
                rrng.set_stream(restart as u64);
                let mean: Vec<f64> = (0..d).map(|_| rrng.random::<f64>()).collect();
                // Restarts explore globally, so they never start narrower than 0.3.
                es = Es::new(mean, self.sigma0.max(0.3), base_lambda << restart.min(6), d);
            }
        }
    }
}

/// The evolution strategy's state.
#[derive(Clone, Debug)]
struct Es {
    d: usize,
    lambda: usize,
    mu: usize,
    weights: Vec<f64>,
    mu_eff: f64,
    c_sigma: f64,
    d_sigma: f64,
    c_c: f64,
    c_1: f64,
    c_mu: f64,
    chi_n: f64,
    mean: Vec<f64>,
    sigma: f64,
    c: Vec<f64>,
    b: Vec<f64>,
    dvec: Vec<f64>,
    p_sigma: Vec<f64>,
    p_c: Vec<f64>,
    gen: usize,
    best_hist: Vec<f64>,
}

impl Es {
    fn new(mean: Vec<f64>, sigma: f64, lambda: usize, d: usize) -> Self {
        let mu = lambda / 2;
        let mut weights: Vec<f64> = (0..mu).map(|i| (mu as f64 + 0.5).ln() - ((i + 1) as f64).ln()).collect();
        let s: f64 = weights.iter().sum();
        weights.iter_mut().for_each(|w| *w /= s);
        let mu_eff = 1.0 / weights.iter().map(|w| w * w).sum::<f64>();
        let df = d as f64;
        let c_sigma = (mu_eff + 2.0) / (df + mu_eff + 5.0);
        let d_sigma = 1.0 + 2.0 * (((mu_eff - 1.0) / (df + 1.0)).sqrt() - 1.0).max(0.0) + c_sigma;
        let c_c = (4.0 + mu_eff / df) / (df + 4.0 + 2.0 * mu_eff / df);
        let c_1 = 2.0 / ((df + 1.3).powi(2) + mu_eff);
        let c_mu = (1.0 - c_1).min(2.0 * (mu_eff - 2.0 + 1.0 / mu_eff) / ((df + 2.0).powi(2) + mu_eff));
        let mut c = vec![0.0; d * d];
        let mut b = vec![0.0; d * d];
        for i in 0..d {
            c[i * d + i] = 1.0;
            b[i * d + i] = 1.0;
        }
        Es {
            d,
            lambda,
            mu,
            weights,
            mu_eff,
            c_sigma,
            d_sigma,
            c_c,
            c_1,
            c_mu,
            chi_n: df.sqrt() * (1.0 - 1.0 / (4.0 * df) + 1.0 / (21.0 * df * df)),
            mean,
            sigma,
            c,
            b,
            dvec: vec![1.0; d],
            p_sigma: vec![0.0; d],
            p_c: vec![0.0; d],
            gen: 0,
            best_hist: Vec::new(),
        }
    }

    /// `B D z`.
    fn bdz(&self, z: &[f64]) -> Vec<f64> {
        let d = self.d;
        (0..d).map(|i| (0..d).map(|k| self.b[i * d + k] * self.dvec[k] * z[k]).sum()).collect()
    }

    fn point(&self, z: &[f64]) -> Vec<f64> {
        let y = self.bdz(z);
        self.mean.iter().zip(&y).map(|(m, y)| m + self.sigma * y).collect()
    }

    fn offspring(&self, rng: &mut ChaCha8Rng) -> (Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let zs: Vec<Vec<f64>> =
            (0..self.lambda).map(|_| (0..self.d).map(|_| StandardNormal.sample(rng)).collect()).collect();
        (zs.iter().map(|z| self.point(z)).collect(), zs)
    }

    fn update(&mut self, zs: &[Vec<f64>], fit: &[f64], best_loss: f64) {
        let d = self.d;
        let mut idx: Vec<usize> = (0..fit.len()).collect();
        idx.sort_by(|&a, &b| fit[a].total_cmp(&fit[b]).then(a.cmp(&b)));
        let ys: Vec<Vec<f64>> = idx[..self.mu].iter().map(|&i| self.bdz(&zs[i])).collect();
        let mut zw = vec![0.0; d];
        let mut yw = vec![0.0; d];
        for (j, &i) in idx[..self.mu].iter().enumerate() {
            for k in 0..d {
                zw[k] += self.weights[j] * zs[i][k];
                yw[k] += self.weights[j] * ys[j][k];
            }
        }
        for k in 0..d {
            self.mean[k] += self.sigma * yw[k];
        }
        // C^{-1/2} y_w = B z_w.
        let bz: Vec<f64> = (0..d).map(|i| (0..d).map(|k| self.b[i * d + k] * zw[k]).sum()).collect();
        let cs = (self.c_sigma * (2.0 - self.c_sigma) * self.mu_eff).sqrt();
        for k in 0..d {
            self.p_sigma[k] = (1.0 - self.c_sigma) * self.p_sigma[k] + cs * bz[k];
        }
        let ps_norm = self.p_sigma.iter().map(|v| v * v).sum::<f64>().sqrt();
        let g1 = (self.gen + 1) as f64;
        let h_sigma =
            ps_norm / (1.0 - (1.0 - self.c_sigma).powf(2.0 * g1)).sqrt() < (1.4 + 2.0 / (d as f64 + 1.0)) * self.chi_n;
        let hs = if h_sigma { 1.0 } else { 0.0 };
        let cc = (self.c_c * (2.0 - self.c_c) * self.mu_eff).sqrt();
        for k in 0..d {
            self.p_c[k] = (1.0 - self.c_c) * self.p_c[k] + hs * cc * yw[k];
        }
        let delta = (1.0 - hs) * self.c_c * (2.0 - self.c_c);
        for i in 0..d {
            for j in 0..d {
                let mut rank_mu = 0.0;
                for (w, y) in self.weights.iter().zip(&ys) {
                    rank_mu += w * y[i] * y[j];
                }
                self.c[i * d + j] = (1.0 - self.c_1 - self.c_mu) * self.c[i * d + j]
                    + self.c_1 * (self.p_c[i] * self.p_c[j] + delta * self.c[i * d + j])
                    + self.c_mu * rank_mu;
            }
        }
        self.sigma *= ((self.c_sigma / self.d_sigma) * (ps_norm / self.chi_n - 1.0)).min(1.0).exp();
        // Keep the step inside what makes sense on the unit cube.
        self.sigma = self.sigma.min(1.0);
        let (w, v) = sym_eigen(&self.c, d);
        self.dvec = w.iter().map(|x| x.max(1e-20).sqrt()).collect();
        self.b = v;
        self.gen += 1;
        self.best_hist.push(best_loss);
    }

    fn should_restart(&self, tol_x: f64) -> bool {
        let dmax = self.dvec.iter().cloned().fold(0.0, f64::max);
        let dmin = self.dvec.iter().cloned().fold(f64::INFINITY, f64::min);
        if self.sigma * dmax < tol_x || dmax / dmin.max(1e-300) > 1e7 {
            return true;
        }
        let window = 10 + (30 * self.d).div_ceil(self.lambda);
        if self.best_hist.len() >= window {
            let recent = &self.best_hist[self.best_hist.len() - window..];
            let lo = recent.iter().cloned().fold(f64::INFINITY, f64::min);
            let hi = recent.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            if hi - lo <= 1e-12 * (1.0 + lo.abs()) {
                return true;
            }
        }
        false
    }
}

impl Sampler for CmaEsSampler {
    fn name(&self) -> &'static str {
        "cmaes"
    }

    fn sample(&mut self, ctx: &SampleContext<'_>, rng: &mut ChaCha8Rng) -> Vec<f64> {
        let n0 = self.n_startup as u64;
        if ctx.trial_id < n0 {
            return sobol_point(ctx.trial_id, ctx.dim(), ctx.seed);
        }
        let mean0 = match best_before(ctx.history, n0) {
            Some(o) if n0 > 0 => o.unit.clone(),
            _ => vec![0.5; ctx.dim()],
        };
        self.propose_from(ctx, rng, mean0)
    }
}
