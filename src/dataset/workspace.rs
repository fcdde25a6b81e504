//! A dataset's own workspace (`dataset.toml` `[workspace]`): which pixels of its frames are objects,
//! for recorded datasets that carry no bin geometry (instance masks or suction labels only).
//!
//! Why: without it `eval --dataset` and `tune --dataset` offer the estimators every pixel with a
//! reading, and on real bin frames their best grasps close on the bin's walls and rim; a robot cell
//! knows its workspace (an ROI, a mask, the empty bin), and so must the data it is tuned on. The
//! criteria are those of `detect --roi --mask --background ...` ([`crate::depth::Workspace`]):
//!
//! ```toml
//! [workspace]
//! roi = [183, 137, 456, 341]      # [u0, v0, u1, v1] pixels, end exclusive
//! mask = "workspace_mask.png"     # relative to the dataset folder; non-zero = selected
//! background = "empty_bin.png"    # the empty bin, a depth PNG at the dataset's depth_scale
//! background_threshold = 0.02     # m nearer than the background to be an object
//! min_depth = 0.5                 # m
//! max_depth = 1.0                 # m
//! remove_floor = 0.01             # m: the dominant plane and everything behind it is not an object
//! bin = "auto"                    # find the tote (floor, walls, rim; in `background` when given)
//! bin_margin = 0.01               # m inside the tote's floor and walls (default 0.01)
//! ```

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::images::read_depth_png;
use crate::depth::{read_mask, FloorRemoval, ToteFinder, Workspace};
use crate::error::{Error, Result};

/// The `[workspace]` table of `dataset.toml`; every key optional.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorkspaceDesc {
    /// Region of interest `[u0, v0, u1, v1]` (pixels, end exclusive).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub roi: Option<[usize; 4]>,
    /// A mask PNG, relative to the dataset folder (non-zero = selected).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// A depth PNG of the empty bin at the dataset's `depth_scale`, relative to the dataset folder.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background: Option<String>,
    /// How much nearer than the background a pixel must be to be an object (m; default 0.02).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub background_threshold: Option<f32>,
    /// Nearest depth of an object (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub min_depth: Option<f32>,
    /// Farthest depth of an object (m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_depth: Option<f32>,
    /// Remove the dominant plane (the bin floor) within this distance (m), and everything behind it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub remove_floor: Option<f32>,
    /// `"auto"`: find the tote in each frame (in the `background` frame when given) and keep only
    /// what lies inside it (see [`crate::depth::ToteFinder`]).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin: Option<String>,
    /// With `bin = "auto"`: how far inside the tote's floor and walls an object must be (m; default 0.01).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bin_margin: Option<f32>,
}

