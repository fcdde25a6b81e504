//! The cell file (`CELL.toml`): the user's camera, sensor, bin, hands and robot, in one place.
//!
//! ```toml
//! [camera]                       # a pinhole camera, camera-to-world pose (world z up, floor at 0)
//! width = 640
//! height = 480
//! fx = 570.0
//! fy = 570.0
//! cx = 319.5
//! cy = 239.5
//! pose = { translation = [0.0, 0.0, 0.8], rotation = [1.0, 0.0, 0.0, 0.0] }  # [qx, qy, qz, qw]
//!
//! [sensor]                       # the sensor model (src/sim/sensor.rs); keys override the preset
//! preset = "ensenso-x36"         # ensenso-x36 (the default), realsense-d435, phoxi-m, ideal
//!
//! [bin]                          # the bin, centred on the world origin (m)
//! inner_size = [0.40, 0.30]
//! wall_height = 0.15
//! wall_thickness = 0.01
//!
//! [two_finger.hand]              # optional: the gripper (src/hand.rs), defaults otherwise
//! [suction.hand]                 # optional: the suction tool; without it each type's own cup
//! [robot]                        # optional: placement and hand-eye error (sim/judge/placement.rs)
//! ```
//!
//! Every table refuses unknown keys. A camera straight down over the bin centre (translation
//! `[0, 0, h]`, rotation exactly `[1, 0, 0, 0]`) is the built-in downward camera at height `h`,
//! built the same way to the bit, so `cells/paper.toml` reproduces the built-in cell exactly.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::bin::BinSpec;
use super::judge::RobotError;
use super::sensor::SensorModel;
use super::shape_desc::PoseDesc;
use crate::depth::Intrinsics;
use crate::error::{Error, Result};
use crate::hand::{SuctionHand, TwoFingerHand};

/// Largest cell file read (bytes): a cell is a few dozen lines.
const MAX_CELL_BYTES: u64 = 1 << 20;

/// `[camera]`: intrinsics and the camera-to-world pose.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct CameraSection {
    /// Image width (pixels).
    pub width: usize,
    /// Image height (pixels).
    pub height: usize,
    /// Focal length along u (pixels).
    pub fx: f64,
    /// Focal length along v (pixels).
    pub fy: f64,
    /// Principal point u (pixels).
    pub cx: f64,
    /// Principal point v (pixels).
    pub cy: f64,
    /// Camera-to-world pose (camera frame: x right, y down, z forward).
    pub pose: PoseDesc,
}

/// `[bin]`: the bin's inside, walls and surface friction (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BinSection {
    /// Inner floor size along world x and y (m).
    pub inner_size: [f32; 2],
    /// Wall height above the floor (m).
    pub wall_height: f32,
    /// Wall thickness (m).
    pub wall_thickness: f32,
    /// Friction of floor and walls (default 0.5).
    #[serde(default = "default_bin_friction")]
    pub friction: f32,
}

fn default_bin_friction() -> f32 {
    BinSpec::default().friction
}

/// `[two_finger]` / `[suction]` of a cell: only the `hand` table (the estimator parameters belong
/// to the config file).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct HandSection<H> {
    /// The hand.
    pub hand: H,
}

/// The raw file: `[sensor]` stays a table until its preset is resolved.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CellFile {
    camera: CameraSection,
    #[serde(default)]
    sensor: toml::Table,
    bin: BinSection,
    two_finger: Option<HandSection<TwoFingerHand>>,
    suction: Option<HandSection<SuctionHand>>,
    robot: Option<RobotError>,
}

/// A loaded and validated cell.
#[derive(Clone, Debug, PartialEq)]
pub struct Cell {
    /// The file it was read from (`None` = the built-in cell).
    pub path: Option<PathBuf>,
    /// The file's text, copied into datasets made in this cell.
    pub text: String,
    /// The bin, its camera and the physics settings.
    pub bin: BinSpec,
    /// The sensor model.
    pub sensor: SensorModel,
    /// The cell's gripper, if it names one (else the config's / the defaults).
    pub two_finger_hand: Option<TwoFingerHand>,
    /// The cell's suction tool, if it names one (else each type's own cup).
    pub suction_hand: Option<SuctionHand>,
    /// The robot's errors.
    pub robot: RobotError,
}

