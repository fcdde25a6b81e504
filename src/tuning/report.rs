//! What a tuning run writes beside its journal, and in which words: the [`TuneSummary`] (a row of
//! `summary.csv`, and what the CLI and Python print), the exported `config.toml` with its
//! [`Provenance`], and the two plots. The column and key names are file formats users keep, so
//! they are spelled once, here, as serde field names.

use std::path::Path;

use grasptune_tuner::{param_importance, Study, TrialState};
use serde::{Deserialize, Serialize};

use super::export::CONFIRMATION_OBSERVATIONS;
use super::hand::HandOps;
use super::options::TuneOptions;
use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::report::plots::{best_so_far_plot, importance_plot};

/// What a run produced.
#[derive(Clone, Debug, Serialize)]
pub struct TuneSummary {
    /// Object type (empty for a dataset without one).
    pub object: String,
    /// Hand.
    pub hand: String,
    /// Scene counts of the split.
    pub tune_scenes: usize,
    /// Scenes the exported config was chosen on.
    pub selection_scenes: usize,
    /// Scenes only reported on.
    pub test_scenes: usize,
    /// Default params, tuning scenes: the objective (the provenance's `default_tune_score`).
    pub default_tune: f64,
    /// Tuned params, tuning scenes (the provenance's `tuned_tune_score`).
    pub tuned_tune: f64,
    /// Default params, test scenes (the provenance's `default_test_score`).
    pub default_test: f64,
    /// Tuned params, test scenes (the provenance's `tuned_test_score`).
    pub tuned_test: f64,
    /// Top-1 success on the test scenes, default.
    pub default_top1_test: f64,
    /// Top-1 success on the test scenes, tuned.
    pub tuned_top1_test: f64,
    /// Bin-clearing success per try on the test piles, default (empty when not run).
    pub default_clearing_test: Option<f64>,
    /// Bin-clearing success per try on the test piles, tuned.
    pub tuned_clearing_test: Option<f64>,
    /// Share of the test piles' objects the default's clearing episodes removed (empty when not run).
    pub default_removed_test: Option<f64>,
    /// Share of the test piles' objects the tuned config's clearing episodes removed.
    pub tuned_removed_test: Option<f64>,
    /// Median detection time per frame, default (ms).
    pub default_ms_per_frame: f64,
    /// Median detection time per frame, tuned (ms).
    pub tuned_ms_per_frame: f64,
    /// Trials run.
    pub trials: usize,
    /// Trials stopped early by racing.
    pub pruned: usize,
    /// Scene evaluations spent by the study.
    pub scene_evals: u64,
    /// Scene evaluations the same trials would have cost without racing.
    pub scene_evals_unraced: u64,
    /// Test scenes on which the tuned config scored higher than the default (top-1: it succeeded,
    /// the default failed). 0 when the default is exported.
    pub test_scenes_better: usize,
    /// Test scenes on which the tuned config scored lower than the default. 0 when the default is
    /// exported.
    pub test_scenes_worse: usize,
    /// Two-sided exact sign test of those two counts
    /// ([`grasptune_tuner::sign_test_p_value`]): small = the test-scene difference
    /// is more than the scenes' luck. 1 when they are equal.
    pub test_sign_p: f64,
    /// Trials among the best few that beat the default on the selection scenes (and so were checked
    /// on fresh observations of them).
    pub screened: usize,
    /// Selection piles on which the exported config (when the default is exported: the best
    /// screened trial, if any) beat the default on the fresh observations. Confirmation is raced:
    /// a refused trial's counts cover the piles judged until it could no longer pass.
    pub confirm_piles_better: usize,
    /// Selection piles on which it lost to the default there.
    pub confirm_piles_worse: usize,
    /// Two-sided exact sign test of those two counts; a trial is exported only at
    /// `p <= 0.1` (and more piles won than lost).
    pub confirm_sign_p: f64,
    /// Whether the exported config is the default: no tuned config beat it on the selection scenes,
    /// confirmed that on fresh observations of them (sign test) and beat it over the tuning and
    /// selection scenes together.
    pub exported_default: bool,
    /// The exported config file.
    pub config: String,
    /// Wall time spent making (or loading) the scenes (s).
    pub seconds_scenes: f64,
    /// Wall time of the study's trials in this process (s; a resumed run counts only its own).
    pub seconds_search: f64,
    /// Wall time of choosing the exported config and scoring it on the test scenes (s).
    pub seconds_export: f64,
}

