//! The TOML config file: one `[two_finger]` and one `[suction]` table of estimator parameters, and an
//! optional `[provenance]` table that `tune` writes (dataset, split, seed, sampler, scores, version).
//!
//! Unknown keys are errors naming the key and the line; every value is range-checked by the
//! parameter struct's [`Tunable::validate`], whose error names `table.key`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hand::{SuctionHand, TwoFingerHand};
use crate::params::Tunable;
use crate::sim::{Hand, ObjectKind};
use crate::suction::SuctionParams;
use crate::two_finger::TwoFingerParams;

/// A whole config file. Missing tables and keys take their documented defaults.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Where a tuned config came from (free-form; written by `tune`, ignored by `detect`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<toml::Table>,
    /// Two-finger estimator parameters.
    #[serde(default)]
    pub two_finger: TwoFingerParams,
    /// Suction estimator parameters.
    #[serde(default)]
    pub suction: SuctionParams,
}

impl Config {
    /// Parses and validates config text; `path` is only used in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Config> {
        let config: Config = toml::from_str(text).map_err(|e| Error::Config {
            path: path.to_path_buf(),
            reason: moved_key(text).unwrap_or_else(|| one_line_toml_error(text, &e)),
        })?;
        config.validate().map_err(|e| Error::Config { path: path.to_path_buf(), reason: e.to_string() })?;
        Ok(config)
    }

    /// Reads and validates a config file.
    pub fn load(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Config::parse(path, &text)
    }

    /// The defaults for scenes of object type `kind` (`None` = the generic defaults): the suction
    /// cup is the one the type's cell carries ([`ObjectKind::suction_cup_radius`]).
    pub fn for_object(kind: Option<ObjectKind>) -> Config {
        let mut config = Config::default();
        if let Some(k) = kind {
            config.suction.hand.cup_radius = k.suction_cup_radius();
        }
        config
    }

    /// Parses config text over `base`: the keys the text sets replace `base`'s, the others keep
    /// `base`'s values (not the generic defaults). Errors as [`Config::parse`].
    pub fn parse_over(path: &Path, text: &str, base: &Config) -> Result<Config> {
        // Parsed alone first, for the messages with line numbers and the range checks.
        Config::parse(path, text)?;
        let user: toml::Table = toml::from_str(text).expect("parsed above");
        let mut merged: toml::Table = toml::from_str(&base.to_toml()).expect("a config serialises to a table");
        merge_tables(&mut merged, user);
        let config: Config = merged.try_into().map_err(|e: toml::de::Error| Error::Config {
            path: path.to_path_buf(),
            reason: e.message().to_string(),
        })?;
        config.validate().map_err(|e| Error::Config { path: path.to_path_buf(), reason: e.to_string() })?;
        Ok(config)
    }

    /// Reads a config file over `base` (see [`Config::parse_over`]).
    pub fn load_over(path: &Path, base: &Config) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Config::parse_over(path, &text, base)
    }

    /// `path` read over the defaults for `kind`, or those defaults when there is no file.
    pub fn load_for(path: Option<&Path>, kind: Option<ObjectKind>) -> Result<Config> {
        Config::load_in_cell(path, kind, &CellHands::default())
    }

    /// [`Config::load_for`] in a cell whose file names `hands`: they replace the defaults' hands,
    /// and a config file's own hand tables still replace them.
    pub fn load_in_cell(path: Option<&Path>, kind: Option<ObjectKind>, hands: &CellHands) -> Result<Config> {
        let mut base = Config::for_object(kind);
        if let Some(h) = &hands.two_finger {
            base.two_finger.hand = h.clone();
        }
        if let Some(h) = &hands.suction {
            base.suction.hand = h.clone();
        }
        match path {
            Some(p) => Config::load_over(p, &base),
            None => Ok(base),
        }
    }

    /// The keys of `hand`'s parameter table with their values, the hardware keys of its `hand`
    /// sub-table among them under their plain names (`cup_radius`, `finger_width`): the names
    /// [`Config::with_overrides`] takes.
    pub fn hand_keys(&self, hand: Hand) -> toml::Table {
        let mut table = self.hand_table(hand);
        if let Some(toml::Value::Table(hw)) = table.remove("hand") {
            table.extend(hw);
        }
        table
    }

    /// `hand`'s parameter table as TOML (the `hand` sub-table nested, as in a file).
    fn hand_table(&self, hand: Hand) -> toml::Table {
        match hand {
            Hand::TwoFinger => toml::Table::try_from(&self.two_finger),
            Hand::Suction => toml::Table::try_from(&self.suction),
        }
        .expect("parameters serialise to a table")
    }

    /// This config with keys of `hand`'s table set as a config file's table would set them, then
    /// that table validated: what keyword overrides (the Python `detect_*(..., edge_threshold=...)`)
    /// mean. A hardware key of the `hand` sub-table may be named plainly (`cup_radius`). Integral
    /// floats are taken for integer keys (as a float-valued search gives them). An unknown key, a
    /// sub-table, a non-finite number, an ill-typed or out-of-range value is an error naming
    /// `table.key`.
    pub fn with_overrides(&self, hand: Hand, overrides: &[(String, toml::Value)]) -> Result<Config> {
        let name = hand_table_name(hand);
        let mut table = self.hand_table(hand);
        let mut out = self.clone();
        for (key, value) in overrides {
            let in_hand = !table.contains_key(key)
                && table.get("hand").and_then(toml::Value::as_table).is_some_and(|h| h.contains_key(key));
            let path = if in_hand { format!("{name}.hand.{key}") } else { format!("{name}.{key}") };
            let slot = if in_hand {
                table.get_mut("hand").and_then(toml::Value::as_table_mut).and_then(|h| h.get_mut(key))
            } else {
                table.get_mut(key)
            };
            let Some(slot) = slot.filter(|v| !v.is_table()) else {
                let mut known: Vec<String> = self.hand_keys(hand).keys().cloned().collect();
                known.sort_unstable();
                return Err(Error::param(path, format!("unknown {name} parameter (known: {})", known.join(", "))));
            };
            let value = match value {
                toml::Value::Float(x) if !x.is_finite() => {
                    return Err(Error::param(path, format!("must be a finite number, got {x}")))
                }
                toml::Value::Float(x) if slot.is_integer() && x.fract() == 0.0 && *x >= 0.0 => {
                    toml::Value::Integer(*x as i64)
                }
                v => v.clone(),
            };
            *slot = value;
            // Read back after each key, so that a value of the wrong type is named by its own key.
            let parsed = toml::Value::Table(table.clone());
            let bad = |e: toml::de::Error| Error::param(path.clone(), e.message().trim().replace('\n', " "));
            match hand {
                Hand::TwoFinger => out.two_finger = parsed.try_into().map_err(bad)?,
                Hand::Suction => out.suction = parsed.try_into().map_err(bad)?,
            }
        }
        match hand {
            Hand::TwoFinger => out.two_finger.validate()?,
            Hand::Suction => out.suction.validate()?,
        }
        Ok(out)
    }

    /// Checks both parameter tables.
    pub fn validate(&self) -> Result<()> {
        self.two_finger.validate()?;
        self.suction.validate()
    }

    /// The config as TOML text.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(self).expect("config serialises")
    }
}

