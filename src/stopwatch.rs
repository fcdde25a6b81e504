//! Stage timing for the estimators' debug output: the time since the previous lap.

use std::time::{Duration, Instant};

/// A clock read at each stage boundary.
pub(crate) struct Stopwatch(Instant);

impl Stopwatch {
    /// Started now.
    pub(crate) fn start() -> Stopwatch {
        Stopwatch(Instant::now())
    }

    /// The time since the start or the previous lap; the next lap counts from now.
    pub(crate) fn lap(&mut self) -> Duration {
        let now = Instant::now();
        let since = now - self.0;
        self.0 = now;
        since
    }
}
