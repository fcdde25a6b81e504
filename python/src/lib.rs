//! Python bindings of grasptune: the extension module `grasptune._grasptune`, wrapped by the pure-Python
//! package `grasptune` (which adds structured-array output and the cached `evaluate` function form).
//!
//! The bindings are a thin shell over the library, like the CLI: every function calls the same library
//! routine as the matching `grasptune` command, so a frame gives the same grasps from Python as from
//! `grasptune detect`. Conversions:
//! - depth maps cross as 2-D float arrays in metres (`NaN` = no reading); float64 is cast to float32,
//!   integer arrays are refused (they are raw sensor units: scale them first);
//! - parameters cross as `{name: value}` dicts applied to a table the way a TOML config is (every key of
//!   the `[two_finger]` / `[suction]` table; unknown keys and invalid values are errors naming the key);
//! - results cross as plain dicts and lists through their serde serialisation, so the Python field names
//!   are the JSON contract's.
//!
//! Every heavy call releases the GIL (`py.detach`), so Python threads can detect in parallel.

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use grasptune::config::Config;
use grasptune::dataset::{self, Dataset};
use grasptune::depth::{read_depth, DepthMap, FloorRemoval, Intrinsics, Mask, ReadOptions, Workspace};
use grasptune::objective::{evaluate, evaluate_scene, EvalOptions, EvalScene, HandParams, Objective};
use grasptune::params::{ParamKind, Tunable};
use grasptune::sim::judge::RobotError;
use grasptune::sim::{Hand, ObjectKind};
use grasptune::suction::SuctionParams;
use grasptune::tuning::run::CLEARING_PILES;
use grasptune::tuning::space::{apply, as_tuner_params, search_space as tuner_space};
use grasptune::tuning::{build_scenes, run_tune, ProgressFn, SceneSource, SharedStudy, TuneOptions, TuneProgress};
use grasptune::two_finger::TwoFingerParams;
use grasptune_tuner::{
    sampler_by_name, Budget, Direction, FinishedTrial, Observer, ParamValue as TunerValue, Params, RacingConfig,
    SceneObjective, Study, StudyView, TrialState, TunerError,
};
use numpy::{PyArray1, PyArrayLike2, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

pyo3::create_exception!(
    _grasptune,
    GrasptuneError,
    PyValueError,
    "An error reported by the grasptune library (bad file, bad parameter, size mismatch ...)."
);

/// The library's one-line message as a Python `GrasptuneError` (a `ValueError`).
fn lib_err(e: grasptune::Error) -> PyErr {
    GrasptuneError::new_err(e.to_string())
}

// ---------------------------------------------------------------------------------------------------
// JSON <-> Python

/// A serde value as Python objects (dict / list / float / int / str / bool / None).
fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => PyBool::new(py, *b).to_owned().into_any(),
        Value::Number(n) => match (n.as_i64(), n.as_u64()) {
            (Some(i), _) => i.into_pyobject(py)?.into_any(),
            (None, Some(u)) => u.into_pyobject(py)?.into_any(),
            _ => PyFloat::new(py, n.as_f64().unwrap_or(f64::NAN)).into_any(),
        },
        Value::String(s) => PyString::new(py, s).into_any(),
        Value::Array(a) => {
            let list = PyList::empty(py);
            for x in a {
                list.append(json_to_py(py, x)?)?;
            }
            list.into_any()
        }
        Value::Object(m) => {
            let d = PyDict::new(py);
            for (k, x) in m {
                d.set_item(k, json_to_py(py, x)?)?;
            }
            d.into_any()
        }
    })
}

/// Any serialisable library value as Python objects.
fn to_py<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value).map_err(|e| PyValueError::new_err(format!("cannot convert result: {e}")))?;
    json_to_py(py, &v)
}

