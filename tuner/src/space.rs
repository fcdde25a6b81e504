//! Search spaces: ordered named parameters, their validation, and the mapping to and from
//! the unit cube `[0,1]^d` on which every sampler works.
//!
//! Samplers never see parameter types. They propose points in the unit cube of the
//! *searched* dimensions (fixed parameters take no dimension), and the space decodes them:
//! floats linearly or in log-space, integers by equal-width bins (so every integer gets the
//! same share of the cube), categoricals by equal-width bins. Decoding clamps, so any point,
//! even outside the cube, gives valid parameters.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::error::{Result, TunerError};

/// The value of one parameter.
///
/// Serialised untagged (`3`, `0.5`, `"rbf"`); `Int` is tried before `Float` so integers read back
/// as integers (serde_json writes floats with a decimal point).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParamValue {
    /// An integer parameter.
    Int(i64),
    /// A real parameter.
    Float(f64),
    /// A categorical choice.
    Cat(String),
}

impl std::fmt::Display for ParamValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ParamValue::Int(v) => write!(f, "{v}"),
            ParamValue::Float(v) => write!(f, "{v}"),
            ParamValue::Cat(v) => write!(f, "{v}"),
        }
    }
}

/// The domain of one parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Domain {
    /// A real interval `[low, high]`, searched linearly or in log-space.
    Float {
        /// Lower bound.
        low: f64,
        /// Upper bound.
        high: f64,
        /// Search in log-space.
        log: bool,
    },
    /// An integer interval `[low, high]`, searched linearly or in log-space.
    Int {
        /// Lower bound (inclusive).
        low: i64,
        /// Upper bound (inclusive).
        high: i64,
        /// Search in log-space.
        log: bool,
    },
    /// One of a list of string choices.
    Categorical {
        /// The choices, in order.
        choices: Vec<String>,
    },
    /// A value pinned by the user: reported in every trial, never searched.
    Fixed {
        /// The pinned value.
        value: ParamValue,
    },
}

/// A named parameter.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ParamSpec {
    /// Unique name.
    pub name: String,
    /// What values it takes.
    pub domain: Domain,
}

/// What kind of coordinate a searched dimension is, for samplers that treat categoricals
/// differently (TPE's categorical kernel).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DimKind {
    /// A real or integer coordinate, ordered.
    Numeric,
    /// An unordered choice among `n` bins of the unit interval.
    Categorical(usize),
}

/// An ordered list of named parameters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SearchSpace {
    params: Vec<ParamSpec>,
}

/// One parameter assignment: name -> value.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct Params {
    values: BTreeMap<String, ParamValue>,
}

impl Params {
    /// An empty assignment.
    pub fn new() -> Self {
        Self::default()
    }

    /// Sets a value (builder style).
    pub fn with(mut self, name: &str, value: ParamValue) -> Self {
        self.values.insert(name.to_string(), value);
        self
    }

    /// Sets a value.
    pub fn insert(&mut self, name: &str, value: ParamValue) {
        self.values.insert(name.to_string(), value);
    }

    /// The value of `name`, if present.
    pub fn get(&self, name: &str) -> Option<&ParamValue> {
        self.values.get(name)
    }

    /// A real parameter's value; integers are widened, since a caller asking for a float
    /// of an integer parameter loses nothing.
    pub fn get_f64(&self, name: &str) -> Result<f64> {
        match self.lookup(name)? {
            ParamValue::Float(v) => Ok(*v),
            ParamValue::Int(v) => Ok(*v as f64),
            ParamValue::Cat(_) => Err(TunerError::WrongType { name: name.to_string(), expected: "a number" }),
        }
    }

    /// An integer parameter's value.
    pub fn get_i64(&self, name: &str) -> Result<i64> {
        match self.lookup(name)? {
            ParamValue::Int(v) => Ok(*v),
            _ => Err(TunerError::WrongType { name: name.to_string(), expected: "an integer" }),
        }
    }

    /// A categorical parameter's value.
    pub fn get_str(&self, name: &str) -> Result<&str> {
        match self.lookup(name)? {
            ParamValue::Cat(v) => Ok(v),
            _ => Err(TunerError::WrongType { name: name.to_string(), expected: "a categorical choice" }),
        }
    }

    /// All values, by name.
    pub fn iter(&self) -> impl Iterator<Item = (&str, &ParamValue)> {
        self.values.iter().map(|(k, v)| (k.as_str(), v))
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    /// True when there are no values.
    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    fn lookup(&self, name: &str) -> Result<&ParamValue> {
        self.values.get(name).ok_or_else(|| TunerError::UnknownParam { name: name.to_string() })
    }
}

/// Clamps a unit coordinate; NaN goes to the centre so a broken sampler cannot produce
/// out-of-bounds parameters.
fn clamp_unit(u: f64) -> f64 {
    if u.is_nan() {
        0.5
    } else {
        u.clamp(0.0, 1.0)
    }
}

impl SearchSpace {
    /// An empty space.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a real parameter on `[low, high]`, searched linearly.
    pub fn with_float(self, name: &str, low: f64, high: f64) -> Result<Self> {
        self.push(name, Domain::Float { low, high, log: false })
    }

