//! The export rule: which config a tuning run exports, the default or one of its best trials, and
//! why. Written apart from the run so that the rule (and its tests) can be read on its own: it is
//! what stands between a lucky streak on a few scenes and a config shipped to a cell.
//!
//! A trial's tuning score is biased upward (it is the best of many on those scenes), so the choice
//! is made on the *selection* scenes, which no trial was tuned on. A candidate that beats the
//! default there must confirm it by a sign test over the selection piles: on simulated piles, in a
//! bin-clearing episode of each (the racing objective, top-1, is the cheap proxy; clearing is what
//! is exported for); on recorded frames without geometry, on [`CONFIRMATION_OBSERVATIONS`] fresh
//! observations of each (the scene itself). On one top-1 frame per pile, which of two near-equal
//! grasps ranks first flips with the noise, so a changed config re-draws a quarter of the
//! outcomes, and a config merely lucky on those frames would be exported.

use grasptune_tuner::{sign_test_p_value, FinishedTrial, TrialState};
use rayon::prelude::*;

use super::hand::HandOps;
use super::options::TuneOptions;
use super::scenes::reobservations;
use super::space::apply;
use crate::dataset::scene_seed;
use crate::error::Result;
use crate::objective::{evaluate, EvalOptions, EvalScene, Metrics, Objective, SceneResult};

/// Fresh observations of each selection pile on which a candidate confirms its lead.
pub const CONFIRMATION_OBSERVATIONS: usize = 2;

/// What the export rule decided, and what it measured on the way (the reports and the exported
/// config's provenance say it).
pub(super) struct Exported<P> {
    /// The exported parameters: the chosen trial's, or the base's when the default is kept.
    pub tuned: P,
    /// The exported trial's id; `None` when the default is kept.
    pub trial: Option<u64>,
    /// The default's metrics on the tuning scenes (measured for the rule, reported as well, so
    /// evaluated once).
    pub default_tune: Metrics,
    /// The default's score on the selection scenes.
    pub default_selection_score: f64,
    /// The exported config's score on the selection scenes (the default's when it is kept).
    pub selection_score: f64,
    /// Trials among the best few that beat the default on the selection scenes.
    pub screened: usize,
    /// Selection piles on which the exported trial (when the default is kept: the best screened
    /// one, if any) beat the default in its confirmation.
    pub confirm_piles_better: usize,
    /// Selection piles on which it lost to the default there.
    pub confirm_piles_worse: usize,
}

impl<P> Exported<P> {
    /// Whether the exported config is the default (no trial passed the rule).
    pub(super) fn is_default(&self) -> bool {
        self.trial.is_none()
    }
}

