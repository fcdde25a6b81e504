//! Racing over scenes.

use grasptune_tuner::{
    paired_worse_p_value, split_scenes, Budget, Direction, PairedTest, Params, RacingConfig, SceneObjective,
    SearchSpace, Study, TrialState,
};

/// Configs have a true mean success rate, plus a per-scene difficulty shared by all configs
/// and per-(config, scene) noise: the structure paired tests exploit.
struct Synthetic;

fn hash(a: f64, b: f64, s: usize) -> f64 {
    let mut h = a.to_bits() ^ b.to_bits().rotate_left(17) ^ (s as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    h ^= h >> 33;
    h = h.wrapping_mul(0xff51_afd7_ed55_8ccd);
    h ^= h >> 33;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

impl Synthetic {
    fn true_mean(p: &Params) -> f64 {
        let x = p.get_f64("x").unwrap();
        let y = p.get_f64("y").unwrap();
        0.9 - (x - 0.3).powi(2) - (y - 0.7).powi(2)
    }
}

impl SceneObjective for Synthetic {
    fn n_scenes(&self) -> usize {
        40
    }
    fn evaluate_scene(&self, p: &Params, scene: usize) -> f64 {
        let difficulty = 0.2 * (hash(0.0, 0.0, scene) - 0.5);
        let noise = 0.1 * (hash(p.get_f64("x").unwrap(), p.get_f64("y").unwrap(), scene) - 0.5);
        Self::true_mean(p) + difficulty + noise
    }
}

fn space() -> SearchSpace {
    SearchSpace::new().with_float("x", 0.0, 1.0).unwrap().with_float("y", 0.0, 1.0).unwrap()
}

fn run(racing: RacingConfig, jobs: usize) -> Study {
    let scenes: Vec<usize> = (0..40).collect();
    let mut s =
        Study::new(space()).with_direction(Direction::Maximize).with_sampler_name("random").unwrap().with_seed(5);
    s.optimize_racing(&Synthetic, &scenes, &racing, Budget::trials(60), jobs).unwrap();
    s
}

#[test]
fn racing_finds_the_same_best_with_fewer_scene_evaluations() {
    let plain = run(RacingConfig::disabled(), 2);
    let raced = run(RacingConfig::new(), 2);
    assert_eq!(plain.scene_evals(), 60 * 40);
    assert!(
        (raced.scene_evals() as f64) < 0.6 * plain.scene_evals() as f64,
        "racing spent {} of {}",
        raced.scene_evals(),
        plain.scene_evals()
    );
    assert!(raced.trials().iter().any(|t| t.state() == TrialState::Pruned));
    println!(
        "racing: {} scene evaluations vs {} without, best trial {} vs {}",
        raced.scene_evals(),
        plain.scene_evals(),
        raced.best_trial().unwrap().id,
        plain.best_trial().unwrap().id
    );
    // The random sampler proposes the same configs either way, so "same best" is exact.
    assert_eq!(plain.best_trial().unwrap().id, raced.best_trial().unwrap().id);
}

#[test]
fn racing_with_a_model_based_sampler_matches_the_unraced_quality() {
    let scenes: Vec<usize> = (0..40).collect();
    let go = |racing: RacingConfig| {
        let mut s = Study::new(space()).with_direction(Direction::Maximize).with_seed(2);
        s.optimize_racing(&Synthetic, &scenes, &racing, Budget::trials(40), 1).unwrap();
        let best = Synthetic::true_mean(&s.best_trial().unwrap().params);
        (best, s.scene_evals())
    };
    let (b_plain, e_plain) = go(RacingConfig::disabled());
    let (b_raced, e_raced) = go(RacingConfig::new());
    println!("default sampler: raced best {b_raced} in {e_raced} evals, plain {b_plain} in {e_plain}");
    assert!(b_raced > b_plain - 0.01, "raced {b_raced} vs plain {b_plain}");
    assert!(e_raced < e_plain);
}

#[test]
fn scene_budget_stops_the_run() {
    let scenes: Vec<usize> = (0..40).collect();
    let mut s = Study::new(space()).with_direction(Direction::Maximize);
    let budget = Budget::default().with_max_scene_evals(400);
    s.optimize_racing(&Synthetic, &scenes, &RacingConfig::disabled(), budget, 1).unwrap();
    assert_eq!(s.scene_evals(), 400);
    assert_eq!(s.trials().len(), 10);
}

#[test]
fn racing_settings_are_validated() {
    assert!(RacingConfig::new().with_alpha(0.0).is_err());
    assert!(RacingConfig::new().with_alpha(0.7).is_err());
    assert!(RacingConfig::new().with_block_size(0).is_err());
    assert!(RacingConfig::new().with_min_scenes(2).is_err());
    let mut s = Study::new(space());
    assert!(s.optimize_racing(&Synthetic, &[], &RacingConfig::new(), Budget::trials(3), 1).is_err());
    assert!(s.optimize_racing(&Synthetic, &[99], &RacingConfig::new(), Budget::trials(3), 1).is_err());
    assert!(s.optimize_racing(&Synthetic, &[0], &RacingConfig::new(), Budget::default(), 1).is_err());
}

#[test]
fn wilcoxon_p_value_is_exact_for_small_samples() {
    // Ten positive differences with distinct ranks: P(W+ >= 55) = 1 / 2^10.
    let cand: Vec<f64> = (1..=10).map(|i| i as f64).collect();
    let inc = vec![0.0; 10];
    let p = paired_worse_p_value(&cand, &inc, PairedTest::Wilcoxon);
    assert!((p - 1.0 / 1024.0).abs() < 1e-12);
    // Identical scores: no evidence at all.
    assert_eq!(paired_worse_p_value(&inc, &inc, PairedTest::Wilcoxon), 1.0);
    // Better candidate: large p.
    assert!(paired_worse_p_value(&inc, &cand, PairedTest::Wilcoxon) > 0.99);
}

#[test]
fn t_test_p_value_matches_the_t_distribution() {
    let inc = vec![0.0; 6];
    let cand = vec![1.0, 2.0, 1.5, 0.5, 1.2, 0.8];
    let p = paired_worse_p_value(&cand, &inc, PairedTest::TTest);
    // mean 1.1667, sd 0.5354, t = 5.337 with 5 df: one-sided p ~ 0.00155.
    assert!((p - 0.00155).abs() < 2e-4, "p = {p}");
    assert!(paired_worse_p_value(&inc, &cand, PairedTest::TTest) > 0.99);
}

#[test]
fn scene_split_is_seeded_disjoint_and_stratified() {
    let groups: Vec<&str> = (0..60).map(|i| if i % 3 == 0 { "box" } else { "bag" }).collect();
    let a = split_scenes(60, 0.25, Some(&groups), 1).unwrap();
    let b = split_scenes(60, 0.25, Some(&groups), 1).unwrap();
    let c = split_scenes(60, 0.25, Some(&groups), 2).unwrap();
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!(a.tune.len() + a.test.len(), 60);
    assert!(a.test.iter().all(|t| !a.tune.contains(t)));
    let boxes = a.test.iter().filter(|&&i| groups[i] == "box").count();
    assert_eq!(boxes, 5, "a quarter of the 20 boxes");
    assert_eq!(a.test.len(), 15);
    assert!(split_scenes::<&str>(60, 1.5, None, 0).is_err());
    assert!(split_scenes(3, 0.5, Some(&["a"]), 0).is_err());
}

/// Reference: the binomial tail summed with exact integer binomial coefficients.
fn sign_test_by_counting(better: usize, worse: usize) -> f64 {
    let n = better + worse;
    if n == 0 {
        return 1.0;
    }
    let k = better.min(worse);
    let mut c: u128 = 1; // C(n, 0)
    let mut tail: u128 = 0;
    for i in 0..=k {
        tail += c;
        c = c * (n - i) as u128 / (i + 1) as u128;
    }
    (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0)
}

#[test]
fn sign_test_matches_closed_form_cases() {
    use grasptune_tuner::sign_test_p_value;
    assert_eq!(sign_test_p_value(0, 0), 1.0);
    assert_eq!(sign_test_p_value(3, 3), 1.0);
    // 5 of 5 one way: 2 / 32.
    assert!((sign_test_p_value(5, 0) - 0.0625).abs() < 1e-12);
    assert!((sign_test_p_value(0, 5) - 0.0625).abs() < 1e-12);
    // 1 against 9: 2 (1 + 10) / 1024.
    assert!((sign_test_p_value(1, 9) - 22.0 / 1024.0).abs() < 1e-12);
    // One scene lost of one differing: no evidence at all.
    assert!((sign_test_p_value(0, 1) - 1.0).abs() < 1e-12);
}

proptest::proptest! {
    #[test]
    fn sign_test_matches_counting(better in 0usize..60, worse in 0usize..60) {
        let fast = grasptune_tuner::sign_test_p_value(better, worse);
        let slow = sign_test_by_counting(better, worse);
        proptest::prop_assert!((fast - slow).abs() < 1e-9 * slow.max(1e-300) + 1e-12, "{} vs {}", fast, slow);
    }
}
