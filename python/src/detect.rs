//! Grasp detection on one frame, as `grasptune detect` runs it: the frame and its workspace (mask,
//! roi, depth range, background, floor removal) from Python keywords, then the hand's estimator.

use std::path::PathBuf;

use grasptune::config::CellHands;
use grasptune::depth::{read_depth, DepthMap, FloorRemoval, Intrinsics, ReadOptions, ToteFinder, Workspace};
use grasptune::gravity;
use grasptune::objective::HandParams;
use grasptune::pose::PoseDesc;
use grasptune::sim::Hand;
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyString};
use serde_json::Value;

use crate::conversion::{depth_arg, depth_from_py, image_to_py, intrinsics_from_py, json_to_py, lib_err, mask_from_py};
use crate::params::hand_params;

/// Reads a depth image (16-bit PNG, f32 TIFF, NPY or PFM) as a float32 array (height, width) in metres;
/// NaN = no reading. `depth_scale` is metres per unit of a 16-bit PNG / integer NPY (0.001 = millimetres;
/// the ARC frames use 0.0001).
#[pyfunction]
#[pyo3(signature = (path, depth_scale = 0.001))]
pub(crate) fn load_depth<'py>(py: Python<'py>, path: PathBuf, depth_scale: f64) -> PyResult<Bound<'py, PyAny>> {
    let opts = ReadOptions { depth_scale, ..ReadOptions::default() };
    opts.validate().map_err(lib_err)?;
    let d = py.detach(|| read_depth(&path, &opts)).map_err(lib_err)?;
    image_to_py(py, d.data(), d.width(), d.height())
}

/// Everything `detect` needs, converted while holding the GIL.
struct Frame {
    depth: DepthMap,
    k: Intrinsics,
    workspace: Workspace,
}

/// The workspace keywords of `detect_*`, as Python gave them (checked by [`WorkspaceArgs::build`]).
struct WorkspaceArgs<'a, 'py> {
    mask: Option<&'a Bound<'py, PyAny>>,
    roi: Option<&'a Bound<'py, PyAny>>,
    min_depth: Option<f64>,
    max_depth: Option<f64>,
    background: Option<&'a Bound<'py, PyAny>>,
    background_threshold: Option<f64>,
    background_holes_are_objects: bool,
    remove_floor: Option<f64>,
    floor_seed: u64,
    bin: Option<&'a str>,
    bin_margin: Option<f64>,
}

/// `roi` as (u0, v0, u1, v1): four non-negative integers (the library checks that the rectangle is
/// non-empty and inside the image).
fn roi_from_py(roi: &Bound<'_, PyAny>) -> PyResult<[usize; 4]> {
    let bad_type = || PyTypeError::new_err(format!("roi: expected (u0, v0, u1, v1), four integers, got {}", roi));
    if roi.is_instance_of::<PyString>() {
        return Err(bad_type());
    }
    let items: Vec<Bound<'_, PyAny>> = roi.try_iter().map_err(|_| bad_type())?.collect::<PyResult<_>>()?;
    if items.len() != 4 {
        return Err(PyValueError::new_err(format!("roi: expected 4 values (u0, v0, u1, v1), got {}", items.len())));
    }
    let mut out = [0usize; 4];
    for (o, x) in out.iter_mut().zip(&items) {
        if x.is_instance_of::<PyBool>() || x.is_instance_of::<PyFloat>() {
            return Err(bad_type());
        }
        let v: i64 = x.extract().map_err(|_| bad_type())?;
        if v < 0 {
            return Err(PyValueError::new_err(format!("roi: pixel coordinates must be >= 0, got {v}")));
        }
        *o = v as usize;
    }
    Ok(out)
}

/// `camera_pose` as a 4 x 4 camera-to-world matrix (world z up), e.g. a numpy array or nested lists.
fn pose_from_py(m: &Bound<'_, PyAny>) -> PyResult<PoseDesc> {
    let bad = || PyTypeError::new_err("camera_pose: expected a 4x4 array of numbers (camera to world)");
    let rows: Vec<Vec<f64>> = m.extract().map_err(|_| bad())?;
    if rows.len() != 4 || rows.iter().any(|r| r.len() != 4) {
        return Err(bad());
    }
    let matrix: [[f64; 4]; 4] = std::array::from_fn(|i| std::array::from_fn(|j| rows[i][j]));
    PoseDesc::from_matrix(&matrix).map_err(|e| PyValueError::new_err(format!("camera_pose: {e}")))
}

/// A keyword argument that was given and is not None.
fn present<'a, 'py>(o: Option<&'a Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
    o.filter(|x| !x.is_none())
}