/// A sensor model built from published figures, by name (see `cells/README.md` for the sources).
pub(super) fn sensor_preset(name: &str) -> Result<SensorModel> {
    let base = SensorModel::default();
    Ok(match name {
        // The paper's Ensenso X36 class: the simulator's calibrated default (see sensor.rs).
        "ensenso-x36" => base,
        // Intel RealSense D435 at 848 x 480: RMS error = z^2 * subpixel / (f * B) (Intel, "Tuning
        // depth cameras for best performance", D400 white paper), subpixel 0.08, B = 50 mm,
        // f = 424 px (848 px over the 90 deg HFOV): 3.8 mm at 1 m. Depth unit 1 mm, min-Z 0.28 m,
        // range to 3 m (D400 datasheet). The second imager, 50 mm along +x, must see the point.
        "realsense-d435" => SensorModel {
            noise_std_at_1m: 0.0038,
            quantisation: 0.001,
            baseline: [0.05, 0.0, 0.0],
            min_range: 0.28,
            max_range: 3.0,
            ..base
        },
        // Photoneo PhoXi 3D Scanner M: scanning range 458-1118 mm, temporal noise 0.1 mm (1 sigma)
        // at the 650 mm sweet spot (Photoneo's PhoXi 3D scanner specifications): 0.1 mm / 0.65^2
        // = 0.24 mm at 1 m on the z^2 law. Float output (no quantisation); projector-camera
        // baseline about 350 mm along x.
        "phoxi-m" => SensorModel {
            noise_std_at_1m: 0.000_24,
            quantisation: 0.0,
            baseline: [0.35, 0.0, 0.0],
            min_range: 0.458,
            max_range: 1.118,
            ..base
        },
        "ideal" => SensorModel::ideal(),
        _ => {
            return Err(Error::param(
                "sensor.preset",
                format!("unknown preset `{name}`; expected ensenso-x36, realsense-d435, phoxi-m or ideal"),
            ))
        }
    })
}

impl Cell {
    /// The built-in cell: the paper's bin, camera and sensor (what `cells/paper.toml` describes).
    pub fn builtin() -> Cell {
        Cell {
            path: None,
            text: String::new(),
            bin: BinSpec::default(),
            sensor: SensorModel::default(),
            two_finger_hand: None,
            suction_hand: None,
            robot: RobotError::default(),
        }
    }

    /// Reads and validates a cell file; every error names the file (and the key).
    pub fn load(path: &Path) -> Result<Cell> {
        let len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
        if len > MAX_CELL_BYTES {
            return Err(Error::format(path, format!("{len} bytes: a cell file is at most {MAX_CELL_BYTES}")));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Cell::parse(path, &text)
    }

    /// Parses cell text; `path` names it in errors.
    pub fn parse(path: &Path, text: &str) -> Result<Cell> {
        let bad = |reason: String| Error::Config { path: path.to_path_buf(), reason };
        let file: CellFile = toml::from_str(text).map_err(|e| bad(one_line(&e)))?;
        let sensor = sensor_from_table(file.sensor).map_err(|e| bad(e.to_string()))?;
        let c = &file.camera;
        let intrinsics = Intrinsics { width: c.width, height: c.height, fx: c.fx, fy: c.fy, cx: c.cx, cy: c.cy };
        let pose = c.pose;
        pose.to_pose().map_err(|e| bad(format!("camera.pose: {e}")))?;
        let straight_down =
            pose.translation[0] == 0.0 && pose.translation[1] == 0.0 && pose.rotation == [1.0, 0.0, 0.0, 0.0];
        let bin = BinSpec {
            inner_size: file.bin.inner_size,
            wall_height: file.bin.wall_height,
            wall_thickness: file.bin.wall_thickness,
            friction: file.bin.friction,
            camera_height: pose.translation[2],
            intrinsics,
            camera_pose: (!straight_down).then_some(pose),
            ..BinSpec::default()
        };
        bin.validate().map_err(|e| bad(e.to_string()))?;
        let robot = file.robot.unwrap_or_default();
        robot.validate().map_err(|e| bad(e.to_string()))?;
        let two_finger_hand = file.two_finger.map(|h| h.hand);
        let suction_hand = file.suction.map(|h| h.hand);
        if let Some(h) = &two_finger_hand {
            h.validate("two_finger").map_err(|e| bad(e.to_string()))?;
        }
        if let Some(h) = &suction_hand {
            h.validate("suction").map_err(|e| bad(e.to_string()))?;
        }
        Ok(Cell {
            path: Some(path.to_path_buf()),
            text: text.to_string(),
            bin,
            sensor,
            two_finger_hand,
            suction_hand,
            robot,
        })
    }

    /// A short name for reports: the file's stem, or `builtin`.
    pub fn name(&self) -> String {
        self.path
            .as_ref()
            .and_then(|p| p.file_stem())
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "builtin".into())
    }
}

