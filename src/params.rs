//! What a tuner needs to know about an estimator's parameters: their names, ranges and kinds.
//!
//! Each parameter struct (`TwoFingerParams`, `SuctionParams`) implements [`Tunable`]: it lists the
//! parameters a tuner may search with their ranges ([`ParamSpec`]), reads and writes them by name, and
//! validates a whole set. The tuner crate itself knows nothing of these structs; `objective` adapts them.

use crate::error::{Error, Result};

/// How a searchable parameter varies.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamKind {
    /// A real number in `[low, high]`.
    Float {
        /// Lower bound (inclusive).
        low: f64,
        /// Upper bound (inclusive).
        high: f64,
        /// Search in log space (both bounds > 0).
        log: bool,
    },
    /// An integer in `[low, high]`.
    Int {
        /// Lower bound (inclusive).
        low: i64,
        /// Upper bound (inclusive).
        high: i64,
    },
    /// One of a fixed list of names.
    Categorical {
        /// The allowed values.
        choices: Vec<&'static str>,
    },
}

/// One searchable parameter: its name as in the config file (without the table prefix), its range,
/// its unit and a one-line description.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamSpec {
    /// Key in the config table, e.g. `edge_threshold`.
    pub name: &'static str,
    /// The range a tuner searches.
    pub kind: ParamKind,
    /// Unit as shown to users: "m", "deg", "px", "" ...
    pub unit: &'static str,
    /// What the parameter does, in one line.
    pub doc: &'static str,
}

impl ParamSpec {
    /// A float parameter searched linearly.
    pub const fn float(name: &'static str, low: f64, high: f64, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec { name, kind: ParamKind::Float { low, high, log: false }, unit, doc }
    }

    /// A float parameter searched in log space.
    pub const fn log_float(name: &'static str, low: f64, high: f64, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec { name, kind: ParamKind::Float { low, high, log: true }, unit, doc }
    }

    /// An integer parameter.
    pub const fn int(name: &'static str, low: i64, high: i64, unit: &'static str, doc: &'static str) -> Self {
        ParamSpec { name, kind: ParamKind::Int { low, high }, unit, doc }
    }
}

/// A value of a parameter, as read or written by name.
#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    /// A float or integer value.
    Num(f64),
    /// A categorical value.
    Cat(String),
}

impl ParamValue {
    /// The number, or an error naming `name`.
    pub fn num(&self, name: &str) -> Result<f64> {
        match self {
            ParamValue::Num(x) => Ok(*x),
            ParamValue::Cat(s) => Err(Error::param(name, format!("expected a number, got `{s}`"))),
        }
    }
}

/// A parameter struct that a tuner can search.
pub trait Tunable: Clone + Default {
    /// The config table the struct lives in (`two_finger` or `suction`).
    const TABLE: &'static str;

    /// Every parameter a tuner may search, with its range.
    fn search_space() -> Vec<ParamSpec>;

    /// The current value of the searchable parameter `name`.
    fn get(&self, name: &str) -> Result<ParamValue>;

    /// Sets the searchable parameter `name` (integers are rounded; no validation here).
    fn set(&mut self, name: &str, value: ParamValue) -> Result<()>;

    /// Checks every field's range and the relations between fields; the error names the key.
    fn validate(&self) -> Result<()>;
}

/// Checks that `value` is finite and inside `[low, high]`; the error names `table.name`.
pub fn check_range(table: &str, name: &str, value: f64, low: f64, high: f64) -> Result<()> {
    if !value.is_finite() {
        return Err(Error::param(format!("{table}.{name}"), format!("must be finite, got {value}")));
    }
    if value < low || value > high {
        return Err(Error::param(format!("{table}.{name}"), format!("must be in [{low}, {high}], got {value}")));
    }
    Ok(())
}