/// The config table of `hand`'s estimator.
fn hand_table_name(hand: Hand) -> &'static str {
    match hand {
        Hand::TwoFinger => TwoFingerParams::TABLE,
        Hand::Suction => SuctionParams::TABLE,
    }
}

/// The hands a cell file describes (`[two_finger.hand]`, `[suction.hand]` of `CELL.toml`); `None`
/// keeps the defaults'.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CellHands {
    /// The cell's gripper.
    pub two_finger: Option<TwoFingerHand>,
    /// The cell's suction tool.
    pub suction: Option<SuctionHand>,
}

/// Sets every key of `user` in `into`, descending into tables that both have (so `[suction.hand]`
/// setting `vacuum_pressure` keeps the base's `cup_radius`).
fn merge_tables(into: &mut toml::Table, user: toml::Table) {
    for (key, value) in user {
        match (into.get_mut(&key), value) {
            (Some(toml::Value::Table(base)), toml::Value::Table(keys)) => merge_tables(base, keys),
            (_, value) => {
                into.insert(key, value);
            }
        }
    }
}

/// The hand's keys that lived in the estimator tables before the hands had a table of their own:
/// a config that still sets one there is told where it went.
const MOVED_TO_HAND: [(&str, &str); 8] = [
    ("two_finger", "finger_width"),
    ("two_finger", "finger_thickness"),
    ("two_finger", "min_opening"),
    ("two_finger", "max_opening"),
    ("two_finger", "opening_widths"),
    ("suction", "cup_radius"),
    ("suction", "tool_radius"),
    ("suction", "tool_length"),
];

