//! Flags shared by the commands that read a depth frame: the depth file, its intrinsics and the
//! workspace (ROI, mask, depth range, background, floor).

use std::path::{Path, PathBuf};

use clap::Args;
use grasptune::depth::{
    intrinsics_from_flags, read_depth, read_intrinsics, read_mask, DepthMap, FloorRemoval, Intrinsics, Mask,
    ReadOptions, ToteFinder, Workspace,
};
use grasptune::objective::{bin_workspace, EvalOptions};
use grasptune::sim::{BinSpec, Camera, Cell};
use grasptune::{Error, Result};

/// A depth frame on disk and how to read it.
#[derive(Args, Debug, Clone)]
pub(super) struct FrameArgs {
    /// Depth image: 16-bit PNG, f32 TIFF, NPY or PFM. `detect` also takes several files, a
    /// directory, a quoted glob (`'frames/*.png'`) or `-` (file names line by line on stdin) and then
    /// answers one JSON line per frame.
    #[arg(long, value_name = "FILE", num_args = 1.., required_unless_present = "dataset")]
    pub depth: Vec<PathBuf>,
    /// Intrinsics: project JSON, ROS CameraInfo YAML, Open3D JSON or a 3x3 K text file.
    #[arg(long, value_name = "FILE")]
    pub intrinsics: Option<PathBuf>,
    /// Metres per unit of a 16-bit PNG / NPY (0.001 = millimetres; the ARC frames use 0.0001).
    #[arg(long, default_value_t = 0.001, value_name = "S")]
    pub depth_scale: f64,
    /// Focal length along u (pixels), when no intrinsics file is given.
    #[arg(long)]
    pub fx: Option<f64>,
    /// Focal length along v (pixels).
    #[arg(long)]
    pub fy: Option<f64>,
    /// Principal point u (pixels).
    #[arg(long)]
    pub cx: Option<f64>,
    /// Principal point v (pixels).
    #[arg(long)]
    pub cy: Option<f64>,
    /// Refuse images whose header announces more pixels than this (before decoding).
    #[arg(long, default_value_t = ReadOptions::default().max_pixels, value_name = "N")]
    pub max_pixels: u64,
}

impl FrameArgs {
    /// Reads the depth image and its intrinsics (sizes checked against each other).
    pub(super) fn load(&self) -> Result<(DepthMap, Intrinsics)> {
        let path = match self.depth.as_slice() {
            [one] => one,
            [] => return Err(Error::Usage("give --depth FILE".into())),
            _ => return Err(Error::Usage("give one --depth FILE".into())),
        };
        let depth = self.read_depth_file(path)?;
        let k = self.intrinsics_for((depth.width(), depth.height()))?;
        Ok((depth, k))
    }

    /// The read options of the flags, validated.
    pub(super) fn read_options(&self) -> Result<ReadOptions> {
        let opts = ReadOptions { depth_scale: self.depth_scale, max_pixels: self.max_pixels };
        opts.validate()?;
        Ok(opts)
    }

    /// Reads one depth image with these flags' scale and pixel limit.
    pub(super) fn read_depth_file(&self, path: &Path) -> Result<DepthMap> {
        read_depth(path, &self.read_options()?)
    }

    /// The intrinsics of the flags (file or --fx/--fy/--cx/--cy) for an image of `size`, checked
    /// against it.
    pub(super) fn intrinsics_for(&self, size: (usize, usize)) -> Result<Intrinsics> {
        let k = match &self.intrinsics {
            Some(path) => {
                if self.fx.is_some() || self.fy.is_some() || self.cx.is_some() || self.cy.is_some() {
                    return Err(Error::Usage("give either --intrinsics or --fx/--fy/--cx/--cy, not both".into()));
                }
                read_intrinsics(path, Some(size))?
            }
            None => intrinsics_from_flags(self.fx, self.fy, self.cx, self.cy, size)?,
        };
        k.check_size(size.0, size.1)?;
        Ok(k)
    }
}