impl WorkspaceArgs<'_, '_> {
    /// `bin="auto"` (with `bin_margin`): the tote finder, seeded by `floor_seed` as the CLI's --seed.
    fn tote(&self) -> PyResult<Option<ToteFinder>> {
        match (self.bin, self.bin_margin) {
            (Some("auto"), margin) => Ok(Some(ToteFinder {
                margin: margin.map_or(ToteFinder::default().margin, |m| m as f32),
                seed: self.floor_seed,
                ..ToteFinder::default()
            })),
            (Some(other), _) => Err(PyValueError::new_err(format!(
                "bin: expected \"auto\" (the tote found in the frame), got {other:?}"
            ))),
            (None, Some(_)) => Err(PyValueError::new_err("bin_margin: only meaningful with bin=\"auto\"")),
            (None, None) => Ok(None),
        }
    }

    /// The workspace for a `w` x `h` frame; errors name the Python keyword. The values are checked
    /// by [`Workspace::validate`] (its errors name fields, [`lib_err`] maps them to keywords); here
    /// only what the library cannot see: Python types, numpy shapes, a threshold without background.
    fn build(&self, w: usize, h: usize) -> PyResult<Workspace> {
        let mask = present(self.mask).map(|m| mask_from_py(m, w, h)).transpose()?;
        let roi = present(self.roi).map(roi_from_py).transpose()?;
        let background = match present(self.background) {
            Some(b) => {
                let bg = depth_arg(b, "background")?;
                if (bg.width(), bg.height()) != (w, h) {
                    return Err(PyValueError::new_err(format!(
                        "background has shape ({}, {}) but the depth map has shape ({h}, {w})",
                        bg.height(),
                        bg.width()
                    )));
                }
                Some(bg)
            }
            None => None,
        };
        let background_threshold = match (self.background_threshold, &background) {
            (Some(_), None) => {
                return Err(PyValueError::new_err(
                    "background_threshold: only meaningful with background= (the empty bin's depth map)",
                ))
            }
            (Some(t), Some(_)) => t as f32,
            (None, _) => Workspace::default().background_threshold,
        };
        let floor = self.remove_floor.map(|t| FloorRemoval { seed: self.floor_seed, ..FloorRemoval::new(t as f32) });
        let ws = Workspace {
            roi,
            mask,
            min_depth: self.min_depth.map(|d| d as f32),
            max_depth: self.max_depth.map(|d| d as f32),
            background,
            background_threshold,
            background_holes_are_objects: self.background_holes_are_objects,
            floor,
            tote: self.tote()?,
            background_tote: None,
        };
        ws.validate(w, h).map_err(lib_err)?;
        Ok(ws)
    }
}

fn frame_from_py(
    depth: &Bound<'_, PyAny>,
    intrinsics: &Bound<'_, PyAny>,
    workspace: &WorkspaceArgs<'_, '_>,
) -> PyResult<Frame> {
    let depth = depth_from_py(depth)?;
    let (w, h) = (depth.width(), depth.height());
    let k = intrinsics_from_py(intrinsics, w, h)?;
    let workspace = workspace.build(w, h)?;
    Ok(Frame { depth, k, workspace })
}

/// The shared body of `detect_two_finger` / `detect_suction`: the same steps as `grasptune detect`.
#[allow(clippy::too_many_arguments)]
fn detect_any<'py>(
    py: Python<'py>,
    hand: Hand,
    depth: &Bound<'py, PyAny>,
    intrinsics: &Bound<'py, PyAny>,
    config: Option<PathBuf>,
    workspace: WorkspaceArgs<'_, 'py>,
    camera_pose: Option<&Bound<'py, PyAny>>,
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let frame = frame_from_py(depth, intrinsics, &workspace)?;
    let pose = present(camera_pose).map(pose_from_py).transpose()?;
    let params = hand_params(hand, None, &CellHands::default(), config, overrides)?;
    let top = top.unwrap_or(usize::MAX);
    if top == 0 {
        return Err(PyValueError::new_err("top: must be at least 1"));
    }
    let json = py
        .detach(|| -> grasptune::Result<Value> {
            let objects = frame.workspace.object_mask(&frame.depth, &frame.k)?;
            let v = match &params {
                HandParams::TwoFinger(p) => {
                    let mut g =
                        gravity::detect_two_finger(&frame.depth, &frame.k, Some(&objects), p, pose.as_ref())?.grasps;
                    g.truncate(top);
                    serde_json::to_value(g)
                }
                HandParams::Suction(p) => {
                    let mut g =
                        gravity::detect_suction(&frame.depth, &frame.k, Some(&objects), p, pose.as_ref())?.grasps;
                    g.truncate(top);
                    serde_json::to_value(g)
                }
            };
            Ok(v.expect("grasps serialise"))
        })
        .map_err(lib_err)?;
    json_to_py(py, &json)
}

