//! Tuning studies shared by workers on several machines: the storage behind
//! [`grasptune_tuner::SharedStorage`], PostgreSQL in Optuna's schema (cargo feature `postgres`,
//! on by default), and how a run names its study. See `docs/distributed.md`.

pub(super) mod optuna;
#[cfg(feature = "postgres")]
pub(super) mod postgres;

use std::time::Duration;

use grasptune_tuner::{SearchSpace, SharedStorage};

use crate::error::{Error, Result};

/// Where a run's study lives when several workers share it (`tune --storage URL --study NAME`).
#[derive(Clone, Debug, PartialEq)]
pub struct SharedStudy {
    /// `postgresql://USER[:PASSWORD]@HOST[:PORT]/DB`.
    pub url: String,
    /// The study's name in the database.
    pub study: String,
    /// Only write the exports from the trials stored so far (run no trial).
    pub report_only: bool,
    /// Seconds between heartbeats of a running trial.
    pub heartbeat_secs: f64,
    /// A running trial without a heartbeat for this long is failed and retried by another worker.
    pub grace_secs: f64,
    /// How long a step is retried while the database cannot be reached, before the worker stops.
    pub retry_secs: f64,
    /// Seconds between looks at the study while only other workers' trials run.
    pub poll_secs: f64,
}

impl SharedStudy {
    /// `url` and `study` with the default timings: heartbeat every 10 s, stale after 60 s, retried
    /// for 120 s, polled every second.
    pub fn new(url: &str, study: &str) -> Self {
        SharedStudy {
            url: url.to_string(),
            study: study.to_string(),
            report_only: false,
            heartbeat_secs: 10.0,
            grace_secs: 60.0,
            retry_secs: 120.0,
            poll_secs: 1.0,
        }
    }

    /// Checks the timings (finite, positive, a grace period longer than the heartbeat interval) and
    /// the study's name. The errors name the fields as [`crate::tuning::TuneOptions::storage`]'s
    /// (`tune.grace_secs`), which the shells name as their users typed them.
    pub fn validate(&self) -> Result<()> {
        let check = |field: &str, v: f64, max: f64| {
            if v.is_finite() && v > 0.0 && v <= max {
                Ok(())
            } else {
                Err(Error::param(field, format!("must be in (0, {max}] seconds, got {v}")))
            }
        };
        check("tune.heartbeat_secs", self.heartbeat_secs, 3600.0)?;
        check("tune.grace_secs", self.grace_secs, 86_400.0)?;
        check("tune.retry_secs", self.retry_secs, 86_400.0)?;
        check("tune.poll_secs", self.poll_secs, 3600.0)?;
        if self.grace_secs <= self.heartbeat_secs {
            return Err(Error::param(
                "tune.grace_secs",
                format!(
                    "must exceed the heartbeat interval ({} s), got {} s: a live worker's trials would be failed",
                    self.heartbeat_secs, self.grace_secs
                ),
            ));
        }
        if self.study.is_empty() || self.study.len() > 512 {
            return Err(Error::param("tune.study", "a name of 1 to 512 characters".to_string()));
        }
        Ok(())
    }

    /// The storage of this study over `space`; `run` describes what the scores depend on (joining
    /// workers must match it).
    pub fn open(&self, space: &SearchSpace, run: serde_json::Value) -> Result<Box<dyn SharedStorage>> {
        self.validate()?;
        #[cfg(feature = "postgres")]
        {
            let settings = postgres::PgSettings {
                url: self.url.clone(),
                study: self.study.clone(),
                heartbeat: Duration::from_secs_f64(self.heartbeat_secs),
                grace: Duration::from_secs_f64(self.grace_secs),
                retry_for: Duration::from_secs_f64(self.retry_secs),
            };
            // A URL that is not PostgreSQL's is the user's to fix: named as the field it came from.
            postgres::normalise_url(&self.url).map_err(|reason| Error::param("tune.storage", reason))?;
            let s = postgres::PgStorage::new(settings, space.clone(), run)
                .map_err(|error| Error::Tuner { during: "shared storage", error })?;
            Ok(Box::new(s))
        }
        #[cfg(not(feature = "postgres"))]
        {
            let _ = (space, run, Duration::ZERO);
            Err(Error::storage_not_built())
        }
    }

    /// The polling interval.
    pub fn poll(&self) -> Duration {
        Duration::from_secs_f64(self.poll_secs)
    }
}
