//! The seeded three-way split of a run's scenes: *tuning* scenes the study races on, *selection*
//! scenes the exported config is chosen on, *test* scenes only reported on. Kept apart so that the
//! choice and the report are each made on scenes the trials were not tuned on.

use grasptune_tuner::split_scenes;

use crate::error::{Error, Result};
use crate::objective::EvalScene;

/// Three seeded, disjoint index sets: tune, selection, test. `fraction` is the share of the scenes
/// in each of selection and test.
pub(super) fn split3(n: usize, fraction: f64, seed: u64) -> Result<(Vec<usize>, Vec<usize>, Vec<usize>)> {
    if n < 6 {
        return Err(Error::param(
            "scene_source.scenes",
            format!("{n} scenes are too few to split into tuning, selection and test sets (need >= 6)"),
        ));
    }
    let tuner_err = |error| Error::Tuner { during: "scene split", error };
    let first = split_scenes::<u8>(n, fraction, None, seed).map_err(tuner_err)?;
    let test = first.test;
    let rest = first.tune;
    // The same share of all scenes again, taken from what the test set left: fraction of n is
    // fraction / (1 - fraction) of the rest. A different seed, so the two draws are independent.
    let second =
        split_scenes::<u8>(rest.len(), fraction / (1.0 - fraction), None, seed ^ 0x5e1ec7).map_err(tuner_err)?;
    let selection: Vec<usize> = second.test.iter().map(|&i| rest[i]).collect();
    let tune: Vec<usize> = second.tune.iter().map(|&i| rest[i]).collect();
    Ok((tune, selection, test))
}

/// The scenes at `idx`, in that order.
pub(super) fn subset(scenes: &[EvalScene], idx: &[usize]) -> Vec<EvalScene> {
    idx.iter().map(|&i| scenes[i].clone()).collect()
}