/// A Python value (bool, int, float, str, list/tuple of those, dict) as a serde value; `what` names it.
fn py_to_json(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Value> {
    if obj.is_none() {
        return Ok(Value::Null);
    }
    if obj.is_instance_of::<PyBool>() {
        return Ok(Value::Bool(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(Value::from(obj.extract::<i64>()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(Value::String(obj.extract()?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        return items.iter().map(|x| py_to_json(x, what)).collect::<PyResult<Vec<_>>>().map(Value::Array);
    }
    // numpy scalars and anything else float-like.
    if let Ok(x) = obj.extract::<f64>() {
        return Ok(serde_json::Number::from_f64(x).map(Value::Number).unwrap_or(Value::Null));
    }
    Err(PyTypeError::new_err(format!("{what}: unsupported value {}", obj.repr()?)))
}

// ---------------------------------------------------------------------------------------------------
// Parameters

fn parse_hand(name: &str) -> PyResult<Hand> {
    name.parse::<Hand>().map_err(|e| PyValueError::new_err(e.to_string()))
}

fn parse_kind(name: &str) -> PyResult<ObjectKind> {
    name.parse::<ObjectKind>().map_err(|e| PyValueError::new_err(e.to_string()))
}

/// `base` with the `{key: value}` overrides applied as a config table would set them, then validated.
/// Unknown keys, ill-typed and out-of-range values are `ValueError`s naming `table.key`.
fn apply_overrides<P: Tunable + Serialize + DeserializeOwned>(
    base: &P,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<P> {
    let Some(overrides) = overrides.filter(|d| !d.is_empty()) else {
        base.validate().map_err(lib_err)?;
        return Ok(base.clone());
    };
    let table = P::TABLE;
    let Value::Object(mut map) = serde_json::to_value(base).map_err(|e| PyValueError::new_err(e.to_string()))? else {
        return Err(PyValueError::new_err(format!("{table}: parameters do not serialise to a table")));
    };
    let base_map = map.clone();
    let mut keys = Vec::new();
    for (k, v) in overrides.iter() {
        let key: String = k.extract().map_err(|_| PyTypeError::new_err("parameter names must be strings"))?;
        // The hand's keys (`cup_radius`, `finger_width`, ...) may be given plainly: they live in the
        // `hand` sub-table.
        let in_hand =
            !map.contains_key(&key) && map.get("hand").and_then(Value::as_object).is_some_and(|h| h.contains_key(&key));
        let old = if in_hand { map["hand"].get(&key) } else { map.get(&key) };
        let Some(old) = old else {
            let mut names: Vec<&str> = map.keys().map(String::as_str).collect();
            if let Some(hand) = map.get("hand").and_then(Value::as_object) {
                names.extend(hand.keys().map(String::as_str));
            }
            names.sort_unstable();
            return Err(PyValueError::new_err(format!(
                "unknown {table} parameter `{key}` (known: {})",
                names.join(", ")
            )));
        };
        let mut value = py_to_json(&v, &format!("{table}.{key}"))?;
        // Integral floats (as from a float-valued search) are accepted for integer keys.
        if old.is_u64() {
            if let Some(x) = value.as_f64().filter(|x| x.fract() == 0.0 && *x >= 0.0) {
                value = Value::from(x as u64);
            }
        }
        if in_hand {
            map["hand"][key.as_str()] = value;
        } else {
            map.insert(key.clone(), value);
        }
        keys.push(key);
    }
    let p: P = serde_json::from_value(Value::Object(map.clone())).map_err(|e| {
        // serde's message does not say which key was ill-typed: find it by trying each alone.
        let culprit = keys.iter().find(|k| {
            let mut one = base_map.clone();
            match map.get(k.as_str()) {
                Some(v) => {
                    one.insert((*k).clone(), v.clone());
                }
                None => one["hand"][k.as_str()] = map["hand"][k.as_str()].clone(),
            }
            serde_json::from_value::<P>(Value::Object(one)).is_err()
        });
        match culprit {
            Some(k) => PyValueError::new_err(format!("{table}.{k}: {e}")),
            None => PyValueError::new_err(format!("invalid {table} parameters: {e}")),
        }
    })?;
    p.validate().map_err(lib_err)?;
    Ok(p)
}

/// `config` (a TOML path) over the defaults for scenes of `kind`, or those defaults.
fn load_config(config: Option<PathBuf>, kind: Option<ObjectKind>) -> PyResult<Config> {
    Config::load_for(config.as_deref(), kind).map_err(lib_err)
}

/// The parameters of `hand` from `config` (a TOML path or None = the defaults for scenes of `kind`)
/// with `overrides` applied.
fn hand_params(
    hand: Hand,
    kind: Option<ObjectKind>,
    config: Option<PathBuf>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<HandParams> {
    let c = load_config(config, kind)?;
    Ok(match hand {
        Hand::TwoFinger => HandParams::TwoFinger(apply_overrides(&c.two_finger, overrides)?),
        Hand::Suction => HandParams::Suction(apply_overrides(&c.suction, overrides)?),
    })
}

// ---------------------------------------------------------------------------------------------------
// Frames

/// A 2-D float array (any float dtype, any strides) as a DepthMap. Integer arrays are refused: they
/// hold sensor units, and silently reading millimetres as metres would be a 1000x error.
fn depth_from_py(depth: &Bound<'_, PyAny>) -> PyResult<DepthMap> {
    depth_arg(depth, "depth")
}

/// [`depth_from_py`] for the argument `name` (named in the errors).
fn depth_arg(depth: &Bound<'_, PyAny>, name: &str) -> PyResult<DepthMap> {
    let py = depth.py();
    let arr = py.import("numpy")?.call_method1("asarray", (depth,))?;
    let kind: String = arr.getattr("dtype")?.getattr("kind")?.extract()?;
    if kind != "f" {
        let dtype = arr.getattr("dtype")?.str()?;
        return Err(PyTypeError::new_err(format!(
            "{name} must be a float array in metres (float32 or float64), got dtype {dtype}; \
             convert sensor units first, e.g. {name}.astype(np.float32) * 0.001 for millimetres"
        )));
    }
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 2 {
        let shape = arr.getattr("shape")?.repr()?;
        return Err(PyValueError::new_err(format!("{name} must be a 2-D array (height, width), got shape {shape}")));
    }
    let a: PyArrayLike2<'_, f32, numpy::AllowTypeChange> = arr.extract()?;
    let view = a.as_array();
    let (h, w) = view.dim();
    let data: Vec<f32> = view.iter().copied().collect();
    DepthMap::new(w, h, data).map_err(lib_err)
}

/// A 2-D array as a mask of the depth map's size (nonzero = may hold objects).
fn mask_from_py(mask: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<Mask> {
    let py = mask.py();
    let np = py.import("numpy")?;
    let kw = PyDict::new(py);
    kw.set_item("dtype", np.getattr("bool_")?)?;
    let arr = np.call_method("asarray", (mask,), Some(&kw))?;
    let ndim: usize = arr.getattr("ndim")?.extract()?;
    if ndim != 2 {
        let shape = arr.getattr("shape")?.repr()?;
        return Err(PyValueError::new_err(format!("mask must be a 2-D array (height, width), got shape {shape}")));
    }
    let a: PyReadonlyArray2<'_, bool> = arr.extract()?;
    let (mh, mw) = a.as_array().dim();
    if (mw, mh) != (w, h) {
        return Err(PyValueError::new_err(format!(
            "mask has shape ({mh}, {mw}) but the depth map has shape ({h}, {w})"
        )));
    }
    Mask::new(w, h, a.as_array().iter().copied().collect()).map_err(lib_err)
}

/// Reads `name` from a dict or an attribute of an object.
fn field<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
    if let Ok(d) = obj.cast::<PyDict>() {
        return d.get_item(name);
    }
    match obj.getattr(name) {
        Ok(v) => Ok(Some(v)),
        Err(_) => Ok(None),
    }
}

/// Intrinsics from a dict {fx, fy, cx, cy, width?, height?} or an object with those attributes, for a
/// frame of `w` x `h` pixels (given sizes must match it).
fn intrinsics_from_py(obj: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<Intrinsics> {
    let num = |name: &str| -> PyResult<f64> {
        let v = field(obj, name)?.ok_or_else(|| {
            PyValueError::new_err(format!("intrinsics: missing `{name}` (need fx, fy, cx, cy in pixels)"))
        })?;
        v.extract::<f64>().map_err(|_| PyTypeError::new_err(format!("intrinsics.{name}: expected a number")))
    };
    let size = |name: &str, default: usize| -> PyResult<usize> {
        match field(obj, name)? {
            Some(v) if !v.is_none() => v
                .extract::<usize>()
                .map_err(|_| PyTypeError::new_err(format!("intrinsics.{name}: expected a non-negative integer"))),
            _ => Ok(default),
        }
    };
    let k = Intrinsics::new(size("width", w)?, size("height", h)?, num("fx")?, num("fy")?, num("cx")?, num("cy")?)
        .map_err(lib_err)?;
    k.check_size(w, h).map_err(lib_err)?;
    Ok(k)
}

/// Intrinsics as a dict.
fn intrinsics_to_py<'py>(py: Python<'py>, k: &Intrinsics) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("width", k.width)?;
    d.set_item("height", k.height)?;
    d.set_item("fx", k.fx)?;
    d.set_item("fy", k.fy)?;
    d.set_item("cx", k.cx)?;
    d.set_item("cy", k.cy)?;
    Ok(d)
}

/// A row-major image as a (height, width) numpy array.
fn image_to_py<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    data: &[T],
    w: usize,
    h: usize,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_slice(py, data).reshape([h, w])?.into_any())
}

// ---------------------------------------------------------------------------------------------------
// Functions

/// Reads a depth image (16-bit PNG, f32 TIFF, NPY or PFM) as a float32 array (height, width) in metres;
/// NaN = no reading. `depth_scale` is metres per unit of a 16-bit PNG / integer NPY (0.001 = millimetres;
/// the ARC frames use 0.0001).
#[pyfunction]
#[pyo3(signature = (path, depth_scale = 0.001))]
fn load_depth<'py>(py: Python<'py>, path: PathBuf, depth_scale: f64) -> PyResult<Bound<'py, PyAny>> {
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
    remove_floor: Option<f64>,
    floor_seed: u64,
}

/// `roi` as (u0, v0, u1, v1): four non-negative integers, u0 < u1 <= width, v0 < v1 <= height.
fn roi_from_py(roi: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<[usize; 4]> {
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
    let [u0, v0, u1, v1] = out;
    if u0 >= u1 || v0 >= v1 {
        return Err(PyValueError::new_err(format!(
            "roi: ({u0}, {v0}, {u1}, {v1}) is empty (need u0 < u1 and v0 < v1; the end is exclusive)"
        )));
    }
    if u1 > w || v1 > h {
        return Err(PyValueError::new_err(format!("roi: ({u0}, {v0}, {u1}, {v1}) reaches outside the {w}x{h} image")));
    }
    Ok(out)
}

/// A length in metres from keyword `name`: finite and >= 0 (> 0 when `positive`).
fn metres(name: &str, v: f64, positive: bool) -> PyResult<f32> {
    let ok = v.is_finite() && if positive { v > 0.0 } else { v >= 0.0 };
    if !ok {
        let need = if positive { "> 0" } else { ">= 0" };
        return Err(PyValueError::new_err(format!("{name}: must be finite and {need} (metres), got {v}")));
    }
    Ok(v as f32)
}

/// A keyword argument that was given and is not None.
fn present<'a, 'py>(o: Option<&'a Bound<'py, PyAny>>) -> Option<&'a Bound<'py, PyAny>> {
    o.filter(|x| !x.is_none())
}

impl WorkspaceArgs<'_, '_> {
    /// The workspace for a `w` x `h` frame; errors name the Python keyword.
    fn build(&self, w: usize, h: usize) -> PyResult<Workspace> {
        let mask = present(self.mask).map(|m| mask_from_py(m, w, h)).transpose()?;
        let roi = present(self.roi).map(|r| roi_from_py(r, w, h)).transpose()?;
        let min_depth = self.min_depth.map(|d| metres("min_depth", d, false)).transpose()?;
        let max_depth = self.max_depth.map(|d| metres("max_depth", d, false)).transpose()?;
        if let (Some(lo), Some(hi)) = (min_depth, max_depth) {
            if lo > hi {
                return Err(PyValueError::new_err(format!("min_depth: {lo} m is above max_depth {hi} m")));
            }
        }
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
            (Some(t), Some(_)) => metres("background_threshold", t, false)?,
            (None, _) => Workspace::default().background_threshold,
        };
        let floor = self
            .remove_floor
            .map(|t| metres("remove_floor", t, true))
            .transpose()?
            .map(|threshold| FloorRemoval { seed: self.floor_seed, ..FloorRemoval::new(threshold) });
        let ws = Workspace {
            roi,
            mask,
            min_depth,
            max_depth,
            background,
            background_threshold,
            background_holes_are_objects: false,
            floor,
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
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let frame = frame_from_py(depth, intrinsics, &workspace)?;
    let params = hand_params(hand, None, config, overrides)?;
    let top = top.unwrap_or(usize::MAX);
    if top == 0 {
        return Err(PyValueError::new_err("top: must be at least 1"));
    }
    let json = py
        .detach(|| -> grasptune::Result<Value> {
            let objects = frame.workspace.object_mask(&frame.depth, &frame.k)?;
            let v = match &params {
                HandParams::TwoFinger(p) => {
                    let mut g = grasptune::two_finger::detect(&frame.depth, &frame.k, Some(&objects), p)?.grasps;
                    g.truncate(top);
                    serde_json::to_value(g)
                }
                HandParams::Suction(p) => {
                    let mut g = grasptune::suction::detect(&frame.depth, &frame.k, Some(&objects), p)?.grasps;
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
/// behind it (--remove-floor / --seed). Bad values raise ValueError / TypeError naming the keyword.
#[pyfunction]
#[pyo3(signature = (depth, intrinsics, config=None, mask=None, *, roi=None, min_depth=None, max_depth=None, background=None, background_threshold=None, remove_floor=None, floor_seed=0, top=None, **overrides))]
#[allow(clippy::too_many_arguments)]
fn detect_two_finger<'py>(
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
    remove_floor: Option<f64>,
    floor_seed: u64,
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let ws =
        WorkspaceArgs { mask, roi, min_depth, max_depth, background, background_threshold, remove_floor, floor_seed };
    detect_any(py, Hand::TwoFinger, depth, intrinsics, config, ws, top, overrides)
}

/// Suction grasps in one depth frame, best first, as a list of dicts with the JSON contract's fields
/// (rank, u, v, position [m], score, approach [unit vector, camera frame], region, area [m^2], ...).
/// Arguments as for `detect_two_finger`; overrides are keys of the [suction] table, e.g. cup_radius=0.01.
#[pyfunction]
#[pyo3(signature = (depth, intrinsics, config=None, mask=None, *, roi=None, min_depth=None, max_depth=None, background=None, background_threshold=None, remove_floor=None, floor_seed=0, top=None, **overrides))]
#[allow(clippy::too_many_arguments)]
fn detect_suction<'py>(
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
    remove_floor: Option<f64>,
    floor_seed: u64,
    top: Option<usize>,
    overrides: Option<&Bound<'py, PyDict>>,
) -> PyResult<Bound<'py, PyAny>> {
    let ws =
        WorkspaceArgs { mask, roi, min_depth, max_depth, background, background_threshold, remove_floor, floor_seed };
    detect_any(py, Hand::Suction, depth, intrinsics, config, ws, top, overrides)
}

fn space_of<'py, P: Tunable + Serialize>(py: Python<'py>) -> PyResult<Bound<'py, PyList>> {
    let defaults = P::default();
    let out = PyList::empty(py);
    for spec in P::search_space() {
        let d = PyDict::new(py);
        d.set_item("name", spec.name)?;
        let (ty, low, high, log, choices): (&str, Option<f64>, Option<f64>, bool, Option<Vec<&str>>) = match &spec.kind
        {
            ParamKind::Float { low, high, log } => ("float", Some(*low), Some(*high), *log, None),
            ParamKind::Int { low, high } => ("int", Some(*low as f64), Some(*high as f64), false, None),
            ParamKind::Categorical { choices } => ("categorical", None, None, false, Some(choices.clone())),
        };
        d.set_item("type", ty)?;
        match &spec.kind {
            ParamKind::Int { low, high } => {
                d.set_item("low", *low)?;
                d.set_item("high", *high)?;
            }
            _ => {
                d.set_item("low", low)?;
                d.set_item("high", high)?;
            }
        }
        d.set_item("log", log)?;
        d.set_item("choices", choices)?;
        let default = match defaults.get(spec.name).map_err(lib_err)? {
            grasptune::params::ParamValue::Num(x) if ty == "int" => (x.round() as i64).into_pyobject(py)?.into_any(),
            grasptune::params::ParamValue::Num(x) => PyFloat::new(py, x).into_any(),
            grasptune::params::ParamValue::Cat(s) => PyString::new(py, &s).into_any(),
        };
        d.set_item("default", default)?;
        d.set_item("unit", spec.unit)?;
        d.set_item("doc", spec.doc)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The parameters a tuner may search for `hand` ("two-finger" or "suction"): a list of dicts
/// {name, type ("float"|"int"|"categorical"), low, high, log, choices, default, unit, doc}.
#[pyfunction]
fn search_space<'py>(py: Python<'py>, hand: &str) -> PyResult<Bound<'py, PyList>> {
    match parse_hand(hand)? {
        Hand::TwoFinger => space_of::<TwoFingerParams>(py),
        Hand::Suction => space_of::<SuctionParams>(py),
    }
}

/// Every key of the hand's parameter table with its value (the defaults, or those of a TOML config),
/// the hardware keys of its `hand` sub-table among them under their plain names (`cup_radius`,
/// `finger_width`: the names the keyword overrides take), so that `detect_suction(depth, k,
/// **default_params("suction"))` is the defaults.
#[pyfunction]
#[pyo3(signature = (hand, config=None))]
fn default_params<'py>(py: Python<'py>, hand: &str, config: Option<PathBuf>) -> PyResult<Bound<'py, PyAny>> {
    let table = match hand_params(parse_hand(hand)?, None, config, None)? {
        HandParams::TwoFinger(p) => serde_json::to_value(&p),
        HandParams::Suction(p) => serde_json::to_value(&p),
    };
    let mut table = table.map_err(|e| PyValueError::new_err(e.to_string()))?;
    if let Value::Object(map) = &mut table {
        if let Some(Value::Object(hand)) = map.remove("hand") {
            map.extend(hand);
        }
    }
    to_py(py, &table)
}

/// The built-in synthetic object types and the hand each is picked with: {name: hand}.
#[pyfunction]
fn object_types<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for k in ObjectKind::ALL {
        d.set_item(k.name(), k.hand().to_string())?;
    }
    Ok(d)
}

/// Writes `scenes` simulated bins of `object` into the new folder `out` (the dataset format of
/// `grasptune synth`; `objects` per pile, default the type's typical pile size) and returns the
/// opened `Dataset`.
#[pyfunction]
#[pyo3(signature = (object, scenes, out, seed = 0, objects = None))]
fn synth(
    py: Python<'_>,
    object: &str,
    scenes: usize,
    out: PathBuf,
    seed: u64,
    objects: Option<usize>,
) -> PyResult<PyDataset> {
    let kind = parse_kind(object)?;
    let n = objects.unwrap_or_else(|| grasptune::sim::objects::default_pile_size(kind));
    let ds = py.detach(|| dataset::synth(kind, scenes, n, seed, &out, None)).map_err(lib_err)?;
    Ok(PyDataset { inner: Arc::new(ds) })
}

/// A dataset folder (see docs/formats.md). `len(ds)` scenes; `ds[i]` is a dict {name, depth
/// (float32 array, metres), intrinsics (dict), instances (uint16 array or None), clean_depth (array or
/// None)}.
#[pyclass(name = "Dataset", module = "grasptune", frozen)]
struct PyDataset {
    inner: Arc<Dataset>,
}

#[pymethods]
impl PyDataset {
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let ds = py.detach(|| Dataset::open(&path)).map_err(lib_err)?;
        Ok(PyDataset { inner: Arc::new(ds) })
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __getitem__<'py>(&self, py: Python<'py>, index: isize) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len() as isize;
        let i = if index < 0 { index + n } else { index };
        if i < 0 || i >= n {
            return Err(PyIndexError::new_err(format!("scene index {index} out of range for {n} scenes")));
        }
        let ds = self.inner.clone();
        let s = py.detach(move || ds.load_scene(i as usize)).map_err(lib_err)?;
        let d = PyDict::new(py);
        d.set_item("name", &s.name)?;
        d.set_item("depth", image_to_py(py, s.depth.data(), s.depth.width(), s.depth.height())?)?;
        d.set_item("intrinsics", intrinsics_to_py(py, &s.intrinsics)?)?;
        match &s.truth.instances {
            Some(m) => d.set_item("instances", image_to_py(py, &m.ids, m.width, m.height)?)?,
            None => d.set_item("instances", py.None())?,
        }
        match &s.truth.clean_depth {
            Some(c) => d.set_item("clean_depth", image_to_py(py, c.data(), c.width(), c.height())?)?,
            None => d.set_item("clean_depth", py.None())?,
        }
        Ok(d)
    }

    /// The dataset folder.
    #[getter]
    fn path(&self) -> PathBuf {
        self.inner.root.clone()
    }

    /// The scene names, in order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.scenes.iter().map(|s| s.name.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!("Dataset({:?}, {} scenes)", self.inner.root.display().to_string(), self.inner.len())
    }
}