/// The `[provenance]` table of an exported `config.toml`: how the config was made, so that a
/// config found in a cell can be traced to its run. Each key is this struct's field name, and the
/// scores repeat [`TuneSummary`]'s under the names configs have always carried (a `_score`
/// suffix: `default_tune_score` is the summary's `default_tune`). Fields are declared in the order
/// the keys were first written; the file lists them in the TOML table's own order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// `grasptune <version>` that ran the tuning.
    pub tool: String,
    /// Where the scenes came from ([`super::SceneSource::describe`]).
    pub dataset: String,
    /// Object type or part name (empty for a dataset without one).
    pub object: String,
    /// Hand (`two-finger`, `suction`).
    pub hand: String,
    /// The objective, lower case (`top1`, `clearing`).
    pub objective: String,
    /// Seed of the split, the sampler and the racing order (as TOML's signed integer).
    pub seed: i64,
    /// Sampler name.
    pub sampler: String,
    /// Whether racing pruned trials.
    pub racing: bool,
    /// Whether trial 0 was the base config.
    pub warm_start: bool,
    /// Trials run.
    pub trials: i64,
    /// Scene evaluations spent by the study.
    pub scene_evals: i64,
    /// The split's scene counts, in words.
    pub split: String,
    /// The exported trial's id; -1 when the default is exported (TOML has no null).
    pub trial: i64,
    /// Whether the exported config is the default.
    pub exported_default: bool,
    /// The exported config's score on the selection scenes.
    pub selection_score: f64,
    /// The default's score on the selection scenes.
    pub default_selection_score: f64,
    /// Fresh observations per selection pile in a confirmation on recorded frames.
    pub confirmation_observations: i64,
    /// Most piles clearing episodes ran on.
    pub clearing_piles: i64,
    /// The `--config` every trial was based on, when one was given.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub base_config: Option<String>,
    /// The cell file the scenes were made and judged in (`--cell`); absent = the built-in cell
    /// (`cells/paper.toml`) or, for a dataset, the cell it records.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cell: Option<String>,
    /// As in summary.csv: trials that beat the default on the selection scenes.
    pub screened: i64,
    /// As in summary.csv: selection piles the exported trial (default exported: the best screened
    /// one) won in its confirmation.
    pub confirm_piles_better: i64,
    /// As in summary.csv: selection piles it lost there.
    pub confirm_piles_worse: i64,
    /// As in summary.csv: the sign test of those two counts.
    pub confirm_sign_p: f64,
    /// The default's score on the tuning scenes (summary.csv `default_tune`).
    pub default_tune_score: f64,
    /// The exported config's score on the tuning scenes (summary.csv `tuned_tune`).
    pub tuned_tune_score: f64,
    /// The default's score on the test scenes (summary.csv `default_test`).
    pub default_test_score: f64,
    /// The exported config's score on the test scenes (summary.csv `tuned_test`).
    pub tuned_test_score: f64,
}

