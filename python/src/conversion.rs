//! Values crossing between Python and the library: the library's errors as `GrasptuneError`,
//! serde values as Python objects (the JSON contract's field names), and frames as numpy arrays
//! (depth in metres, masks, intrinsics).

use grasptune::depth::{DepthMap, Intrinsics, Mask};
use grasptune::Error;
use numpy::{PyArray1, PyArrayLike2, PyArrayMethods, PyReadonlyArray2};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyList, PyString};
use serde::Serialize;
use serde_json::Value;

pyo3::create_exception!(
    _grasptune,
    GrasptuneError,
    PyValueError,
    "An error reported by the grasptune library (bad file, bad parameter, size mismatch ...)."
);

/// The library's one-line message as a Python `GrasptuneError` (a `ValueError`), each parameter it
/// names by the keyword that sets it ([`keyword`]).
pub(crate) fn lib_err(e: Error) -> PyErr {
    GrasptuneError::new_err(e.rename_parameters(keyword).to_string())
}

/// The one map from the library's field names to this module's keywords (`workspace.roi` ->
/// `roi`), so that a message names what the user typed; `None` keeps the library's name (config
/// keys such as `suction.cup_radius`, `intrinsics.fx` of an intrinsics dict, and the fields no
/// keyword sets, such as `tune.clearing_piles`).
fn keyword(name: &str) -> Option<String> {
    let kw = match name {
        "read.depth_scale" => "depth_scale",
        "workspace.roi" => "roi",
        "workspace.mask" => "mask",
        "workspace.min_depth" => "min_depth",
        "workspace.max_depth" => "max_depth",
        "workspace.background" => "background",
        "workspace.background_threshold" => "background_threshold",
        "floor.threshold" => "remove_floor",
        "floor.seed" => "floor_seed",
        "workspace.bin" => "bin",
        "workspace.bin_margin" => "bin_margin",
        "synth.object" => "object",
        "synth.part" => "part",
        "synth.scenes" => "scenes",
        "synth.objects" => "objects",
        "synth.out" => "out",
        "scene_source.scenes" => "n_scenes",
        "scene_source.objects" => "objects",
        "tune.trials" => "trials",
        "tune.jobs" => "jobs",
        "tune.sampler" => "sampler",
        "tune.test_fraction" => "test_fraction",
        "tune.max_ms_per_frame" => "max_ms_per_frame",
        "tune.storage" => "storage",
        "tune.study" => "study",
        "tune.resume" => "resume",
        "tune.out" => "out",
        "tune.part" => "part",
        _ => return None,
    };
    Some(kw.to_string())
}

// ---------------------------------------------------------------------------------------------------
// JSON <-> Python

/// A serde value as Python objects (dict / list / float / int / str / bool / None).
pub(crate) fn json_to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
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
pub(crate) fn to_py<'py, T: Serialize>(py: Python<'py>, value: &T) -> PyResult<Bound<'py, PyAny>> {
    let v = serde_json::to_value(value).map_err(|e| PyValueError::new_err(format!("cannot convert result: {e}")))?;
    json_to_py(py, &v)
}

// ---------------------------------------------------------------------------------------------------
// Frames

/// hold sensor units, and silently reading millimetres as metres would be a 1000x error.
pub(crate) fn depth_from_py(depth: &Bound<'_, PyAny>) -> PyResult<DepthMap> {
    depth_arg(depth, "depth")
}

/// [`depth_from_py`] for the argument `name` (named in the errors).
pub(crate) fn depth_arg(depth: &Bound<'_, PyAny>, name: &str) -> PyResult<DepthMap> {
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
pub(crate) fn mask_from_py(mask: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<Mask> {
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
pub(crate) fn field<'py>(obj: &Bound<'py, PyAny>, name: &str) -> PyResult<Option<Bound<'py, PyAny>>> {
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
pub(crate) fn intrinsics_from_py(obj: &Bound<'_, PyAny>, w: usize, h: usize) -> PyResult<Intrinsics> {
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
pub(crate) fn intrinsics_to_py<'py>(py: Python<'py>, k: &Intrinsics) -> PyResult<Bound<'py, PyDict>> {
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
pub(crate) fn image_to_py<'py, T: numpy::Element + Copy>(
    py: Python<'py>,
    data: &[T],
    w: usize,
    h: usize,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_slice(py, data).reshape([h, w])?.into_any())
}
