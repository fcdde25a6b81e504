//! Search spaces: domains, the unit-cube mapping, pinned values and bad input.

use grasptune_tuner::{Domain, ParamValue, Params, SearchSpace, TunerError};
use proptest::prelude::*;

fn mixed_space() -> SearchSpace {
    SearchSpace::new()
        .with_float("a", -3.0, 7.0)
        .unwrap()
        .with_float_log("lr", 1e-5, 1e-1)
        .unwrap()
        .with_int("n", -4, 9)
        .unwrap()
        .with_int_log("k", 1, 1000)
        .unwrap()
        .with_categorical("c", &["x", "y", "z"])
        .unwrap()
        .with_fixed("pinned", ParamValue::Float(0.25))
        .unwrap()
}

#[test]
fn invalid_bounds_are_rejected() {
    assert!(matches!(SearchSpace::new().with_float("a", 1.0, 1.0), Err(TunerError::InvalidBounds { .. })));
    assert!(SearchSpace::new().with_float("a", 2.0, 1.0).is_err());
    assert!(SearchSpace::new().with_float("a", f64::NAN, 1.0).is_err());
    assert!(SearchSpace::new().with_float("a", 0.0, f64::INFINITY).is_err());
    assert!(SearchSpace::new().with_int("n", 3, 3).is_err());
}

#[test]
fn log_scale_requires_positive_low() {
    assert!(matches!(SearchSpace::new().with_float_log("a", 0.0, 1.0), Err(TunerError::LogNeedsPositive { .. })));
    assert!(SearchSpace::new().with_int_log("n", 0, 10).is_err());
    assert!(SearchSpace::new().with_int_log("n", 1, 10).is_ok());
}

#[test]
fn empty_or_repeated_choices_are_rejected() {
    assert!(matches!(SearchSpace::new().with_categorical("c", &[]), Err(TunerError::InvalidChoices { .. })));
    assert!(SearchSpace::new().with_categorical("c", &["a", "a"]).is_err());
}

#[test]
fn duplicate_and_empty_names_are_rejected() {
    let s = SearchSpace::new().with_float("a", 0.0, 1.0).unwrap();
    assert!(matches!(s.clone().with_int("a", 0, 3), Err(TunerError::DuplicateName { .. })));
    assert!(matches!(s.with_int("", 0, 3), Err(TunerError::EmptyName)));
}

#[test]
fn fixed_values_take_no_dimension_and_appear_in_params() {
    let s = mixed_space();
    assert_eq!(s.params().len(), 6);
    assert_eq!(s.dim(), 5);
    let p = s.from_unit(&[0.5; 5]).unwrap();
    assert_eq!(p.get_f64("pinned").unwrap(), 0.25);
}

#[test]
fn fix_pins_an_existing_parameter_inside_its_domain() {
    let s = mixed_space().fix("n", ParamValue::Int(2)).unwrap();
    assert_eq!(s.dim(), 4);
    assert!(matches!(s.params().iter().find(|p| p.name == "n").unwrap().domain, Domain::Fixed { .. }));
    for u in [0.0, 0.3, 1.0] {
        assert_eq!(s.from_unit(&[u; 4]).unwrap().get_i64("n").unwrap(), 2);
    }
    assert!(mixed_space().fix("n", ParamValue::Int(100)).is_err());
    assert!(mixed_space().fix("c", ParamValue::Cat("w".into())).is_err());
    assert!(mixed_space().fix("nope", ParamValue::Int(1)).is_err());
}

#[test]
fn wrong_point_length_is_an_error() {
    assert!(matches!(mixed_space().from_unit(&[0.5; 3]), Err(TunerError::DimensionMismatch { expected: 5, got: 3 })));
}

#[test]
fn getters_check_types() {
    let p = mixed_space().from_unit(&[0.1, 0.2, 0.3, 0.4, 0.9]).unwrap();
    assert!(p.get_f64("a").is_ok());
    assert!(p.get_i64("n").is_ok());
    assert!(p.get_f64("n").is_ok(), "integers widen to f64");
    assert_eq!(p.get_str("c").unwrap(), "z");
    assert!(matches!(p.get_i64("a"), Err(TunerError::WrongType { .. })));
    assert!(matches!(p.get_str("a"), Err(TunerError::WrongType { .. })));
    assert!(matches!(p.get_f64("zz"), Err(TunerError::UnknownParam { .. })));
}