impl WorkspaceDesc {
    /// The workspace for frames of `size` pixels, its files read from `root` (the dataset folder)
    /// at `depth_scale`. Errors name `dataset.toml`'s key or the file.
    pub fn build(&self, root: &Path, depth_scale: f64, size: (usize, usize)) -> Result<Workspace> {
        let meta = root.join("dataset.toml");
        let key = |name: &str, reason: String| Error::Config {
            path: meta.clone(),
            reason: format!("workspace.{name}: {reason}"),
        };
        // Workspace::validate (below) checks these are finite and not negative; a dataset file also
        // gets an upper bound, so that millimetres written as metres (`max_depth = 900`) are refused.
        for (name, value) in [
            ("background_threshold", self.background_threshold),
            ("min_depth", self.min_depth),
            ("max_depth", self.max_depth),
            ("remove_floor", self.remove_floor),
            ("bin_margin", self.bin_margin),
        ] {
            if let Some(x) = value {
                if !(0.0..=100.0).contains(&x) {
                    return Err(key(name, format!("must be a length in [0, 100] m, got {x}")));
                }
            }
        }
        let tote = match (self.bin.as_deref(), self.bin_margin) {
            (Some("auto"), margin) => {
                Some(ToteFinder { margin: margin.unwrap_or(ToteFinder::default().margin), ..ToteFinder::default() })
            }
            (Some(other), _) => {
                return Err(key(
                    "bin",
                    format!("expected \"auto\", got {other:?} (a cell's bin is given to eval and tune with --cell)"),
                ))
            }
            (None, Some(_)) => return Err(key("bin_margin", "applies to bin = \"auto\" only".into())),
            (None, None) => None,
        };
        let mask = match &self.mask {
            Some(file) => Some(read_mask(&root.join(file), size.0, size.1)?),
            None => None,
        };
        let background = match &self.background {
            Some(file) => Some(read_depth_png(&root.join(file), depth_scale, size)?),
            None => None,
        };
        let defaults = Workspace::default();
        let workspace = Workspace {
            roi: self.roi,
            mask,
            min_depth: self.min_depth,
            max_depth: self.max_depth,
            background,
            background_threshold: self.background_threshold.unwrap_or(defaults.background_threshold),
            floor: self.remove_floor.map(FloorRemoval::new),
            tote,
            ..defaults
        };
        // Its errors name the workspace's fields, which are this table's keys but for the floor's.
        let as_key = |field: &str| (field == "floor.threshold").then(|| "workspace.remove_floor".to_string());
        workspace
            .validate(size.0, size.1)
            .map_err(|e| Error::Config { path: meta.clone(), reason: e.rename_parameters(as_key).to_string() })?;
        Ok(workspace)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unknown_keys_and_absurd_lengths_are_refused_naming_the_key() {
        let err = toml::from_str::<WorkspaceDesc>("bins = \"auto\"").unwrap_err().to_string();
        assert!(err.contains("bins"), "{err}");
        let dir = tempfile::tempdir().unwrap();
        let desc: WorkspaceDesc = toml::from_str("bin = \"cell.toml\"").unwrap();
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.bin:") && err.contains("auto"), "{err}");
        let desc: WorkspaceDesc = toml::from_str("bin_margin = 0.01").unwrap();
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.bin_margin"), "{err}");
        let desc: WorkspaceDesc = toml::from_str("bin = \"auto\"\nbin_margin = 500.0").unwrap();
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.bin_margin"), "{err}");
        let desc: WorkspaceDesc = toml::from_str("bin = \"auto\"\nbin_margin = 0.5").unwrap();
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.bin_margin") && err.contains("dataset.toml"), "{err}");
        let desc = WorkspaceDesc { remove_floor: Some(f32::NAN), ..Default::default() };
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.remove_floor") && err.contains("dataset.toml"), "{err}");
        let desc = WorkspaceDesc { roi: Some([0, 0, 20, 5]), ..Default::default() };
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.roi"), "{err}");
        // The shared checks' errors keep their own field (they were all labelled `roi` once).
        let desc = WorkspaceDesc { min_depth: Some(1.0), max_depth: Some(0.5), ..Default::default() };
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("workspace.min_depth") && !err.contains("workspace.roi"), "{err}");
        let desc = WorkspaceDesc { mask: Some("missing.png".into()), ..Default::default() };
        let err = desc.build(dir.path(), 0.001, (10, 10)).unwrap_err().to_string();
        assert!(err.contains("missing.png"), "{err}");
    }

    #[test]
    fn the_criteria_reach_the_workspace() {
        let dir = tempfile::tempdir().unwrap();
        let desc = WorkspaceDesc {
            roi: Some([1, 2, 8, 9]),
            min_depth: Some(0.5),
            max_depth: Some(1.0),
            background_threshold: Some(0.01),
            remove_floor: Some(0.005),
            ..Default::default()
        };
        let ws = desc.build(dir.path(), 0.001, (10, 10)).unwrap();
        assert_eq!(ws.roi, Some([1, 2, 8, 9]));
        assert_eq!((ws.min_depth, ws.max_depth, ws.background_threshold), (Some(0.5), Some(1.0), 0.01));
        assert_eq!(ws.floor.map(|f| f.threshold), Some(0.005));
        assert_eq!(ws.tote, None);
        let desc: WorkspaceDesc = toml::from_str("bin = \"auto\"\nbin_margin = 0.02").unwrap();
        let ws = desc.build(dir.path(), 0.001, (10, 10)).unwrap();
        assert_eq!(ws.tote.map(|t| t.margin), Some(0.02));
    }
}
