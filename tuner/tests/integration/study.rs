//! Ask/tell, determinism, CSV output, bad input.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use grasptune_tuner::testfns::{branin, hartmann6};
use grasptune_tuner::{
    sampler_by_name, CsvObserver, FinishedTrial, ProgressObserver, SearchSpace, Study, TrialOutcome, TrialState,
    TunerError,
};

fn run(sampler: &str, seed: u64, n: usize, jobs: usize) -> Vec<FinishedTrial> {
    let f = hartmann6();
    let mut s = Study::new(f.space.clone()).with_sampler(sampler_by_name(sampler).unwrap()).with_seed(seed);
    s.optimize(|p| f.eval(p), n, jobs).unwrap();
    strip_seconds(s.trials())
}

fn strip_seconds(t: &[FinishedTrial]) -> Vec<FinishedTrial> {
    t.iter()
        .cloned()
        .map(|mut t| {
            if let TrialOutcome::Complete { seconds, .. } = &mut t.outcome {
                *seconds = 0.0;
            }
            t
        })
        .collect()
}

#[test]
fn same_seed_gives_the_same_trials() {
    for s in ["default", "tpe", "cmaes", "nelder-mead", "pso", "sobol", "random"] {
        assert_eq!(run(s, 4, 30, 1), run(s, 4, 30, 1), "{s}");
    }
}

#[test]
fn different_seeds_give_different_trials() {
    assert_ne!(run("default", 1, 12, 1), run("default", 2, 12, 1));
}

#[test]
fn parallel_optimize_is_deterministic_whatever_the_thread_timing() {
    let f = branin();
    let go = |slow: bool| {
        let mut s = Study::new(f.space.clone()).with_sampler_name("tpe").unwrap().with_seed(9);
        s.optimize(
            |p| {
                if slow {
                    // Finish in an order unrelated to ask order.
                    let x = p.get_f64("x0").unwrap();
                    std::thread::sleep(std::time::Duration::from_micros(((x + 5.0) * 300.0) as u64));
                }
                f.eval(p)
            },
            40,
            4,
        )
        .unwrap();
        strip_seconds(s.trials())
    };
    assert_eq!(go(false), go(true));
}

#[test]
fn ask_tell_tracks_pending_and_best() {
    let space = SearchSpace::new().with_float("x", 0.0, 1.0).unwrap();
    let mut s = Study::new(space).with_sampler_name("random").unwrap();
    let a = s.ask().unwrap();
    let b = s.ask().unwrap();
    assert_eq!((a.id, b.id), (0, 1));
    assert_eq!(s.pending().len(), 2);
    s.tell(b.id, TrialOutcome::complete(2.0)).unwrap();
    s.tell(a.id, TrialOutcome::complete(1.0)).unwrap();
    assert!(s.pending().is_empty());
    assert_eq!(s.trials().iter().map(|t| t.id).collect::<Vec<_>>(), vec![0, 1]);
    assert_eq!(s.best_trial().unwrap().id, 0);
}

#[test]
fn telling_an_unknown_or_finished_trial_is_an_error() {
    let space = SearchSpace::new().with_float("x", 0.0, 1.0).unwrap();
    let mut s = Study::new(space);
    assert!(matches!(s.tell(7, TrialOutcome::complete(1.0)), Err(TunerError::NotPending { id: 7 })));
    let t = s.ask().unwrap();
    s.tell(t.id, TrialOutcome::complete(1.0)).unwrap();
    assert!(s.tell(t.id, TrialOutcome::complete(1.0)).is_err());
}

#[test]
fn non_finite_values_are_rejected_and_the_trial_stays_pending() {
    let space = SearchSpace::new().with_float("x", 0.0, 1.0).unwrap();
    let mut s = Study::new(space);
    let t = s.ask().unwrap();
    assert!(matches!(s.tell(t.id, TrialOutcome::complete(f64::NAN)), Err(TunerError::NonFiniteValue { .. })));
    assert_eq!(s.pending().len(), 1);
}

#[test]
fn panicking_objectives_become_failed_trials_and_the_run_goes_on() {
    let f = branin();
    let mut s = Study::new(f.space.clone()).with_seed(1);
    s.optimize(
        |p| {
            if p.get_f64("x0").unwrap() > 5.0 {
                panic!("simulated crash");
            }
            f.eval(p)
        },
        30,
        2,
    )
    .unwrap();
    assert_eq!(s.trials().len(), 30);
    assert!(s.trials().iter().any(|t| t.state() == TrialState::Failed));
    assert_eq!(s.best_trial().unwrap().state(), TrialState::Complete);
}

#[test]
fn optimize_refuses_zero_jobs() {
    let f = branin();
    let mut s = Study::new(f.space.clone());
    assert!(s.optimize(|p| f.eval(p), 5, 0).is_err());
}

