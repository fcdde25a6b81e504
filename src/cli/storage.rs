//! The flags of `tune` that make it a worker of a study shared through a database.

use clap::Args;
use grasptune::tuning::SharedStudy;
use grasptune::{Error, Result};

/// Flags of a shared study (`tune --storage URL --study NAME`).
#[derive(Args, Debug, Default)]
pub(super) struct StorageArgs {
    /// Share the study with other workers through this database, in Optuna's schema:
    /// postgresql://USER[:PASSWORD]@HOST[:PORT]/DB (without it: the local journal in --out).
    #[arg(long, value_name = "URL", requires = "study")]
    pub storage: Option<String>,
    /// The shared study's name (with --object all: NAME-<object>-<hand> per type).
    #[arg(long, value_name = "NAME", requires = "storage")]
    pub study: Option<String>,
    /// Run no trial: write the exports and reports of the --storage study from its stored trials.
    #[arg(long, requires = "storage")]
    pub report_only: bool,
    /// Seconds between heartbeats of this worker's running trials.
    #[arg(long, default_value_t = 10.0, value_name = "S", requires = "storage")]
    pub heartbeat_interval: f64,
    /// A running trial without a heartbeat for this long is failed and retried by another worker.
    #[arg(long, default_value_t = 60.0, value_name = "S", requires = "storage")]
    pub grace_period: f64,
    /// How long a step is retried while the database is unreachable, before this worker stops.
    #[arg(long, default_value_t = 120.0, value_name = "S", requires = "storage")]
    pub storage_retry: f64,
}

impl StorageArgs {
    /// The shared study for one object type (`label` when several are tuned), if any.
    pub(super) fn shared(&self, label: Option<&str>) -> Result<Option<SharedStudy>> {
        let (Some(url), Some(study)) = (&self.storage, &self.study) else {
            return Ok(None);
        };
        let name = match label {
            Some(l) => format!("{study}-{l}"),
            None => study.clone(),
        };
        let s = SharedStudy {
            report_only: self.report_only,
            heartbeat_secs: self.heartbeat_interval,
            grace_secs: self.grace_period,
            retry_secs: self.storage_retry,
            ..SharedStudy::new(url, &name)
        };
        s.validate()?;
        if s.url.trim().is_empty() {
            return Err(Error::param("tune.storage", "an empty URL"));
        }
        Ok(Some(s))
    }
}