/// Applies the export rule to a finished study's `trials` over `base`: screening of the best
/// [`EXPORT_CANDIDATES`] complete trials on the `select` scenes (at `select_idx` in the run's
/// scenes, which seeds their fresh observations), then the raced confirmation on the selection
/// piles, then [`choose_export`] over the tuning and selection scenes pooled.
pub(super) fn choose_exported<P: HandOps>(
    trials: &[FinishedTrial],
    base: &P,
    tune_scenes: &[EvalScene],
    select: &[EvalScene],
    select_idx: &[usize],
    opts: &TuneOptions,
) -> Result<Exported<P>> {
    // A candidate must do at least as well as the default on the selection scenes, which it was
    // not tuned on, and better than it over tuning and selection scenes together: with a few dozen
    // binary outcomes a lucky streak on the selection scenes alone would otherwise export a config
    // worse than the default.
    let mut complete: Vec<&FinishedTrial> =
        trials.iter().filter(|t| t.state() == TrialState::Complete && t.value().is_some()).collect();
    complete.sort_by(|a, b| b.value().unwrap().total_cmp(&a.value().unwrap()).then(a.id.cmp(&b.id)));
    let default_select = evaluate(select, &base.clone().wrap(), &opts.eval, true)?.score;
    // The default's tuning-scene metrics are reported by the run as well: evaluated once, here.
    let d_tune = evaluate(tune_scenes, &base.clone().wrap(), &opts.eval, true)?;
    // Screening: the best few trials that beat the default on the selection scenes. Their scores
    // (confirmed below) and their trial ids and parameters, index for index.
    let mut scores: Vec<ExportScores> = Vec::new();
    let mut candidates: Vec<(u64, P)> = Vec::new();
    for t in complete.iter().take(EXPORT_CANDIDATES) {
        let p = apply(base, &t.params)?;
        let hp = p.clone().wrap();
        if hp.validate().is_err() {
            continue;
        }
        let select_score = evaluate(select, &hp, &opts.eval, true)?.score;
        if select_score > default_select {
            scores.push(ExportScores { tune: t.value().unwrap(), select: select_score, better: 0, worse: 0 });
            candidates.push((t.id, p));
        }
    }
    // Confirmation, made only when a candidate survived: on scenes with geometry, a bin-clearing
    // episode of each selection pile (what a cell lives on: the racing objective is its cheap
    // proxy); on recorded frames, fresh observations of each under the run's own objective.
    let clearing_confirms = select.iter().all(|s| s.pile.is_some());
    let confirm_eval = if clearing_confirms {
        EvalOptions { objective: Objective::Clearing, ..opts.eval.clone() }
    } else {
        opts.eval.clone()
    };
    let default_scores = ExportScores { tune: d_tune.score, select: default_select, better: 0, worse: 0 };
    let chosen = if candidates.is_empty() {
        None
    } else {
        let frames: Vec<Vec<EvalScene>> = if clearing_confirms {
            // One clearing episode per pile (it observes the pile afresh before every try), on the
            // first `clearing_piles` piles.
            select.iter().take(opts.clearing_piles).map(|scene| vec![scene.clone()]).collect()
        } else {
            select
                .par_iter()
                .zip(select_idx)
                .map(|(scene, &i)| {
                    let fresh =
                        reobservations(scene, CONFIRMATION_OBSERVATIONS, scene_seed(opts.seed, i, 3), &opts.eval);
                    if fresh.is_empty() {
                        vec![scene.clone()]
                    } else {
                        fresh
                    }
                })
                .collect()
        };
        let piles: Vec<usize> = frames.iter().map(Vec::len).collect();
        let frames: Vec<EvalScene> = frames.into_iter().flatten().collect();
        let d_piles = pile_scores(&evaluate(&frames, &base.clone().wrap(), &confirm_eval, true)?.per_scene, &piles);
        // Frame offsets of the piles: pile k's frames are frames[starts[k]..starts[k + 1]].
        let starts: Vec<usize> = std::iter::once(0)
            .chain(piles.iter().scan(0, |end, &n| {
                *end += n;
                Some(*end)
            }))
            .collect();
        confirm_lazily(default_scores, &mut scores, tune_scenes.len(), select_idx.len(), |i| {
            let params = candidates[i].1.clone().wrap();
            race_piles(piles.len(), CONFIRMATION_BLOCK, |block| {
                let m = evaluate(&frames[starts[block.start]..starts[block.end]], &params, &confirm_eval, true)?;
                Ok(paired_pile_counts(&d_piles[block.clone()], &pile_scores(&m.per_scene, &piles[block])))
            })
        })?
    };
    // The exported config's score on the selection scenes (written to its provenance).
    let selection_score = chosen.map_or(default_select, |i| scores[i].select);
    // What the confirmation said of the exported trial, or of the best screened one it refused.
    let confirmed = chosen.or_else(|| best_pooled(&scores, tune_scenes.len(), select_idx.len())).map(|i| scores[i]);
    let (confirm_better, confirm_worse) = confirmed.map_or((0, 0), |c| (c.better, c.worse));
    let screened = scores.len();
    let (tuned, trial) = match chosen {
        Some(i) => {
            let (id, p) = candidates.swap_remove(i);
            (p, Some(id))
        }
        None => (base.clone(), None),
    };
    Ok(Exported {
        tuned,
        trial,
        default_tune: d_tune,
        default_selection_score: default_select,
        selection_score,
        screened,
        confirm_piles_better: confirm_better,
        confirm_piles_worse: confirm_worse,
    })
}

/// How many of the best complete trials are compared with the default on the selection piles.
const EXPORT_CANDIDATES: usize = 5;

/// The two-sided sign-test p-value over the selection piles' confirmation frames (piles won against
/// piles lost) a candidate must reach to replace the default. With one frame per pile and a
/// two-scene margin instead, one of the demo's nine types exported a config that had won its
/// selection scenes by three and lost its test scenes 5 to 6: a changed config re-draws a quarter of
/// the outcomes, and a few scenes' lead is that noise. The least that passes is 5 piles won and none
/// lost (p = 0.0625).
const SELECTION_ALPHA: f64 = 0.1;

/// A candidate's scores on the tuning and the selection scenes, and the selection piles on which it
/// beat the default and lost to it on the confirmation frames (per-pile means over the pile's fresh
/// observations).
#[derive(Clone, Copy, Debug, PartialEq)]
struct ExportScores {
    tune: f64,
    select: f64,
    better: usize,
    worse: usize,
}

