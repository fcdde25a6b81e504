//! `dataset.toml`: what a dataset is (object type, hand, camera, units, depth scales) and how it was
//! made (bin, sensor model, generator, command and seed).

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::depth::Intrinsics;
use crate::error::{Error, Result};
use crate::sim::bin::BinSpec;
use crate::sim::sensor::SensorModel;
use crate::sim::shape_desc::PoseDesc;
use crate::sim::{Hand, ObjectKind};

/// Version of the dataset layout this crate reads and writes.
pub const FORMAT_VERSION: u32 = 1;

/// How a synthetic dataset was generated (absent for recorded data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GeneratorInfo {
    /// Program name (`grasptune`).
    pub name: String,
    /// Program version.
    pub version: String,
    /// The command that regenerates this dataset exactly.
    pub command: String,
    /// Master seed; scene `i` uses seeds derived from it (see `docs/formats.md`).
    pub seed: u64,
    /// Objects dropped per scene (a few may have bounced out of the bin).
    pub objects_per_scene: usize,
}

/// The content of `dataset.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DatasetMeta {
    /// Layout version ([`FORMAT_VERSION`]).
    pub format_version: u32,
    /// Object type of every scene, if the dataset holds one type.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub object: Option<ObjectKind>,
    /// The hand the scenes are meant for.
    pub hand: Hand,
    /// Length unit of every number in the dataset: always `"m"`.
    pub units: String,
    /// Metres per unit of `depth.png` (0.001 = millimetres, 0.0001 = the ARC frames' 0.1 mm).
    /// An `f64`, like the CLI's `--depth-scale`, so that `0.001` is written and read exactly.
    pub depth_scale: f64,
    /// Metres per unit of `clean_depth.png`, when scenes have one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clean_depth_scale: Option<f64>,
    /// Camera intrinsics shared by all scenes (a scene's `intrinsics.json` overrides them).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics: Option<Intrinsics>,
    /// Camera-to-world pose shared by all scenes (world: z up, bin floor at z = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub camera_pose: Option<PoseDesc>,
    /// Free text.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub description: Option<String>,
    /// The bin (synthetic data).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin: Option<BinSpec>,
    /// The sensor model the depth maps went through (synthetic data).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sensor: Option<SensorModel>,
    /// How the data was generated (synthetic data).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub generator: Option<GeneratorInfo>,
    /// Which pixels are objects, for datasets without bin geometry (recorded frames): applied by
    /// `eval`, `tune`, `judge` and `detect --dataset` (see [`super::WorkspaceDesc`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub workspace: Option<super::WorkspaceDesc>,
}

/// A scale read from a file written when scales were `f32`: such a file may hold the `f32`'s
/// exact value (`0.0010000000474974513` for 0.001). A value that is exactly an `f32` is taken as
/// the shortest decimal of that `f32` (0.001); any other value is kept as written.
fn undo_f32_widening(s: f64) -> f64 {
    let f = s as f32;
    if f64::from(f) == s && f.is_finite() {
        f.to_string().parse().unwrap_or(s)
    } else {
        s
    }
}

fn check_scale(path: &Path, name: &str, s: f64) -> Result<()> {
    if s.is_finite() && s > 0.0 && s <= 1.0 {
        Ok(())
    } else {
        Err(Error::Config { path: path.into(), reason: format!("{name} = {s}: must be in (0, 1] metres per unit") })
    }
}

impl DatasetMeta {
    /// Parses and validates `dataset.toml` text; errors name `path` and the key.
    pub fn parse(path: &Path, text: &str) -> Result<DatasetMeta> {
        let mut meta: DatasetMeta =
            toml::from_str(text).map_err(|e| Error::Config { path: path.into(), reason: e.to_string() })?;
        meta.depth_scale = undo_f32_widening(meta.depth_scale);
        meta.clean_depth_scale = meta.clean_depth_scale.map(undo_f32_widening);
        meta.validate(path)?;
        Ok(meta)
    }

    /// Checks version, units, scales and the nested specs.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let config = |reason: String| Error::Config { path: path.into(), reason };
        if self.format_version != FORMAT_VERSION {
            return Err(config(format!(
                "format_version = {}: this grasptune reads {FORMAT_VERSION}",
                self.format_version
            )));
        }
        if self.units != "m" {
            return Err(config(format!("units = {:?}: only \"m\" is supported", self.units)));
        }
        check_scale(path, "depth_scale", self.depth_scale)?;
        if let Some(s) = self.clean_depth_scale {
            check_scale(path, "clean_depth_scale", s)?;
        }
        if let (Some(kind), hand) = (self.object, self.hand) {
            if kind.hand() != hand {
                return Err(config(format!("hand = {hand} but {kind} is picked with the {} hand", kind.hand())));
            }
        }
        let nested = |e: Error| config(e.to_string());
        if let Some(k) = &self.intrinsics {
            k.validate().map_err(nested)?;
        }
        if let Some(p) = &self.camera_pose {
            p.to_pose().map_err(nested)?;
        }
        if let Some(b) = &self.bin {
            b.validate().map_err(nested)?;
        }
        if let Some(s) = &self.sensor {
            s.validate().map_err(nested)?;
        }
        Ok(())
    }

    /// The TOML text.
    pub fn to_toml(&self) -> Result<String> {
        toml::to_string_pretty(self).map_err(|e| Error::Usage(format!("dataset.toml: cannot serialise: {e}")))
    }
}
