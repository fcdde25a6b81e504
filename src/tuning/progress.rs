//! Progress of a tuning run for a front end (the CLI's bars, a Python callback), and how the
//! front end stops the run: one callback for the scenes, the trials and the report, so that a
//! front end has one place to draw and one way to interrupt.

use std::ops::ControlFlow;

use grasptune_tuner::{FinishedTrial, Observer, StudyView, TunerError};

/// Progress events for a front end's progress bar.
#[derive(Clone, Copy, Debug)]
pub enum TuneProgress {
    /// `done` of `total` scenes made.
    Scenes {
        /// Scenes made so far.
        done: usize,
        /// Scenes to make.
        total: usize,
    },
    /// `done` of `total` trials finished.
    Trials {
        /// Trials finished so far (resumed ones included).
        done: usize,
        /// Trials to run (the run may end sooner when a scene-evaluation cap is reached).
        total: usize,
        /// The best complete trial's score on the tuning scenes so far (`None` before the first).
        best: Option<f64>,
    },
    /// Final evaluations on the held-out scenes.
    Reporting,
}

/// A progress callback, shared with the tuner's observer (hence `Arc` and `'static`).
///
/// Returning `ControlFlow::Break(())` stops the run: right after the scenes are built (scene
/// events may come from worker threads), after the trial just finished (it is journaled, so
/// `resume` continues from there), or before the final report; [`super::run_tune`] then returns
/// [`crate::Error::TuningStopped`].
pub type ProgressFn = std::sync::Arc<dyn Fn(TuneProgress) -> ControlFlow<()> + Send + Sync>;

/// Forwards every finished trial to the progress callback; a `Break` stops the study.
pub(super) struct CallbackObserver {
    /// The front end's callback.
    pub progress: ProgressFn,
    /// Trials the run was given, for "done of total".
    pub total: usize,
}

impl Observer for CallbackObserver {
    fn on_trial(&mut self, view: &StudyView<'_>, _: &FinishedTrial) -> grasptune_tuner::Result<()> {
        let best = view.best.and_then(FinishedTrial::value);
        match (self.progress)(TuneProgress::Trials { done: view.trials.len(), total: self.total, best }) {
            ControlFlow::Continue(()) => Ok(()),
            ControlFlow::Break(()) => Err(TunerError::Stopped { by: "the progress callback".into() }),
        }
    }
}
