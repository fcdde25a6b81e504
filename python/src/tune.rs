//! Tuning from Python: `tune` (a whole `grasptune tune` run: split, study, export, reports) and
//! `Evaluator.tune` (the same study on an evaluator's scenes, without files, split or export). The
//! study is set up by the library ([`grasptune::tuning::new_study`]), as for the CLI.

use std::path::PathBuf;

use grasptune::objective::{EvalOptions, HandParams};
use grasptune::sim::{Cell, ObjectKind};
use grasptune::tuning::{
    check_jobs, check_trials, new_study, part_studies, racing_config, run_tune, write_summary_csv, PlannedStudy,
    SceneSource, SharedStudy, TrialObjective, TuneOptions, CLEARING_PILES,
};
use grasptune_tuner::{
    sampler_by_name, Budget, FinishedTrial, ParamValue as TunerValue, Params, Sampler, TrialState, TunerError,
};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyString, PyTuple};
use serde_json::json;

use crate::conversion::{lib_err, to_py, GrasptuneError};
use crate::evaluator::PyEvaluator;
use crate::params::{parse_hand, parse_kind};
use crate::progress::{PyProgress, PyProgressObserver};

/// The keywords of `Evaluator.tune` besides its progress callback.
pub(crate) struct StudyArgs<'a> {
    pub(crate) sampler: &'a str,
    pub(crate) max_scene_evals: Option<u64>,
    pub(crate) trials: Option<usize>,
    pub(crate) scenes: Option<Vec<usize>>,
    pub(crate) seed: u64,
    pub(crate) racing: bool,
    pub(crate) jobs: usize,
    pub(crate) warm_start: bool,
    pub(crate) storage: Option<String>,
    pub(crate) study: Option<String>,
}

/// `Evaluator.tune`: checks the keywords, runs the study with the GIL released, and returns its
/// trials as a dict (see the method's docs).
pub(crate) fn evaluator_tune<'py>(
    ev: &PyEvaluator,
    py: Python<'py>,
    args: StudyArgs<'_>,
    progress: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyAny>> {
    let cb = PyProgress::new(progress)?;
    let shared = match (args.storage, args.study) {
        (None, None) => None,
        (Some(url), Some(name)) => {
            let s = SharedStudy::new(&url, &name);
            s.validate().map_err(lib_err)?;
            Some(s)
        }
        _ => return Err(PyValueError::new_err("give storage=URL and study=NAME together")),
    };
    let trials = args.trials;
    if args.max_scene_evals.is_none() && trials.is_none() {
        return Err(PyValueError::new_err("give a budget: max_scene_evals=N and/or trials=N"));
    }
    if args.max_scene_evals == Some(0) {
        return Err(PyValueError::new_err("max_scene_evals: must be at least 1"));
    }
    trials.map(check_trials).transpose().map_err(lib_err)?;
    check_jobs(args.jobs).map_err(lib_err)?;
    let sampler = sampler_by_name(args.sampler).map_err(|e| PyValueError::new_err(format!("sampler: {e}")))?;
    let idx = ev.indices(args.scenes)?;
    if idx.is_empty() {
        return Err(PyValueError::new_err("scenes: no scenes to tune on"));
    }
    let mut budget = Budget { max_trials: trials, max_scene_evals: None };
    if let Some(n) = args.max_scene_evals {
        budget = budget.with_max_scene_evals(n);
    }
    // The base of every trial: the scenes' type defaults in the evaluator's cell.
    let base = ev.params(None, None)?;
    let run = EvaluatorStudy {
        ev,
        idx: &idx,
        seed: args.seed,
        racing: args.racing,
        warm_start: args.warm_start,
        jobs: args.jobs,
        budget,
        progress: cb.clone(),
        total: trials,
        shared,
    };
    let done = py.detach(move || run.run(sampler, base));
    let (space_trials, scene_evals) = cb.finish(done)?;
    study_result(py, args.sampler, args.seed, args.racing, scene_evals, &space_trials)
}

