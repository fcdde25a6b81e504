//! Datasets on disk: depth frames with ground truth, synthetic or recorded.
//!
//! Layout (documented for users in `docs/formats.md`):
//! ```text
//! DIR/dataset.toml               format version, object type, hand, units, depth scales, camera,
//!                                bin, sensor model, generator + exact command and seed, and
//!                                (recorded data) the workspace: roi, mask, empty-bin frame, ...
//! DIR/scenes/0000/depth.png      uint16 sensor depth, metres = value * depth_scale, 0 = no reading
//!                 intrinsics.json (optional) per-scene intrinsics, overriding dataset.toml's
//!                 clean_depth.png (optional) uint16 noise-free depth at clean_depth_scale
//!                 instances.png   (optional) uint16 instance id per pixel: 0 = environment, 65535 = nothing
//!                 truth.json      (optional) exact geometry: objects, environment, camera, bin
//!                 suction_labels.png (optional) 8-bit: 0 bad, 128 good, 255 unknown (Zeng et al.)
//! ```
//! [`Dataset::open`] reads `dataset.toml` and lists the scenes with the truth each one carries;
//! [`Dataset::load_scene`] reads one scene. Every malformed file is an error naming that file.

mod images;
mod meta;
#[cfg(feature = "sim")]
mod synth;
mod truth;
mod workspace;

use std::path::{Path, PathBuf};

pub use images::{read_depth_png, write_depth_png, InstanceMask, SuctionLabel, SuctionLabels, INSTANCE_NOTHING};
pub use meta::{DatasetMeta, GeneratorInfo, FORMAT_VERSION};
#[cfg(feature = "sim")]
pub use synth::{scene_seed, synth, synth_with, SynthOptions, SynthRequest};
pub use truth::{CameraRecord, ObjectRecord, TruthRecord, TRUTH_VERSION};
pub use workspace::WorkspaceDesc;

use crate::depth::{DepthMap, Intrinsics, Mask, Workspace};
use crate::error::{Error, Result};
use crate::sim::pile::Pile;
use crate::sim::scene::{Camera, Scene};

/// File names inside a scene folder.
pub mod files {
    /// Sensor depth (required).
    pub const DEPTH: &str = "depth.png";
    /// Per-scene intrinsics (optional).
    pub const INTRINSICS: &str = "intrinsics.json";
    /// Noise-free depth (optional).
    pub const CLEAN_DEPTH: &str = "clean_depth.png";
    /// Instance ids (optional).
    pub const INSTANCES: &str = "instances.png";
    /// Exact geometry (optional).
    pub const TRUTH: &str = "truth.json";
    /// Suction labels (optional).
    pub const SUCTION_LABELS: &str = "suction_labels.png";
}

/// A kind of ground truth a scene may carry.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum TruthKind {
    /// `truth.json`: every body's shape and pose; grasps can be judged by simulation.
    Geometry,
    /// `instances.png`: which object each pixel belongs to.
    InstanceMask,
    /// `suction_labels.png`: where suction holds.
    SuctionLabels,
}

/// One scene folder, as listed by [`Dataset::open`].
#[derive(Clone, Debug, PartialEq)]
pub struct SceneEntry {
    /// Folder name (`0000`, ...).
    pub name: String,
    /// Folder path.
    pub dir: PathBuf,
    /// The truth files present.
    pub truth: Vec<TruthKind>,
}

impl SceneEntry {
    /// Whether the scene carries truth of `kind`.
    pub fn has(&self, kind: TruthKind) -> bool {
        self.truth.contains(&kind)
    }
}

/// Exact geometry of a scene: the stored record and the pile rebuilt from it.
#[derive(Clone)]
pub struct GeometryTruth {
    /// What `truth.json` says.
    pub record: TruthRecord,
    pile: Pile,
}

impl GeometryTruth {
    /// The pile (scene, camera, bin, shape descriptions) to judge grasps on or to re-simulate.
    pub fn to_pile(&self) -> Pile {
        self.pile.clone()
    }

    /// The scene of rigid bodies.
    pub fn scene(&self) -> &Scene {
        &self.pile.scene
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.pile.camera
    }
}

/// The truth loaded with a scene; each part is present when its file is.
#[derive(Clone, Default)]
pub struct SceneTruth {
    /// Exact geometry (`truth.json`).
    pub geometry: Option<GeometryTruth>,
    /// Instance masks (`instances.png`).
    pub instances: Option<InstanceMask>,
    /// Suction labels (`suction_labels.png`).
    pub suction_labels: Option<SuctionLabels>,
    /// Noise-free depth (`clean_depth.png`), quantised at the dataset's `clean_depth_scale`.
    pub clean_depth: Option<DepthMap>,
}

/// One loaded scene.
#[derive(Clone)]
pub struct LoadedScene {
    /// Folder name.
    pub name: String,
    /// The sensor depth map (metres, NaN = no reading).
    pub depth: DepthMap,
    /// The intrinsics of `depth`.
    pub intrinsics: Intrinsics,
    /// The ground truth available.
    pub truth: SceneTruth,
    /// The object pixels by the dataset's `[workspace]`, when it has one.
    pub workspace: Option<Mask>,
}

/// An opened dataset.
#[derive(Clone, Debug)]
pub struct Dataset {
    /// The dataset folder.
    pub root: PathBuf,
    /// `dataset.toml`.
    pub meta: DatasetMeta,
    /// The scenes, sorted by folder name.
    pub scenes: Vec<SceneEntry>,
    /// The `[workspace]` built once for the frame size of `dataset.toml`'s `[intrinsics]` (its mask
    /// and empty-bin files read once, not per scene); scenes of another size build their own.
    workspace: Option<((usize, usize), Workspace)>,
}

