//! The bridge between an estimator's [`Tunable`] parameters and the generic tuner's search space.

use grasptune_tuner::{ParamValue as TunerValue, Params, SearchSpace};

use crate::error::{Error, Result};
use crate::params::{ParamKind, ParamValue, Tunable};

/// The tuner's search space for `P`, with the parameters named in `pinned` fixed at their values.
pub fn search_space<P: Tunable>(pinned: &[(String, ParamValue)]) -> Result<SearchSpace> {
    let specs = P::search_space();
    for (name, _) in pinned {
        if !specs.iter().any(|s| s.name == name) {
            let names: Vec<&str> = specs.iter().map(|s| s.name).collect();
            return Err(Error::param(
                format!("{}.{name}", P::TABLE),
                format!("not a searchable {} parameter; expected one of {}", P::TABLE, names.join(", ")),
            ));
        }
    }
    let tuner_err = |error| Error::Tuner { during: "search space", error };
    let mut space = SearchSpace::new();
    for spec in specs {
        if let Some((_, value)) = pinned.iter().find(|(n, _)| n == spec.name) {
            let v = match (value, &spec.kind) {
                (ParamValue::Num(x), ParamKind::Int { .. }) => TunerValue::Int(x.round() as i64),
                (ParamValue::Num(x), _) => TunerValue::Float(*x),
                (ParamValue::Cat(s), _) => TunerValue::Cat(s.clone()),
            };
            space = space.with_fixed(spec.name, v).map_err(tuner_err)?;
            continue;
        }
        space = match spec.kind {
            ParamKind::Float { low, high, log: false } => space.with_float(spec.name, low, high),
            ParamKind::Float { low, high, log: true } => space.with_float_log(spec.name, low, high),
            ParamKind::Int { low, high } => space.with_int(spec.name, low, high),
            ParamKind::Categorical { ref choices } => space.with_categorical(spec.name, choices),
        }
        .map_err(tuner_err)?;
    }
    Ok(space)
}

/// `base` with every value of `params` set by name (names unknown to `P` are errors).
pub fn apply<P: Tunable>(base: &P, params: &Params) -> Result<P> {
    let mut p = base.clone();
    for (name, value) in params.iter() {
        let v = match value {
            TunerValue::Float(x) => ParamValue::Num(*x),
            TunerValue::Int(i) => ParamValue::Num(*i as f64),
            TunerValue::Cat(s) => ParamValue::Cat(s.clone()),
        };
        p.set(name, v)?;
    }
    Ok(p)
}

/// The values of `P`'s searchable parameters in `p`, as tuner params (for reports of the default).
pub fn current<P: Tunable>(p: &P) -> Result<Vec<(String, ParamValue)>> {
    P::search_space().iter().map(|s| Ok((s.name.to_string(), p.get(s.name)?))).collect()
}

/// `p`'s searchable parameters as tuner params: the point a study enqueues as its trial 0, so
/// that tuning starts from (and never reports a best below) the config it is meant to improve.
pub fn as_tuner_params<P: Tunable>(p: &P) -> Result<Params> {
    let mut out = Params::new();
    for spec in P::search_space() {
        let v = match (p.get(spec.name)?, &spec.kind) {
            (ParamValue::Num(x), ParamKind::Int { .. }) => TunerValue::Int(x.round() as i64),
            (ParamValue::Num(x), _) => TunerValue::Float(x),
            (ParamValue::Cat(s), _) => TunerValue::Cat(s),
        };
        out.insert(spec.name, v);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::suction::SuctionParams;
    use crate::two_finger::TwoFingerParams;

    fn round_trip<P: Tunable + PartialEq + std::fmt::Debug>() {
        let space = search_space::<P>(&[]).unwrap();
        assert_eq!(space.dim(), P::search_space().len());
        // Any point of the cube decodes to a parameter set that applies and validates.
        for t in [0.0, 0.25, 0.5, 0.75, 1.0] {
            let unit = vec![t; space.dim()];
            let params = space.from_unit(&unit).unwrap();
            let p = apply(&P::default(), &params).unwrap();
            for spec in P::search_space() {
                assert!(p.get(spec.name).is_ok());
            }
        }
    }

    #[test]
    fn every_searchable_parameter_maps_to_the_tuner_and_back() {
        round_trip::<TwoFingerParams>();
        round_trip::<SuctionParams>();
    }

    fn defaults_are_a_point_of_the_space<P: Tunable + PartialEq + std::fmt::Debug>() {
        // The defaults lie inside their search ranges (else trial 0 would be clamped and not be
        // the default) and come back unchanged through the tuner.
        let space = search_space::<P>(&[]).unwrap();
        let point = as_tuner_params(&P::default()).unwrap();
        assert_eq!(space.restrict(&point).unwrap(), point, "{} defaults outside their ranges", P::TABLE);
        assert_eq!(apply(&P::default(), &point).unwrap(), P::default());
    }

    #[test]
    fn the_default_configs_are_points_of_their_search_spaces() {
        defaults_are_a_point_of_the_space::<TwoFingerParams>();
        defaults_are_a_point_of_the_space::<SuctionParams>();
    }

    #[test]
    fn pinned_parameters_are_fixed_and_unknown_pins_are_named() {
        let name = TwoFingerParams::search_space()[0].name.to_string();
        let value = TwoFingerParams::default().get(&name).unwrap();
        let space = search_space::<TwoFingerParams>(&[(name.clone(), value)]).unwrap();
        assert_eq!(space.dim(), TwoFingerParams::search_space().len() - 1);
        let err = search_space::<TwoFingerParams>(&[("no_such".into(), ParamValue::Num(1.0))]).unwrap_err();
        assert!(err.to_string().contains("no_such"), "{err}");
    }
}