/// Scenes built once and scored many times: what an external optimiser (Optuna ...) calls in its
/// objective. `source` is a dataset folder or a built-in object type name (then `n_scenes` piles of
/// `objects` objects made in memory from `scene_seed`, exactly as `grasptune eval --object` makes
/// them). `hand` defaults to the type's / dataset's hand. `seed` seeds the judge's noise and the
/// robot's placement error; `objective` is "top1" or "clearing" (bin-clearing episodes, slower);
/// `perfect_robot=True` executes every grasp exactly where it was planned. Parameters are applied over the defaults
/// of the scenes' object type, whose cell carries its own suction cup (`cup_radius`: 15 mm for soap
/// bottles, 7.5 mm for hinges and flat cables, else 10 mm); the judge lifts with the config's cup.
#[pyclass(name = "Evaluator", module = "grasptune", frozen)]
struct PyEvaluator {
    scenes: Arc<Vec<EvalScene>>,
    /// The scenes' object type, when known: its defaults (the cup) are the base of every config.
    kind: Option<ObjectKind>,
    hand: Hand,
    options: EvalOptions,
    source: String,
}

impl PyEvaluator {
    fn params(&self, params: Option<&Bound<'_, PyDict>>, config: Option<PathBuf>) -> PyResult<HandParams> {
        hand_params(self.hand, self.kind, config, params)
    }

