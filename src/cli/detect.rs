//! `grasptune detect`: one frame in, ranked grasps out (JSON on stdout, or --output JSON/CSV, and an
//! optional overlay PNG). Many frames in one process: `detect_batch.rs`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Args;
use grasptune::config::Config;
use grasptune::dataset::Dataset;
use grasptune::depth::Mask;
use grasptune::error::{Error, Result};
use grasptune::gravity;
use grasptune::objective::{EvalOptions, EvalScene};
use grasptune::pose::PoseDesc;
use grasptune::report::output::{to_json, write_output, DetectOutput};
use grasptune::report::overlay::{save_png, suction_overlay, two_finger_overlay, FingerShape};
use grasptune::sim::{Hand, ObjectKind};

use super::detect_batch;
use super::input::{FrameArgs, WorkspaceArgs};

/// Flags of `detect`.
#[derive(Args, Debug)]
pub(super) struct DetectArgs {
    /// Which hand to plan for.
    #[arg(long, value_name = "two-finger|suction")]
    pub hand: Hand,
    #[command(flatten)]
    pub frame: FrameArgs,
    #[command(flatten)]
    pub workspace: WorkspaceArgs,
    /// Parameter file (TOML with [two_finger] and/or [suction] tables), e.g. one exported by `tune`.
    #[arg(long, value_name = "FILE.toml")]
    pub config: Option<PathBuf>,
    /// Keep the N best grasps.
    #[arg(long, default_value_t = 10, value_name = "N")]
    pub top: usize,
    /// No two returned grasps closer than M (metres, 3-D), the better kept; overrides the config's
    /// `min_separation` (default 0.02 two-finger, 0.01 suction). 0 returns near-duplicates too.
    #[arg(long, value_name = "M")]
    pub min_separation: Option<f64>,
    /// Write the result here (.json or .csv) instead of printing JSON.
    #[arg(long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Camera-to-world pose of the depth camera (world z up): an ARC-style 4x4 matrix text file, or
    /// TOML/JSON `{translation = [x, y, z], rotation = [qx, qy, qz, qw]}`. The search then runs in a
    /// gravity-aligned view and grasps also carry `position_world` and `approach_world`
    /// (two-finger: `closing_world`). With --dataset the scene's own camera pose is used.
    #[arg(long, value_name = "FILE", conflicts_with = "dataset")]
    pub camera_pose: Option<PathBuf>,
    /// Also draw the grasps over the colourised depth into this PNG.
    #[arg(long, value_name = "FILE.png")]
    pub overlay: Option<PathBuf>,
    /// Detect on a stored dataset scene exactly as `eval` does: its depth and intrinsics, the
    /// workspace `eval` gives it (the bin's geometry where the scene has one) and the config over the
    /// defaults of the dataset's object type. With --scene; instead of --depth and the workspace flags.
    #[arg(long, value_name = "DIR", requires = "scene", conflicts_with_all = ["depth", "intrinsics", "roi", "mask", "background", "remove_floor", "min_depth", "max_depth", "bin"])]
    pub dataset: Option<PathBuf>,
    /// With --dataset: the scene's folder name (e.g. 0003).
    #[arg(long, value_name = "NAME", requires = "dataset")]
    pub scene: Option<String>,
}