/// Which candidate to export instead of the default, if any: among those that beat the default on
/// the selection scenes and, on their confirmation frames, on more selection piles than they lose
/// (sign test over those piles at [`SELECTION_ALPHA`]), the best over tuning and selection scenes
/// pooled (weighted by their scene counts), when it beats the default's pooled score. Ties keep the
/// earlier candidate.
fn choose_export(default: ExportScores, candidates: &[ExportScores], n_tune: usize, n_select: usize) -> Option<usize> {
    let pooled = |s: &ExportScores| pooled_score(s, n_tune, n_select);
    let mut best = (pooled(&default), None);
    for (i, c) in candidates.iter().enumerate() {
        let significant = c.better > c.worse && sign_test_p_value(c.better, c.worse) <= SELECTION_ALPHA;
        if significant && c.select > default.select && pooled(c) > best.0 {
            best = (pooled(c), Some(i));
        }
    }
    best.1
}

/// The mean over the tuning and the selection scenes together.
fn pooled_score(s: &ExportScores, n_tune: usize, n_select: usize) -> f64 {
    let (a, b) = (n_tune as f64, n_select as f64);
    (s.tune * a + s.select * b) / (a + b).max(1.0)
}

/// Confirms candidates one at a time, best pooled score first (the earlier on ties), and stops as
/// soon as one is exported or none of the rest could be: the same choice as confirming every
/// candidate and then calling [`choose_export`], for fewer evaluations (confirming is the costly part
/// of the choice: each candidate is judged on every fresh frame). `confirm(i)` returns candidate
/// `i`'s (piles won, piles lost); candidates left unconfirmed keep (0, 0). The best pooled candidate
/// is always confirmed, since a kept default reports its confirmation.
fn confirm_lazily(
    default: ExportScores,
    candidates: &mut [ExportScores],
    n_tune: usize,
    n_select: usize,
    mut confirm: impl FnMut(usize) -> Result<(usize, usize)>,
) -> Result<Option<usize>> {
    let pooled = |s: &ExportScores| pooled_score(s, n_tune, n_select);
    let mut order: Vec<usize> = (0..candidates.len()).collect();
    order.sort_by(|&a, &b| pooled(&candidates[b]).total_cmp(&pooled(&candidates[a])));
    for (k, &i) in order.iter().enumerate() {
        // Below the default's pooled score a candidate cannot be exported, nor can any after it.
        if k > 0 && pooled(&candidates[i]) <= pooled(&default) {
            break;
        }
        (candidates[i].better, candidates[i].worse) = confirm(i)?;
        if choose_export(default, std::slice::from_ref(&candidates[i]), n_tune, n_select).is_some() {
            break;
        }
    }
    Ok(choose_export(default, candidates, n_tune, n_select))
}

/// Piles judged at a time while confirming a candidate: each block is one parallel evaluation, and
/// after each the confirmation stops if the candidate can no longer pass.
const CONFIRMATION_BLOCK: usize = 8;

/// Whether a candidate that has won `better` and lost `worse` piles could still pass the sign test of
/// [`choose_export`] if it won every one of the `remaining` piles (more wins and fewer losses only
/// lower the p-value, so this is its best case).
fn can_still_pass(better: usize, worse: usize, remaining: usize) -> bool {
    let best = better + remaining;
    best > worse && sign_test_p_value(best, worse) <= SELECTION_ALPHA
}

/// A candidate's (piles won, piles lost) over `n_piles` piles, judged `block` piles at a time by
/// `judge(range)`, stopping as soon as [`can_still_pass`] says the rest cannot make it pass: racing,
/// as the study's trials are raced, applied to the confirmation. The verdict of [`choose_export`] is
/// the same as with every pile judged; a stopped candidate's counts are those of the piles judged.
fn race_piles(
    n_piles: usize,
    block: usize,
    mut judge: impl FnMut(std::ops::Range<usize>) -> Result<(usize, usize)>,
) -> Result<(usize, usize)> {
    let (mut better, mut worse) = (0, 0);
    let mut start = 0;
    while start < n_piles {
        let end = (start + block.max(1)).min(n_piles);
        let (b, w) = judge(start..end)?;
        (better, worse) = (better + b, worse + w);
        start = end;
        if !can_still_pass(better, worse, n_piles - start) {
            break;
        }
    }
    Ok((better, worse))
}