    /// Adds a real parameter on `[low, high]`, searched in log-space (`low > 0`).
    pub fn with_float_log(self, name: &str, low: f64, high: f64) -> Result<Self> {
        self.push(name, Domain::Float { low, high, log: true })
    }

    /// Adds an integer parameter on `[low, high]` (inclusive).
    pub fn with_int(self, name: &str, low: i64, high: i64) -> Result<Self> {
        self.push(name, Domain::Int { low, high, log: false })
    }

    /// Adds an integer parameter on `[low, high]`, searched in log-space (`low >= 1`).
    pub fn with_int_log(self, name: &str, low: i64, high: i64) -> Result<Self> {
        self.push(name, Domain::Int { low, high, log: true })
    }

    /// Adds a categorical parameter.
    pub fn with_categorical(self, name: &str, choices: &[&str]) -> Result<Self> {
        let choices = choices.iter().map(|s| s.to_string()).collect();
        self.push(name, Domain::Categorical { choices })
    }

    /// Adds a parameter whose value is fixed.
    pub fn with_fixed(self, name: &str, value: ParamValue) -> Result<Self> {
        self.push(name, Domain::Fixed { value })
    }

    /// Pins an existing parameter to `value` (the user overrides the search). The value must
    /// lie in the parameter's domain, so a pinned run stays comparable with searched ones.
    pub fn fix(mut self, name: &str, value: ParamValue) -> Result<Self> {
        let idx = self
            .params
            .iter()
            .position(|p| p.name == name)
            .ok_or_else(|| TunerError::UnknownParam { name: name.to_string() })?;
        let ok = match (&self.params[idx].domain, &value) {
            (Domain::Float { low, high, .. }, ParamValue::Float(v)) => *v >= *low && *v <= *high,
            (Domain::Int { low, high, .. }, ParamValue::Int(v)) => v >= low && v <= high,
            (Domain::Categorical { choices }, ParamValue::Cat(v)) => choices.contains(v),
            (Domain::Fixed { .. }, _) => true,
            _ => false,
        };
        if !ok {
            return Err(TunerError::InvalidSetting {
                what: "fix",
                reason: format!("value {value} is outside the domain of `{name}`"),
            });
        }
        self.params[idx].domain = Domain::Fixed { value };
        Ok(self)
    }

    /// Builds a space from specs, validating each (used when reading a journal header).
    pub fn from_specs(specs: Vec<ParamSpec>) -> Result<Self> {
        specs.into_iter().try_fold(SearchSpace::new(), |s, p| s.push(&p.name, p.domain))
    }

    fn push(mut self, name: &str, domain: Domain) -> Result<Self> {
        if name.is_empty() {
            return Err(TunerError::EmptyName);
        }
        if self.params.iter().any(|p| p.name == name) {
            return Err(TunerError::DuplicateName { name: name.to_string() });
        }
        let bad_bounds = |low: f64, high: f64| TunerError::InvalidBounds { name: name.to_string(), low, high };
        match &domain {
            Domain::Float { low, high, log } => {
                if !(low.is_finite() && high.is_finite() && low < high) {
                    return Err(bad_bounds(*low, *high));
                }
                if *log && *low <= 0.0 {
                    return Err(TunerError::LogNeedsPositive { name: name.to_string(), low: *low });
                }
            }
            Domain::Int { low, high, log } => {
                if low >= high {
                    return Err(bad_bounds(*low as f64, *high as f64));
                }
                // Log bins run over [low - 0.5, high + 0.5], which needs low >= 1.
                if *log && *low < 1 {
                    return Err(TunerError::LogNeedsPositive { name: name.to_string(), low: *low as f64 });
                }
            }
            Domain::Categorical { choices } => {
                if choices.is_empty() {
                    return Err(TunerError::InvalidChoices { name: name.to_string(), reason: "no choices".into() });
                }
                for (i, c) in choices.iter().enumerate() {
                    if choices[..i].contains(c) {
                        return Err(TunerError::InvalidChoices {
                            name: name.to_string(),
                            reason: format!("`{c}` appears twice"),
                        });
                    }
                }
            }
            Domain::Fixed { value } => {
                if let ParamValue::Float(v) = value {
                    if !v.is_finite() {
                        return Err(TunerError::InvalidFixed { name: name.to_string() });
                    }
                }
            }
        }
        self.params.push(ParamSpec { name: name.to_string(), domain });
        Ok(self)
    }

    /// All parameters, in order (fixed ones included).
    pub fn params(&self) -> &[ParamSpec] {
        &self.params
    }

    /// The searched parameters, in order: the coordinates of the unit cube.
    pub fn searched(&self) -> impl Iterator<Item = &ParamSpec> {
        self.params.iter().filter(|p| !matches!(p.domain, Domain::Fixed { .. }))
    }

    /// Number of searched dimensions.
    pub fn dim(&self) -> usize {
        self.searched().count()
    }

