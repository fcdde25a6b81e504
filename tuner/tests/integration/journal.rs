//! Journal, kill and resume.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

use grasptune_tuner::testfns::hartmann6;
use grasptune_tuner::{
    read_journal, sampler_by_name, write_trials_csv, Direction, FinishedTrial, Study, TrialOutcome, TunerError,
};

fn study(seed: u64, sampler: &str) -> Study {
    Study::new(hartmann6().space).with_sampler(sampler_by_name(sampler).unwrap()).with_seed(seed)
}

fn no_seconds(t: &[FinishedTrial]) -> Vec<FinishedTrial> {
    t.iter()
        .cloned()
        .map(|mut t| {
            t.outcome = TrialOutcome::complete(t.value().unwrap());
            t
        })
        .collect()
}

/// Runs `n` trials, but "dies" after `kill_after` finished trials: the study is dropped and
/// the journal's last line is cut in half, as a crash in the middle of a write would.
fn killed_then_resumed(path: &Path, sampler: &str, n: usize, kill_after: usize, jobs: usize) -> Study {
    let f = hartmann6();
    let mut s = study(7, sampler).with_journal(path).unwrap();
    s.optimize(|p| f.eval(p), kill_after, jobs).unwrap();
    drop(s);
    let text = std::fs::read(path).unwrap();
    let last_start = text[..text.len() - 1].iter().rposition(|&b| b == b'\n').unwrap() + 1;
    let cut = last_start + (text.len() - last_start) / 2;
    std::fs::OpenOptions::new().write(true).open(path).unwrap().set_len(cut as u64).unwrap();
    let calls = AtomicUsize::new(0);
    let mut s = study(7, sampler).resume_journal(path).unwrap();
    assert_eq!(s.warnings().len(), 1, "torn line reported: {:?}", s.warnings());
    assert_eq!(s.trials().len(), kill_after - 1);
    s.optimize(
        |p| {
            calls.fetch_add(1, Ordering::SeqCst);
            f.eval(p)
        },
        n,
        jobs,
    )
    .unwrap();
    // Only the torn trial and the remaining ones were evaluated.
    assert_eq!(calls.load(Ordering::SeqCst), n - kill_after + 1);
    s
}

#[test]
fn killed_and_resumed_run_equals_the_uninterrupted_run() {
    let f = hartmann6();
    for (sampler, jobs) in [("default", 1), ("default", 3), ("cmaes", 2), ("tpe", 1)] {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("journal.jsonl");
        let resumed = killed_then_resumed(&path, sampler, 40, 23, jobs);
        let mut full = study(7, sampler);
        full.optimize(|p| f.eval(p), 40, jobs).unwrap();
        let ids: Vec<u64> = resumed.trials().iter().map(|t| t.id).collect();
        assert_eq!(ids, (0..40).collect::<Vec<_>>(), "{sampler}: every trial once");
        assert_eq!(no_seconds(resumed.trials()), no_seconds(full.trials()), "{sampler} x{jobs}");
        // And the journal on disk now holds every trial exactly once.
        let j = read_journal(&path).unwrap();
        assert!(j.warnings.is_empty());
        let mut jids: Vec<u64> = j.trials.iter().map(|t| t.id).collect();
        jids.sort_unstable();
        assert_eq!(jids, (0..40).collect::<Vec<_>>());
    }
}

#[test]
fn journal_round_trips_trials_exactly() {
    let f = hartmann6();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    let mut s = study(1, "default").with_journal(&path).unwrap();
    s.optimize(|p| f.eval(p), 15, 1).unwrap();
    let j = read_journal(&path).unwrap();
    assert_eq!(j.trials, s.trials());
    let h = j.header.unwrap();
    assert_eq!(h.sampler, "default");
    assert_eq!(h.seed, 1);
    // A CSV can be rebuilt from the journal alone.
    let csv = dir.path().join("trials.csv");
    write_trials_csv(&csv, &h.space, &j.trials, true).unwrap();
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 16);
}

fn journal_with_trials(path: &Path) {
    let f = hartmann6();
    let mut s = study(7, "tpe").with_journal(path).unwrap();
    s.optimize(|p| f.eval(p), 5, 1).unwrap();
}

#[test]
fn resuming_with_a_different_space_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    journal_with_trials(&path);
    let other = grasptune_tuner::testfns::branin().space;
    let err = Study::new(other).with_sampler_name("tpe").unwrap().with_seed(7).resume_journal(&path).unwrap_err();
    match err {
        TunerError::JournalMismatch { reason, .. } => assert!(reason.contains("space")),
        e => panic!("unexpected {e}"),
    }
}

#[test]
fn resuming_with_a_different_seed_sampler_or_direction_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    journal_with_trials(&path);
    assert!(matches!(study(8, "tpe").resume_journal(&path), Err(TunerError::JournalMismatch { .. })));
    assert!(matches!(study(7, "random").resume_journal(&path), Err(TunerError::JournalMismatch { .. })));
    assert!(matches!(
        study(7, "tpe").with_direction(Direction::Maximize).resume_journal(&path),
        Err(TunerError::JournalMismatch { .. })
    ));
}

#[test]
fn a_corrupt_line_before_the_end_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    journal_with_trials(&path);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<&str> = text.lines().collect();
    lines[2] = "{not json";
    std::fs::write(&path, lines.join("\n") + "\n").unwrap();
    assert!(matches!(study(7, "tpe").resume_journal(&path), Err(TunerError::JournalCorrupt { line: 3, .. })));
}

#[test]
fn resuming_from_a_missing_journal_starts_a_fresh_one() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("new.jsonl");
    let mut s = study(7, "tpe").resume_journal(&path).unwrap();
    assert!(s.trials().is_empty());
    let t = s.ask().unwrap();
    s.tell(t.id, TrialOutcome::complete(1.0)).unwrap();
    assert_eq!(read_journal(&path).unwrap().trials.len(), 1);
}

#[test]
fn a_torn_line_is_reported_to_observers() {
    struct Warn(std::sync::Arc<std::sync::Mutex<Vec<String>>>);
    impl grasptune_tuner::Observer for Warn {
        fn on_trial(&mut self, _v: &grasptune_tuner::StudyView<'_>, _t: &FinishedTrial) -> grasptune_tuner::Result<()> {
            Ok(())
        }
        fn on_warning(&mut self, m: &str) {
            self.0.lock().unwrap().push(m.to_string());
        }
    }
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    journal_with_trials(&path);
    std::fs::OpenOptions::new().append(true).open(&path).unwrap().write_all(b"{\"type\":\"trial\",\"id\":").unwrap();
    let seen = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let s = study(7, "tpe").with_observer(Box::new(Warn(seen.clone()))).resume_journal(&path).unwrap();
    assert_eq!(s.trials().len(), 5);
    assert_eq!(seen.lock().unwrap().len(), 1);
    assert!(seen.lock().unwrap()[0].contains("torn"));
}
