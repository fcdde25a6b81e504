//! Datasets: writing a simulated one (`grasptune synth`) and reading its scenes.

use std::path::PathBuf;
use std::sync::Arc;

use grasptune::dataset::{synth_with, Dataset, SynthRequest};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conversion::{image_to_py, intrinsics_to_py, lib_err};
use crate::params::parse_kind;

/// Writes `scenes` simulated bins into the new folder `out` (the dataset format of `grasptune
/// synth`) and returns the opened `Dataset`: piles of the built-in type `object` (`objects` per
/// pile, default the type's typical pile size) or of the part file `part` (a PART.toml, see
/// parts/README.md; `objects` default: drawn per scene from its `objects_per_pile`), made in the
/// cell of the file `cell` (a CELL.toml, see cells/README.md; default the built-in cell). As
/// `grasptune synth --object TYPE | --part PART.toml [--cell CELL.toml]`: copies of the part (and
/// its mesh) and of the cell are written into the dataset.
#[pyfunction]
#[pyo3(signature = (object = None, scenes = 20, out = None, seed = 0, objects = None, *, cell = None, part = None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn synth(
    py: Python<'_>,
    object: Option<&str>,
    scenes: usize,
    out: Option<PathBuf>,
    seed: u64,
    objects: Option<usize>,
    cell: Option<PathBuf>,
    part: Option<PathBuf>,
) -> PyResult<PyDataset> {
    let out = out.ok_or_else(|| PyValueError::new_err("out: give the folder to write the dataset into"))?;
    let object = object.map(parse_kind).transpose()?;
    let request = SynthRequest { object, part: part.as_deref(), cell: cell.as_deref(), scenes, objects, seed };
    let opts = request.options(&out).map_err(lib_err)?;
    let ds = py.detach(|| synth_with(&opts, &out, None)).map_err(lib_err)?;
    Ok(PyDataset { inner: Arc::new(ds) })
}

/// A dataset folder (see docs/formats.md). `len(ds)` scenes; `ds[i]` is a dict {name, depth
/// (float32 array, metres), intrinsics (dict), instances (uint16 array or None), clean_depth (array or
/// None)}.
#[pyclass(name = "Dataset", module = "grasptune", frozen)]
pub(crate) struct PyDataset {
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
