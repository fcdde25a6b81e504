//! Where the scenes of a tuning run come from: the built-in simulator (piles generated in memory from a
//! seed, nothing on disk) or a dataset folder.

use std::path::PathBuf;
use std::sync::Arc;

use rayon::prelude::*;

use crate::dataset::scene_seed;
use crate::dataset::Dataset;
use crate::error::{Error, Result};
use crate::objective::{EvalOptions, EvalScene};
use crate::sim::objects::default_pile_size;
#[cfg(test)]
use crate::sim::SensorModel;
use crate::sim::{Hand, ObjectKind, Part, Pile};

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
    /// Simulated piles of a user's part (`PART.toml`), made in memory.
    Part {
        /// The part.
        part: Arc<Part>,
        /// Number of scenes.
        scenes: usize,
        /// Objects per pile (`None` = the part's `objects_per_pile`, drawn per scene from
        /// `scene_seed(seed, i, 3)`).
        objects: Option<usize>,
        /// Master seed, as for [`SceneSource::Synthetic`].
        seed: u64,
    },
}

impl SceneSource {
    /// How many scenes a simulated source will make (0 for a dataset: known once it is open).
    pub fn planned_scenes(&self) -> usize {
        match self {
            SceneSource::Synthetic { scenes, .. } | SceneSource::Part { scenes, .. } => *scenes,
            SceneSource::Dataset(_) => 0,
        }
    }

    /// A short description for reports and provenance.
    pub fn describe(&self) -> String {
        match self {
            SceneSource::Synthetic { kind, scenes, objects, seed } => format!(
                "synthetic:{kind} scenes={scenes} objects={} seed={seed}",
                objects.unwrap_or_else(|| default_pile_size(*kind))
            ),
            SceneSource::Dataset(p) => format!("dataset:{}", p.display()),
            SceneSource::Part { part, scenes, objects, seed } => {
                let [lo, hi] = part.objects_per_pile;
                let n = objects.map(|n| n.to_string()).unwrap_or_else(|| {
                    if lo == hi {
                        lo.to_string()
                    } else {
                        format!("{lo}-{hi}")
                    }
                });
                format!("part:{} scenes={scenes} objects={n} seed={seed}", part.name)
            }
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
                return Err(Error::param("scene_source.scenes", format!("must be in 1..=10000, got {scenes}")));
            }
            let n_objects = objects.unwrap_or_else(|| default_pile_size(*kind));
            if n_objects == 0 || n_objects > 200 {
                return Err(Error::param("scene_source.objects", format!("must be in 1..=200, got {n_objects}")));
            }
            let (bin, sensor) = (&options.bin, &options.sensor);
            let done = std::sync::atomic::AtomicUsize::new(0);
            let scenes: Result<Vec<EvalScene>> = (0..*scenes)
                .into_par_iter()
                .map(|i| {
                    let pile = Pile::generate(*kind, n_objects, bin, scene_seed(*seed, i, 0))?;
                    let frame = pile.observe(sensor, scene_seed(*seed, i, 1));
                    let s = EvalScene::from_sim(format!("{i:04}"), &pile, &frame, options);
                    progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                    Ok(s)
                })
                .collect();
            Ok(SceneSet { scenes: scenes?, kind: Some(*kind), hand: kind.hand() })
        }
        SceneSource::Part { part, scenes, objects, seed } => {
            if *scenes == 0 || *scenes > 10_000 {
                return Err(Error::param("scene_source.scenes", format!("must be in 1..=10000, got {scenes}")));
            }
            if let Some(n) = objects {
                if *n == 0 || *n > 200 {
                    return Err(Error::param("scene_source.objects", format!("must be in 1..=200, got {n}")));
                }
            }
            let (bin, sensor) = (&options.bin, &options.sensor);
            let done = std::sync::atomic::AtomicUsize::new(0);
            let scenes: Result<Vec<EvalScene>> = (0..*scenes)
                .into_par_iter()
                .map(|i| {
                    let n = objects.unwrap_or_else(|| part.pile_size(scene_seed(*seed, i, PILE_SIZE_STREAM)));
                    let pile = Pile::generate_part(part, n, bin, scene_seed(*seed, i, 0))?;
                    let frame = pile.observe(sensor, scene_seed(*seed, i, 1));
                    let s = EvalScene::from_sim(format!("{i:04}"), &pile, &frame, options);
                    progress(done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1);
                    Ok(s)
                })
                .collect();
            Ok(SceneSet { scenes: scenes?, kind: None, hand: part.hand })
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

/// The [`scene_seed`] stream that draws a part's pile size (streams 0 and 1 seed the pile and its
/// first frame, 2 its re-observations).
pub(crate) const PILE_SIZE_STREAM: u64 = 3;

/// The [`scene_seed`] stream of re-observations (streams 0 and 1 seed a scene's pile and first frame).
const REOBSERVATION_STREAM: u64 = 2;

/// `n` fresh observations of `scene`'s pile: the same objects in the same places, seen through new
/// sensor noise (`options.sensor`, as [`build_scenes`] uses), observation `r` seeded by
/// `scene_seed(seed, r, 2)` and named `<scene>~<r + 1>`. A scene without pile geometry (a recorded
/// frame) cannot be seen again: none.
pub fn reobservations(scene: &EvalScene, n: usize, seed: u64, options: &EvalOptions) -> Vec<EvalScene> {
    let Some(pile) = &scene.pile else { return Vec::new() };
    let seeds: Vec<u64> = (0..n).map(|r| scene_seed(seed, r, REOBSERVATION_STREAM)).collect();
    let frames = pile.observations(&options.sensor, &seeds);
    let name = |r: usize| format!("{}~{}", scene.name, r + 1);
    frames.iter().enumerate().map(|(r, frame)| EvalScene::from_sim(name(r), pile, frame, options)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reobservations_see_the_same_pile_through_new_noise() {
        let options = EvalOptions::default();
        let source = SceneSource::Synthetic { kind: ObjectKind::SoapBottle, scenes: 1, objects: None, seed: 5 };
        let scene = build_scenes(&source, &options, &|_| ()).unwrap().scenes.remove(0);
        let fresh = reobservations(&scene, 2, 9, &options);
        assert_eq!(fresh.iter().map(|s| s.name.as_str()).collect::<Vec<_>>(), ["0000~1", "0000~2"]);
        let bits = |s: &EvalScene| s.depth.data().iter().map(|z| z.to_bits()).collect::<Vec<_>>();
        for f in &fresh {
            assert_eq!(f.instances, scene.instances, "same objects in the same places");
            assert_ne!(bits(f), bits(&scene), "new sensor noise");
        }
        assert_ne!(bits(&fresh[0]), bits(&fresh[1]));
        // Seeded: the same call gives the same frames, and each is the pile's own `observe` of its seed.
        assert_eq!(bits(&reobservations(&scene, 1, 9, &options)[0]), bits(&fresh[0]));
        let pile = scene.pile.as_ref().unwrap();
        for (r, f) in fresh.iter().enumerate() {
            let own = pile.observe(&SensorModel::default(), scene_seed(9, r, REOBSERVATION_STREAM));
            assert_eq!(bits(f), own.depth.data().iter().map(|z| z.to_bits()).collect::<Vec<_>>());
        }
        let recorded = EvalScene { pile: None, ..scene };
        assert!(reobservations(&recorded, 2, 9, &options).is_empty(), "a recorded frame has no other view");
    }
}
