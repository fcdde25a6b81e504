//! Parameters from Python: hand and object-type names, `{key: value}` overrides applied by the
//! library's [`Config::with_overrides`] (unknown keys and bad values named `table.key`), and the
//! search space and defaults of a hand's table.

use std::path::PathBuf;

use grasptune::config::{CellHands, Config};
use grasptune::objective::HandParams;
use grasptune::params::{ParamKind, ParamValue};
use grasptune::sim::{Hand, ObjectKind};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::conversion::{lib_err, to_py};

pub(crate) fn parse_hand(name: &str) -> PyResult<Hand> {
    name.parse::<Hand>().map_err(|e| PyValueError::new_err(e.to_string()))
}

pub(crate) fn parse_kind(name: &str) -> PyResult<ObjectKind> {
    name.parse::<ObjectKind>().map_err(|e| PyValueError::new_err(e.to_string()))
}

/// A Python value (bool, int, float, str, list/tuple of those) as the TOML value a config file
/// would hold; `what` names it.
fn py_to_toml(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<toml::Value> {
    if obj.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(obj.extract()?));
    }
    if obj.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(obj.extract::<i64>()?));
    }
    if obj.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(obj.extract()?));
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let items: Vec<Bound<'_, PyAny>> = obj.try_iter()?.collect::<PyResult<_>>()?;
        return items.iter().map(|x| py_to_toml(x, what)).collect::<PyResult<Vec<_>>>().map(toml::Value::Array);
    }
    // numpy scalars and anything else float-like.
    if !obj.is_none() {
        if let Ok(x) = obj.extract::<f64>() {
            return Ok(toml::Value::Float(x));
        }
    }
    Err(PyTypeError::new_err(format!("{what}: unsupported value {}", obj.repr()?)))
}

/// `{key: value}` keyword overrides as the (key, value) pairs of [`Config::with_overrides`].
fn overrides_of(hand: Hand, overrides: Option<&Bound<'_, PyDict>>) -> PyResult<Vec<(String, toml::Value)>> {
    let Some(d) = overrides else { return Ok(Vec::new()) };
    let table = HandParams::of(&Config::default(), hand).table();
    d.iter()
        .map(|(k, v)| {
            let key: String = k.extract().map_err(|_| PyTypeError::new_err("parameter names must be strings"))?;
            let value = py_to_toml(&v, &format!("{table}.{key}"))?;
            Ok((key, value))
        })
        .collect()
}

/// The parameters of `hand`: `config` (a TOML path, or None) read over the defaults for scenes of
/// `kind` in a cell with `hands`, with the keyword `overrides` applied.
pub(crate) fn hand_params(
    hand: Hand,
    kind: Option<ObjectKind>,
    hands: &CellHands,
    config: Option<PathBuf>,
    overrides: Option<&Bound<'_, PyDict>>,
) -> PyResult<HandParams> {
    let c = Config::load_in_cell(config.as_deref(), kind, hands).map_err(lib_err)?;
    let c = c.with_overrides(hand, &overrides_of(hand, overrides)?).map_err(lib_err)?;
    Ok(HandParams::of(&c, hand))
}

/// The parameters a tuner may search for `hand` ("two-finger" or "suction"): a list of dicts
/// {name, type ("float"|"int"|"categorical"), low, high, log, choices, default, unit, doc}.
#[pyfunction]
pub(crate) fn search_space<'py>(py: Python<'py>, hand: &str) -> PyResult<Bound<'py, PyList>> {
    let defaults = HandParams::of(&Config::default(), parse_hand(hand)?);
    let out = PyList::empty(py);
    for spec in defaults.search_space() {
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
            ParamValue::Num(x) if ty == "int" => (x.round() as i64).into_pyobject(py)?.into_any(),
            ParamValue::Num(x) => PyFloat::new(py, x).into_any(),
            ParamValue::Cat(s) => PyString::new(py, &s).into_any(),
        };
        d.set_item("default", default)?;
        d.set_item("unit", spec.unit)?;
        d.set_item("doc", spec.doc)?;
        out.append(d)?;
    }
    Ok(out)
}

/// Every key of the hand's parameter table with its value (the defaults, or those of a TOML config),
/// the hardware keys of its `hand` sub-table among them under their plain names (`cup_radius`,
/// `finger_width`: the names the keyword overrides take), so that `detect_suction(depth, k,
/// **default_params("suction"))` is the defaults.
#[pyfunction]
#[pyo3(signature = (hand, config=None))]
pub(crate) fn default_params<'py>(py: Python<'py>, hand: &str, config: Option<PathBuf>) -> PyResult<Bound<'py, PyAny>> {
    let hand = parse_hand(hand)?;
    let c = Config::load_for(config.as_deref(), None).map_err(lib_err)?;
    to_py(py, &c.hand_keys(hand))
}

/// The built-in synthetic object types and the hand each is picked with: {name: hand}.
#[pyfunction]
pub(crate) fn object_types<'py>(py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for k in ObjectKind::ALL {
        d.set_item(k.name(), k.hand().to_string())?;
    }
    Ok(d)
}