/// A one-line message for a key of an older config that moved to the `hand` table, if `text` has one.
fn moved_key(text: &str) -> Option<String> {
    let table: toml::Table = toml::from_str(text).ok()?;
    MOVED_TO_HAND.iter().find_map(|&(t, key)| {
        let in_table = table.get(t)?.as_table()?.contains_key(key);
        in_table.then(|| {
            let new = match key {
                "tool_radius" => "shaft_radius",
                "tool_length" => "shaft_length (plus bellows_height: the tool behind the lip)",
                other => other,
            };
            format!("`{t}.{key}` is hardware and moved to the `[{t}.hand]` table (as `{new}`)")
        })
    })
}

/// toml's messages span several lines (with a source excerpt); the CLI wants one line:
/// "line N: message".
fn one_line_toml_error(text: &str, e: &toml::de::Error) -> String {
    let msg = e.message().trim().replace('\n', " ");
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            let table = enclosing_table(text, span.start);
            match table {
                Some(t) => format!("line {line} (in [{t}]): {msg}"),
                None => format!("line {line}: {msg}"),
            }
        }
        None => msg,
    }
}

/// The `[table]` header in force at byte offset `pos`, if any.
fn enclosing_table(text: &str, pos: usize) -> Option<String> {
    text[..pos.min(text.len())]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('[') && l.ends_with(']'))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_config_over_an_object_types_defaults_keeps_what_it_does_not_set() {
        let base = Config::for_object(Some(ObjectKind::SoapBottle));
        assert_eq!(base.suction.hand.cup_radius, 0.015);
        let c = Config::parse_over(Path::new("c.toml"), "[suction]\nvariance_threshold = 0.01\n", &base).unwrap();
        assert_eq!(c.suction.hand.cup_radius, 0.015, "the type's cup, not the generic default");
        assert_eq!(c.suction.variance_threshold, 0.01);
        let c = Config::parse_over(Path::new("c.toml"), "[suction.hand]\ncup_radius = 0.02\n", &base).unwrap();
        assert_eq!(c.suction.hand.cup_radius, 0.02, "a key the file sets wins");
        let c = Config::parse_over(Path::new("c.toml"), "[suction.hand]\nvacuum_pressure = 70000.0\n", &base).unwrap();
        assert_eq!(c.suction.hand.cup_radius, 0.015, "a hand key beside it keeps the type's cup");
        let err = Config::parse(Path::new("c.toml"), "[suction]\ncup_radius = 0.02\n").unwrap_err().to_string();
        assert!(err.contains("[suction.hand]") && err.contains("cup_radius"), "{err}");
        let err = Config::parse_over(Path::new("c.toml"), "[suction]\ncup_radus = 0.02\n", &base).unwrap_err();
        assert!(err.to_string().contains("cup_radus") && err.to_string().contains("line 2"), "{err}");
        assert_eq!(Config::load_for(None, None).unwrap(), Config::default());
    }

    #[test]
    fn overrides_set_keys_as_a_table_would_and_name_the_bad_one() {
        let base = Config::for_object(Some(ObjectKind::SoapBottle));
        let set = |hand, key: &str, v: toml::Value| base.with_overrides(hand, &[(key.to_string(), v)]);
        let c = set(Hand::Suction, "variance_threshold", 0.01.into()).unwrap();
        assert_eq!(c.suction.variance_threshold, 0.01);
        assert_eq!(c.suction.hand.cup_radius, 0.015, "the base's cup is kept");
        assert_eq!(c.two_finger, base.two_finger, "the other table is untouched");
        // A hand key by its plain name, as `hand_keys` lists it.
        let c = set(Hand::Suction, "cup_radius", 0.02.into()).unwrap();
        assert_eq!(c.suction.hand.cup_radius, 0.02);
        assert!(base.hand_keys(Hand::Suction).contains_key("cup_radius"));
        assert!(!base.hand_keys(Hand::Suction).contains_key("hand"));
        // The same as the config file that sets the same key.
        let file = Config::parse_over(Path::new("c.toml"), "[suction]\nvariance_threshold = 0.01\n", &base).unwrap();
        assert_eq!(set(Hand::Suction, "variance_threshold", 0.01.into()).unwrap(), file);
        assert_eq!(base.with_overrides(Hand::TwoFinger, &[]).unwrap(), base);
        let err = |hand, key: &str, v: toml::Value| set(hand, key, v).unwrap_err().to_string();
        let e = err(Hand::Suction, "cup_radus", 0.02.into());
        assert!(e.contains("suction.cup_radus") && e.contains("cup_radius"), "unknown, with the known keys: {e}");
        let e = err(Hand::Suction, "cup_radius", (-1.0).into());
        assert!(e.contains("suction.hand.cup_radius"), "out of range: {e}");
        let e = err(Hand::Suction, "cup_radius", "wide".into());
        assert!(e.contains("suction.hand.cup_radius"), "ill-typed: {e}");
        let e = err(Hand::Suction, "cup_radius", f64::NAN.into());
        assert!(e.contains("suction.hand.cup_radius") && e.contains("finite"), "{e}");
        let e = err(Hand::TwoFinger, "hand", 1.into());
        assert!(e.contains("two_finger.hand"), "the sub-table is not a key: {e}");
        // Several keys: the ill-typed one is named, not the first.
        let e = base
            .with_overrides(
                Hand::Suction,
                &[("variance_threshold".into(), 0.01.into()), ("tie_break".into(), "no-such-rule".into())],
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("suction.tie_break") && !e.contains("variance_threshold"), "{e}");
    }

    #[test]
    fn empty_config_is_the_defaults() {
        let c = Config::parse(Path::new("c.toml"), "").unwrap();
        assert_eq!(c, Config::default());
    }

    #[test]
    fn unknown_key_is_named_with_its_line_and_table() {
        let err = Config::parse(Path::new("c.toml"), "[two_finger]\nfinger_widht = 0.01\n").unwrap_err().to_string();
        assert!(err.contains("c.toml") && err.contains("finger_widht") && err.contains("line 2"), "{err}");
        assert!(err.contains("two_finger"), "{err}");
        assert!(!err.contains('\n'), "one line: {err}");
    }

    #[test]
    fn unknown_table_is_refused() {
        let err = Config::parse(Path::new("c.toml"), "[three_finger]\nx = 1\n").unwrap_err().to_string();
        assert!(err.contains("three_finger"), "{err}");
    }

    #[test]
    fn out_of_range_value_names_the_key() {
        let err =
            Config::parse(Path::new("c.toml"), "[two_finger.hand]\nfinger_width = -0.01\n").unwrap_err().to_string();
        assert!(err.contains("two_finger.hand.finger_width"), "{err}");
        let err = Config::parse(Path::new("c.toml"), "[suction.hand]\ncup_radius = -1.0\n").unwrap_err().to_string();
        assert!(err.contains("suction.hand.cup_radius"), "{err}");
    }

    #[test]
    fn config_round_trips_through_toml() {
        let mut c = Config::default();
        let mut prov = toml::Table::new();
        prov.insert("seed".into(), toml::Value::Integer(7));
        c.provenance = Some(prov);
        let back = Config::parse(Path::new("c.toml"), &c.to_toml()).unwrap();
        assert_eq!(back, c);
    }
}
