//! Parameter importance from finished trials.

use grasptune_tuner::{param_importance, SearchSpace, Study};

#[test]
fn importance_ranks_the_parameter_that_matters_first_and_sums_to_one() {
    let space = SearchSpace::new()
        .with_float("big", 0.0, 1.0)
        .unwrap()
        .with_float("small", 0.0, 1.0)
        .unwrap()
        .with_float("none", 0.0, 1.0)
        .unwrap()
        .with_categorical("cat", &["a", "b"])
        .unwrap();
    let mut s = Study::new(space.clone()).with_sampler_name("random").unwrap().with_seed(4);
    s.optimize(
        |p| {
            let c = if p.get_str("cat").unwrap() == "a" { 0.0 } else { 1.5 };
            10.0 * p.get_f64("big").unwrap() + 2.0 * p.get_f64("small").unwrap() + c
        },
        300,
        1,
    )
    .unwrap();
    let imp = param_importance(&space, s.trials());
    assert_eq!(imp.len(), 4);
    assert_eq!(imp[0].0, "big");
    let total: f64 = imp.iter().map(|x| x.1).sum();
    assert!((total - 1.0).abs() < 1e-9);
    let none = imp.iter().find(|x| x.0 == "none").unwrap().1;
    assert!(none < 0.05, "irrelevant parameter got {none}");
}

#[test]
fn importance_with_too_few_trials_is_an_even_split() {
    let space = SearchSpace::new().with_float("a", 0.0, 1.0).unwrap().with_int("b", 0, 3).unwrap();
    let imp = param_importance(&space, &[]);
    assert_eq!(imp.len(), 2);
    assert!(imp.iter().all(|x| (x.1 - 0.5).abs() < 1e-12));
}