    fn indices(&self, scenes: Option<Vec<usize>>) -> PyResult<Vec<usize>> {
        let n = self.scenes.len();
        let idx = scenes.unwrap_or_else(|| (0..n).collect());
        if let Some(bad) = idx.iter().find(|&&i| i >= n) {
            return Err(PyIndexError::new_err(format!("scene index {bad} out of range for {n} scenes")));
        }
        Ok(idx)
    }
}

#[pymethods]
impl PyEvaluator {
    #[new]
    #[pyo3(signature = (source, hand=None, *, n_scenes=40, scene_seed=0, objects=None, seed=0, objective="top1", perfect_robot=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        source: &str,
        hand: Option<&str>,
        n_scenes: usize,
        scene_seed: u64,
        objects: Option<usize>,
        seed: u64,
        objective: &str,
        perfect_robot: bool,
    ) -> PyResult<Self> {
        let objective = match objective {
            "top1" => Objective::Top1,
            "clearing" => Objective::Clearing,
            other => return Err(PyValueError::new_err(format!("objective: expected top1 or clearing, got `{other}`"))),
        };
        let src = match source.parse::<ObjectKind>() {
            Ok(kind) => SceneSource::Synthetic { kind, scenes: n_scenes, objects, seed: scene_seed },
            Err(e) => {
                let p = PathBuf::from(source);
                if !p.is_dir() {
                    return Err(PyValueError::new_err(format!(
                        "`{source}` is neither a dataset folder nor an object type: {e}"
                    )));
                }
                SceneSource::Dataset(p)
            }
        };
        let robot = if perfect_robot { RobotError::perfect() } else { RobotError::default() };
        let options = EvalOptions { objective, seed, robot, ..EvalOptions::default() };
        options.validate().map_err(lib_err)?;
        let hand = hand.map(parse_hand).transpose()?;
        let set = py.detach(|| build_scenes(&src, &options, &|_| {})).map_err(lib_err)?;
        Ok(PyEvaluator {
            kind: set.kind,
            scenes: Arc::new(set.scenes),
            hand: hand.unwrap_or(set.hand),
            options,
            source: src.describe(),
        })
    }

    fn __len__(&self) -> usize {
        self.scenes.len()
    }

    /// The hand being evaluated.
    #[getter]
    fn hand(&self) -> String {
        self.hand.to_string()
    }

    /// The scene names, in order.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.scenes.iter().map(|s| s.name.clone()).collect()
    }

    fn __repr__(&self) -> String {
        format!("Evaluator({}, hand={}, {} scenes)", self.source, self.hand, self.scenes.len())
    }

    /// Scores `params` (dict of the hand's table keys over the defaults / `config`) on the scenes
    /// `scenes` (indices; None = all): {score, top1_success, top1_tries, clearing_success, failures,
    /// ms_per_frame, no_grasp_frames, per_scene=[{name, score, ...}]}. Deterministic.
    #[pyo3(signature = (params=None, scenes=None, config=None, parallel=true))]
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        params: Option<&Bound<'py, PyDict>>,
        scenes: Option<Vec<usize>>,
        config: Option<PathBuf>,
        parallel: bool,
    ) -> PyResult<Bound<'py, PyAny>> {
        let p = self.params(params, config)?;
        let idx = self.indices(scenes)?;
        let all = self.scenes.clone();
        let options = self.options.clone();
        let metrics = py
            .detach(move || {
                if idx.len() == all.len() && idx.iter().enumerate().all(|(a, &b)| a == b) {
                    evaluate(&all, &p, &options, parallel)
                } else {
                    let subset: Vec<EvalScene> = idx.iter().map(|&i| all[i].clone()).collect();
                    evaluate(&subset, &p, &options, parallel)
                }
            })
            .map_err(lib_err)?;
        to_py(py, &metrics)
    }

    /// Scores `params` on scene `index` alone: {name, score, counted, tries, successes, ...}. For
    /// per-scene pruning (report the running mean, ask the pruner).
    #[pyo3(signature = (index, params=None, config=None))]
    fn evaluate_scene<'py>(
        &self,
        py: Python<'py>,
        index: usize,
        params: Option<&Bound<'py, PyDict>>,
        config: Option<PathBuf>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let p = self.params(params, config)?;
        let i = self.indices(Some(vec![index]))?[0];
        let all = self.scenes.clone();
        let options = self.options.clone();
        let r = py.detach(move || evaluate_scene(&all[i], &p, &options)).map_err(lib_err)?;
        to_py(py, &r)
    }

    /// Runs the built-in tuner's study (a sampler of `grasptune tune --sampler`, with racing) on these
    /// scenes, over the hand's whole search space from the defaults, without files, split or export:
    /// for comparing tuners on exactly the same evaluator and scenes.
    ///
    /// The budget: `max_scene_evals` scene evaluations and/or `trials` trials (at least one; the trial
    /// that crosses the scene limit is finished, so the total may exceed it by under one trial's
    /// scenes). `scenes`: indices to tune on, in evaluation order (None = all). A trial's value is
    /// the mean per-scene score over them, a scene that cannot be scored counting 0, as in `tune`.
    /// `seed` seeds the sampler and the racing; `jobs` trials run at once. `progress(done, total,
    /// best)` as for `tune` (`total` = `trials`, or None). `warm_start`: trial 0 is the default
    /// config (as in `tune`); False lets the sampler choose it too.
    ///
    /// Returns {sampler, seed, racing, scene_evals, best: {id, value, params} | None, trials: [{id,
    /// state ("complete"|"pruned"|"failed"), value, scenes_evaluated, scene_evals (cumulative, in
    /// trial order: exact with jobs=1), seconds, params}]}.
    ///
    /// `storage="postgresql://USER@HOST:PORT/DB"` and `study="NAME"`: this call is one worker of a
    /// study shared with other processes (`grasptune tune --storage`, more `Evaluator.tune` calls,
    /// Optuna workers) in Optuna's schema; it returns when the study's budget is spent and every
    /// trial is finished, with the whole study's trials (see docs/distributed.md).
    #[pyo3(signature = (sampler="default", *, max_scene_evals=None, trials=None, scenes=None, seed=0, racing=true, jobs=1, warm_start=true, progress=None, storage=None, study=None))]
    #[allow(clippy::too_many_arguments)]
    fn tune<'py>(
        &self,
        py: Python<'py>,
        sampler: &str,
        max_scene_evals: Option<u64>,
        trials: Option<usize>,
        scenes: Option<Vec<usize>>,
        seed: u64,
        racing: bool,
        jobs: usize,
        warm_start: bool,
        progress: Option<&Bound<'py, PyAny>>,
        storage: Option<String>,
        study: Option<String>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let cb = PyProgress::new(progress)?;
        let shared = match (storage, study) {
            (None, None) => None,
            (Some(url), Some(name)) => {
                let s = SharedStudy::new(&url, &name);
                s.validate().map_err(|e| PyValueError::new_err(e.to_string()))?;
                Some(s)
            }
            _ => return Err(PyValueError::new_err("give storage=URL and study=NAME together")),
        };
        if max_scene_evals.is_none() && trials.is_none() {
            return Err(PyValueError::new_err("give a budget: max_scene_evals=N and/or trials=N"));
        }
        if max_scene_evals == Some(0) {
            return Err(PyValueError::new_err("max_scene_evals: must be at least 1"));
        }
        if let Some(t) = trials.filter(|t| !(1..=100_000).contains(t)) {
            return Err(PyValueError::new_err(format!("trials: must be in 1..=100000, got {t}")));
        }
        if !(1..=256).contains(&jobs) {
            return Err(PyValueError::new_err(format!("jobs: must be in 1..=256, got {jobs}")));
        }
        let sampler_box = sampler_by_name(sampler).map_err(|e| PyValueError::new_err(format!("sampler: {e}")))?;
        let idx = self.indices(scenes)?;
        if idx.is_empty() {
            return Err(PyValueError::new_err("scenes: no scenes to tune on"));
        }
        let mut budget = Budget { max_trials: trials, max_scene_evals: None };
        if let Some(n) = max_scene_evals {
            budget = budget.with_max_scene_evals(n);
        }
        let run = StudyRun {
            scenes: &self.scenes,
            idx: &idx,
            eval: &self.options,
            seed,
            racing,
            warm_start,
            jobs,
            budget,
            progress: cb.clone(),
            total: trials,
            shared,
            kind: self.kind,
        };
        let hand = self.hand;
        let done = py.detach(move || match hand {
            Hand::TwoFinger => run.run(sampler_box, Config::for_object(self.kind).two_finger, HandParams::TwoFinger),
            Hand::Suction => run.run(sampler_box, Config::for_object(self.kind).suction, HandParams::Suction),
        });
        let (space_trials, scene_evals) = cb.finish(done)?;
        let out = PyDict::new(py);
        out.set_item("sampler", sampler)?;
        out.set_item("seed", seed)?;
        out.set_item("racing", racing)?;
        out.set_item("scene_evals", scene_evals)?;
        let list = PyList::empty(py);
        let mut cumulative = 0u64;
        let mut best: Option<&FinishedTrial> = None;
        for t in &space_trials {
            cumulative += t.outcome.scenes_evaluated();
            let d = PyDict::new(py);
            d.set_item("id", t.id)?;
            d.set_item("state", t.state().as_str())?;
            d.set_item("value", t.value())?;
            d.set_item("scenes_evaluated", t.outcome.scenes_evaluated())?;
            d.set_item("scene_evals", cumulative)?;
            d.set_item("seconds", t.outcome.seconds())?;
            d.set_item("params", params_to_py(py, &t.params)?)?;
            list.append(d)?;
            if t.state() == TrialState::Complete && best.is_none_or(|b| t.value() > b.value()) {
                best = Some(t);
            }
        }
        match best {
            Some(b) => {
                let d = PyDict::new(py);
                d.set_item("id", b.id)?;
                d.set_item("value", b.value())?;
                d.set_item("params", params_to_py(py, &b.params)?)?;
                out.set_item("best", d)?;
            }
            None => out.set_item("best", py.None())?,
        }
        out.set_item("trials", list)?;
        Ok(out.into_any())
    }
}

