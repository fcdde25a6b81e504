//! Racing over scenes, in the spirit of irace: a trial is evaluated scene by scene (in
//! parallel blocks) and abandoned as soon as a one-sided paired test over the scenes seen so
//! far says it is worse than the incumbent.
//!
//! All trials see the scenes in the same order, so the candidate's first `m` scores pair
//! with the incumbent's first `m`. The incumbent is the best complete trial finished before
//! the candidate's batch (so parallel batches stay deterministic). The test is repeated after
//! every block; that inflates the false-prune rate above `alpha`, which irace accepts as the
//! price of early stopping, and `min_scenes` keeps the first tests from acting on noise.

use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use crate::error::{Result, TunerError};
use crate::space::Params;
use crate::stats::{inc_beta, norm_cdf, ranks, student_t_sf};
use crate::study::{Direction, Study};
use crate::trial::{Trial, TrialOutcome};

/// An objective evaluated one scene at a time.
pub trait SceneObjective: Sync {
    /// Number of scenes available.
    fn n_scenes(&self) -> usize;

    /// The score of `params` on scene `scene` (in the study's direction: higher is better
    /// when maximising). The trial's value is the mean over its scenes.
    fn evaluate_scene(&self, params: &Params, scene: usize) -> f64;
}

/// The paired test used to prune.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PairedTest {
    /// Wilcoxon signed-rank (exact for up to 60 non-zero differences, normal beyond).
    Wilcoxon,
    /// Paired Student t-test.
    TTest,
}

/// Racing settings.
#[derive(Clone, Debug, PartialEq)]
pub struct RacingConfig {
    block_size: usize,
    min_scenes: usize,
    alpha: f64,
    test: PairedTest,
    enabled: bool,
}

impl Default for RacingConfig {
    fn default() -> Self {
        Self::new()
    }
}

impl RacingConfig {
    /// Blocks of 4 scenes, first test after 8, alpha 0.05, Wilcoxon.
    pub fn new() -> Self {
        RacingConfig { block_size: 4, min_scenes: 8, alpha: 0.05, test: PairedTest::Wilcoxon, enabled: true }
    }

    /// No pruning: every trial runs on every scene (the baseline racing is compared with).
    pub fn disabled() -> Self {
        RacingConfig { enabled: false, ..Self::new() }
    }

    /// Scenes evaluated in parallel between two tests (>= 1).
    pub fn with_block_size(mut self, k: usize) -> Result<Self> {
        if k == 0 {
            return Err(TunerError::InvalidSetting { what: "block_size", reason: "must be at least 1".into() });
        }
        self.block_size = k;
        Ok(self)
    }

    /// Scenes before the first test (>= 3: fewer pairs cannot reach significance).
    pub fn with_min_scenes(mut self, m: usize) -> Result<Self> {
        if m < 3 {
            return Err(TunerError::InvalidSetting { what: "min_scenes", reason: "must be at least 3".into() });
        }
        self.min_scenes = m;
        Ok(self)
    }

    /// Significance level (0 < alpha < 0.5).
    pub fn with_alpha(mut self, alpha: f64) -> Result<Self> {
        if !(alpha > 0.0 && alpha < 0.5) {
            return Err(TunerError::InvalidSetting {
                what: "alpha",
                reason: format!("need 0 < alpha < 0.5, got {alpha}"),
            });
        }
        self.alpha = alpha;
        Ok(self)
    }

    /// The paired test.
    pub fn with_test(mut self, test: PairedTest) -> Self {
        self.test = test;
        self
    }
}

/// A stopping budget: whichever limit is reached first. The last batch may overrun the
/// scene limit by at most one batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Budget {
    /// Most trials (ids `0..max_trials`).
    pub max_trials: Option<usize>,
    /// Most scene evaluations.
    pub max_scene_evals: Option<u64>,
}

impl Budget {
    /// A budget of `n` trials.
    pub fn trials(n: usize) -> Self {
        Budget { max_trials: Some(n), max_scene_evals: None }
    }

    /// Adds a scene-evaluation limit.
    pub fn with_max_scene_evals(mut self, n: u64) -> Self {
        self.max_scene_evals = Some(n);
        self
    }
}

/// Two-sided exact sign test (McNemar's exact test for paired binary outcomes): the p-value of
/// `better` scenes won and `worse` scenes lost (ties dropped) if either config were as likely to win
/// a scene as the other, `min(1, 2 P(X <= min(better, worse)))` with `X ~ Binomial(better + worse,
/// 1/2)`. 1 when nothing differs. Used to say whether a tuned config's gain or loss over the default
/// (on test scenes, or on the selection piles' fresh views) is more than the scenes' luck.
pub fn sign_test_p_value(better: usize, worse: usize) -> f64 {
    let n = better + worse;
    let k = better.min(worse);
    if n == 0 || 2 * k == n {
        return 1.0;
    }
    // P(X <= k) for X ~ Bin(n, 1/2) is the regularised incomplete beta I_{1/2}(n - k, k + 1).
    (2.0 * inc_beta((n - k) as f64, (k + 1) as f64, 0.5)).min(1.0)
}