/// The candidate with the best pooled score (the earlier on ties), if any.
fn best_pooled(candidates: &[ExportScores], n_tune: usize, n_select: usize) -> Option<usize> {
    let pooled = |i: usize| pooled_score(&candidates[i], n_tune, n_select);
    (0..candidates.len()).reduce(|best, i| if pooled(i) > pooled(best) { i } else { best })
}

/// Per-pile mean score over consecutive groups of frames (`piles[k]` frames for pile `k`), counting
/// only the frames that were scored; `None` for a pile with none.
fn pile_scores(frames: &[SceneResult], piles: &[usize]) -> Vec<Option<f64>> {
    let mut rest = frames;
    piles
        .iter()
        .map(|&n| {
            let (pile, tail) = rest.split_at(n);
            rest = tail;
            let counted: Vec<f64> = pile.iter().filter(|r| r.counted).map(|r| r.score).collect();
            (!counted.is_empty()).then(|| counted.iter().sum::<f64>() / counted.len() as f64)
        })
        .collect()
}

/// Piles (or scenes; scored by both) on which `tuned` scored higher than `default`, and lower.
fn paired_pile_counts(default: &[Option<f64>], tuned: &[Option<f64>]) -> (usize, usize) {
    default.iter().zip(tuned).fold((0, 0), |(better, worse), pair| match pair {
        (Some(d), Some(t)) => (better + usize::from(t > d), worse + usize::from(t < d)),
        _ => (better, worse),
    })
}

