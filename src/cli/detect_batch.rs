//! `grasptune detect` on many frames in one process: `--depth` given several files, a directory, a
//! quoted glob or `-` (file names line by line on stdin). The config, the intrinsics and the
//! workspace files are read once; each frame is answered by one JSON line on stdout as soon as it is
//! done, so that a cell pays thread start-up and first-touch page faults once, not per frame.
//!
//! A frame that fails (unreadable, wrong size, ...) gives the line `{"file": F, "error": MSG}` (MSG
//! names F) and an `error: MSG` line on stderr, and the next frame goes on; the exit status is non-zero when any
//! frame failed.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};
use std::time::Instant;

use grasptune::config::Config;
use grasptune::depth::{DepthMap, Intrinsics};
use grasptune::error::{Error, Result};
use grasptune::gravity;
use grasptune::pose::PoseDesc;
use grasptune::report::output::DetectOutput;
use grasptune::sim::Hand;
use serde::Serialize;

use super::detect::DetectArgs;
use super::flags::named_by_flags;
use super::input::FrameWorkspace;
use super::progress;

/// File extensions taken from a `--depth DIR` (the readers' formats; the file's magic number still
/// decides how it is read).
const DEPTH_EXTENSIONS: [&str; 5] = ["png", "tif", "tiff", "npy", "pfm"];

/// Whether `--depth` asks for the batch mode: more than one value, `-`, a directory or a glob.
/// One plain file keeps the single-frame output of the contract.
pub(super) fn is_batch(depth: &[PathBuf]) -> bool {
    match depth {
        [] => false, // --dataset
        [one] => is_stdin(one) || one.is_dir() || is_glob(one),
        _ => true,
    }
}

fn is_stdin(p: &Path) -> bool {
    p.as_os_str() == "-"
}

/// A glob pattern (`*`, `?` or `[`) naming no existing file (a file may carry such a character).
fn is_glob(p: &Path) -> bool {
    let s = p.to_string_lossy();
    s.contains(['*', '?', '[']) && !p.exists()
}

/// One frame to do: a file name, or an error found while listing the inputs (a directory without
/// depth files, a glob matching nothing), reported in the frame's place.
type Item = std::result::Result<PathBuf, (String, Error)>;

/// The files of one `--depth` value other than `-`, in name order.
fn expand(value: &Path) -> Vec<Item> {
    let name = value.display().to_string();
    let found = if value.is_dir() {
        list_dir(value)
    } else if is_glob(value) {
        list_glob(&name)
    } else {
        return vec![Ok(value.to_path_buf())];
    };
    match found {
        Ok(files) if files.is_empty() => {
            let what = if value.is_dir() {
                format!("{name}: no depth files (.{}) in this directory", DEPTH_EXTENSIONS.join(", ."))
            } else {
                format!("{name}: the pattern matches no file")
            };
            vec![Err((name, Error::Usage(what)))]
        }
        Ok(files) => files.into_iter().map(Ok).collect(),
        Err(e) => vec![Err((name, e))],
    }
}

fn list_dir(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let path = entry.map_err(|e| Error::io(dir, e))?.path();
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        if path.is_file() && ext.is_some_and(|e| DEPTH_EXTENSIONS.contains(&e.as_str())) {
            files.push(path);
        }
    }
    files.sort();
    Ok(files)
}

fn list_glob(pattern: &str) -> Result<Vec<PathBuf>> {
    let paths = glob::glob(pattern).map_err(|e| Error::param("--depth", format!("`{pattern}`: {e}")))?;
    let mut files = Vec::new();
    for p in paths {
        let p = p.map_err(|e| Error::io(e.path().to_path_buf(), std::io::Error::other(e.to_string())))?;
        if p.is_file() {
            files.push(p);
        }
    }
    files.sort();
    Ok(files)
}

/// The line of a frame done: the file, then the fields of the single-frame document.
#[derive(Serialize)]
struct FrameLine<'a, G> {
    file: &'a str,
    #[serde(flatten)]
    out: &'a DetectOutput<G>,
}

/// The line of a frame that failed.
#[derive(Serialize)]
struct ErrorLine<'a> {
    file: &'a str,
    error: &'a str,
}

/// The intrinsics and workspace built for one image size, or why they could not be.
type SizeSetup = ((usize, usize), std::result::Result<(Intrinsics, FrameWorkspace), String>);

/// What stays the same from frame to frame: read once, or once per image size.
struct Session<'a> {
    args: &'a DetectArgs,
    config: Config,
    /// The `--camera-pose` (one camera for the whole batch).
    pose: Option<PoseDesc>,
    /// The intrinsics and workspace of the last image size seen (a batch is one camera: rebuilt only
    /// when the size changes, and then the size checks name what does not fit).
    by_size: Option<SizeSetup>,
}

