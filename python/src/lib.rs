//! Python bindings of grasptune: the extension module `grasptune._grasptune`, wrapped by the pure-Python
//! package `grasptune` (which adds structured-array output and the cached `evaluate` function form).
//!
//! The bindings are a thin shell over the library, like the CLI: every function calls the same library
//! routine as the matching `grasptune` command, so a frame gives the same grasps from Python as from
//! `grasptune detect`, and a cell or part file means what `--cell` / `--part` mean. By topic:
//! - [`conversion`]: library errors as `GrasptuneError` (a parameter named by its Python keyword),
//!   results as plain dicts and lists through their serde serialisation (the JSON contract's field
//!   names), depth maps as 2-D float arrays in metres (`NaN` = no reading; float64 is cast to
//!   float32, integer arrays are refused: they are raw sensor units);
//! - [`params`]: `{name: value}` parameter overrides, applied by the library's config
//!   (`Config::with_overrides`: unknown keys and invalid values are errors naming the key), the
//!   search space and the defaults;
//! - [`detect`]: one frame's grasps, with `grasptune detect`'s workspace options;
//! - [`dataset`]: `synth` and reading a dataset;
//! - [`evaluator`]: scenes built once and scored many times (`grasptune eval`);
//! - [`tune`]: `grasptune tune` runs, and the same study on an evaluator's scenes;
//! - [`progress`]: a tuning run's Python progress callback and Ctrl-C.
//!
//! Every heavy call releases the GIL (`py.detach`), so Python threads can detect in parallel.

mod conversion;
mod dataset;
mod detect;
mod evaluator;
mod params;
mod progress;
mod tune;

use pyo3::prelude::*;

/// The extension module; the public API is the `grasptune` package that re-exports it.
#[pymodule]
fn _grasptune(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("GrasptuneError", m.py().get_type::<conversion::GrasptuneError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SAMPLERS", grasptune_tuner::SAMPLER_NAMES.to_vec())?;
    m.add_function(wrap_pyfunction!(detect::load_depth, m)?)?;
    m.add_function(wrap_pyfunction!(detect::detect_two_finger, m)?)?;
    m.add_function(wrap_pyfunction!(detect::detect_suction, m)?)?;
    m.add_function(wrap_pyfunction!(params::search_space, m)?)?;
    m.add_function(wrap_pyfunction!(params::default_params, m)?)?;
    m.add_function(wrap_pyfunction!(params::object_types, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::synth, m)?)?;
    m.add_function(wrap_pyfunction!(tune::tune, m)?)?;
    m.add_class::<dataset::PyDataset>()?;
    m.add_class::<evaluator::PyEvaluator>()?;
    Ok(())
}