/// Parses `U0,V0,U1,V1`.
fn parse_roi(s: &str) -> std::result::Result<[usize; 4], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(format!("expected U0,V0,U1,V1 (four integers), got `{s}`"));
    }
    let mut roi = [0usize; 4];
    for (r, p) in roi.iter_mut().zip(&parts) {
        *r = p.parse().map_err(|_| format!("`{p}` is not a non-negative integer"))?;
    }
    Ok(roi)
}

/// What `--bin` names: the tote found in the frame, or a cell file's bin.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum BinArg {
    /// `--bin auto`: find the tote's floor, walls and rim in the frame (or the --background frame).
    Auto,
    /// `--bin CELL.toml`: the cell's bin and camera.
    Cell(PathBuf),
}

/// Parses `auto` or a cell file's path (a file named `auto` is `./auto`).
fn parse_bin(s: &str) -> std::result::Result<BinArg, String> {
    match s {
        "auto" => Ok(BinArg::Auto),
        "" => Err("expected `auto` or a cell file (CELL.toml)".into()),
        path => Ok(BinArg::Cell(PathBuf::from(path))),
    }
}

/// Which pixels are objects: the workspace flags.
#[derive(Args, Debug, Clone)]
pub(super) struct WorkspaceArgs {
    /// Region of interest in pixels, end exclusive.
    #[arg(long, value_name = "U0,V0,U1,V1", value_parser = parse_roi)]
    pub roi: Option<[usize; 4]>,
    /// PNG mask of the same size: nonzero = may hold objects.
    #[arg(long, value_name = "FILE")]
    pub mask: Option<PathBuf>,
    /// Ignore readings nearer than this (metres).
    #[arg(long, value_name = "M")]
    pub min_depth: Option<f32>,
    /// Ignore readings farther than this (metres).
    #[arg(long, value_name = "M")]
    pub max_depth: Option<f32>,
    /// Depth image of the empty bin, same size and units as --depth.
    #[arg(long, value_name = "FILE")]
    pub background: Option<PathBuf>,
    /// With --background: a pixel is an object where it is nearer than the background by more than M.
    #[arg(long, default_value_t = 0.02, value_name = "M")]
    pub background_threshold: f32,
    /// With --background: pixels where the empty-bin frame has no reading nearby count as objects
    /// (the older rule). By default they are background: no evidence that anything was added there.
    #[arg(long)]
    pub background_holes_are_objects: bool,
    /// Find the bin floor as the dominant plane (RANSAC) and treat points within M of it as background.
    #[arg(long, value_name = "M")]
    pub remove_floor: Option<f32>,
    /// Seed of the floor and tote RANSAC.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// `auto`: find the tote (floor, walls, rim) in the frame, or in the --background frame when
    /// given, and keep only what lies inside it by --bin-margin. Or a cell file (CELL.toml) whose bin
    /// and camera say where the bin's inside is (3 mm margins, as `eval` masks simulated bins; the
    /// cell's camera must have the frame's intrinsics). Readings on the floor or walls, or outside
    /// the bin, are not objects.
    #[arg(long, value_name = "auto|CELL.toml", value_parser = parse_bin)]
    pub bin: Option<BinArg>,
    /// With --bin auto: how far inside the tote's floor and walls an object must be (metres; 0.01
    /// covers the sensor's noise and the pixels mixing rim and floor at the wall's edges).
    #[arg(long, value_name = "M")]
    pub bin_margin: Option<f32>,
}

/// The bin of a `--bin` cell file and the camera that sees it: a mask of the bin's inside per frame.
struct BinGeometry {
    /// The cell's camera (intrinsics and pose).
    camera: Camera,
    /// The cell's bin.
    bin: BinSpec,
    /// The cell file, for messages.
    path: PathBuf,
}

impl BinGeometry {
    /// The bin of the cell file `path`.
    fn load(path: &Path) -> Result<BinGeometry> {
        let cell = Cell::load(path)?;
        Ok(BinGeometry { camera: cell.bin.camera(), bin: cell.bin, path: path.to_path_buf() })
    }

