//! The journal: one JSON line per finished trial, after a header line that identifies the
//! study (space, sampler, seed, direction).
//!
//! Each line is written, flushed and `fsync`ed before `tell` returns, so a killed run loses at
//! most the line being written. Reading tolerates exactly that: an unparsable *last* line is
//! reported as a warning and cut off (so the next append starts on a clean line); an
//! unparsable line anywhere else is corruption and an error.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Result, TunerError};
use crate::space::SearchSpace;
use crate::study::Direction;
use crate::trial::FinishedTrial;

/// Journal format version.
pub const JOURNAL_VERSION: u32 = 1;

/// The first line of a journal.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JournalHeader {
    /// Format version.
    pub version: u32,
    /// The study's space.
    pub space: SearchSpace,
    /// The sampler's name.
    pub sampler: String,
    /// The study seed.
    pub seed: u64,
    /// The direction.
    pub direction: Direction,
    /// The unit-cube points of the enqueued first trials (absent in journals without any).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub enqueued: Vec<Vec<f64>>,
}

#[derive(Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
enum Line {
    Header(JournalHeader),
    Trial(FinishedTrial),
}

/// What reading a journal found.
#[derive(Clone, Debug)]
pub struct JournalContents {
    /// The header (None for an empty file).
    pub header: Option<JournalHeader>,
    /// Finished trials in file order.
    pub trials: Vec<FinishedTrial>,
    /// Non-fatal problems (a torn last line).
    pub warnings: Vec<String>,
    /// Byte length of the valid prefix.
    pub valid_len: u64,
}

/// Reads a journal.
pub fn read_journal(path: &Path) -> Result<JournalContents> {
    let text = std::fs::read(path).map_err(|e| TunerError::io(path, e))?;
    let mut out = JournalContents { header: None, trials: Vec::new(), warnings: Vec::new(), valid_len: 0 };
    let mut pos = 0usize;
    let mut line_no = 0usize;
    while pos < text.len() {
        line_no += 1;
        let end = text[pos..].iter().position(|&b| b == b'\n').map(|i| pos + i);
        let (line, next, complete) = match end {
            Some(e) => (&text[pos..e], e + 1, true),
            None => (&text[pos..], text.len(), false),
        };
        let is_last = next >= text.len();
        let parsed: std::result::Result<Line, String> = std::str::from_utf8(line)
            .map_err(|e| e.to_string())
            .and_then(|s| serde_json::from_str(s).map_err(|e| e.to_string()));
        match parsed {
            // A line without its newline was not finished being written: torn, even if it
            // happens to parse.
            Ok(l) if complete => {
                match l {
                    Line::Header(h) => {
                        if line_no != 1 {
                            return Err(corrupt(path, line_no, "header after line 1".into()));
                        }
                        out.header = Some(h);
                    }
                    Line::Trial(t) => {
                        if out.header.is_none() {
                            return Err(corrupt(path, line_no, "trial before header".into()));
                        }
                        out.trials.push(t);
                    }
                }
                out.valid_len = next as u64;
            }
            Ok(_) | Err(_) if is_last => {
                out.warnings.push(format!(
                    "journal {}: ignored torn last line {line_no} ({} bytes)",
                    path.display(),
                    line.len()
                ));
            }
            Ok(_) => unreachable!("a line followed by more text has a newline"),
            Err(e) => return Err(corrupt(path, line_no, e)),
        }
        pos = next;
    }
    Ok(out)
}

fn corrupt(path: &Path, line: usize, reason: String) -> TunerError {
    TunerError::JournalCorrupt { path: path.display().to_string(), line, reason }
}

/// Appends lines durably.
#[derive(Debug)]
pub(crate) struct JournalWriter {
    path: PathBuf,
    file: File,
}

impl JournalWriter {
    /// Creates (truncating) a journal and writes its header.
    pub(crate) fn create(path: &Path, header: &JournalHeader) -> Result<Self> {
        let file = File::create(path).map_err(|e| TunerError::io(path, e))?;
        let mut w = JournalWriter { path: path.to_path_buf(), file };
        w.write_line(&Line::Header(header.clone()))?;
        Ok(w)
    }

    /// Opens an existing journal for appending after cutting it to `valid_len`.
    pub(crate) fn append(path: &Path, valid_len: u64) -> Result<Self> {
        let file = OpenOptions::new().write(true).open(path).map_err(|e| TunerError::io(path, e))?;
        file.set_len(valid_len).map_err(|e| TunerError::io(path, e))?;
        drop(file);
        let file = OpenOptions::new().append(true).open(path).map_err(|e| TunerError::io(path, e))?;
        Ok(JournalWriter { path: path.to_path_buf(), file })
    }

    pub(crate) fn write_trial(&mut self, t: &FinishedTrial) -> Result<()> {
        // Serialising a borrowed trial through the enum needs an owned value; the clone is
        // tiny next to an fsync.
        self.write_line(&Line::Trial(t.clone()))
    }

    fn write_line(&mut self, line: &Line) -> Result<()> {
        let mut s = serde_json::to_string(line)?;
        s.push('\n');
        let p = &self.path;
        self.file.write_all(s.as_bytes()).map_err(|e| TunerError::io(p, e))?;
        self.file.flush().map_err(|e| TunerError::io(p, e))?;
        self.file.sync_data().map_err(|e| TunerError::io(p, e))
    }
}