impl Provenance {
    /// The provenance of a run's export: its options, its summary `s`, the exported `trial` (or
    /// `None`) and the two selection scores the export rule compared.
    pub(super) fn new(
        opts: &TuneOptions,
        s: &TuneSummary,
        trial: Option<u64>,
        default_selection_score: f64,
        selection_score: f64,
    ) -> Provenance {
        Provenance {
            tool: format!("grasptune {}", env!("CARGO_PKG_VERSION")),
            dataset: opts.source.describe(),
            object: s.object.clone(),
            hand: s.hand.clone(),
            objective: format!("{:?}", opts.eval.objective).to_lowercase(),
            // `as`: TOML integers are i64, and a seed above i64::MAX was always written wrapped.
            seed: opts.seed as i64,
            sampler: opts.sampler.clone(),
            racing: opts.racing,
            warm_start: opts.warm_start,
            trials: s.trials as i64,
            scene_evals: s.scene_evals as i64,
            split: format!(
                "tune={} selection={} test={} (seeded by `seed`)",
                s.tune_scenes, s.selection_scenes, s.test_scenes
            ),
            trial: trial.map_or(-1, |t| t as i64),
            exported_default: s.exported_default,
            selection_score,
            default_selection_score,
            confirmation_observations: CONFIRMATION_OBSERVATIONS as i64,
            clearing_piles: opts.clearing_piles as i64,
            base_config: opts.base_config.as_ref().map(|p| p.display().to_string()),
            cell: opts.cell.as_ref().map(|p| p.display().to_string()),
            screened: s.screened as i64,
            confirm_piles_better: s.confirm_piles_better as i64,
            confirm_piles_worse: s.confirm_piles_worse as i64,
            confirm_sign_p: s.confirm_sign_p,
            default_tune_score: s.default_tune,
            tuned_tune_score: s.tuned_tune,
            default_test_score: s.default_test,
            tuned_test_score: s.tuned_test,
        }
    }

    /// As the config's `[provenance]` table.
    fn to_table(&self) -> toml::Table {
        toml::Table::try_from(self).expect("a provenance of strings, numbers and booleans is a TOML table")
    }
}

/// Writes the exported config, `tuned` with its provenance, atomically at `path`; its first line
/// says how it was made and how to load it.
pub(super) fn write_config<P: HandOps>(path: &Path, tuned: P, opts: &TuneOptions, prov: &Provenance) -> Result<()> {
    let mut config = tuned.into_config();
    config.provenance = Some(prov.to_table());
    let text = format!(
        "# Tuned by `grasptune tune` ({}). Load with `grasptune detect --config {}`.\n{}",
        opts.source.describe(),
        path.display(),
        config.to_toml()
    );
    write_atomic(path, text.as_bytes())
}

/// Writes summary rows (one per object type) as CSV, atomically.
pub fn write_summary_csv(path: &Path, rows: &[TuneSummary]) -> Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| Error::SummaryCsv { reason: e.to_string() })?;
    }
    let bytes = w.into_inner().map_err(|e| Error::SummaryCsv { reason: e.to_string() })?;
    write_atomic(path, &bytes)
}

/// Writes the study's plots into `out`: the best score so far per trial (`best_so_far.png`) and
/// the parameters' importance (`importance.png`), titled `<object> / <hand>` (or the hand alone).
pub(super) fn write_plots(out: &Path, object: &str, hand: &str, sampler: &str, study: &Study) -> Result<()> {
    // Pruned and failed trials have no score on all tuning scenes: NaN, which the plot skips,
    // keeps every trial at its index.
    let values: Vec<f64> = study
        .trials()
        .iter()
        .map(|t| if t.state() == TrialState::Complete { t.value().unwrap_or(f64::NAN) } else { f64::NAN })
        .collect();
    let title = if object.is_empty() { hand.to_string() } else { format!("{object} / {hand}") };
    best_so_far_plot(
        &out.join("best_so_far.png"),
        &format!("{title}: best so far on the tuning scenes"),
        &[(format!("sampler: {sampler}"), values)],
        true,
        "mean scene score",
    )?;
    importance_plot(
        &out.join("importance.png"),
        &format!("{title}: parameter importance"),
        &param_importance(study.space(), study.trials()),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The provenance's keys are those the shipped tuned configs carry (users' configs have them):
    /// renaming a field here would silently change the file format.
    #[test]
    fn provenance_keys_are_those_of_the_shipped_configs() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("reports/example/tuned/banana.toml");
        let shipped = crate::config::Config::load(&path).unwrap().provenance.expect("shipped provenance");
        let prov: Provenance = shipped.clone().try_into().expect("the shipped provenance reads as a Provenance");
        let table = prov.to_table();
        assert_eq!(table.keys().collect::<Vec<_>>(), shipped.keys().collect::<Vec<_>>());
        assert_eq!(table, shipped, "read and written back unchanged");
    }
}
