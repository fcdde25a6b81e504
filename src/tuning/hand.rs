//! The estimator-specific part of a tuning run, [`HandOps`], so that the run, the export rule and
//! the reports are written once for both hands instead of once per parameter type.

use crate::config::Config;
use crate::objective::HandParams;
use crate::params::Tunable;
use crate::suction::SuctionParams;
use crate::two_finger::TwoFingerParams;

/// What a run needs of one estimator's parameter type besides [`Tunable`]: how to evaluate it
/// (as [`HandParams`]), how to export it (as a [`Config`]) and where it sits in a config.
pub(crate) trait HandOps: Tunable + Send + Sync + 'static {
    /// These parameters as the evaluator takes them.
    fn wrap(self) -> HandParams;
    /// A config holding these parameters and the defaults elsewhere: what is exported.
    fn into_config(self) -> Config;
    /// This estimator's table of `config`.
    fn of(config: Config) -> Self;
}

impl HandOps for TwoFingerParams {
    fn wrap(self) -> HandParams {
        HandParams::TwoFinger(self)
    }
    fn into_config(self) -> Config {
        Config { two_finger: self, ..Config::default() }
    }
    fn of(config: Config) -> Self {
        config.two_finger
    }
}

impl HandOps for SuctionParams {
    fn wrap(self) -> HandParams {
        HandParams::Suction(self)
    }
    fn into_config(self) -> Config {
        Config { suction: self, ..Config::default() }
    }
    fn of(config: Config) -> Self {
        config.suction
    }
}