/// Tuner params as a Python dict {name: int | float | str}.
fn params_to_py<'py>(py: Python<'py>, params: &Params) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for (name, v) in params.iter() {
        match v {
            TunerValue::Int(i) => d.set_item(name, *i)?,
            TunerValue::Float(x) => d.set_item(name, *x)?,
            TunerValue::Cat(c) => d.set_item(name, c)?,
        }
    }
    Ok(d)
}

/// The scene objective of `Evaluator.tune`: the same per-scene value as `grasptune tune`'s (an
/// unrunnable parameter combination or an unscorable scene counts 0).
struct EvaluatorObjective<'a, P> {
    scenes: &'a [EvalScene],
    base: P,
    wrap: fn(P) -> HandParams,
    eval: &'a EvalOptions,
}

impl<P: Tunable + Sync> SceneObjective for EvaluatorObjective<'_, P> {
    fn n_scenes(&self) -> usize {
        self.scenes.len()
    }

    fn evaluate_scene(&self, params: &Params, scene: usize) -> f64 {
        let Ok(p) = apply(&self.base, params) else { return 0.0 };
        let hp = (self.wrap)(p);
        if hp.validate().is_err() {
            return 0.0;
        }
        match evaluate_scene(&self.scenes[scene], &hp, self.eval) {
            Ok(r) if r.counted => r.score,
            _ => 0.0,
        }
    }
}

