//! The TOML config file: one `[two_finger]` and one `[suction]` table of estimator parameters, and an
//! optional `[provenance]` table that `tune` writes (dataset, split, seed, sampler, scores, version).
//!
//! Unknown keys are errors naming the key and the line; every value is range-checked by the
//! parameter struct's [`Tunable::validate`], whose error names `table.key`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::params::Tunable;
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
        let config: Config = toml::from_str(text)
            .map_err(|e| Error::Config { path: path.to_path_buf(), reason: one_line_toml_error(text, &e) })?;
        config.validate().map_err(|e| Error::Config { path: path.to_path_buf(), reason: e.to_string() })?;
        Ok(config)
    }

    /// Reads and validates a config file.
    pub fn load(path: &Path) -> Result<Config> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Config::parse(path, &text)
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
        let err = Config::parse(Path::new("c.toml"), "[two_finger]\nfinger_width = -0.01\n").unwrap_err().to_string();
        assert!(err.contains("two_finger.finger_width"), "{err}");
        let err = Config::parse(Path::new("c.toml"), "[suction]\ncup_radius = -1.0\n").unwrap_err().to_string();
        assert!(err.contains("suction.cup_radius"), "{err}");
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
