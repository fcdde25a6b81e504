//! How a grasptune trial's parameters read in Optuna's schema: each parameter's distribution as
//! Optuna serialises it (`distribution_json`), and its value in Optuna's *internal*
//! representation (`trial_params.param_value`: the number itself for floats and integers, the
//! index into `choices` for categoricals). Pure functions, so they are tested without a database.
//!
//! A parameter the space fixes is recorded as a one-choice `CategoricalDistribution`, so every
//! reader sees the full configuration of a trial.

use grasptune_tuner::{Domain, ParamSpec, ParamValue, Params, SearchSpace};
use serde_json::{json, Value};

use crate::error::{Error, Result};

/// The `distribution_json` of `spec`, as Optuna 5 writes it.
pub(crate) fn distribution_json(spec: &ParamSpec) -> Value {
    match &spec.domain {
        Domain::Float { low, high, log } => json!({
            "name": "FloatDistribution",
            "attributes": {"step": null, "low": low, "high": high, "log": log},
        }),
        Domain::Int { low, high, log } => json!({
            "name": "IntDistribution",
            "attributes": {"log": log, "step": 1, "low": low, "high": high},
        }),
        Domain::Categorical { choices } => json!({
            "name": "CategoricalDistribution",
            "attributes": {"choices": choices},
        }),
        Domain::Fixed { value } => json!({
            "name": "CategoricalDistribution",
            "attributes": {"choices": [external_json(value)]},
        }),
    }
}

/// `value` of `spec` in Optuna's internal representation.
pub(crate) fn internal_value(spec: &ParamSpec, value: &ParamValue) -> Result<f64> {
    let wrong = || Error::param(&spec.name, format!("value {value} does not fit its domain"));
    match (&spec.domain, value) {
        (Domain::Float { .. }, ParamValue::Float(x)) => Ok(*x),
        (Domain::Int { .. }, ParamValue::Int(x)) => Ok(*x as f64),
        (Domain::Categorical { choices }, ParamValue::Cat(c)) => {
            choices.iter().position(|x| x == c).map(|i| i as f64).ok_or_else(wrong)
        }
        (Domain::Fixed { .. }, _) => Ok(0.0),
        _ => Err(wrong()),
    }
}

/// A parameter's value from its row (`distribution_json`, internal value), whoever wrote it.
pub(crate) fn external_value(name: &str, distribution_json: &str, internal: f64) -> Result<ParamValue> {
    let bad = |why: String| Error::param(name, why);
    let d: Value =
        serde_json::from_str(distribution_json).map_err(|e| bad(format!("unreadable distribution_json ({e})")))?;
    if !internal.is_finite() {
        return Err(bad(format!("value {internal} is not finite")));
    }
    match d["name"].as_str() {
        Some("FloatDistribution") | Some("UniformDistribution") | Some("LogUniformDistribution") => {
            Ok(ParamValue::Float(internal))
        }
        Some("IntDistribution") | Some("IntUniformDistribution") | Some("IntLogUniformDistribution") => {
            Ok(ParamValue::Int(internal.round() as i64))
        }
        Some("CategoricalDistribution") => {
            let choices = d["attributes"]["choices"].as_array().ok_or_else(|| bad("no choices".into()))?;
            let i = internal.round();
            let choice = (i >= 0.0).then(|| choices.get(i as usize)).flatten();
            let choice = choice.ok_or_else(|| bad(format!("choice index {internal} out of range")))?;
            value_from_json(choice).ok_or_else(|| bad(format!("choice {choice} is not a string or a number")))
        }
        other => Err(bad(format!("unknown distribution {other:?}"))),
    }
}

/// A JSON value (of `fixed_params`, or a categorical choice) as a parameter value.
pub(crate) fn value_from_json(v: &Value) -> Option<ParamValue> {
    match v {
        Value::String(s) => Some(ParamValue::Cat(s.clone())),
        Value::Number(n) => n.as_i64().map(ParamValue::Int).or_else(|| n.as_f64().map(ParamValue::Float)),
        _ => None,
    }
}

/// A parameter value as JSON (its external representation).
pub(crate) fn external_json(v: &ParamValue) -> Value {
    match v {
        ParamValue::Int(x) => json!(x),
        ParamValue::Float(x) => json!(x),
        ParamValue::Cat(s) => json!(s),
    }
}

