//! What a tuning run is told, [`TuneOptions`], and the checks made on it before any scene is
//! made (so that a bad flag fails in a second, not after the scenes' minutes).

use std::path::PathBuf;

use grasptune_tuner::sampler_by_name;

use super::scenes::SceneSource;
use super::shared::SharedStudy;
use super::study::{check_jobs, check_trials};
use crate::config::Config;
use crate::error::{Error, Result};
use crate::objective::EvalOptions;
use crate::sim::Hand;

/// Everything a tuning run is told.
#[derive(Clone, Debug)]
pub struct TuneOptions {
    /// Where the scenes come from.
    pub source: SceneSource,
    /// The hand to tune (default: the scenes' hand).
    pub hand: Option<Hand>,
    /// Trials (configs tried), including pruned ones.
    pub trials: usize,
    /// Optional cap on scene evaluations (the budget racing saves).
    pub max_scene_evals: Option<u64>,
    /// Sampler name (see `grasptune_tuner::SAMPLER_NAMES`).
    pub sampler: String,
    /// Trials evaluated at once.
    pub jobs: usize,
    /// Seed of the split, the sampler and the racing order.
    pub seed: u64,
    /// Output folder (config, CSVs, plots, journal).
    pub out: PathBuf,
    /// Continue the run journaled in `out` instead of starting a new one.
    pub resume: bool,
    /// Prune configs that a paired test says are worse than the incumbent (irace-style).
    pub racing: bool,
    /// Start the study from the default config (trial 0), so its best on the tuning scenes is
    /// never below the default's and racing has a good incumbent from the start.
    pub warm_start: bool,
    /// Per-frame detection time limit (ms): a scene whose detection takes longer scores 0.
    pub max_ms_per_frame: Option<f64>,
    /// Share of scenes held out for the test report, and for the selection of the exported config.
    pub test_fraction: f64,
    /// How the scenes are scored, and the simulated robot.
    pub eval: EvalOptions,
    /// Also run bin-clearing episodes on the test scenes for the report (slower: physics).
    pub clearing_report: bool,
    /// A config read over the scenes' type defaults as the base of every trial: the user's hand
    /// (`[two_finger.hand]`, `[suction.hand]`, never tuned) and any setting to start from. `None` =
    /// the type's defaults.
    pub base_config: Option<PathBuf>,
    /// Most piles clearing episodes run on (confirmation, report); see [`CLEARING_PILES`].
    pub clearing_piles: usize,
    /// A study shared with other workers (`--storage`, `--study`) instead of the local journal.
    pub storage: Option<SharedStudy>,
    /// The cell file that [`TuneOptions::eval`] was read from (`--cell`; `None` = the built-in
    /// cell, or a dataset's own). Only recorded: a config tuned for one camera, bin and sensor says
    /// which, so that nobody ships it to another cell unknowingly.
    pub cell: Option<PathBuf>,
}

/// The default of [`TuneOptions::clearing_piles`]: most piles a clearing episode is run on, for the
/// export's confirmation (the first selection piles) and for the clearing report (the first test
/// piles). An episode re-settles the pile with physics
/// after every pick: a good config clears a 30-nugget pile in 30-40 tries, and 80 piles of it for
/// each of several candidates made the full run's export ten times its search. 24 piles still pass
/// the sign test's bar (5 piles won, none lost, p = 0.0625) with room to lose a few.
pub const CLEARING_PILES: usize = 24;

/// Checks every option of a run; the errors name the fields (`tune.trials`), which the shells
/// name as their users typed them.
pub(super) fn validate(opts: &TuneOptions) -> Result<()> {
    check_trials(opts.trials)?;
    check_jobs(opts.jobs)?;
    if !(opts.test_fraction > 0.0 && opts.test_fraction < 0.8) {
        return Err(Error::param("tune.test_fraction", format!("must be in (0, 0.8), got {}", opts.test_fraction)));
    }
    if let Some(ms) = opts.max_ms_per_frame {
        if !(ms.is_finite() && ms > 0.0) {
            return Err(Error::param("tune.max_ms_per_frame", format!("must be finite and > 0, got {ms}")));
        }
    }
    sampler_by_name(&opts.sampler).map_err(|e| Error::param("tune.sampler", e.to_string()))?;
    if opts.clearing_piles == 0 || opts.clearing_piles > 100_000 {
        return Err(Error::param("tune.clearing_piles", format!("must be in 1..=100000, got {}", opts.clearing_piles)));
    }
    if let Some(path) = &opts.base_config {
        // Checked before the scenes are made (it is read again over the scenes' type defaults).
        Config::load(path)?;
    }
    opts.eval.validate()
}
