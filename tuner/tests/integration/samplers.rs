//! Sampler behaviour: valid points, names, parallel asks, and beating random search.

use grasptune_tuner::testfns::{branin, hartmann6, mixed, noisy_sphere, rosenbrock4, TestFunction};
use grasptune_tuner::{
    sampler_by_name, CmaEsSampler, Direction, Observation, SampleContext, Sampler, Study, TrialState, TunerError,
    SAMPLER_NAMES,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

fn best_after(f: &TestFunction, sampler: &str, seed: u64, n: usize) -> f64 {
    let mut study = Study::new(f.space.clone()).with_sampler(sampler_by_name(sampler).unwrap()).with_seed(seed);
    study.optimize(|p| f.eval(p), n, 1).unwrap();
    study.best_trial().unwrap().value().unwrap()
}

fn median_best(f: &TestFunction, sampler: &str, n: usize, seeds: u64) -> f64 {
    let mut v: Vec<f64> = (0..seeds).map(|s| best_after(f, sampler, s, n)).collect();
    v.sort_by(|a, b| a.total_cmp(b));
    v[v.len() / 2]
}

fn assert_beats_random(f: &TestFunction, sampler: &str, n: usize) {
    let r = median_best(f, "random", n, 5);
    let s = median_best(f, sampler, n, 5);
    assert!(s < r, "{sampler} on {}: median best {s} not below random's {r}", f.name);
}

#[test]
fn every_sampler_proposes_valid_points_on_a_mixed_space() {
    let f = mixed();
    for name in SAMPLER_NAMES {
        let mut study = Study::new(f.space.clone()).with_sampler(sampler_by_name(name).unwrap()).with_seed(3);
        study.optimize(|p| f.eval(p), 25, 2).unwrap();
        assert_eq!(study.trials().len(), 25, "{name}");
        for t in study.trials() {
            assert!(t.unit.iter().all(|u| (0.0..=1.0).contains(u)), "{name}");
            assert_eq!(t.state(), TrialState::Complete);
            assert!(["a", "b", "c"].contains(&t.params.get_str("kind").unwrap()));
        }
    }
}

#[test]
fn unknown_sampler_name_is_an_error_listing_valid_names() {
    match sampler_by_name("annealing") {
        Err(TunerError::UnknownSampler { name, valid }) => {
            assert_eq!(name, "annealing");
            for n in SAMPLER_NAMES {
                assert!(valid.contains(n));
            }
        }
        other => panic!("expected UnknownSampler, got {:?}", other.map(|s| s.name())),
    }
}

#[test]
fn every_listed_name_builds_the_sampler_of_that_name() {
    for n in SAMPLER_NAMES {
        assert_eq!(sampler_by_name(n).unwrap().name(), n);
    }
}

#[test]
fn parallel_asks_do_not_repeat_points() {
    let f = hartmann6();
    for name in SAMPLER_NAMES {
        let mut study = Study::new(f.space.clone()).with_sampler(sampler_by_name(name).unwrap()).with_seed(5);
        // Past the startup phases: 30 told trials, then 6 asks in flight at once.
        study.optimize(|p| f.eval(p), 30, 1).unwrap();
        let asked: Vec<_> = (0..6).map(|_| study.ask().unwrap()).collect();
        for i in 0..asked.len() {
            for j in 0..i {
                assert_ne!(asked[i].unit, asked[j].unit, "{name}: duplicate in-flight point");
            }
        }
    }
}

#[test]
fn tpe_beats_random_search_on_hartmann6() {
    assert_beats_random(&hartmann6(), "tpe", 60);
}

#[test]
fn cmaes_beats_random_search_on_rosenbrock4() {
    assert_beats_random(&rosenbrock4(), "cmaes", 60);
}

#[test]
fn default_beats_random_search_on_hartmann6_and_branin() {
    assert_beats_random(&hartmann6(), "default", 50);
    assert_beats_random(&branin(), "default", 40);
}

#[test]
fn default_beats_random_search_on_a_noisy_sphere() {
    assert_beats_random(&noisy_sphere(), "default", 40);
}

#[test]
fn tpe_and_default_beat_random_search_on_a_mixed_space() {
    assert_beats_random(&mixed(), "tpe", 60);
    assert_beats_random(&mixed(), "default", 40);
}

#[test]
fn nelder_mead_refines_better_than_random_search_on_rosenbrock4() {
    assert_beats_random(&rosenbrock4(), "nelder-mead", 80);
}

#[test]
fn pso_beats_random_search_on_hartmann6_given_generations() {
    assert_beats_random(&hartmann6(), "pso", 160);
}

#[test]
fn default_reaches_optuna_100_trial_level_on_branin_within_50_trials() {
    // Optuna 5.1 TPE's median after 100 trials is 0.416.
    assert!(median_best(&branin(), "default", 50, 5) <= 0.416);
}

#[test]
fn cmaes_replay_cache_gives_the_same_proposal_as_a_fresh_replay() {
    let f = rosenbrock4();
    let mut study = Study::new(f.space.clone()).with_sampler(Box::new(CmaEsSampler::new())).with_seed(11);
    study.optimize(|p| f.eval(p), 90, 1).unwrap();
    let history: Vec<Observation> = study
        .trials()
        .iter()
        .map(|t| Observation { id: t.id, unit: t.unit.clone(), loss: t.value().unwrap(), state: t.state() })
        .collect();
    let kinds = f.space.dim_kinds();
    let ctx = SampleContext { space: &f.space, kinds: &kinds, trial_id: 90, seed: 11, history: &history, pending: &[] };
    let mut warm = CmaEsSampler::new();
    // Warm its cache on a shorter history, then ask on the full one.
    let short = SampleContext { history: &history[..60], trial_id: 60, ..ctx };
    let _ = warm.sample(&short, &mut ChaCha8Rng::seed_from_u64(0));
    let a = warm.sample(&ctx, &mut ChaCha8Rng::seed_from_u64(1));
    let b = CmaEsSampler::new().sample(&ctx, &mut ChaCha8Rng::seed_from_u64(1));
    assert_eq!(a, b);
}

#[test]
fn maximising_studies_are_optimised_in_the_right_direction() {
    let f = branin();
    let mut study = Study::new(f.space.clone()).with_direction(Direction::Maximize).with_seed(2);
    study.optimize(|p| -f.eval(p), 40, 1).unwrap();
    let best = study.best_trial().unwrap().value().unwrap();
    assert!(best > -0.6, "best of -branin: {best}");
    assert!(study.trials().iter().all(|t| t.value().unwrap() <= best));
}
