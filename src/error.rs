//! The crate's one error type. Every variant names what was wrong, so that the CLI can print it as a
//! single line and exit non-zero.

use std::path::PathBuf;

/// Everything that can go wrong in grasptune, from reading a file to validating a parameter.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be opened, read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A file was read but its content is not what its format requires.
    #[error("{path}: {reason}")]
    Format {
        /// The file concerned.
        path: PathBuf,
        /// What is wrong with it, in a few words.
        reason: String,
    },
    /// An image announces more pixels than the configured limit; refused before decoding.
    #[error("{path}: image of {width}x{height} pixels exceeds the limit of {limit} pixels")]
    TooLarge {
        /// The file concerned.
        path: PathBuf,
        /// Width announced by the header.
        width: u64,
        /// Height announced by the header.
        height: u64,
        /// The pixel limit in force.
        limit: u64,
    },
    /// Two things that must have the same size do not (image vs intrinsics, mask vs depth, ...).
    #[error("size mismatch: {what}: expected {expected}, got {got}")]
    SizeMismatch {
        /// What was compared.
        what: String,
        /// The size that was required, as "WxH".
        expected: String,
        /// The size that was found.
        got: String,
    },
    /// A parameter has a value outside its valid range.
    #[error("parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's field name (`workspace.roi`, `two_finger.finger_width`): the config key
        /// where there is one. The shells name it as their user typed it with
        /// [`Error::rename_parameters`] (`--roi`, `roi=`).
        name: String,
        /// Why the value is refused.
        reason: String,
    },
    /// Two parameters that must be ordered are not (a range whose low end is above its high end).
    #[error("parameter `{low}`: {low_value} is above `{high}` {high_value}")]
    Misordered {
        /// The parameter that must be the smaller, by field name (`workspace.min_depth`).
        low: String,
        /// Its value, with the unit (`0.9 m`).
        low_value: String,
        /// The parameter that must be the larger (`workspace.max_depth`).
        high: String,
        /// Its value, with the unit.
        high_value: String,
    },
    /// Of parameters that exclude each other, exactly one must be given, and none or several were.
    #[error("give exactly one of {}", quoted(names))]
    OneOf {
        /// The alternatives, by field name (`synth.object`, `synth.part`).
        names: Vec<String>,
    },
    /// Parameters needed together were not all given.
    #[error("{reason}: missing {}", quoted(names))]
    MissingParameters {
        /// The ones missing, by field name (`intrinsics.fy`).
        names: Vec<String>,
        /// What needs them.
        reason: String,
    },
    /// An output folder already holds what the call would write there; nothing was changed. The
    /// caller chooses another folder (or removes the old content).
    #[error("{path}: already holds {what}; remove it or choose another `{name}`")]
    AlreadyExists {
        /// The folder concerned.
        path: PathBuf,
        /// What it holds (`a dataset`).
        what: String,
        /// The parameter that names the folder, by field name (`synth.out`).
        name: String,
    },
    /// A configuration file could not be parsed or has unknown keys.
    #[error("{path}: {reason}")]
    Config {
        /// The config file.
        path: PathBuf,
        /// The parser's message, naming the key.
        reason: String,
    },
    /// The input is well-formed but unusable for the request, and no variant above says why.
    #[error("{0}")]
    Usage(String),
    // tuning
    /// A tuning run's progress callback asked it to stop; what finished is journaled.
    #[error(
        "tuning stopped by the progress callback; the trials finished so far are journaled in {} (resume to continue)",
        .out.display()
    )]
    TuningStopped {
        /// The run's output folder, which holds its journal.
        out: PathBuf,
    },
    /// A new tuning run was pointed at a folder that already holds a run's journal (refused so
    /// that a finished or interrupted run is never overwritten by accident).
    #[error("{} holds a tuning journal: set `{resume}` to continue that run, or choose another `{out_name}`", .out.display())]
    JournalExists {
        /// The output folder.
        out: PathBuf,
        /// The field that resumes a run (`tune.resume`; renamed by [`Error::rename_parameters`]).
        resume: String,
        /// The field that names the output folder (`tune.out`).
        out_name: String,
    },
    /// A resume was asked of a shared study, whose trials live in the storage, not a journal.
    #[error("`{resume}` continues a local journal; a `{storage}` study is continued by starting a worker")]
    ResumeShared {
        /// The field that resumes a run (`tune.resume`).
        resume: String,
        /// The field that names the shared storage (`tune.storage`).
        storage: String,
    },
    /// A worker of a shared study found its budget spent while another worker writes the exports,
    /// and its caller needs a summary ([`crate::tuning::run_tune`]).
    #[error(
        "study `{study}`: its budget is spent and another worker writes the exports; run with `{report_only}` to write them here"
    )]
    ExportedElsewhere {
        /// The shared study's name.
        study: String,
        /// The field that writes the exports only (`tune.report_only`).
        report_only: String,
    },
    /// The generic tuner refused or failed, while doing `during` (say "tuner", "scene split").
    /// The tuner's error is part of the message, so it is not also a `source()`: a printer that
    /// walks the chain would say it twice.
    #[error("{during}: {error}")]
    Tuner {
        /// What grasptune asked of the tuner.
        during: &'static str,
        /// What the tuner said.
        error: grasptune_tuner::TunerError,
    },
    /// The tuner's shared-study loop failed (a storage, a mismatched study); its message is
    /// shown as is, since it names the storage or the study itself.
    #[error("{error}")]
    SharedStudy {
        /// What the tuner said.
        error: grasptune_tuner::TunerError,
    },
    /// A run's summary rows could not be written as CSV.
    #[error("summary CSV: {reason}")]
    SummaryCsv {
        /// The CSV writer's message.
        reason: String,
    },
    /// Two part files of one tuning command have the same part name, so their studies' folders
    /// (`<part>-<hand>`) would clash.
    #[error("two `{part}` files are both named `{name}`")]
    DuplicatePart {
        /// The shared part name.
        name: String,
        /// The field that names the part files (`tune.part`).
        part: String,
    },
    /// A shared study was asked of a build without its PostgreSQL client.
    #[error("`{storage}` needs grasptune built with the `postgres` feature")]
    StorageNotBuilt {
        /// The field that names the shared storage (`tune.storage`).
        storage: String,
    },
}

