//! Seeded train/test split of scene indices, optionally stratified by a group label, so that
//! the configuration exported by the caller is judged on scenes it was not tuned on.

use std::collections::BTreeMap;

use rand::seq::SliceRandom;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::error::{Result, TunerError};

/// Scene indices for tuning and for testing, each sorted.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SceneSplit {
    /// Scenes to tune on.
    pub tune: Vec<usize>,
    /// Held-out scenes to pick / report the exported configuration on.
    pub test: Vec<usize>,
}

/// Splits `0..n_scenes` into tuning and test scenes. With `groups` (one label per scene), each
/// group is split separately so both sides keep the group proportions; a group of two or more
/// scenes always gives at least one scene to each side.
pub fn split_scenes<G: Ord + Clone>(
    n_scenes: usize,
    test_fraction: f64,
    groups: Option<&[G]>,
    seed: u64,
) -> Result<SceneSplit> {
    if !(test_fraction > 0.0 && test_fraction < 1.0) {
        return Err(TunerError::InvalidSetting {
            what: "test_fraction",
            reason: format!("need 0 < fraction < 1, got {test_fraction}"),
        });
    }
    if n_scenes < 2 {
        return Err(TunerError::InvalidSetting { what: "n_scenes", reason: "need at least 2 scenes to split".into() });
    }
    let mut by_group: BTreeMap<Option<G>, Vec<usize>> = BTreeMap::new();
    match groups {
        Some(g) => {
            if g.len() != n_scenes {
                return Err(TunerError::InvalidSetting {
                    what: "groups",
                    reason: format!("{} labels for {n_scenes} scenes", g.len()),
                });
            }
            for (i, label) in g.iter().enumerate() {
                by_group.entry(Some(label.clone())).or_default().push(i);
            }
        }
        None => {
            by_group.insert(None, (0..n_scenes).collect());
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut split = SceneSplit { tune: Vec::new(), test: Vec::new() };
    for (_, mut idx) in by_group {
        idx.shuffle(&mut rng);
        let n = idx.len();
        let mut n_test = (n as f64 * test_fraction).round() as usize;
        if n >= 2 {
            n_test = n_test.clamp(1, n - 1);
        }
        split.test.extend_from_slice(&idx[..n_test]);
        split.tune.extend_from_slice(&idx[n_test..]);
    }
    split.tune.sort_unstable();
    split.test.sort_unstable();
    Ok(split)
}
