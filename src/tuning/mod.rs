//! Automatic parameter tuning (the paper's future work): the estimators' parameters searched by the
//! generic tuner (`grasptune-tuner`) against simulated grasp outcomes or a labeled dataset.
//!
//! One job per module:
//! - `plan.rs` says which studies a command runs and where each writes;
//! - `options.rs` is what a run is told, checked before any work;
//! - `scenes.rs` makes or loads the scenes, `split.rs` splits them into tuning, selection and test;
//! - [`space`] maps [`crate::params::Tunable`] parameters to the tuner's search space;
//! - `trial.rs` turns a trial's parameters into a scene's score (the objective adapter);
//! - `study.rs` sets up the study a run races (for the CLI and Python alike), `shared/` keeps a
//!   study several workers share;
//! - `export.rs` is the rule that decides which config is exported;
//! - `report.rs` is what a run writes: `summary.csv`, the exported config's provenance, plots;
//! - `progress.rs` reports a run's progress to a front end, which may stop it;
//! - `run.rs` orders those steps into one run, from scenes to the exported config and reports.

// The steps are private: the crate's users find what they call re-exported below.
mod export;
mod hand;
mod options;
mod plan;
mod progress;
mod report;
mod run;
// The scene seeds' streams are shared with `crate::dataset`'s synthetic scenes.
pub(crate) mod scenes;
mod shared;
// Public for examples/search_defaults.rs, which searches the defaults over this space itself.
pub mod space;
mod split;
mod study;
mod trial;

pub use export::CONFIRMATION_OBSERVATIONS;
pub use options::{TuneOptions, CLEARING_PILES};
pub use plan::{part_studies, PlannedStudy};
pub use progress::{ProgressFn, TuneProgress};
pub use report::{write_summary_csv, Provenance, TuneSummary};
pub use run::{run_tune, run_tune_worker};
pub use scenes::{build_scenes, reobservations, SceneSet, SceneSource};
pub use shared::SharedStudy;
pub use study::{check_jobs, check_trials, new_study, racing_config, MAX_JOBS, MAX_TRIALS};
pub use trial::{trial_scene_score, TrialObjective};
