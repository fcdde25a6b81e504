//! Parameter importance: the share of the objective's variation each parameter explains.
//!
//! For each searched parameter, complete trials are grouped into bins of that parameter
//! (its choices for a categorical, equal-count bins of the value otherwise) and the
//! *adjusted* correlation ratio (epsilon squared) of the ranked objective is computed: the
//! between-bin variance minus what chance alone would give with that many bins. Ranks make
//! it robust to a few huge values; the adjustment keeps irrelevant parameters near zero
//! instead of collecting noise. It sees main effects only (no interactions), like the first
//! order terms of fANOVA. Importances are clipped at zero and normalised to sum to 1.

use crate::space::{DimKind, SearchSpace};
use crate::stats::ranks;
use crate::trial::{FinishedTrial, TrialState};

/// (parameter name, importance) for every searched parameter, most important first, summing
/// to 1 (equal shares when nothing can be told apart, e.g. fewer than 4 complete trials).
pub fn param_importance(space: &SearchSpace, trials: &[FinishedTrial]) -> Vec<(String, f64)> {
    let names: Vec<String> = space.searched().map(|p| p.name.clone()).collect();
    let kinds = space.dim_kinds();
    let done: Vec<&FinishedTrial> =
        trials.iter().filter(|t| t.state() == TrialState::Complete && t.unit.len() == names.len()).collect();
    let d = names.len();
    if d == 0 {
        return Vec::new();
    }
    let equal = || names.iter().map(|n| (n.clone(), 1.0 / d as f64)).collect::<Vec<_>>();
    let n = done.len();
    if n < 4 {
        return equal();
    }
    let y = ranks(&done.iter().map(|t| t.value().unwrap_or(0.0)).collect::<Vec<_>>());
    let mean = y.iter().sum::<f64>() / n as f64;
    let sst: f64 = y.iter().map(|v| (v - mean) * (v - mean)).sum();
    if sst <= 0.0 {
        return equal();
    }
    let mut imp: Vec<f64> = Vec::with_capacity(d);
    for (k, kind) in kinds.iter().enumerate() {
        let xs: Vec<f64> = done.iter().map(|t| t.unit[k]).collect();
        let bins: Vec<usize> = match *kind {
            DimKind::Categorical(nc) => xs.iter().map(|u| ((u * nc as f64).floor() as usize).min(nc - 1)).collect(),
            DimKind::Numeric => {
                let b = (n / 8).clamp(2, 10);
                let r = ranks(&xs);
                r.iter().map(|ri| (((ri - 1.0) / n as f64 * b as f64).floor() as usize).min(b - 1)).collect()
            }
        };
        let nb = bins.iter().max().map(|m| m + 1).unwrap_or(1);
        let mut sum = vec![0.0; nb];
        let mut cnt = vec![0usize; nb];
        for (b, v) in bins.iter().zip(&y) {
            sum[*b] += v;
            cnt[*b] += 1;
        }
        let used = cnt.iter().filter(|c| **c > 0).count();
        let ssb: f64 = (0..nb)
            .filter(|&b| cnt[b] > 0)
            .map(|b| {
                let m = sum[b] / cnt[b] as f64;
                cnt[b] as f64 * (m - mean) * (m - mean)
            })
            .sum();
        let ssw = sst - ssb;
        let dfw = (n - used).max(1) as f64;
        let msw = ssw / dfw;
        let eps2 = (ssb - (used as f64 - 1.0) * msw) / (sst + msw);
        imp.push(eps2.max(0.0));
    }
    let total: f64 = imp.iter().sum();
    if total <= 0.0 {
        return equal();
    }
    let mut out: Vec<(String, f64)> = names.into_iter().zip(imp).map(|(n, v)| (n, v / total)).collect();
    out.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.cmp(&b.0)));
    out
}