/// Two-finger grasps in one depth frame, best first, as a list of dicts with the JSON contract's
/// fields (rank, u, v, position [m, camera frame], score, angle [rad], opening_width [m],
/// convex_height [m], linearity, ...).
///
/// depth: 2-D float32/float64 array in metres (NaN or <= 0 = no reading). intrinsics: dict or object
/// with fx, fy, cx, cy (pixels) and optionally width, height. config: path of a TOML config (e.g. one
/// exported by `tune`) or None for the defaults. top: keep the N best (None = all). overrides: keys
/// of the [two_finger] table, e.g. edge_threshold=0.01.
///
/// The workspace (what may be picked), as `grasptune detect`'s options: mask: 2-D array of the
/// frame's shape, nonzero = may hold objects (--mask). roi: (u0, v0, u1, v1) in pixels, end exclusive
/// (--roi). min_depth / max_depth: accepted depth range in metres (--min-depth / --max-depth).
/// background: depth map of the empty bin (2-D float array in metres, the frame's shape); a pixel is
/// an object where it is nearer than the background by more than background_threshold metres
/// (default 0.02; --background / --background-threshold). remove_floor: find the bin floor as the
/// dominant plane (RANSAC, seeded by floor_seed) and drop points within this many metres of it and
/// behind it (--remove-floor / --seed). background_holes_are_objects: pixels where the background has
/// no reading nearby count as objects (--background-holes-are-objects; by default they do not).
/// bin="auto": find the tote (floor, walls, rim; in background when given) and keep only what lies
/// more than bin_margin metres (default 0.01) inside it (--bin auto / --bin-margin).
/// camera_pose: 4x4 camera-to-world matrix (world z up; --camera-pose): the search runs in a
/// gravity-aligned view and grasps gain position_world, approach_world (and closing_world).
/// Bad values raise ValueError / TypeError naming the keyword.
#[pyfunction]
#[pyo3(signature = (depth, intrinsics, config=None, mask=None, *, roi=None, min_depth=None, max_depth=None, background=None, background_threshold=None, background_holes_are_objects=false, remove_floor=None, floor_seed=0, bin=None, bin_margin=None, camera_pose=None, top=None, **overrides))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn detect_two_finger<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: &Bound<'py, PyAny>,
    config: Option<PathBuf>,
    mask: Option<&Bound<'py, PyAny>>,
    roi: Option<&Bound<'py, PyAny>>,
    min_depth: Option<f64>,
    max_depth: Option<f64>,
    background: Option<&Bound<'py, PyAny>>,
    background_threshold: Option<f64>,
    background_holes_are_objects: bool,
    remove_floor: Option<f64>,
    floor_seed: u64,
    bin: Option<&str>,
    bin_margin: Option<f64>,
    camera_pose: Option<&Bound<'py, PyAny>>,
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let ws = WorkspaceArgs {
        mask,
        roi,
        min_depth,
        max_depth,
        background,
        background_threshold,
        background_holes_are_objects,
        remove_floor,
        floor_seed,
        bin,
        bin_margin,
    };
    detect_any(py, Hand::TwoFinger, depth, intrinsics, config, ws, camera_pose, top, overrides)
}

/// Suction grasps in one depth frame, best first, as a list of dicts with the JSON contract's fields
/// (rank, u, v, position [m], score, approach [unit vector, camera frame], region, area [m^2], ...).
/// Arguments as for `detect_two_finger`; overrides are keys of the [suction] table, e.g. cup_radius=0.01.
#[pyfunction]
#[pyo3(signature = (depth, intrinsics, config=None, mask=None, *, roi=None, min_depth=None, max_depth=None, background=None, background_threshold=None, background_holes_are_objects=false, remove_floor=None, floor_seed=0, bin=None, bin_margin=None, camera_pose=None, top=None, **overrides))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn detect_suction<'py>(
    py: Python<'py>,
    depth: &Bound<'py, PyAny>,
    intrinsics: &Bound<'py, PyAny>,
    config: Option<PathBuf>,
    mask: Option<&Bound<'py, PyAny>>,
    roi: Option<&Bound<'py, PyAny>>,
    min_depth: Option<f64>,
    max_depth: Option<f64>,
    background: Option<&Bound<'py, PyAny>>,
    background_threshold: Option<f64>,
    background_holes_are_objects: bool,
    remove_floor: Option<f64>,
    floor_seed: u64,
    bin: Option<&str>,
    bin_margin: Option<f64>,
    camera_pose: Option<&Bound<'py, PyAny>>,
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let ws = WorkspaceArgs {
        mask,
        roi,
        min_depth,
        max_depth,
        background,
        background_threshold,
        background_holes_are_objects,
        remove_floor,
        floor_seed,
        bin,
        bin_margin,
    };
    detect_any(py, Hand::Suction, depth, intrinsics, config, ws, camera_pose, top, overrides)
}
