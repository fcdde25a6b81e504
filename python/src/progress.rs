//! Progress of a tuning run reported to a Python callback `progress(done, total, best)`, and
//! Ctrl-C: both stop the run, and the callback's exception is raised from the call that tuned.

use std::ops::ControlFlow;
use std::sync::{Arc, Mutex};

use grasptune::tuning::{ProgressFn, TuneProgress};
use grasptune_tuner::{FinishedTrial, Observer, StudyView, TunerError};
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;

/// A Python progress callback `progress(done, total, best)` of a tuning run.
///
/// It is called after every finished trial with the GIL re-acquired, on the thread that called
/// `tune` (the study's thread). Its first exception, or a pending signal such as Ctrl-C (checked at
/// every trial, callback or not), is kept and stops the run; [`PyProgress::finish`] re-raises it.
pub(crate) struct PyProgress {
    callback: Option<Py<PyAny>>,
    error: Mutex<Option<PyErr>>,
}

impl PyProgress {
    pub(crate) fn new(callback: Option<&Bound<'_, PyAny>>) -> PyResult<Arc<Self>> {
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

    pub(crate) fn failed(&self) -> bool {
        self.error.lock().expect("progress lock").is_some()
    }

    /// One finished trial: signals, then the callback. `Break` once anything raised.
    pub(crate) fn trial(&self, done: usize, total: Option<usize>, best: Option<f64>) -> ControlFlow<()> {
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
    pub(crate) fn poll(&self) -> ControlFlow<()> {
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
    pub(crate) fn finish<T>(&self, r: PyResult<T>) -> PyResult<T> {
        match self.error.lock().expect("progress lock").take() {
            Some(e) => Err(e),
            None => r,
        }
    }

    /// The library's progress callback of a `grasptune tune` run, reporting here.
    pub(crate) fn tune_progress(self: &Arc<Self>) -> ProgressFn {
        let cb = self.clone();
        Arc::new(move |p: TuneProgress| match p {
            TuneProgress::Trials { done, total, best } => cb.trial(done, Some(total), best),
            // Scene events come from worker threads, where signals cannot be checked.
            TuneProgress::Scenes { .. } if cb.failed() => ControlFlow::Break(()),
            TuneProgress::Scenes { .. } => ControlFlow::Continue(()),
            TuneProgress::Reporting => cb.poll(),
        })
    }
}

/// Forwards finished trials to a [`PyProgress`]; its `Break` stops the study.
pub(crate) struct PyProgressObserver {
    pub(crate) progress: Arc<PyProgress>,
    pub(crate) total: Option<usize>,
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