fn csv_run(path: &std::path::Path, seed: u64) {
    let f = hartmann6();
    let mut s =
        Study::new(f.space.clone()).with_seed(seed).with_observer(Box::new(CsvObserver::new(path).with_seconds(false)));
    s.optimize_with(
        |t| {
            let v = f.eval(&t.params);
            TrialOutcome::Complete {
                value: v,
                metrics: [("neg".to_string(), -v)].into_iter().collect(),
                scenes_evaluated: 3,
                seconds: 0.0,
                scene_scores: vec![],
            }
        },
        20,
        2,
    )
    .unwrap();
}

#[test]
fn same_seed_gives_byte_identical_trials_csv() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    csv_run(&a, 3);
    csv_run(&b, 3);
    let (ba, bb) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert_eq!(ba, bb);
    let text = String::from_utf8(ba).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next().unwrap(), "id,state,x0,x1,x2,x3,x4,x5,value,neg,scenes_evaluated,pruned");
    assert_eq!(lines.count(), 20);
}

#[test]
fn csv_is_complete_after_every_trial() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("t.csv");
    let f = branin();
    let rows = Arc::new(Mutex::new(Vec::new()));
    let r2 = rows.clone();
    let p2 = path.clone();
    let mut s = Study::new(f.space.clone()).with_observer(Box::new(CsvObserver::new(&path))).with_observer(Box::new(
        ProgressObserver::new(move |view, _t| {
            // The CSV observer ran first: the file must hold every trial told so far.
            let text = std::fs::read_to_string(&p2).unwrap();
            r2.lock().unwrap().push((view.trials.len(), text.lines().count() - 1));
        }),
    ));
    s.optimize(|p| f.eval(p), 8, 1).unwrap();
    for (told, in_csv) in rows.lock().unwrap().iter() {
        assert_eq!(told, in_csv);
    }
}

#[test]
fn progress_observer_sees_every_trial_once() {
    let f = branin();
    let n = Arc::new(AtomicUsize::new(0));
    let n2 = n.clone();
    let mut s = Study::new(f.space.clone()).with_observer(Box::new(ProgressObserver::new(move |_v, _t| {
        n2.fetch_add(1, Ordering::SeqCst);
    })));
    s.optimize(|p| f.eval(p), 15, 3).unwrap();
    assert_eq!(n.load(Ordering::SeqCst), 15);
}

fn branin_default() -> grasptune_tuner::Params {
    grasptune_tuner::Params::new()
        .with("x0", grasptune_tuner::ParamValue::Float(2.5))
        .with("x1", grasptune_tuner::ParamValue::Float(7.25))
}

#[test]
fn enqueued_points_are_the_first_trials_exactly_then_the_sampler_takes_over() {
    let f = branin();
    let far = branin_default().with("x0", grasptune_tuner::ParamValue::Float(99.0));
    let mut s =
        Study::new(f.space.clone()).with_seed(3).with_enqueued(&branin_default()).unwrap().with_enqueued(&far).unwrap();
    s.optimize(|p| f.eval(p), 12, 2).unwrap();
    let t = s.trials();
    assert_eq!(t.len(), 12);
    assert_eq!(t[0].params, branin_default(), "trial 0 is the enqueued point, bit for bit");
    // Out-of-bounds values are clamped to the space (Branin's x0 is in [-5, 10]).
    assert_eq!(t[1].params.get_f64("x0").unwrap(), 10.0);
    // The sampler's own points follow, and they are the ones it proposes without enqueued
    // points at the same ids (the enqueued trials are ordinary history to it).
    let mut plain = Study::new(f.space.clone()).with_seed(3);
    plain.optimize(|p| f.eval(p), 3, 1).unwrap();
    assert_eq!(t[2].params, plain.trials()[2].params, "Sobol start points are indexed by trial id");
    assert!(t[2..].iter().all(|x| x.params != branin_default()));
}

#[test]
fn enqueued_points_must_fit_the_space_and_come_before_the_journal() {
    let f = branin();
    let missing = grasptune_tuner::Params::new().with("x0", grasptune_tuner::ParamValue::Float(1.0));
    let err = Study::new(f.space.clone()).with_enqueued(&missing).unwrap_err();
    assert!(err.to_string().contains("x1"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let err = Study::new(f.space.clone())
        .with_journal(&dir.path().join("j.jsonl"))
        .unwrap()
        .with_enqueued(&branin_default())
        .unwrap_err();
    assert!(matches!(err, TunerError::InvalidSetting { what: "enqueue", .. }), "{err}");
}

#[test]
fn a_resumed_study_must_enqueue_the_same_points() {
    let f = branin();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("j.jsonl");
    let mut s = Study::new(f.space.clone()).with_enqueued(&branin_default()).unwrap().with_journal(&path).unwrap();
    s.optimize(|p| f.eval(p), 4, 1).unwrap();
    drop(s);
    let mut again =
        Study::new(f.space.clone()).with_enqueued(&branin_default()).unwrap().resume_journal(&path).unwrap();
    again.optimize(|p| f.eval(p), 6, 1).unwrap();
    assert_eq!(again.trials().len(), 6);
    assert_eq!(again.trials()[0].params, branin_default());
    let err = Study::new(f.space.clone()).resume_journal(&path).unwrap_err();
    assert!(err.to_string().contains("enqueued"), "{err}");
}
