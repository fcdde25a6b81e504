//! Automatic parameter tuning (the paper's future work): the estimators' parameters searched by the
//! generic tuner (`grasptune-tuner`) against simulated grasp outcomes or a labeled dataset.
//!
//! One job per module:
//! - [`plan`] says which studies a command runs and where each writes;
//! - [`options`] is what a run is told, checked before any work;
//! - [`scenes`] makes or loads the scenes, [`split`] splits them into tuning, selection and test;
//! - [`space`] maps [`crate::params::Tunable`] parameters to the tuner's search space;
//! - [`trial`] turns a trial's parameters into a scene's score (the objective adapter);
//! - [`study`] sets up the study a run races (for the CLI and Python alike), [`shared`] keeps a
//!   study several workers share;
//! - [`export`] is the rule that decides which config is exported;
//! - [`report`] is what a run writes: `summary.csv`, the exported config's provenance, plots;
//! - [`progress`] reports a run's progress to a front end, which may stop it;
//! - [`run`] orders those steps into one run, from scenes to the exported config and reports.

pub mod export;
mod hand;
pub mod options;
pub mod plan;
pub mod progress;
pub mod report;
pub mod run;
pub mod scenes;
pub mod shared;
pub mod space;
pub mod split;
pub mod study;
pub mod trial;

pub use export::CONFIRMATION_OBSERVATIONS;
pub use options::{TuneOptions, CLEARING_PILES};
pub use plan::{part_studies, PlannedStudy};
pub use progress::{ProgressFn, TuneProgress};
pub use report::{write_summary_csv, Provenance, TuneSummary};
pub use run::{run_tune, run_tune_worker};
pub use scenes::{build_scenes, reobservations, SceneSet, SceneSource};
pub use shared::SharedStudy;
pub use study::{new_study, racing_config, MAX_JOBS, MAX_TRIALS};
pub use trial::{trial_scene_score, TrialObjective};