#[test]
fn params_serde_round_trip_keeps_ints_and_floats_apart() {
    let p = Params::new()
        .with("f", ParamValue::Float(3.0))
        .with("i", ParamValue::Int(3))
        .with("c", ParamValue::Cat("rbf".into()));
    let s = serde_json::to_string(&p).unwrap();
    let back: Params = serde_json::from_str(&s).unwrap();
    assert_eq!(back, p);
}

#[test]
fn integer_bins_give_every_value_an_equal_share() {
    let s = SearchSpace::new().with_int("n", 0, 3).unwrap();
    let mut counts = [0usize; 4];
    for i in 0..4000 {
        let u = (i as f64 + 0.5) / 4000.0;
        counts[s.from_unit(&[u]).unwrap().get_i64("n").unwrap() as usize] += 1;
    }
    assert_eq!(counts, [1000; 4]);
}

#[test]
fn log_float_decodes_geometrically() {
    let s = SearchSpace::new().with_float_log("lr", 1e-4, 1.0).unwrap();
    let mid = s.from_unit(&[0.5]).unwrap().get_f64("lr").unwrap();
    assert!((mid - 1e-2).abs() < 1e-12);
}

proptest! {
    #[test]
    fn decoding_any_point_stays_in_bounds(u in proptest::collection::vec(-2.0f64..3.0, 5)) {
        let s = mixed_space();
        let p = s.from_unit(&u).unwrap();
        let a = p.get_f64("a").unwrap();
        prop_assert!((-3.0..=7.0).contains(&a));
        let lr = p.get_f64("lr").unwrap();
        prop_assert!((1e-5..=1e-1).contains(&lr));
        let n = p.get_i64("n").unwrap();
        prop_assert!((-4..=9).contains(&n));
        let k = p.get_i64("k").unwrap();
        prop_assert!((1..=1000).contains(&k));
        prop_assert!(["x", "y", "z"].contains(&p.get_str("c").unwrap()));
        let back = s.to_unit(&p).unwrap();
        prop_assert!(back.iter().all(|v| (0.0..=1.0).contains(v)));
    }

    #[test]
    fn params_survive_the_unit_cube_round_trip(u in proptest::collection::vec(0.0f64..=1.0, 5)) {
        let s = mixed_space();
        let p = s.from_unit(&u).unwrap();
        let q = s.from_unit(&s.to_unit(&p).unwrap()).unwrap();
        prop_assert_eq!(p.get_i64("n").unwrap(), q.get_i64("n").unwrap());
        prop_assert_eq!(p.get_i64("k").unwrap(), q.get_i64("k").unwrap());
        prop_assert_eq!(p.get_str("c").unwrap(), q.get_str("c").unwrap());
        let (a, b) = (p.get_f64("a").unwrap(), q.get_f64("a").unwrap());
        prop_assert!((a - b).abs() <= 1e-9 * (1.0 + a.abs()));
        let (a, b) = (p.get_f64("lr").unwrap(), q.get_f64("lr").unwrap());
        prop_assert!((a - b).abs() <= 1e-9 * a);
    }

    #[test]
    fn float_coordinates_round_trip(u in 0.0f64..=1.0) {
        let s = SearchSpace::new().with_float("a", -1.0, 4.0).unwrap();
        let back = s.to_unit(&s.from_unit(&[u]).unwrap()).unwrap()[0];
        prop_assert!((back - u).abs() < 1e-12);
    }
}

#[test]
fn nan_coordinates_decode_to_the_centre() {
    let s = SearchSpace::new().with_float("a", 0.0, 2.0).unwrap();
    assert_eq!(s.from_unit(&[f64::NAN]).unwrap().get_f64("a").unwrap(), 1.0);
}