/// A `fixed_params` object (Optuna's `enqueue_trial`) read over `space`: every searched
/// parameter must be present; a float given as an integer (`{"x": 1}`) is read as a float, and
/// fixed parameters take the space's value.
pub(crate) fn params_from_fixed(space: &SearchSpace, fixed: &Value) -> Result<Params> {
    let obj = fixed.as_object().ok_or_else(|| Error::Usage("fixed_params is not a JSON object".into()))?;
    let mut p = Params::new();
    for spec in space.params() {
        let value = match (&spec.domain, obj.get(&spec.name)) {
            (Domain::Fixed { value }, _) => value.clone(),
            (_, None) => {
                return Err(Error::Usage(format!(
                    "an enqueued trial does not set parameter `{}` (grasptune needs every searched parameter)",
                    spec.name
                )))
            }
            (Domain::Float { .. }, Some(v)) => match v.as_f64() {
                Some(x) => ParamValue::Float(x),
                None => return Err(Error::Usage(format!("enqueued `{}` = {v} is not a number", spec.name))),
            },
            (_, Some(v)) => value_from_json(v)
                .ok_or_else(|| Error::Usage(format!("enqueued `{}` = {v} is not a string or a number", spec.name)))?,
        };
        p.insert(&spec.name, value);
    }
    space.restrict(&p).map_err(|error| Error::Tuner { during: "enqueued trial", error })
}

/// `params` as a `fixed_params` object.
pub(crate) fn params_to_fixed(params: &Params) -> Value {
    Value::Object(params.iter().map(|(k, v)| (k.to_string(), external_json(v))).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn space() -> SearchSpace {
        SearchSpace::new()
            .with_float("x", -1.0, 2.5)
            .unwrap()
            .with_float_log("s", 1e-3, 10.0)
            .unwrap()
            .with_int("k", 1, 9)
            .unwrap()
            .with_categorical("c", &["rbf", "linear", "poly"])
            .unwrap()
            .with_fixed("f", ParamValue::Float(0.25))
            .unwrap()
    }

    #[test]
    fn values_round_trip_through_the_internal_representation_bit_for_bit() {
        let space = space();
        for u in [[0.0, 0.0, 0.0, 0.0], [0.123456789, 0.7, 0.5, 0.99], [1.0, 1.0, 1.0, 0.4]] {
            let p = space.from_unit(&u).unwrap();
            for spec in space.params() {
                let v = p.get(&spec.name).unwrap();
                let d = distribution_json(spec).to_string();
                let back = external_value(&spec.name, &d, internal_value(spec, v).unwrap()).unwrap();
                match (v, &back) {
                    (ParamValue::Float(a), ParamValue::Float(b)) => assert_eq!(a.to_bits(), b.to_bits()),
                    _ => assert_eq!(v, &back, "{}", spec.name),
                }
            }
            let fixed = params_to_fixed(&p);
            assert_eq!(params_from_fixed(&space, &serde_json::from_str(&fixed.to_string()).unwrap()).unwrap(), p);
        }
    }

    #[test]
    fn distributions_read_as_optuna_writes_them() {
        let space = space();
        let d: Vec<Value> = space.params().iter().map(distribution_json).collect();
        assert_eq!(
            d[0],
            json!({"name": "FloatDistribution", "attributes": {"low": -1.0, "high": 2.5, "log": false, "step": null}})
        );
        assert_eq!(d[1]["attributes"]["log"], json!(true));
        assert_eq!(
            d[2],
            json!({"name": "IntDistribution", "attributes": {"low": 1, "high": 9, "log": false, "step": 1}})
        );
        assert_eq!(
            d[3],
            json!({"name": "CategoricalDistribution", "attributes": {"choices": ["rbf", "linear", "poly"]}})
        );
        assert_eq!(d[4], json!({"name": "CategoricalDistribution", "attributes": {"choices": [0.25]}}));
        let d: Vec<String> = d.iter().map(Value::to_string).collect();
        // A row Optuna wrote (its key order, a categorical index).
        let optuna = r#"{"name": "CategoricalDistribution", "attributes": {"choices": ["a", "b"]}}"#;
        assert_eq!(external_value("c", optuna, 1.0).unwrap(), ParamValue::Cat("b".into()));
        assert!(external_value("c", optuna, 2.0).unwrap_err().to_string().contains("out of range"));
        assert!(external_value("c", "{", 0.0).unwrap_err().to_string().contains("unreadable"));
        assert!(external_value("x", &d[0], f64::NAN).is_err());
    }

    #[test]
    fn enqueued_trials_must_set_every_searched_parameter() {
        let space = space();
        let partial = json!({"x": 1, "s": 0.1, "k": 3});
        assert!(params_from_fixed(&space, &partial).unwrap_err().to_string().contains("`c`"));
        let full = json!({"x": 1, "s": 0.1, "k": 3, "c": "poly"});
        let p = params_from_fixed(&space, &full).unwrap();
        assert_eq!(p.get("x"), Some(&ParamValue::Float(1.0)));
        assert_eq!(p.get("f"), Some(&ParamValue::Float(0.25)));
        assert!(params_from_fixed(&space, &json!({"x": 1, "s": 0.1, "k": 3, "c": "cubic"})).is_err());
        assert!(params_from_fixed(&space, &json!([1, 2])).is_err());
    }
}