/// One-sided p-value of "candidate losses are larger than incumbent losses" over paired
/// samples. Small means the candidate is significantly worse.
pub fn paired_worse_p_value(candidate: &[f64], incumbent: &[f64], test: PairedTest) -> f64 {
    let d: Vec<f64> = candidate.iter().zip(incumbent).map(|(c, i)| c - i).collect();
    match test {
        PairedTest::TTest => {
            let n = d.len() as f64;
            if d.len() < 2 {
                return 1.0;
            }
            let mean = d.iter().sum::<f64>() / n;
            let var = d.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / (n - 1.0);
            if var <= 0.0 {
                return if mean > 0.0 { 0.0 } else { 1.0 };
            }
            student_t_sf(mean / (var / n).sqrt(), n - 1.0)
        }
        PairedTest::Wilcoxon => {
            let nz: Vec<f64> = d.into_iter().filter(|v| *v != 0.0).collect();
            let n = nz.len();
            if n == 0 {
                return 1.0;
            }
            let abs: Vec<f64> = nz.iter().map(|v| v.abs()).collect();
            let r = ranks(&abs);
            // Doubled ranks are integers even with ties (average ranks are halves).
            let r2: Vec<usize> = r.iter().map(|v| (v * 2.0).round() as usize).collect();
            let w_plus: usize = nz.iter().zip(&r2).filter(|(v, _)| **v > 0.0).map(|(_, r)| *r).sum();
            if n <= 60 {
                // Exact null distribution of the doubled W+ given these ranks.
                let total: usize = r2.iter().sum();
                let mut dp = vec![0.0f64; total + 1];
                dp[0] = 1.0;
                for &rk in &r2 {
                    for s in (rk..=total).rev() {
                        dp[s] += dp[s - rk];
                    }
                }
                let all: f64 = dp.iter().sum();
                dp[w_plus..].iter().sum::<f64>() / all
            } else {
                let w = w_plus as f64 / 2.0;
                let nf = n as f64;
                let mean = nf * (nf + 1.0) / 4.0;
                let sd = (r.iter().map(|x| x * x).sum::<f64>() / 4.0).sqrt();
                1.0 - norm_cdf((w - mean - 0.5) / sd)
            }
        }
    }
}

/// Evaluates configurations scene by scene with racing.
pub struct Racer<'a, O: SceneObjective> {
    objective: &'a O,
    scenes: Vec<usize>,
    config: RacingConfig,
    direction: Direction,
}

impl<'a, O: SceneObjective> Racer<'a, O> {
    /// A racer over `scenes` (indices into the objective's scenes, in evaluation order).
    pub fn new(objective: &'a O, scenes: &[usize], config: RacingConfig, direction: Direction) -> Result<Self> {
        if scenes.is_empty() {
            return Err(TunerError::InvalidSetting { what: "scenes", reason: "no scenes to evaluate".into() });
        }
        let n = objective.n_scenes();
        if let Some(s) = scenes.iter().find(|s| **s >= n) {
            return Err(TunerError::InvalidSetting {
                what: "scenes",
                reason: format!("scene {s} out of range (objective has {n})"),
            });
        }
        Ok(Racer { objective, scenes: scenes.to_vec(), config, direction })
    }

    /// Evaluates `params`, racing against the incumbent's per-scene scores when given.
    pub fn evaluate(&self, params: &Params, incumbent: Option<&[f64]>) -> TrialOutcome {
        let incumbent = incumbent.filter(|s| s.len() == self.scenes.len() && self.config.enabled);
        let mut scores: Vec<f64> = Vec::with_capacity(self.scenes.len());
        for block in self.scenes.chunks(self.config.block_size) {
            let s: Vec<f64> = block.par_iter().map(|&sc| self.objective.evaluate_scene(params, sc)).collect();
            scores.extend(s);
            let m = scores.len();
            if let Some(inc) = incumbent {
                if m >= self.config.min_scenes && m < self.scenes.len() {
                    let cand: Vec<f64> = scores.iter().map(|v| self.direction.loss(*v)).collect();
                    let incl: Vec<f64> = inc[..m].iter().map(|v| self.direction.loss(*v)).collect();
                    let p = paired_worse_p_value(&cand, &incl, self.config.test);
                    if p < self.config.alpha {
                        return TrialOutcome::Pruned {
                            value_so_far: mean(&scores),
                            metrics: Default::default(),
                            scenes_evaluated: m as u64,
                            seconds: 0.0,
                            scene_scores: scores,
                        };
                    }
                }
            }
        }
        TrialOutcome::Complete {
            value: mean(&scores),
            metrics: Default::default(),
            scenes_evaluated: scores.len() as u64,
            seconds: 0.0,
            scene_scores: scores,
        }
    }
}

fn mean(v: &[f64]) -> f64 {
    v.iter().sum::<f64>() / v.len().max(1) as f64
}

impl Study {
    /// Optimises a scene objective with racing until the budget is spent, `n_jobs` trials at a
    /// time. Each trial is raced against the incumbent as of the start of its batch.
    pub fn optimize_racing<O: SceneObjective>(
        &mut self,
        objective: &O,
        scenes: &[usize],
        racing: &RacingConfig,
        budget: Budget,
        n_jobs: usize,
    ) -> Result<()> {
        if budget.max_trials.is_none() && budget.max_scene_evals.is_none() {
            return Err(TunerError::InvalidSetting {
                what: "budget",
                reason: "set max_trials or max_scene_evals".into(),
            });
        }
        let racer = Racer::new(objective, scenes, racing.clone(), self.direction())?;
        let n_sc = scenes.len();
        let id_limit = budget.max_trials.map(|n| n as u64).unwrap_or(u64::MAX);
        let max_evals = budget.max_scene_evals.unwrap_or(u64::MAX);
        self.run_batches_with_incumbent(
            n_jobs,
            move |study: &Study| study.scene_evals() < max_evals,
            id_limit,
            n_sc,
            |t: &Trial, inc: Option<&[f64]>| {
                let start = std::time::Instant::now();
                let mut out = racer.evaluate(&t.params, inc);
                out.set_seconds(start.elapsed().as_secs_f64());
                out
            },
        )
    }
}