fn read_text(path: &Path) -> Result<String> {
    std::fs::read_to_string(path).map_err(|e| Error::io(path, e))
}

impl Dataset {
    /// Reads `dir/dataset.toml` and lists `dir/scenes/*`. A scene folder without `depth.png` is an
    /// error naming it.
    pub fn open(dir: impl AsRef<Path>) -> Result<Dataset> {
        let root = dir.as_ref().to_path_buf();
        let meta_path = root.join("dataset.toml");
        let meta = DatasetMeta::parse(&meta_path, &read_text(&meta_path)?)?;
        let scenes_dir = root.join("scenes");
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&scenes_dir).map_err(|e| Error::io(&scenes_dir, e))? {
            let entry = entry.map_err(|e| Error::io(&scenes_dir, e))?;
            if entry.file_type().map_err(|e| Error::io(entry.path(), e))?.is_dir() {
                names.push(entry.file_name().to_string_lossy().into_owned());
            }
        }
        names.sort();
        let mut scenes = Vec::with_capacity(names.len());
        for name in names {
            let dir = scenes_dir.join(&name);
            if !dir.join(files::DEPTH).is_file() {
                return Err(Error::format(&dir, format!("scene has no {}", files::DEPTH)));
            }
            let mut truth = Vec::new();
            for (file, kind) in [
                (files::TRUTH, TruthKind::Geometry),
                (files::INSTANCES, TruthKind::InstanceMask),
                (files::SUCTION_LABELS, TruthKind::SuctionLabels),
            ] {
                if dir.join(file).is_file() {
                    truth.push(kind);
                }
            }
            scenes.push(SceneEntry { name, dir, truth });
        }
        if scenes.is_empty() {
            return Err(Error::format(&scenes_dir, "no scene folders"));
        }
        let workspace = match (&meta.workspace, &meta.intrinsics) {
            (Some(desc), Some(k)) => {
                let size = (k.width, k.height);
                // The empty bin's tote once for the dataset, not once per scene.
                Some((size, desc.build(&root, meta.depth_scale, size)?.with_background_tote(k)?))
            }
            _ => None,
        };
        Ok(Dataset { root, meta, scenes, workspace })
    }

    /// Number of scenes.
    pub fn len(&self) -> usize {
        self.scenes.len()
    }

    /// Whether the dataset has no scenes (never true for an opened dataset).
    pub fn is_empty(&self) -> bool {
        self.scenes.is_empty()
    }

    /// The intrinsics of scene `entry`: its `intrinsics.json`, else `dataset.toml`'s.
    fn intrinsics(&self, entry: &SceneEntry) -> Result<Intrinsics> {
        let path = entry.dir.join(files::INTRINSICS);
        if path.is_file() {
            let k: Intrinsics = serde_json::from_str(&read_text(&path)?)
                .map_err(|e| Error::format(&path, format!("invalid intrinsics JSON: {e}")))?;
            k.validate().map_err(|e| Error::format(&path, e.to_string()))?;
            return Ok(k);
        }
        self.meta
            .intrinsics
            .ok_or_else(|| Error::format(&path, "missing, and dataset.toml has no [intrinsics] either".to_string()))
    }

    /// Loads scene `i` (an index into `scenes`) with all its truth.
    pub fn load_scene(&self, i: usize) -> Result<LoadedScene> {
        let entry = self.scenes.get(i).ok_or_else(|| {
            Error::param("scene", format!("index {i} out of range: {} has {} scenes", self.root.display(), self.len()))
        })?;
        let intrinsics = self.intrinsics(entry)?;
        let size = (intrinsics.width, intrinsics.height);
        let depth = read_depth_png(&entry.dir.join(files::DEPTH), self.meta.depth_scale, size)?;
        let mut truth = SceneTruth::default();
        if entry.has(TruthKind::Geometry) {
            let path = entry.dir.join(files::TRUTH);
            let record = TruthRecord::parse(&path, &read_text(&path)?)?;
            let pile = record.to_pile(&path)?;
            if pile.camera.intrinsics != intrinsics {
                return Err(Error::format(&path, "camera intrinsics differ from the scene's intrinsics"));
            }
            truth.geometry = Some(GeometryTruth { record, pile });
        }
        if entry.has(TruthKind::InstanceMask) {
            truth.instances = Some(InstanceMask::read_png(&entry.dir.join(files::INSTANCES), size)?);
        }
        if entry.has(TruthKind::SuctionLabels) {
            truth.suction_labels = Some(SuctionLabels::read_png(&entry.dir.join(files::SUCTION_LABELS), size)?);
        }
        let clean = entry.dir.join(files::CLEAN_DEPTH);
        if clean.is_file() {
            let scale = self.meta.clean_depth_scale.ok_or_else(|| {
                Error::format(&clean, "present, but dataset.toml has no clean_depth_scale".to_string())
            })?;
            truth.clean_depth = Some(read_depth_png(&clean, scale, size)?);
        }
        let workspace = match (&self.meta.workspace, &self.workspace) {
            (None, _) => None,
            (Some(_), Some((built_for, ws))) if *built_for == size => Some(ws.object_mask(&depth, &intrinsics)?),
            (Some(desc), _) => {
                Some(desc.build(&self.root, self.meta.depth_scale, size)?.object_mask(&depth, &intrinsics)?)
            }
        };
        Ok(LoadedScene { name: entry.name.clone(), depth, intrinsics, truth, workspace })
    }
}