/// Forwards finished trials to a [`PyProgress`]; its `Break` stops the study.
struct PyProgressObserver {
    progress: Arc<PyProgress>,
    total: Option<usize>,
}

impl Observer for PyProgressObserver {
    fn on_trial(&mut self, view: &StudyView<'_>, _: &FinishedTrial) -> grasptune_tuner::Result<()> {
        let best = view.best.and_then(FinishedTrial::value);
        match self.progress.trial(view.trials.len(), self.total, best) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(TunerError::Stopped { by: "the progress callback".into() }),
        }
    }
}

/// One `Evaluator.tune` study, run with the GIL released.
struct StudyRun<'a> {
    scenes: &'a [EvalScene],
    idx: &'a [usize],
    eval: &'a EvalOptions,
    seed: u64,
    racing: bool,
    warm_start: bool,
    jobs: usize,
    budget: Budget,
    progress: Arc<PyProgress>,
    total: Option<usize>,
    /// A study shared with other workers, if any.
    shared: Option<SharedStudy>,
    kind: Option<ObjectKind>,
}

impl StudyRun<'_> {
    fn run<P: Tunable + Sync + Send + 'static>(
        &self,
        sampler: Box<dyn grasptune_tuner::Sampler>,
        base: P,
        wrap: fn(P) -> HandParams,
    ) -> PyResult<(Vec<FinishedTrial>, u64)> {
        let space = tuner_space::<P>(&[]).map_err(lib_err)?;
        let mut study = Study::new(space)
            .with_direction(Direction::Maximize)
            .with_seed(self.seed)
            .with_sampler(sampler)
            .with_observer(Box::new(PyProgressObserver { progress: self.progress.clone(), total: self.total }));
        let tuner_err = |e: TunerError| GrasptuneError::new_err(format!("tuner: {e}"));
        if self.warm_start {
            let default = as_tuner_params(&base).map_err(lib_err)?;
            study = study.with_enqueued(&default).map_err(tuner_err)?;
        }
        let objective = EvaluatorObjective { scenes: self.scenes, base, wrap, eval: self.eval };
        let racing = if self.racing { RacingConfig::new() } else { RacingConfig::disabled() };
        let done = match &self.shared {
            None => study.optimize_racing(&objective, self.idx, &racing, self.budget, self.jobs),
            Some(shared) => {
                // What the scores depend on: joining workers must evaluate the same scenes the same way.
                let run = serde_json::json!({
                    "evaluator": {
                        "object": self.kind.map(ObjectKind::name),
                        "scenes": self.idx.iter().map(|&i| self.scenes[i].name.clone()).collect::<Vec<_>>(),
                        "eval": serde_json::to_value(self.eval).map_err(|e| GrasptuneError::new_err(e.to_string()))?,
                    },
                    "racing": self.racing,
                });
                let mut storage = shared.open(study.space(), run).map_err(lib_err)?;
                study.attach_shared(storage.as_mut(), true).map_err(|e| GrasptuneError::new_err(e.to_string()))?;
                study
                    .optimize_racing_shared(
                        storage.as_mut(),
                        &objective,
                        self.idx,
                        &racing,
                        self.budget,
                        self.jobs,
                        shared.poll(),
                    )
                    .map(|_| ())
                    .map_err(|e| match e {
                        TunerError::Stopped { .. } => e,
                        other => TunerError::Storage { reason: other.to_string() },
                    })
            }
        };
        match done {
            // The progress callback's exception is raised by the caller.
            Ok(()) | Err(TunerError::Stopped { .. }) => {}
            Err(TunerError::Storage { reason }) => return Err(GrasptuneError::new_err(reason)),
            Err(e) => return Err(tuner_err(e)),
        }
        let evals = study.scene_evals();
        Ok((study.trials().to_vec(), evals))
    }
}