/// The `[sensor]` table: the preset's model (default `ensenso-x36`) with the table's other keys
/// set over it; unknown keys and bad values are refused with the key's name.
fn sensor_from_table(mut table: toml::Table) -> Result<SensorModel> {
    let preset = match table.remove("preset") {
        None => "ensenso-x36".to_string(),
        Some(toml::Value::String(s)) => s,
        Some(v) => return Err(Error::param("sensor.preset", format!("must be a string, got {v}"))),
    };
    let base = sensor_preset(&preset)?;
    let mut merged = toml::Table::try_from(&base).expect("a sensor model serialises to a table");
    for (k, v) in table {
        if !merged.contains_key(&k) {
            return Err(Error::param(format!("sensor.{k}"), "unknown key"));
        }
        merged.insert(k, v);
    }
    let sensor: SensorModel = merged.try_into().map_err(|e: toml::de::Error| Error::param("sensor", e.message()))?;
    sensor.validate()?;
    Ok(sensor)
}

/// A TOML error as one line: the message and where.
fn one_line(e: &toml::de::Error) -> String {
    let msg = e.message().replace('\n', " ");
    match e.span() {
        Some(span) => format!("{msg} (at byte {})", span.start),
        None => msg,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PAPER: &str = include_str!("../../cells/paper.toml");

    #[test]
    fn the_shipped_paper_cell_is_the_builtin_cell() {
        let cell = Cell::parse(Path::new("cells/paper.toml"), PAPER).unwrap();
        let builtin = Cell::builtin();
        assert_eq!(cell.bin, builtin.bin);
        assert_eq!(cell.sensor, builtin.sensor);
        assert_eq!(cell.robot, builtin.robot);
        assert_eq!(cell.suction_hand, None, "each type keeps its own cup");
        assert!(cell.bin.camera_pose.is_none());
        let (a, b) = (cell.bin.camera().pose, builtin.bin.camera().pose);
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }

    #[test]
    fn unknown_keys_bad_values_and_presets_are_refused_by_name() {
        let p = Path::new("bad.toml");
        let with = |from: &str, to: &str| {
            assert!(PAPER.contains(from), "{from}");
            Cell::parse(p, &PAPER.replacen(from, to, 1)).unwrap_err().to_string()
        };
        let e = with("[bin]", "[bin]\ncolour = 3");
        assert!(e.contains("bad.toml") && e.contains("colour"), "{e}");
        let e = with("[sensor]", "[sensor]\nnoise = 0.1");
        assert!(e.contains("sensor.noise"), "{e}");
        let e = with("[sensor]", "[sensor]\nnoise_std_at_1m = -1.0");
        assert!(e.contains("noise_std_at_1m"), "{e}");
        let e = with("preset = \"ensenso-x36\"", "preset = \"kinect\"");
        assert!(e.contains("kinect"), "{e}");
        let e = with("wall_height = 0.15", "wall_height = nan");
        assert!(e.contains("wall_height"), "{e}");
        let e = with("translation = [0.0, 0.0, 0.8]", "translation = [0.0, 0.0, 0.1]");
        assert!(e.contains("above the walls"), "{e}");
        let e = with("rotation = [1.0, 0.0, 0.0, 0.0]", "rotation = [1.0, 1.0, 0.0, 0.0]");
        assert!(e.contains("camera.pose"), "{e}");
        let e = with("width = 640", "width = 0");
        assert!(e.contains("bad.toml"), "{e}");
        let e = with("[robot]", "[robot]\nspeed = 2");
        assert!(e.contains("speed"), "{e}");
        assert!(Cell::parse(p, "[camera]\n").unwrap_err().to_string().contains("bad.toml"));
    }

    #[test]
    fn presets_override_and_a_tilted_pose_is_kept() {
        let text = PAPER
            .replace("preset = \"ensenso-x36\"", "preset = \"realsense-d435\"\nquantisation = 0.0005")
            .replace("translation = [0.0, 0.0, 0.8]", "translation = [0.0, -0.3, 0.7]")
            .replace("rotation = [1.0, 0.0, 0.0, 0.0]", "rotation = [0.9659258, 0.0, 0.0, 0.2588190]");
        let cell = Cell::parse(Path::new("t.toml"), &text).unwrap();
        assert_eq!(cell.sensor.noise_std_at_1m, 0.0038);
        assert_eq!(cell.sensor.quantisation, 0.0005);
        assert!(cell.bin.camera_pose.is_some());
        let t = cell.bin.camera().pose.translation;
        assert_eq!([t.x, t.y, t.z], [0.0, -0.3, 0.7]);
    }
}