    /// The kind of each searched dimension.
    pub fn dim_kinds(&self) -> Vec<DimKind> {
        self.searched()
            .map(|p| match &p.domain {
                Domain::Categorical { choices } => DimKind::Categorical(choices.len()),
                _ => DimKind::Numeric,
            })
            .collect()
    }

    /// Decodes a unit-cube point (one coordinate per searched parameter) into parameters.
    /// Coordinates are clamped to `[0,1]` first.
    pub fn from_unit(&self, u: &[f64]) -> Result<Params> {
        let d = self.dim();
        if u.len() != d {
            return Err(TunerError::DimensionMismatch { expected: d, got: u.len() });
        }
        let mut out = Params::new();
        let mut k = 0;
        for p in &self.params {
            let value = match &p.domain {
                Domain::Fixed { value } => value.clone(),
                dom => {
                    let x = clamp_unit(u[k]);
                    k += 1;
                    decode(dom, x)
                }
            };
            out.values.insert(p.name.clone(), value);
        }
        Ok(out)
    }

    /// `params` as this space would hand them out: every parameter of the space (fixed ones
    /// at the space's value, searched ones as given, clamped to their bounds) and nothing
    /// else. Missing, mistyped or unknown-choice searched values are errors, as in
    /// [`SearchSpace::to_unit`].
    pub fn restrict(&self, params: &Params) -> Result<Params> {
        // to_unit checks presence, types and choices.
        self.to_unit(params)?;
        let mut out = Params::new();
        for p in &self.params {
            let value = match (&p.domain, params.lookup(&p.name)) {
                (Domain::Fixed { value }, _) => value.clone(),
                (Domain::Float { low, high, .. }, Ok(ParamValue::Float(x))) => ParamValue::Float(x.clamp(*low, *high)),
                (Domain::Int { low, high, .. }, Ok(ParamValue::Int(x))) => ParamValue::Int((*x).clamp(*low, *high)),
                (_, Ok(v)) => v.clone(),
                (_, Err(e)) => return Err(e),
            };
            out.values.insert(p.name.clone(), value);
        }
        Ok(out)
    }

    /// Encodes parameters as a unit-cube point (the centre of the bin for integers and
    /// categoricals). Values outside the bounds are clamped.
    pub fn to_unit(&self, params: &Params) -> Result<Vec<f64>> {
        let mut out = Vec::with_capacity(self.dim());
        for p in self.searched() {
            let v = params.lookup(&p.name)?;
            let wrong = |expected| TunerError::WrongType { name: p.name.clone(), expected };
            let u = match (&p.domain, v) {
                (Domain::Float { low, high, log }, ParamValue::Float(x)) => {
                    let x = x.clamp(*low, *high);
                    if *log {
                        (x.ln() - low.ln()) / (high.ln() - low.ln())
                    } else {
                        (x - low) / (high - low)
                    }
                }
                (Domain::Float { .. }, _) => return Err(wrong("a float")),
                (Domain::Int { low, high, log }, ParamValue::Int(x)) => {
                    let x = (*x).clamp(*low, *high);
                    if *log {
                        let (a, b) = ((*low as f64 - 0.5).ln(), (*high as f64 + 0.5).ln());
                        ((x as f64).ln() - a) / (b - a)
                    } else {
                        let n = (high - low + 1) as f64;
                        ((x - low) as f64 + 0.5) / n
                    }
                }
                (Domain::Int { .. }, _) => return Err(wrong("an integer")),
                (Domain::Categorical { choices }, ParamValue::Cat(c)) => {
                    let i = choices
                        .iter()
                        .position(|x| x == c)
                        .ok_or_else(|| TunerError::UnknownChoice { name: p.name.clone(), value: c.clone() })?;
                    (i as f64 + 0.5) / choices.len() as f64
                }
                (Domain::Categorical { .. }, _) => return Err(wrong("a categorical choice")),
                (Domain::Fixed { .. }, _) => unreachable!("searched() skips fixed parameters"),
            };
            out.push(clamp_unit(u));
        }
        Ok(out)
    }
}

fn decode(dom: &Domain, x: f64) -> ParamValue {
    match dom {
        Domain::Float { low, high, log } => {
            let v = if *log { (low.ln() + x * (high.ln() - low.ln())).exp() } else { low + x * (high - low) };
            // Rounding in exp/ln can step a hair outside the bounds.
            ParamValue::Float(v.clamp(*low, *high))
        }
        Domain::Int { low, high, log } => {
            let v = if *log {
                let (a, b) = ((*low as f64 - 0.5).ln(), (*high as f64 + 0.5).ln());
                (a + x * (b - a)).exp().round() as i64
            } else {
                let n = (high - low + 1) as f64;
                low + ((x * n).floor() as i64).min(high - low)
            };
            ParamValue::Int(v.clamp(*low, *high))
        }
        Domain::Categorical { choices } => {
            let k = choices.len();
            let i = ((x * k as f64).floor() as usize).min(k - 1);
            ParamValue::Cat(choices[i].clone())
        }
        Domain::Fixed { value } => value.clone(),
    }
}