/// The dict `Evaluator.tune` returns.
fn study_result<'py>(
    py: Python<'py>,
    sampler: &str,
    seed: u64,
    racing: bool,
    scene_evals: u64,
    space_trials: &[FinishedTrial],
) -> PyResult<Bound<'py, PyAny>> {
    let out = PyDict::new(py);
    out.set_item("sampler", sampler)?;
    out.set_item("seed", seed)?;
    out.set_item("racing", racing)?;
    out.set_item("scene_evals", scene_evals)?;
    let list = PyList::empty(py);
    let mut cumulative = 0u64;
    let mut best: Option<&FinishedTrial> = None;
    for t in space_trials {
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

/// One `Evaluator.tune` study, run with the GIL released.
struct EvaluatorStudy<'a> {
    ev: &'a PyEvaluator,
    idx: &'a [usize],
    seed: u64,
    racing: bool,
    warm_start: bool,
    jobs: usize,
    budget: Budget,
    progress: std::sync::Arc<PyProgress>,
    total: Option<usize>,
    /// A study shared with other workers, if any.
    shared: Option<SharedStudy>,
}

impl EvaluatorStudy<'_> {
    fn run(&self, sampler: Box<dyn Sampler>, base: HandParams) -> PyResult<(Vec<FinishedTrial>, u64)> {
        let observer = PyProgressObserver { progress: self.progress.clone(), total: self.total };
        let mut study =
            new_study(&base, sampler, self.seed, self.warm_start).map_err(lib_err)?.with_observer(Box::new(observer));
        let eval = &self.ev.options;
        let objective = TrialObjective { scenes: &self.ev.scenes, base, eval, max_ms: None };
        let racing = racing_config(self.racing);
        let done = match &self.shared {
            None => study.optimize_racing(&objective, self.idx, &racing, self.budget, self.jobs),
            Some(shared) => {
                // What the scores depend on: joining workers must evaluate the same scenes the same way.
                let mut evaluator = json!({
                    "object": self.ev.kind.map(ObjectKind::name),
                    "scenes": self.idx.iter().map(|&i| self.ev.scenes[i].name.clone()).collect::<Vec<_>>(),
                    "eval": serde_json::to_value(eval).map_err(|e| GrasptuneError::new_err(e.to_string()))?,
                });
                if let Some(part) = &self.ev.part {
                    evaluator["part"] = json!(part);
                }
                let run = json!({ "evaluator": evaluator, "racing": self.racing });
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
            Err(e) => return Err(GrasptuneError::new_err(format!("tuner: {e}"))),
        }
        let evals = study.scene_evals();
        Ok((study.trials().to_vec(), evals))
    }
}

/// `part=`: one path, or a list / tuple of paths (then the result is a list too).
fn part_paths(part: &Bound<'_, PyAny>) -> PyResult<(Vec<PathBuf>, bool)> {
    if part.is_instance_of::<PyList>() || part.is_instance_of::<PyTuple>() {
        let paths: Vec<PathBuf> =
            part.extract().map_err(|_| PyTypeError::new_err("part: expected a PART.toml path or a list of them"))?;
        if paths.is_empty() {
            return Err(PyValueError::new_err("part: the list of part files is empty"));
        }
        return Ok((paths, true));
    }
    if part.is_instance_of::<PyString>() || part.hasattr("__fspath__")? {
        return Ok((vec![part.extract()?], false));
    }
    Err(PyTypeError::new_err(format!("part: expected a PART.toml path or a list of them, got {}", part.repr()?)))
}