/// Scenes (counted by both) on which `tuned` scored higher than `default`, and lower: the two are
/// [`evaluate`]'s per-scene results on the same scenes, which come in scene order. (The run's test
/// report pairs scenes as the rule pairs piles, hence here.)
pub(super) fn paired_counts(default: &[SceneResult], tuned: &[SceneResult]) -> (usize, usize) {
    debug_assert!(default.iter().zip(tuned).all(|(d, t)| d.name == t.name), "per-scene results out of step");
    let scores = |r: &[SceneResult]| r.iter().map(|s| s.counted.then_some(s.score)).collect::<Vec<_>>();
    paired_pile_counts(&scores(default), &scores(tuned))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(tune: f64, select: f64, better: usize, worse: usize) -> ExportScores {
        ExportScores { tune, select, better, worse }
    }

    #[test]
    fn export_needs_a_significant_selection_lead_and_the_pooled_score_to_agree() {
        let default = s(0.50, 0.50, 0, 0);
        // Better on both, winning 8 selection piles of 8 (sign test p = 0.008): exported.
        assert_eq!(choose_export(default, &[s(0.70, 0.75, 8, 0)], 16, 8), Some(0));
        // Winning 5 piles and losing 1 (p = 0.22): noise, the default stays.
        assert_eq!(choose_export(default, &[s(0.90, 0.625, 5, 1)], 16, 8), None);
        // A significant streak on the selection piles but worse over all 24 scenes: the default stays.
        assert_eq!(choose_export(default, &[s(0.30, 0.875, 8, 0)], 16, 8), None);
        // Great on its own tuning scenes but worse on the selection piles: the default stays.
        assert_eq!(choose_export(default, &[s(0.95, 0.375, 0, 6)], 16, 8), None);
        // Equal everywhere: no reason to change.
        assert_eq!(choose_export(default, &[s(0.50, 0.50, 0, 0)], 16, 8), None);
        // Of two admissible candidates the better pooled one wins; ties keep the earlier.
        assert_eq!(choose_export(default, &[s(0.60, 0.75, 7, 0), s(0.80, 0.875, 8, 0)], 16, 8), Some(1));
        assert_eq!(choose_export(default, &[s(0.80, 0.75, 7, 0), s(0.80, 0.75, 7, 0)], 16, 8), Some(0));
        assert_eq!(choose_export(default, &[], 16, 8), None);
    }

    proptest::proptest! {
        /// Confirming lazily exports what confirming every candidate would, reports the same
        /// confirmation for a kept default, and never confirms more.
        #[test]
        fn lazy_confirmation_chooses_as_confirming_every_candidate(
            raw in proptest::collection::vec((0u8..9, 0u8..9, 0usize..12, 0usize..12), 0..6),
        ) {
            let default = s(0.5, 0.5, 0, 0);
            // Coarse scores, so that ties in the pooled score are common.
            let piles: Vec<(usize, usize)> = raw.iter().map(|r| (r.2, r.3)).collect();
            let unconfirmed: Vec<ExportScores> =
                raw.iter().map(|r| s(r.0 as f64 / 8.0, r.1 as f64 / 8.0, 0, 0)).collect();
            let eager: Vec<ExportScores> =
                unconfirmed.iter().zip(&piles).map(|(c, p)| s(c.tune, c.select, p.0, p.1)).collect();
            let expected = choose_export(default, &eager, 16, 8);
            let mut lazy = unconfirmed.clone();
            let mut calls = 0;
            let chosen = confirm_lazily(default, &mut lazy, 16, 8, |i| {
                calls += 1;
                Ok(piles[i])
            })
            .unwrap();
            proptest::prop_assert_eq!(chosen, expected);
            proptest::prop_assert!(calls <= eager.len());
            let report = |scores: &[ExportScores]| {
                chosen.or_else(|| best_pooled(scores, 16, 8)).map(|i| (scores[i].better, scores[i].worse))
            };
            proptest::prop_assert_eq!(report(&lazy), report(&eager));
        }
    }

    #[test]
    fn lazy_confirmation_stops_at_the_first_exported_candidate() {
        let default = s(0.5, 0.5, 0, 0);
        let mut scores = [s(0.6, 0.75, 0, 0), s(0.9, 0.875, 0, 0), s(0.7, 0.75, 0, 0)];
        let mut confirmed = Vec::new();
        let chosen = confirm_lazily(default, &mut scores, 16, 8, |i| {
            confirmed.push(i);
            Ok((8, 0))
        })
        .unwrap();
        assert_eq!(chosen, Some(1));
        assert_eq!(confirmed, vec![1], "the best pooled passes: the others are not confirmed");
    }

    fn result(name: &str, score: f64, counted: bool) -> SceneResult {
        SceneResult {
            name: name.into(),
            score,
            counted,
            tries: 1,
            successes: score as usize,
            grasps_found: 1,
            no_grasp_frames: 0,
            verdicts: Vec::new(),
            detect_ms: Vec::new(),
            episode: None,
            objects: 0,
        }
    }

    proptest::proptest! {
        /// Racing the confirmation passes exactly the candidates that judging every pile passes.
        #[test]
        fn raced_confirmation_passes_what_full_confirmation_passes(
            outcomes in proptest::collection::vec(-1i8..=1, 0..60),
            block in 1usize..12,
        ) {
            let count = |range: std::ops::Range<usize>| {
                let o = &outcomes[range];
                (o.iter().filter(|&&x| x > 0).count(), o.iter().filter(|&&x| x < 0).count())
            };
            let full = count(0..outcomes.len());
            let mut judged = 0;
            let raced = race_piles(outcomes.len(), block, |r| {
                judged += r.len();
                Ok(count(r))
            })
            .unwrap();
            let passes = |(b, w): (usize, usize)| b > w && sign_test_p_value(b, w) <= SELECTION_ALPHA;
            proptest::prop_assert_eq!(passes(raced), passes(full));
            if passes(full) {
                proptest::prop_assert_eq!(raced, full);
                proptest::prop_assert_eq!(judged, outcomes.len());
            }
        }
    }

    #[test]
    fn confirmation_stops_once_the_rest_cannot_make_a_candidate_pass() {
        // Eight losses in the first block: winning all 12 piles left would give 12 / 8, p = 0.5.
        let outcomes: Vec<i8> = [vec![-1; 8], vec![1; 12]].concat();
        let mut calls = 0;
        let (b, w) = race_piles(outcomes.len(), 8, |r| {
            calls += 1;
            let o = &outcomes[r];
            Ok((o.iter().filter(|&&x| x > 0).count(), o.iter().filter(|&&x| x < 0).count()))
        })
        .unwrap();
        assert_eq!((b, w, calls), (0, 8, 1));
        assert!(can_still_pass(0, 0, 10) && !can_still_pass(0, 8, 12) && !can_still_pass(5, 5, 0));
    }

    #[test]
    fn piles_average_their_counted_frames_and_pair_up() {
        let frames = [
            result("a", 1.0, true),
            result("a~1", 0.0, true),
            result("a~2", 1.0, true),
            result("b", 1.0, false),
            result("c", 0.0, false),
            result("c~1", 0.0, true),
        ];
        let piles = pile_scores(&frames, &[3, 1, 2]);
        assert_eq!(piles, vec![Some(2.0 / 3.0), None, Some(0.0)]);
        let tuned = [Some(1.0), Some(1.0), Some(0.0)];
        // Pile a: better; b: not scored by the default; c: tied.
        assert_eq!(paired_pile_counts(&piles, &tuned), (1, 0));
        assert_eq!(paired_pile_counts(&tuned, &piles), (0, 1));
    }
}
