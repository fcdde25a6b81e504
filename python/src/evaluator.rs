//! `Evaluator`: scenes built once (a dataset, a built-in type's or a part's simulated piles, in
//! the built-in cell or a cell file) and scored many times, as `grasptune eval` scores them.

use std::path::PathBuf;
use std::sync::Arc;

use grasptune::objective::{evaluate, evaluate_scene, EvalOptions, EvalScene, HandParams, Objective};
use grasptune::sim::judge::RobotError;
use grasptune::sim::{Cell, Hand, ObjectKind, Part};
use grasptune::tuning::{build_scenes, SceneSource};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::conversion::{lib_err, to_py};
use crate::params::{hand_params, parse_hand};
use crate::tune::{evaluator_tune, StudyArgs};

/// Scenes built once and scored many times: what an external optimiser (Optuna ...) calls in its
/// objective. `source` is a dataset folder or a built-in object type name (then `n_scenes` piles of
/// `objects` objects made in memory from `scene_seed`, exactly as `grasptune eval --object` makes
/// them); or give `part` instead: a PART.toml (see parts/README.md), whose piles are made as
/// `grasptune eval --part` makes them (`objects` default: drawn per scene from its
/// `objects_per_pile`). `cell`: a CELL.toml (see cells/README.md) the simulated scenes are made and
/// judged in, its hands and robot errors included, as `--cell` (default: the built-in cell,
/// cells/paper.toml; a dataset carries its own). `hand` defaults to the type's / part's /
/// dataset's hand. `seed` seeds the judge's noise and the robot's placement error; `objective` is
/// "top1" or "clearing" (bin-clearing episodes, slower); `perfect_robot=True` executes every grasp
/// exactly where it was planned. Parameters are applied over the defaults of the scenes' object
/// type, whose cell carries its own suction cup (`cup_radius`: 15 mm for soap bottles, 7.5 mm for
/// hinges and flat cables, else 10 mm), and the cell file's hands; the judge lifts with the
/// config's cup.
#[pyclass(name = "Evaluator", module = "grasptune", frozen)]
pub(crate) struct PyEvaluator {
    pub(crate) scenes: Arc<Vec<EvalScene>>,
    /// The scenes' object type, when known: its defaults (the cup) are the base of every config.
    pub(crate) kind: Option<ObjectKind>,
    /// The part's name, for piles of a part file.
    pub(crate) part: Option<String>,
    pub(crate) hand: Hand,
    pub(crate) options: EvalOptions,
    source: String,
}

impl PyEvaluator {
    pub(crate) fn params(&self, params: Option<&Bound<'_, PyDict>>, config: Option<PathBuf>) -> PyResult<HandParams> {
        hand_params(self.hand, self.kind, &self.options.hands, config, params)
    }

    pub(crate) fn indices(&self, scenes: Option<Vec<usize>>) -> PyResult<Vec<usize>> {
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
    #[pyo3(signature = (source=None, hand=None, *, part=None, cell=None, n_scenes=40, scene_seed=0, objects=None, seed=0, objective="top1", perfect_robot=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        source: Option<&str>,
        hand: Option<&str>,
        part: Option<PathBuf>,
        cell: Option<PathBuf>,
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
        let src = match (source, part) {
            (Some(_), Some(_)) => {
                return Err(PyValueError::new_err(
                    "give source (a dataset folder or an object type) or part=, not both",
                ))
            }
            (None, None) => {
                return Err(PyValueError::new_err("give source (a dataset folder or an object type) or part=PART.toml"))
            }
            (None, Some(path)) => {
                let part = Arc::new(Part::load(&path).map_err(lib_err)?);
                SceneSource::Part { part, scenes: n_scenes, objects, seed: scene_seed }
            }
            (Some(source), None) => match source.parse::<ObjectKind>() {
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
            },
        };
        let mut options = EvalOptions { objective, seed, ..EvalOptions::default() };
        if let Some(path) = &cell {
            if matches!(src, SceneSource::Dataset(_)) {
                return Err(PyValueError::new_err("cell: a dataset carries its own cell (as --cell with --dataset)"));
            }
            options = options.in_cell(&Cell::load(path).map_err(lib_err)?);
        }
        if perfect_robot {
            options.robot = RobotError::perfect();
        }
        options.validate().map_err(lib_err)?;
        let hand = hand.map(parse_hand).transpose()?;
        let set = py.detach(|| build_scenes(&src, &options, &|_| {})).map_err(lib_err)?;
        let part = match &src {
            SceneSource::Part { part, .. } => Some(part.name.clone()),
            _ => None,
        };
        Ok(PyEvaluator {
            kind: set.kind,
            part,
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
        let args =
            StudyArgs { sampler, max_scene_evals, trials, scenes, seed, racing, jobs, warm_start, storage, study };
        evaluator_tune(self, py, args, progress)
    }
}
