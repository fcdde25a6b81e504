//! Where the scenes of a tuning run come from: the built-in simulator (piles generated in memory from a
//! seed, nothing on disk) or a dataset folder.

use std::path::PathBuf;

use rayon::prelude::*;

use crate::dataset::scene_seed;
use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::objective::{EvalOptions, EvalScene};
use crate::sim::objects::default_pile_size;
use crate::sim::{BinSpec, Hand, ObjectKind, Pile, SensorModel};

/// The scenes to tune on.
#[derive(Clone, Debug, PartialEq)]
pub enum SceneSource {
    /// Simulated piles of one object type, made in memory.
    Synthetic {
        /// Object type.
        kind: ObjectKind,
        /// Number of scenes.
        scenes: usize,
        /// Objects per pile (`None` = the type's default pile size).
        objects: Option<usize>,
        /// Master seed: scene `i` is pile seed `scene_seed(seed, i, 0)` and sensor seed
        /// `scene_seed(seed, i, 1)`, exactly as `grasptune synth` writes it.
        seed: u64,
    },
    /// A dataset folder (see `datasets/README.md`).
    Dataset(PathBuf),
}

impl SceneSource {
    /// A short description for reports and provenance.
    pub fn describe(&self) -> String {
        match self {
            SceneSource::Synthetic { kind, scenes, objects, seed } => format!(
                "synthetic:{kind} scenes={scenes} objects={} seed={seed}",
                objects.unwrap_or_else(|| default_pile_size(*kind))
            ),
            SceneSource::Dataset(p) => format!("dataset:{}", p.display()),
        }
    }
}

/// Scenes ready for evaluation, with what they are.
pub struct SceneSet {
    /// The scenes, in a fixed order.
    pub scenes: Vec<EvalScene>,
    /// The object type, when known.
    pub kind: Option<ObjectKind>,
    /// The hand the scenes are for.
    pub hand: Hand,
}

/// Builds the scenes of `source` (synthetic piles in parallel). `progress(done)` is called as scenes
/// are made.
pub fn build_scenes(
    source: &SceneSource,
    options: &EvalOptions,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<SceneSet> {
    match source {
        SceneSource::Synthetic { kind, scenes, objects, seed } => {
            if *scenes == 0 || *scenes > 10_000 {
                return Err(Error::param("--scenes", format!("must be in 1..=10000, got {scenes}")));
            }
            let n_objects = objects.unwrap_or_else(|| default_pile_size(*kind));
            if n_objects == 0 || n_objects > 200 {
                return Err(Error::param("--objects", format!("must be in 1..=200, got {n_objects}")));
            }
            let bin = BinSpec::default();
            let sensor = SensorModel::default();
            let done = std::sync::atomic::AtomicUsize::new(0);
            let scenes: Result<Vec<EvalScene>> = (0..*scenes)
                .into_par_iter()
                .map(|i| {
                    let pile = Pile::generate(*kind, n_objects, &bin, scene_seed(*seed, i, 0))?;
                    let frame = pile.observe(&sensor, scene_seed(*seed, i, 1));
                    let s = EvalScene::from_sim(format!("{i:04}"), &pile, &frame, options);
                    progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                    Ok(s)
                })
                .collect();
            Ok(SceneSet { scenes: scenes?, kind: Some(*kind), hand: kind.hand() })
        }
        SceneSource::Dataset(dir) => {
            let ds = Dataset::open(dir)?;
            if ds.is_empty() {
                return Err(Error::format(dir, "dataset has no scenes"));
            }
            let done = std::sync::atomic::AtomicUsize::new(0);
            let scenes: Result<Vec<EvalScene>> = (0..ds.len())
                .into_par_iter()
                .map(|i| {
                    let s = EvalScene::from_loaded(&ds.load_scene(i)?, options);
                    progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                    Ok(s)
                })
                .collect();
            Ok(SceneSet { scenes: scenes?, kind: ds.meta.object, hand: ds.meta.hand })
        }
    }
}