// ---------------------------------------------------------------------------------------------------
// Tuning

/// A Python progress callback `progress(done, total, best)` of a tuning run.
///
/// It is called after every finished trial with the GIL re-acquired, on the thread that called
/// `tune` (the study's thread). Its first exception, or a pending signal such as Ctrl-C (checked at
/// every trial, callback or not), is kept and stops the run; [`PyProgress::finish`] re-raises it.
struct PyProgress {
    callback: Option<Py<PyAny>>,
    error: Mutex<Option<PyErr>>,
}

impl PyProgress {
    fn new(callback: Option<&Bound<'_, PyAny>>) -> PyResult<Arc<Self>> {
        let callback = callback.filter(|c| !c.is_none());
        if let Some(c) = callback {
            if !c.is_callable() {
                return Err(PyTypeError::new_err(format!(
                    "progress: expected a callable progress(done, total, best), got {}",
                    c.get_type().name()?
                )));
            }
        }
        Ok(Arc::new(PyProgress { callback: callback.map(|c| c.clone().unbind()), error: Mutex::new(None) }))
    }

    fn failed(&self) -> bool {
        self.error.lock().expect("progress lock").is_some()
    }

    /// One finished trial: signals, then the callback. `Break` once anything raised.
    fn trial(&self, done: usize, total: Option<usize>, best: Option<f64>) -> ControlFlow<()> {
        if self.failed() {
            return ControlFlow::Break(());
        }
        let r = Python::attach(|py| {
            py.check_signals()?;
            match &self.callback {
                Some(cb) => cb.call1(py, (done, total, best)).map(drop),
                None => Ok(()),
            }
        });
        match r {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                *self.error.lock().expect("progress lock") = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// Between phases: only signals.
    fn poll(&self) -> ControlFlow<()> {
        if self.failed() {
            return ControlFlow::Break(());
        }
        match Python::attach(|py| py.check_signals()) {
            Ok(()) => ControlFlow::Continue(()),
            Err(e) => {
                *self.error.lock().expect("progress lock") = Some(e);
                ControlFlow::Break(())
            }
        }
    }

    /// The run's result, or the exception that stopped it.
    fn finish<T>(&self, r: PyResult<T>) -> PyResult<T> {
        match self.error.lock().expect("progress lock").take() {
            Some(e) => Err(e),
            None => r,
        }
    }
}

/// Runs the built-in tuner exactly as `grasptune tune` does (racing, train/selection/test split,
/// journal, exported config, CSVs and plots in `out`) and returns the summary dict (default vs tuned
/// scores on tuning and test scenes, trials, pruned, scene evaluations, config path ...).
///
/// progress: optional `progress(done, total, best)`, called after every finished trial with the
/// GIL held: `done` trials finished (resumed ones included, never decreasing), `total` the trial
/// budget (the run ends sooner when max_scene_evals is reached), `best` the best complete trial's
/// mean score on the tuning scenes so far (None before the first). An exception it raises stops the
/// run after that trial and propagates from `tune`; so does Ctrl-C (KeyboardInterrupt), callback or
/// not. The finished trials stay in the journal: `resume=True` continues the run. `warm_start`:
/// trial 0 is the default config (False: the sampler chooses it, as `--no-warm-start`).
#[pyfunction]
#[pyo3(signature = (object=None, hand=None, *, dataset=None, trials=40, sampler="default", seed=0, out=PathBuf::from("reports/tune"), jobs=2, n_scenes=40, scene_seed=0, objects=None, resume=false, racing=true, warm_start=true, test_fraction=0.25, max_scene_evals=None, max_ms_per_frame=None, progress=None))]
#[allow(clippy::too_many_arguments)]
fn tune<'py>(
    py: Python<'py>,
    object: Option<&str>,
    hand: Option<&str>,
    dataset: Option<PathBuf>,
    trials: usize,
    sampler: &str,
    seed: u64,
    out: PathBuf,
    jobs: usize,
    n_scenes: usize,
    scene_seed: u64,
    objects: Option<usize>,
    resume: bool,
    racing: bool,
    warm_start: bool,
    test_fraction: f64,
    max_scene_evals: Option<u64>,
    max_ms_per_frame: Option<f64>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let cb = PyProgress::new(progress)?;
    let kind = object.map(parse_kind).transpose()?;
    let source = match (dataset, kind) {
        (Some(_), Some(_)) => return Err(PyValueError::new_err("give either object or dataset, not both")),
        (Some(dir), None) => SceneSource::Dataset(dir),
        (None, Some(kind)) => SceneSource::Synthetic { kind, scenes: n_scenes, objects, seed: scene_seed },
        (None, None) => return Err(PyValueError::new_err("give object=TYPE or dataset=DIR")),
    };
    let hand = hand.map(parse_hand).transpose()?.or(kind.map(ObjectKind::hand));
    let opts = TuneOptions {
        source,
        hand,
        trials,
        max_scene_evals,
        sampler: sampler.to_string(),
        jobs,
        seed,
        out,
        resume,
        racing,
        warm_start,
        max_ms_per_frame,
        test_fraction,
        eval: EvalOptions { seed, ..EvalOptions::default() },
        clearing_report: false,
        base_config: None,
        clearing_piles: CLEARING_PILES,
        storage: None,
    };
    let progress: ProgressFn = {
        let cb = cb.clone();
        Arc::new(move |p: TuneProgress| match p {
            TuneProgress::Trials { done, total, best } => cb.trial(done, Some(total), best),
            // Scene events come from worker threads, where signals cannot be checked.
            TuneProgress::Scenes { .. } if cb.failed() => ControlFlow::Break(()),
            TuneProgress::Scenes { .. } => ControlFlow::Continue(()),
            TuneProgress::Reporting => cb.poll(),
        })
    };
    let summary = cb.finish(py.detach(|| run_tune(&opts, progress)).map_err(lib_err))?;
    to_py(py, &summary)
}

/// The extension module; the public API is the `grasptune` package that re-exports it.
#[pymodule]
fn _grasptune(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GrasptuneError", m.py().get_type::<GrasptuneError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SAMPLERS", grasptune_tuner::SAMPLER_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(load_depth, m)?)?;
    m.add_function(wrap_pyfunction!(detect_two_finger, m)?)?;
    m.add_function(wrap_pyfunction!(detect_suction, m)?)?;
    m.add_function(wrap_pyfunction!(search_space, m)?)?;
    m.add_function(wrap_pyfunction!(default_params, m)?)?;
    m.add_function(wrap_pyfunction!(object_types, m)?)?;
    m.add_function(wrap_pyfunction!(synth, m)?)?;
    m.add_function(wrap_pyfunction!(tune, m)?)?;
    m.add_class::<PyDataset>()?;
    m.add_class::<PyEvaluator>()?;
    Ok(())
}