/// Runs the built-in tuner exactly as `grasptune tune` does (racing, train/selection/test split,
/// journal, exported config, CSVs and plots in `out`) and returns the summary dict (default vs tuned
/// scores on tuning and test scenes, trials, pruned, scene evaluations, config path ...).
///
/// The scenes: `object` (a built-in type's piles made in memory: `n_scenes`, `objects`,
/// `scene_seed`), `dataset` (a folder), or `part`: a PART.toml (see parts/README.md), or a list of
/// them, one study each, as `grasptune tune --part A.toml --part B.toml`: each study writes into
/// `out/<part>-<hand>/`, `out/summary.csv` has one row per study, and a list of summary dicts is
/// returned. `cell`: a CELL.toml (see cells/README.md) the simulated scenes are made and judged in,
/// as `--cell` (default: the built-in cell; not with a dataset, which carries its own).
///
/// progress: optional `progress(done, total, best)`, called after every finished trial with the
/// GIL held: `done` trials finished (resumed ones included, never decreasing; counted per study),
/// `total` the trial budget (the run ends sooner when max_scene_evals is reached), `best` the best
/// complete trial's mean score on the tuning scenes so far (None before the first). An exception it
/// raises stops the run after that trial and propagates from `tune`; so does Ctrl-C
/// (KeyboardInterrupt), callback or not. The finished trials stay in the journal: `resume=True`
/// continues the run. `warm_start`: trial 0 is the default config (False: the sampler chooses it,
/// as `--no-warm-start`).
#[pyfunction]
#[pyo3(signature = (object=None, hand=None, *, dataset=None, part=None, cell=None, trials=40, sampler="default", seed=0, out=PathBuf::from("reports/tune"), jobs=2, n_scenes=40, scene_seed=0, objects=None, resume=false, racing=true, warm_start=true, test_fraction=0.25, max_scene_evals=None, max_ms_per_frame=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub(crate) fn tune<'py>(
    py: Python<'py>,
    object: Option<&str>,
    hand: Option<&str>,
    dataset: Option<PathBuf>,
    part: Option<&Bound<'py, PyAny>>,
    cell: Option<PathBuf>,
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
    let hand = hand.map(parse_hand).transpose()?;
    let part = part.filter(|p| !p.is_none()).map(part_paths).transpose()?;
    let (studies, list) = match (dataset, kind, part) {
        (Some(dir), None, None) => (vec![PlannedStudy::of_source(SceneSource::Dataset(dir), None, hand)], false),
        (None, Some(kind), None) => {
            let source = SceneSource::Synthetic { kind, scenes: n_scenes, objects, seed: scene_seed };
            (vec![PlannedStudy::of_source(source, Some(kind), hand)], false)
        }
        (None, None, Some((paths, list))) => {
            (part_studies(&paths, hand, n_scenes, objects, scene_seed).map_err(lib_err)?, list)
        }
        (None, None, None) => return Err(PyValueError::new_err("give object=TYPE, dataset=DIR or part=PART.toml")),
        _ => return Err(PyValueError::new_err("give one of object, dataset and part, not several")),
    };
    let mut eval = EvalOptions { seed, ..EvalOptions::default() };
    if let Some(path) = &cell {
        if studies.iter().any(|s| matches!(s.source, SceneSource::Dataset(_))) {
            return Err(PyValueError::new_err("cell: a dataset carries its own cell (as --cell with --dataset)"));
        }
        eval = EvalOptions { seed, ..EvalOptions::default().in_cell(&Cell::load(path).map_err(lib_err)?) };
    }
    let several = studies.len() > 1;
    let mut summaries = Vec::new();
    for study in studies {
        let opts = TuneOptions {
            out: study.out(&out, several, true),
            source: study.source,
            hand: study.hand,
            trials,
            max_scene_evals,
            sampler: sampler.to_string(),
            jobs,
            seed,
            resume,
            racing,
            warm_start,
            max_ms_per_frame,
            test_fraction,
            eval: eval.clone(),
            clearing_report: false,
            base_config: None,
            clearing_piles: CLEARING_PILES,
            storage: None,
            cell: cell.clone(),
        };
        let progress = cb.tune_progress();
        summaries.push(cb.finish(py.detach(|| run_tune(&opts, progress)).map_err(lib_err))?);
    }
    if several {
        write_summary_csv(&out.join("summary.csv"), &summaries).map_err(lib_err)?;
    }
    if list {
        to_py(py, &summaries)
    } else {
        to_py(py, &summaries[0])
    }
}