    /// The pixels of `depth` (intrinsics `k`) whose points lie inside the bin, above its floor.
    fn mask(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Mask> {
        let c = self.camera.intrinsics;
        if c != *k {
            return Err(Error::param(
                "workspace.bin",
                format!(
                    "the camera of {} ({}x{}, fx {}, fy {}, cx {}, cy {}) is not the frame's ({}x{}, fx {}, fy {}, cx {}, cy {})",
                    self.path.display(),
                    c.width, c.height, c.fx, c.fy, c.cx, c.cy, k.width, k.height, k.fx, k.fy, k.cx, k.cy
                ),
            ));
        }
        let margins = EvalOptions::default();
        Ok(bin_workspace(depth, &self.camera, &self.bin, margins.floor_margin, margins.wall_margin))
    }
}

/// The workspace the flags describe: the library's criteria (with `--bin auto`, the tote found in
/// the frame) and, with `--bin CELL.toml`, the cell's bin.
pub(super) struct FrameWorkspace {
    /// ROI, mask, depth range, background, floor.
    criteria: Workspace,
    /// The `--bin` cell's bin.
    bin: Option<BinGeometry>,
}

impl FrameWorkspace {
    /// This workspace for the frames of one camera (intrinsics `k`): the empty bin's tote is found
    /// once here instead of once per frame ([`Workspace::with_background_tote`]).
    pub(super) fn for_camera(self, k: &Intrinsics) -> Result<FrameWorkspace> {
        Ok(FrameWorkspace { criteria: self.criteria.with_background_tote(k)?, ..self })
    }

    /// The object pixels of `depth` (intrinsics `k`): every criterion, and inside the bin.
    pub(super) fn object_mask(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Mask> {
        let mask = self.criteria.object_mask(depth, k)?;
        match &self.bin {
            Some(bin) => mask.and(&bin.mask(depth, k)?),
            None => Ok(mask),
        }
    }
}

impl WorkspaceArgs {
    /// Builds the workspace for a frame of `depth`'s size, reading the mask, background and cell
    /// files.
    pub(super) fn build(&self, frame: &FrameArgs, depth: &DepthMap) -> Result<FrameWorkspace> {
        let (w, h) = (depth.width(), depth.height());
        let mask = self.mask.as_ref().map(|p| read_mask(p, w, h)).transpose()?;
        let background = match &self.background {
            Some(p) => {
                let opts = ReadOptions { depth_scale: frame.depth_scale, max_pixels: frame.max_pixels };
                let bg = read_depth(p, &opts)?;
                if bg.width() != w || bg.height() != h {
                    return Err(Error::SizeMismatch {
                        what: format!("--background {} vs --depth", p.display()),
                        expected: format!("{w}x{h}"),
                        got: format!("{}x{}", bg.width(), bg.height()),
                    });
                }
                Some(bg)
            }
            None => None,
        };
        let floor = self.remove_floor.map(|threshold| FloorRemoval { seed: self.seed, ..FloorRemoval::new(threshold) });
        if self.bin_margin.is_some() && self.bin != Some(BinArg::Auto) {
            return Err(Error::Usage("--bin-margin applies to --bin auto only".into()));
        }
        let tote = (self.bin == Some(BinArg::Auto)).then(|| ToteFinder {
            margin: self.bin_margin.unwrap_or(ToteFinder::default().margin),
            seed: self.seed,
            ..ToteFinder::default()
        });
        let ws = Workspace {
            roi: self.roi,
            mask,
            min_depth: self.min_depth,
            max_depth: self.max_depth,
            background,
            background_threshold: self.background_threshold,
            background_holes_are_objects: self.background_holes_are_objects,
            floor,
            tote,
            background_tote: None,
        };
        ws.validate(w, h)?;
        let bin = match &self.bin {
            Some(BinArg::Cell(path)) => Some(BinGeometry::load(path)?),
            Some(BinArg::Auto) | None => None,
        };
        Ok(FrameWorkspace { criteria: ws, bin })
    }
}