impl Session<'_> {
    /// The intrinsics and workspace for a frame of `depth`'s size.
    fn setup<'s>(
        args: &DetectArgs,
        by_size: &'s mut Option<SizeSetup>,
        depth: &DepthMap,
    ) -> Result<(&'s Intrinsics, &'s FrameWorkspace)> {
        let size = (depth.width(), depth.height());
        if by_size.as_ref().is_none_or(|(s, _)| *s != size) {
            let built = args
                .frame
                .intrinsics_for(size)
                .and_then(|k| {
                    let ws = args.workspace.build(&args.frame, depth)?.for_camera(&k)?;
                    Ok((k, ws))
                })
                .map_err(|e| named_by_flags(e).to_string());
            *by_size = Some((size, built));
        }
        match by_size {
            Some((_, Ok((k, ws)))) => Ok((k, ws)),
            Some((_, Err(msg))) => Err(Error::Usage(msg.clone())),
            None => unreachable!("set above"),
        }
    }

    /// Detects on the frame in `path` and returns its JSON line.
    fn frame(&mut self, path: &Path) -> Result<String> {
        let depth = self.args.frame.read_depth_file(path)?;
        let (hand, top) = (self.args.hand, self.args.top);
        let (k, ws) = Self::setup(self.args, &mut self.by_size, &depth)?;
        let start = Instant::now();
        let objects = ws.object_mask(&depth, k)?;
        let file = path.to_string_lossy();
        let line = match hand {
            Hand::TwoFinger => {
                let mut det =
                    gravity::detect_two_finger(&depth, k, Some(&objects), &self.config.two_finger, self.pose.as_ref())?;
                det.grasps.truncate(top);
                let elapsed = start.elapsed().as_secs_f64() * 1e3;
                let out = DetectOutput::new(hand, depth.width(), depth.height(), elapsed, det.grasps);
                serde_json::to_string(&FrameLine { file: &file, out: &out })
            }
            Hand::Suction => {
                let mut det =
                    gravity::detect_suction(&depth, k, Some(&objects), &self.config.suction, self.pose.as_ref())?;
                det.grasps.truncate(top);
                let elapsed = start.elapsed().as_secs_f64() * 1e3;
                let out = DetectOutput::new(hand, depth.width(), depth.height(), elapsed, det.grasps);
                serde_json::to_string(&FrameLine { file: &file, out: &out })
            }
        };
        Ok(line.expect("grasps serialise"))
    }
}

/// Runs `detect` in batch mode (see the module docs). Errors before the first frame (the config,
/// flags that take one frame) end the run; a frame's error is that frame's line.
pub(super) fn run(args: &DetectArgs) -> Result<()> {
    if args.output.is_some() || args.overlay.is_some() {
        return Err(Error::Usage(
            "--output and --overlay take one frame; with several frames detect prints one JSON line per frame".into(),
        ));
    }
    args.frame.read_options()?;
    let mut config = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    super::detect::apply_overrides(args, &mut config);
    let pose = super::detect::camera_pose(args)?;
    let mut session = Session { args, config, pose, by_size: None };
    let (mut done, mut failed) = (0usize, 0usize);
    let stdout = std::io::stdout();
    let mut emit = |item: Item, session: &mut Session| -> Result<()> {
        let line = match item {
            Ok(path) => match session.frame(&path) {
                Ok(line) => {
                    done += 1;
                    line
                }
                Err(e) => failure(&path.to_string_lossy(), e, &mut failed),
            },
            Err((name, e)) => failure(&name, e, &mut failed),
        };
        let mut out = stdout.lock();
        writeln!(out, "{line}").and_then(|()| out.flush()).map_err(|e| Error::io("<stdout>", e))
    };
    let from_stdin = args.frame.depth.iter().any(|p| is_stdin(p));
    if from_stdin {
        if args.frame.depth.len() > 1 {
            return Err(Error::param("--depth", "`-` (names on stdin) cannot be mixed with file names"));
        }
        for line in std::io::stdin().lock().lines() {
            let line = line.map_err(|e| Error::io("<stdin>", e))?;
            let name = line.trim();
            if !name.is_empty() {
                emit(Ok(PathBuf::from(name)), &mut session)?;
            }
        }
    } else {
        let items: Vec<Item> = args.frame.depth.iter().flat_map(|p| expand(p)).collect();
        let bar = progress::bar(items.len() as u64, "detect");
        for item in items {
            bar.suspend(|| emit(item, &mut session))?;
            bar.inc(1);
        }
        bar.finish_and_clear();
    }
    if failed > 0 {
        return Err(Error::Usage(format!("{failed} of {} frames failed (their lines carry the error)", done + failed)));
    }
    Ok(())
}

/// The JSON line of a failed frame; the error also goes to stderr as one line.
fn failure(file: &str, e: Error, failed: &mut usize) -> String {
    *failed += 1;
    let mut msg = named_by_flags(e).to_string().replace('\n', " ");
    if !msg.contains(file) {
        msg = format!("{file}: {msg}");
    }
    eprintln!("error: {msg}");
    serde_json::to_string(&ErrorLine { file, error: &msg }).expect("strings serialise")
}