/// `names` as "`a`, `b`" for the messages.
fn quoted(names: &[String]) -> String {
    names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")
}

/// Shorthand used throughout the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// An [`Error::Format`] for `path`.
    pub fn format(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Error::Format { path: path.into(), reason: reason.into() }
    }

    /// An [`Error::InvalidParameter`].
    pub fn param(name: impl Into<String>, reason: impl Into<String>) -> Self {
        Error::InvalidParameter { name: name.into(), reason: reason.into() }
    }

    /// [`Error::JournalExists`] for the output folder `out`, naming the library's fields.
    pub fn journal_exists(out: PathBuf) -> Error {
        Error::JournalExists { out, resume: "tune.resume".into(), out_name: "tune.out".into() }
    }

    /// [`Error::ResumeShared`], naming the library's fields.
    pub fn resume_shared() -> Error {
        Error::ResumeShared { resume: "tune.resume".into(), storage: "tune.storage".into() }
    }

    /// [`Error::ExportedElsewhere`] for the shared study `study`, naming the library's fields.
    pub fn exported_elsewhere(study: String) -> Error {
        Error::ExportedElsewhere { study, report_only: "tune.report_only".into() }
    }

    /// [`Error::DuplicatePart`] for the part name `name`, naming the library's fields.
    pub fn duplicate_part(name: String) -> Error {
        Error::DuplicatePart { name, part: "tune.part".into() }
    }

    /// [`Error::StorageNotBuilt`], naming the library's fields.
    pub fn storage_not_built() -> Error {
        Error::StorageNotBuilt { storage: "tune.storage".into() }
    }

    /// This error with each parameter it names passed through `rename`, the one map of a shell from
    /// the library's field names to what its user typed (the CLI: `workspace.roi` -> `--roi`; Python:
    /// -> `roi`). Names `rename` does not know (`None`) are kept. The library names fields rather
    /// than flags so that each shell can name them its own way without checking everything again.
    pub fn rename_parameters(self, rename: impl Fn(&str) -> Option<String>) -> Self {
        let r = |name: String| rename(&name).unwrap_or(name);
        match self {
            Error::InvalidParameter { name, reason } => Error::InvalidParameter { name: r(name), reason },
            Error::Misordered { low, low_value, high, high_value } => {
                Error::Misordered { low: r(low), low_value, high: r(high), high_value }
            }
            Error::OneOf { names } => Error::OneOf { names: names.into_iter().map(r).collect() },
            Error::MissingParameters { names, reason } => {
                Error::MissingParameters { names: names.into_iter().map(r).collect(), reason }
            }
            Error::AlreadyExists { path, what, name } => Error::AlreadyExists { path, what, name: r(name) },
            Error::JournalExists { out, resume, out_name } => {
                Error::JournalExists { out, resume: r(resume), out_name: r(out_name) }
            }
            Error::ResumeShared { resume, storage } => Error::ResumeShared { resume: r(resume), storage: r(storage) },
            Error::ExportedElsewhere { study, report_only } => {
                Error::ExportedElsewhere { study, report_only: r(report_only) }
            }
            Error::DuplicatePart { name, part } => Error::DuplicatePart { name, part: r(part) },
            Error::StorageNotBuilt { storage } => Error::StorageNotBuilt { storage: r(storage) },
            e => e,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renaming_reaches_every_named_parameter() {
        let flag = |n: &str| (n == "workspace.min_depth").then(|| "--min-depth".to_string());
        let e = Error::param("workspace.min_depth", "must be finite").rename_parameters(flag);
        assert_eq!(e.to_string(), "parameter `--min-depth`: must be finite");
        let e = Error::Misordered {
            low: "workspace.min_depth".into(),
            low_value: "1 m".into(),
            high: "workspace.max_depth".into(),
            high_value: "0.5 m".into(),
        };
        assert_eq!(
            e.rename_parameters(flag).to_string(),
            "parameter `--min-depth`: 1 m is above `workspace.max_depth` 0.5 m"
        );
        let e = Error::OneOf { names: vec!["workspace.min_depth".into(), "x".into()] }.rename_parameters(flag);
        assert_eq!(e.to_string(), "give exactly one of `--min-depth`, `x`");
    }
}