/// Runs `detect`. Nothing is written unless everything before it succeeded.
pub(super) fn run(args: DetectArgs) -> Result<()> {
    if args.top == 0 {
        return Err(Error::param("--top", "must be at least 1"));
    }
    if let Some(p) = &args.overlay {
        if p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() != Some("png") {
            return Err(Error::param("--overlay", format!("{}: expected a .png file", p.display())));
        }
    }
    if detect_batch::is_batch(&args.frame.depth) {
        return detect_batch::run(&args);
    }
    let (mut config, depth, k, objects, pose, start) = match (&args.dataset, &args.scene) {
        (Some(dir), Some(name)) => {
            let scene = dataset_scene(dir, name)?;
            let config = Config::load_for(args.config.as_deref(), scene.1)?;
            let s = scene.0;
            let pose = s.camera_pose();
            let objects = s.workspace.unwrap_or_else(|| Mask::filled(s.depth.width(), s.depth.height(), true));
            (config, s.depth, s.intrinsics, objects, pose, Instant::now())
        }
        _ => {
            let config = match &args.config {
                Some(p) => Config::load(p)?,
                None => Config::default(),
            };
            let pose = camera_pose(&args)?;
            let (depth, k) = args.frame.load()?;
            let workspace = args.workspace.build(&args.frame, &depth)?;
            let start = Instant::now();
            let objects = workspace.object_mask(&depth, &k)?;
            (config, depth, k, objects, pose, start)
        }
    };
    apply_overrides(&args, &mut config);
    match args.hand {
        Hand::TwoFinger => {
            let p = &config.two_finger;
            let mut det = gravity::detect_two_finger(&depth, &k, Some(&objects), p, pose.as_ref())?;
            det.grasps.truncate(args.top);
            let elapsed = start.elapsed().as_secs_f64() * 1e3;
            let overlay = args.overlay.as_ref().map(|_| {
                let finger = FingerShape { width: p.hand.finger_width, thickness: p.hand.finger_thickness };
                two_finger_overlay(&depth, &k, Some(&objects), &det.grasps, finger)
            });
            let out = DetectOutput::new(args.hand, depth.width(), depth.height(), elapsed, det.grasps);
            emit(&out, args.output.as_ref(), overlay, args.overlay.as_ref())
        }
        Hand::Suction => {
            let p = &config.suction;
            let mut det = gravity::detect_suction(&depth, &k, Some(&objects), p, pose.as_ref())?;
            det.grasps.truncate(args.top);
            let elapsed = start.elapsed().as_secs_f64() * 1e3;
            let overlay = args
                .overlay
                .as_ref()
                .map(|_| suction_overlay(&depth, &k, Some(&objects), &det.regions, &det.grasps, p.hand.cup_radius));
            let out = DetectOutput::new(args.hand, depth.width(), depth.height(), elapsed, det.grasps);
            emit(&out, args.output.as_ref(), overlay, args.overlay.as_ref())
        }
    }
}

/// The `--camera-pose` file, read and checked (the error names the file).
pub(super) fn camera_pose(args: &DetectArgs) -> Result<Option<PoseDesc>> {
    args.camera_pose.as_deref().map(PoseDesc::load).transpose()
}

/// The flags that override the config's parameters (`--min-separation`), for one frame or many.
pub(super) fn apply_overrides(args: &DetectArgs, config: &mut Config) {
    if let Some(m) = args.min_separation {
        // Checked with the rest of the parameters by the estimator (a negative or NaN value is refused).
        config.two_finger.min_separation = m;
        config.suction.min_separation = m;
    }
}

/// Scene `name` of the dataset in `dir`, as `eval` prepares it, and the dataset's object type.
fn dataset_scene(dir: &Path, name: &str) -> Result<(EvalScene, Option<ObjectKind>)> {
    let ds = Dataset::open(dir)?;
    let i = ds.scenes.iter().position(|s| s.name == name).ok_or_else(|| {
        let names: Vec<&str> = ds.scenes.iter().map(|s| s.name.as_str()).collect();
        Error::param("--scene", format!("{} has no scene `{name}` (it has {})", dir.display(), names.join(", ")))
    })?;
    let loaded = ds.load_scene(i)?;
    Ok((EvalScene::from_loaded(&loaded, &EvalOptions::default()), ds.meta.object))
}

fn emit<G: serde::Serialize + grasptune::report::output::CsvRow>(
    out: &DetectOutput<G>,
    output: Option<&PathBuf>,
    overlay: Option<image::RgbImage>,
    overlay_path: Option<&PathBuf>,
) -> Result<()> {
    if let (Some(img), Some(path)) = (overlay, overlay_path) {
        save_png(&img, path)?;
    }
    match output {
        Some(path) => write_output(out, path),
        None => {
            println!("{}", to_json(out));
            Ok(())
        }
    }
}
