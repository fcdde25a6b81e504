//! Automatic parameter tuning (the paper's future work): the estimators' parameters searched by the
//! generic tuner (`grasptune-tuner`) against simulated grasp outcomes or a labeled dataset.
//!
//! [`space`] maps [`crate::params::Tunable`] parameters to the tuner's search space; [`scenes`] makes
//! or loads the scenes; [`shared`] keeps a study several workers share; [`study`] sets up the study a run races (for the CLI and Python alike); [`plan`] says which studies a command runs; [`run`] is one run from scenes to the exported config and reports.

pub mod plan;
pub mod run;
pub mod scenes;
pub mod shared;
pub mod space;
pub mod study;

pub use plan::{part_studies, PlannedStudy};
pub use run::{
    run_tune, run_tune_worker, trial_scene_score, write_summary_csv, ProgressFn, TuneOptions, TuneProgress, TuneSummary,
};
pub use scenes::{build_scenes, reobservations, SceneSet, SceneSource};
pub use shared::SharedStudy;
pub use study::{new_study, racing_config, TrialObjective, MAX_JOBS, MAX_TRIALS};
