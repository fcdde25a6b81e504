//! Observers: called on every finished trial (argmin's observer idea). The library never
//! prints; progress bars, logs and files are observers.

use std::collections::BTreeSet;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{Result, TunerError};
use crate::space::SearchSpace;
use crate::study::Direction;
use crate::trial::{FinishedTrial, TrialState};

/// A read-only view of a study, handed to observers.
#[derive(Clone, Copy, Debug)]
pub struct StudyView<'a> {
    /// The search space.
    pub space: &'a SearchSpace,
    /// Optimisation direction.
    pub direction: Direction,
    /// Every finished trial, sorted by id.
    pub trials: &'a [FinishedTrial],
    /// The best complete trial so far.
    pub best: Option<&'a FinishedTrial>,
}

/// Something that wants to know about finished trials.
pub trait Observer: Send {
    /// Called once per told trial, after it was journaled.
    fn on_trial(&mut self, view: &StudyView<'_>, trial: &FinishedTrial) -> Result<()>;

    /// Called once after a resume read the journal back (instead of once per old trial).
    fn on_resume(&mut self, _view: &StudyView<'_>) -> Result<()> {
        Ok(())
    }

    /// Called with non-fatal problems, such as a torn last journal line.
    fn on_warning(&mut self, _message: &str) {}
}

/// Writes `trials.csv`: one row per trial, rewritten atomically (temp file + rename) after
/// every trial, so a killed run always leaves a complete, valid CSV of the trials told.
///
/// Rewriting (not appending) is what lets the metric columns grow as new metrics appear;
/// at a few hundred trials it costs well under a millisecond per trial.
#[derive(Clone, Debug)]
pub struct CsvObserver {
    path: PathBuf,
    seconds: bool,
}

impl CsvObserver {
    /// Writes to `path`.
    pub fn new(path: impl Into<PathBuf>) -> Self {
        CsvObserver { path: path.into(), seconds: true }
    }

    /// Whether to include the `seconds` column (wall-clock times differ between runs, so
    /// byte-identical CSVs of two runs need it off).
    pub fn with_seconds(mut self, yes: bool) -> Self {
        self.seconds = yes;
        self
    }
}

impl Observer for CsvObserver {
    fn on_trial(&mut self, view: &StudyView<'_>, _trial: &FinishedTrial) -> Result<()> {
        write_trials_csv(&self.path, view.space, view.trials, self.seconds)
    }

    fn on_resume(&mut self, view: &StudyView<'_>) -> Result<()> {
        write_trials_csv(&self.path, view.space, view.trials, self.seconds)
    }
}

/// Writes the trials as CSV to `path` atomically. Columns: `id, state, <parameters in space
/// order>, value, <metrics, sorted>, scenes_evaluated, pruned[, seconds]`. This is also how to
/// rebuild a CSV from a journal ([`crate::read_journal`]).
pub fn write_trials_csv(path: &Path, space: &SearchSpace, trials: &[FinishedTrial], seconds: bool) -> Result<()> {
    let metrics: BTreeSet<&str> =
        trials.iter().filter_map(|t| t.outcome.metrics()).flat_map(|m| m.keys().map(|k| k.as_str())).collect();
    let mut buf = Vec::new();
    {
        let mut w = csv::Writer::from_writer(&mut buf);
        let mut header: Vec<String> = vec!["id".into(), "state".into()];
        header.extend(space.params().iter().map(|p| p.name.clone()));
        header.push("value".into());
        header.extend(metrics.iter().map(|m| m.to_string()));
        header.push("scenes_evaluated".into());
        header.push("pruned".into());
        if seconds {
            header.push("seconds".into());
        }
        w.write_record(&header)?;
        let mut sorted: Vec<&FinishedTrial> = trials.iter().collect();
        sorted.sort_by_key(|t| t.id);
        for t in sorted {
            let mut row: Vec<String> = vec![t.id.to_string(), t.state().as_str().to_string()];
            for p in space.params() {
                row.push(t.params.get(&p.name).map(|v| v.to_string()).unwrap_or_default());
            }
            row.push(t.value().map(|v| v.to_string()).unwrap_or_default());
            for m in &metrics {
                row.push(t.outcome.metrics().and_then(|x| x.get(*m)).map(|v| v.to_string()).unwrap_or_default());
            }
            row.push(t.outcome.scenes_evaluated().to_string());
            row.push((t.state() == TrialState::Pruned).to_string());
            if seconds {
                row.push(format!("{:.6}", t.outcome.seconds()));
            }
            w.write_record(&row)?;
        }
        w.flush().map_err(|e| TunerError::io(path, e))?;
    }
    let tmp = path.with_extension("csv.tmp");
    {
        let mut f = std::fs::File::create(&tmp).map_err(|e| TunerError::io(&tmp, e))?;
        f.write_all(&buf).map_err(|e| TunerError::io(&tmp, e))?;
        f.sync_data().map_err(|e| TunerError::io(&tmp, e))?;
    }
    std::fs::rename(&tmp, path).map_err(|e| TunerError::io(path, e))
}

/// Calls a closure on every finished trial: the hook for progress bars and logs.
pub struct ProgressObserver<F> {
    f: F,
}

impl<F> ProgressObserver<F>
where
    F: FnMut(&StudyView<'_>, &FinishedTrial) + Send,
{
    /// Wraps `f`.
    pub fn new(f: F) -> Self {
        ProgressObserver { f }
    }
}

impl<F> Observer for ProgressObserver<F>
where
    F: FnMut(&StudyView<'_>, &FinishedTrial) + Send,
{
    fn on_trial(&mut self, view: &StudyView<'_>, trial: &FinishedTrial) -> Result<()> {
        (self.f)(view, trial);
        Ok(())
    }
}
