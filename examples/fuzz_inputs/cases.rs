//! The fuzz cases of `examples/fuzz_inputs`: valid seed files of every reader, the mutations applied
//! to them, and the run of one mutated file through the public entry points (and, where it was
//! accepted, through the workspace and both estimators). Shared with the bounded seeded slice that
//! CI runs (`tests/integration/fuzz_slice.rs` includes this file).
//!
//! A case fails when it panics (the caller catches it), when an error does not name the input, or
//! when a reader accepts what the contract refuses (an image over the pixel limit, intrinsics that do
//! not validate). Hangs and allocations are the caller's to watch.

use std::path::{Path, PathBuf};

use grasptune::config::Config;
use grasptune::dataset::Dataset;
use grasptune::depth::{
    read_depth, read_intrinsics, read_mask, write_depth_npy, write_depth_pfm, write_depth_png16, DepthMap,
    FloorRemoval, Intrinsics, Mask, ReadOptions, Workspace,
};
use grasptune::grasp::{SuctionGrasp, TwoFingerGrasp};
use grasptune::report::output::{read_output, DetectOutput};
use grasptune::sim::{render, Camera, Hand, Scene};
use grasptune::{suction, two_finger};
use rand::{Rng, RngCore, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Width and height of the seed depth frames: small, so that a case costs little, and large enough
/// for both estimators to find grasps.
pub(super) const SEED_SIZE: (usize, usize) = (64, 48);

/// The largest image a fuzzed reader may accept (the readers' `max_pixels`): headers announcing more
/// must be refused before decoding.
pub(super) const MAX_PIXELS: u64 = 1 << 20;

/// Estimators run on accepted frames of at most this many pixels (a mutated header may announce a
/// valid but large image; its pixels then come from the reader, and the estimators' cost on large
/// frames is the benches' business, not the fuzzer's).
pub(super) const MAX_ESTIMATOR_PIXELS: usize = 1 << 16;

/// Every input the harness mutates.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(super) enum Target {
    /// 16-bit grey PNG depth.
    Png16,
    /// 32-bit float TIFF depth.
    TiffF32,
    /// 16-bit TIFF depth.
    TiffU16,
    /// NumPy f32 depth.
    NpyF32,
    /// NumPy u16 depth.
    NpyU16,
    /// Portable float map depth.
    Pfm,
    /// The project's intrinsics JSON.
    IntrinsicsProject,
    /// ROS CameraInfo YAML.
    IntrinsicsRos,
    /// Open3D PinholeCameraIntrinsic JSON.
    IntrinsicsOpen3d,
    /// A 3x3 K matrix text file.
    IntrinsicsK,
    /// An 8-bit PNG workspace mask.
    Mask,
    /// The config TOML (every key of both estimators and hands).
    Config,
    /// A dataset's `dataset.toml`.
    DatasetMeta,
    /// A dataset scene's `truth.json`.
    DatasetTruth,
    /// A dataset scene's `depth.png`.
    DatasetDepth,
    /// A dataset scene's `instances.png`.
    DatasetInstances,
    /// A `detect` JSON document as `judge` reads it (suction).
    DetectJsonSuction,
    /// A `detect` JSON document as `judge` reads it (two-finger).
    DetectJsonTwoFinger,
}

impl Target {
    /// Every target, with its share of the cases (the dataset ones read a 640x480 scene and cost more).
    pub(super) const ALL: [(Target, u32); 18] = [
        (Target::Png16, 10),
        (Target::TiffF32, 8),
        (Target::TiffU16, 6),
        (Target::NpyF32, 8),
        (Target::NpyU16, 6),
        (Target::Pfm, 8),
        (Target::IntrinsicsProject, 6),
        (Target::IntrinsicsRos, 6),
        (Target::IntrinsicsOpen3d, 6),
        (Target::IntrinsicsK, 6),
        (Target::Mask, 6),
        (Target::Config, 10),
        (Target::DatasetMeta, 1),
        (Target::DatasetTruth, 1),
        (Target::DatasetDepth, 1),
        (Target::DatasetInstances, 1),
        (Target::DetectJsonSuction, 4),
        (Target::DetectJsonTwoFinger, 4),
    ];

    /// The seed file's name (its extension is what the user would give).
    fn file_name(self) -> &'static str {
        match self {
            Target::Png16 => "depth.png",
            Target::TiffF32 => "depth_f32.tiff",
            Target::TiffU16 => "depth_u16.tif",
            Target::NpyF32 => "depth_f32.npy",
            Target::NpyU16 => "depth_u16.npy",
            Target::Pfm => "depth.pfm",
            Target::IntrinsicsProject => "intrinsics.json",
            Target::IntrinsicsRos => "camera_info.yaml",
            Target::IntrinsicsOpen3d => "open3d.json",
            Target::IntrinsicsK => "K.txt",
            Target::Mask => "mask.png",
            Target::Config => "config.toml",
            Target::DatasetMeta => "dataset.toml",
            Target::DatasetTruth => "truth.json",
            Target::DatasetDepth => "depth.png",
            Target::DatasetInstances => "instances.png",
            Target::DetectJsonSuction => "suction.json",
            Target::DetectJsonTwoFinger => "two_finger.json",
        }
    }

    /// Whether the file is text (the mutations then favour its tokens).
    fn is_text(self) -> bool {
        matches!(
            self,
            Target::IntrinsicsProject
                | Target::IntrinsicsRos
                | Target::IntrinsicsOpen3d
                | Target::IntrinsicsK
                | Target::Config
                | Target::DatasetMeta
                | Target::DatasetTruth
                | Target::DetectJsonSuction
                | Target::DetectJsonTwoFinger
        )
    }

    /// A short name for reports.
    pub(super) fn name(self) -> String {
        format!("{self:?}")
    }
}

/// What a case did with its input.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) enum Outcome {
    /// The input was accepted (and, for frames, went through the estimators).
    Accepted,
    /// The input was refused with an error naming it (the message).
    Refused(String),
}

/// The valid files, a scratch folder for the mutated ones and a copy of one dataset scene.
pub(super) struct Fuzzer {
    seeds: Vec<(Target, Vec<u8>)>,
    /// The seed frame, for the targets that are not frames (intrinsics, masks, configs).
    depth: DepthMap,
    intrinsics: Intrinsics,
    dir: PathBuf,
    /// A one-scene dataset (`dataset/`), when `datasets/<type>` is there; its files are mutated in
    /// place and restored after each case.
    dataset: Option<PathBuf>,
    opts: ReadOptions,
}

/// 15 seeded boxes and plates from 0.8 m at [`SEED_SIZE`]: the seed frame.
fn seed_frame() -> (DepthMap, Intrinsics) {
    let (w, h) = SEED_SIZE;
    let f = 60.0 * w as f64 / 64.0;
    let k = Intrinsics::new(w, h, f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut scene = Scene::new().with_floor();
    for id in 1..=15u32 {
        let xy = [rng.random_range(-0.2..0.2f32), rng.random_range(-0.15..0.15f32)];
        let size = [rng.random_range(0.04..0.12), rng.random_range(0.03..0.09), rng.random_range(0.01..0.06)];
        scene = scene.with_box_on_floor(id, xy, size, rng.random_range(0.0..180.0f32));
    }
    let mut depth = render(&scene, &Camera::looking_down(k, 0.8)).depth;
    // A few holes (no reading), as real frames have.
    let mut data = depth.data().to_vec();
    for i in (0..data.len()).step_by(97) {
        data[i] = f32::NAN;
    }
    depth = DepthMap::new(w, h, data).unwrap();
    (depth, k)
}

fn tiff_bytes(depth: &DepthMap, u16_scale: Option<f64>) -> Vec<u8> {
    use tiff::encoder::{colortype, TiffEncoder};
    let mut buf = std::io::Cursor::new(Vec::new());
    let (w, h) = (depth.width() as u32, depth.height() as u32);
    let mut enc = TiffEncoder::new(&mut buf).unwrap();
    match u16_scale {
        None => enc.write_image::<colortype::Gray32Float>(w, h, depth.data()).unwrap(),
        Some(s) => {
            let d: Vec<u16> =
                depth.data().iter().map(|&z| if z.is_nan() { 0 } else { (z as f64 / s).round() as u16 }).collect();
            enc.write_image::<colortype::Gray16>(w, h, &d).unwrap()
        }
    }
    buf.into_inner()
}

fn npy_u16_bytes(depth: &DepthMap) -> Vec<u8> {
    let (w, h) = (depth.width(), depth.height());
    let header = format!("{{'descr': '<u2', 'fortran_order': False, 'shape': ({h}, {w}), }}");
    let mut head = header.into_bytes();
    while (10 + head.len() + 1) % 64 != 0 {
        head.push(b' ');
    }
    head.push(b'\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(head.len() as u16).to_le_bytes());
    out.extend_from_slice(&head);
    for &z in depth.data() {
        let v: u16 = if z.is_nan() { 0 } else { (z * 1000.0).round() as u16 };
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

fn written(dir: &Path, name: &str, write: impl FnOnce(&Path)) -> Vec<u8> {
    let p = dir.join(name);
    write(&p);
    std::fs::read(&p).unwrap()
}

impl Fuzzer {
    /// Seeds in a new scratch folder `dir` (created); the dataset seed is a copy of scene `0000` of
    /// `datasets_dir/potato` when that exists.
    pub(super) fn new(dir: &Path, datasets_dir: Option<&Path>) -> Fuzzer {
        std::fs::create_dir_all(dir).unwrap();
        let (depth, k) = seed_frame();
        let (w, h) = SEED_SIZE;
        let mut seeds = vec![
            (Target::Png16, written(dir, "seed.png", |p| write_depth_png16(p, &depth, 0.001).unwrap())),
            (Target::TiffF32, tiff_bytes(&depth, None)),
            (Target::TiffU16, tiff_bytes(&depth, Some(0.001))),
            (Target::NpyF32, written(dir, "seed.npy", |p| write_depth_npy(p, &depth).unwrap())),
            (Target::NpyU16, npy_u16_bytes(&depth)),
            (Target::Pfm, written(dir, "seed.pfm", |p| write_depth_pfm(p, &depth).unwrap())),
            (Target::IntrinsicsProject, serde_json::to_vec(&k).unwrap()),
            (
                Target::IntrinsicsRos,
                format!(
                    "header:\n  frame_id: camera\nheight: {h}\nwidth: {w}\ndistortion_model: plumb_bob\nD: [0.0, 0.0, 0.0, 0.0, 0.0]\nK: [{fx}, 0.0, {cx}, 0.0, {fy}, {cy}, 0.0, 0.0, 1.0]\nR: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]\nP: [{fx}, 0.0, {cx}, 0.0, 0.0, {fy}, {cy}, 0.0, 0.0, 0.0, 1.0, 0.0]\n",
                    fx = k.fx, fy = k.fy, cx = k.cx, cy = k.cy
                )
                .into_bytes(),
            ),
            (
                Target::IntrinsicsOpen3d,
                format!(
                    "{{\"width\": {w}, \"height\": {h}, \"intrinsic_matrix\": [{fx}, 0.0, 0.0, 0.0, {fy}, 0.0, {cx}, {cy}, 1.0]}}",
                    fx = k.fx, fy = k.fy, cx = k.cx, cy = k.cy
                )
                .into_bytes(),
            ),
            (
                Target::IntrinsicsK,
                format!("{} 0 {}\n0 {} {}\n0 0 1\n", k.fx, k.cx, k.fy, k.cy).into_bytes(),
            ),
            (
                Target::Mask,
                written(dir, "seed_mask.png", |p| {
                    image::GrayImage::from_fn(w as u32, h as u32, |u, v| image::Luma([if (u + v) % 7 == 0 { 0 } else { 255 }]))
                        .save(p)
                        .unwrap()
                }),
            ),
            (Target::Config, Config::default().to_toml().into_bytes()),
        ];
        let det_s = suction::detect(&depth, &k, None, &Default::default()).unwrap();
        let det_t = two_finger::detect(&depth, &k, None, &Default::default()).unwrap();
        let doc_s = DetectOutput::new(
            Hand::Suction,
            w,
            h,
            1.0,
            det_s.grasps.into_iter().take(3).collect::<Vec<SuctionGrasp>>(),
        );
        let doc_t = DetectOutput::new(
            Hand::TwoFinger,
            w,
            h,
            1.0,
            det_t.grasps.into_iter().take(3).collect::<Vec<TwoFingerGrasp>>(),
        );
        seeds.push((Target::DetectJsonSuction, serde_json::to_vec_pretty(&doc_s).unwrap()));
        seeds.push((Target::DetectJsonTwoFinger, serde_json::to_vec_pretty(&doc_t).unwrap()));
        let dataset = datasets_dir.map(|d| d.join("potato")).filter(|d| d.join("dataset.toml").is_file()).map(|src| {
            let dst = dir.join("dataset");
            let scene = dst.join("scenes/0000");
            std::fs::create_dir_all(&scene).unwrap();
            std::fs::copy(src.join("dataset.toml"), dst.join("dataset.toml")).unwrap();
            for (t, name) in [
                (Target::DatasetTruth, "truth.json"),
                (Target::DatasetDepth, "depth.png"),
                (Target::DatasetInstances, "instances.png"),
            ] {
                std::fs::copy(src.join("scenes/0000").join(name), scene.join(name)).unwrap();
                seeds.push((t, std::fs::read(scene.join(name)).unwrap()));
            }
            seeds.push((Target::DatasetMeta, std::fs::read(dst.join("dataset.toml")).unwrap()));
            dst
        });
        let opts = ReadOptions { depth_scale: 0.001, max_pixels: MAX_PIXELS };
        Fuzzer { seeds, depth, intrinsics: k, dir: dir.to_path_buf(), dataset, opts }
    }

    /// Runs every seed unmutated: each must be accepted, or the mutations of it test nothing.
    pub(super) fn check_seeds(&self) -> Result<(), String> {
        for (t, bytes) in &self.seeds {
            match self.run(*t, bytes) {
                Ok(Outcome::Accepted) => {}
                Ok(Outcome::Refused(e)) => return Err(format!("the seed of {t:?} is refused: {e}")),
                Err(e) => return Err(format!("the seed of {t:?}: {e}")),
            }
        }
        Ok(())
    }

    /// The targets this fuzzer has seeds for, with their shares.
    pub(super) fn targets(&self) -> Vec<(Target, u32)> {
        Target::ALL.iter().copied().filter(|(t, _)| self.seeds.iter().any(|(s, _)| s == t)).collect()
    }

    /// The seed bytes of `target`.
    pub(super) fn seed(&self, target: Target) -> &[u8] {
        &self.seeds.iter().find(|(t, _)| *t == target).expect("a seed per target").1
    }

    /// Case `index` of run `seed`: its target and mutated bytes (a pure function of the two numbers,
    /// so that a failure replays with `--only INDEX`).
    pub(super) fn case(&self, seed: u64, index: u64) -> (Target, Vec<u8>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ index.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let targets = self.targets();
        let total: u32 = targets.iter().map(|t| t.1).sum();
        let mut pick = rng.random_range(0..total);
        let target = targets
            .iter()
            .find(|(_, w)| {
                if pick < *w {
                    true
                } else {
                    pick -= w;
                    false
                }
            })
            .unwrap()
            .0;
        let bytes = mutate(&mut rng, self.seed(target), target);
        (target, bytes)
    }

    /// Runs one mutated input of `target`. `Err` is a failure (a message saying what was wrong).
    pub(super) fn run(&self, target: Target, bytes: &[u8]) -> Result<Outcome, String> {
        match target {
            Target::DatasetMeta | Target::DatasetTruth | Target::DatasetDepth | Target::DatasetInstances => {
                self.run_dataset(target, bytes)
            }
            _ => {
                let path = self.dir.join(target.file_name());
                std::fs::write(&path, bytes).map_err(|e| format!("cannot write the case: {e}"))?;
                let r = self.run_file(target, &path);
                let _ = std::fs::remove_file(&path);
                r
            }
        }
    }

    fn run_file(&self, target: Target, path: &Path) -> Result<Outcome, String> {
        let named = |e: grasptune::Error| named_error(e, path);
        match target {
            Target::Png16 | Target::TiffF32 | Target::TiffU16 | Target::NpyF32 | Target::NpyU16 | Target::Pfm => {
                let depth = match read_depth(path, &self.opts) {
                    Ok(d) => d,
                    Err(e) => return named(e),
                };
                let (w, h) = (depth.width(), depth.height());
                if (w * h) as u64 > MAX_PIXELS {
                    return Err(format!("accepted a {w}x{h} image over the {MAX_PIXELS}-pixel limit"));
                }
                if w * h <= MAX_ESTIMATOR_PIXELS {
                    let f = 60.0 * w as f64 / 64.0;
                    let k = Intrinsics::new(w, h, f, f, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0)
                        .map_err(|e| format!("intrinsics for an accepted {w}x{h} frame: {e}"))?;
                    estimators(&depth, &k, None, &Config::default())?;
                }
                Ok(Outcome::Accepted)
            }
            Target::IntrinsicsProject | Target::IntrinsicsRos | Target::IntrinsicsOpen3d | Target::IntrinsicsK => {
                let k = match read_intrinsics(path, Some(SEED_SIZE)) {
                    Ok(k) => k,
                    Err(e) => return named(e),
                };
                k.validate().map_err(|e| format!("accepted intrinsics that do not validate: {e}"))?;
                if k.check_size(SEED_SIZE.0, SEED_SIZE.1).is_ok() {
                    estimators(&self.depth, &k, None, &Config::default())?;
                }
                Ok(Outcome::Accepted)
            }
            Target::Mask => {
                let mask = match read_mask(path, SEED_SIZE.0, SEED_SIZE.1) {
                    Ok(m) => m,
                    Err(e) => return named(e),
                };
                estimators(&self.depth, &self.intrinsics, Some(&mask), &Config::default())?;
                Ok(Outcome::Accepted)
            }
            Target::Config => {
                let config = match Config::load(path) {
                    Ok(c) => c,
                    Err(e) => return named(e),
                };
                estimators(&self.depth, &self.intrinsics, None, &config)?;
                Ok(Outcome::Accepted)
            }
            Target::DetectJsonSuction => match read_output::<SuctionGrasp>(path, Hand::Suction) {
                Ok(_) => Ok(Outcome::Accepted),
                Err(e) => named(e),
            },
            Target::DetectJsonTwoFinger => match read_output::<TwoFingerGrasp>(path, Hand::TwoFinger) {
                Ok(_) => Ok(Outcome::Accepted),
                Err(e) => named(e),
            },
            _ => unreachable!("dataset targets are run_dataset's"),
        }
    }

    /// Writes the mutated file into the dataset copy, opens the dataset and loads its scene, then
    /// puts the seed file back.
    fn run_dataset(&self, target: Target, bytes: &[u8]) -> Result<Outcome, String> {
        let root = self.dataset.as_ref().expect("a dataset seed");
        let path = match target {
            Target::DatasetMeta => root.join("dataset.toml"),
            _ => root.join("scenes/0000").join(target.file_name()),
        };
        std::fs::write(&path, bytes).map_err(|e| format!("cannot write the case: {e}"))?;
        let r = Dataset::open(root).and_then(|ds| ds.load_scene(0).map(|_| ()));
        std::fs::write(&path, self.seed(target)).map_err(|e| format!("cannot restore the seed: {e}"))?;
        match r {
            Ok(()) => Ok(Outcome::Accepted),
            // A mutated `dataset.toml` may contradict a scene file (its size, its camera): the error
            // then names the scene file it was checked against, which is a file of the input too.
            Err(e) if e.to_string().contains(&root.display().to_string()) => Ok(Outcome::Refused(e.to_string())),
            Err(e) => named_error(e, &path),
        }
    }
}

/// A refusal is right when its message names the file (its name, or its folder for a dataset file).
fn named_error(e: grasptune::Error, path: &Path) -> Result<Outcome, String> {
    let msg = e.to_string();
    let name = path.file_name().unwrap().to_string_lossy();
    if msg.contains(name.as_ref()) || msg.contains(&path.display().to_string()) {
        Ok(Outcome::Refused(msg))
    } else {
        Err(format!("the error does not name the input {name}: {msg}"))
    }
}

/// The workspace (floor removal) and both estimators with `config` on an accepted input: any error
/// is fine (the frame may be unusable), a panic is not (the caller catches it).
fn estimators(depth: &DepthMap, k: &Intrinsics, mask: Option<&Mask>, config: &Config) -> Result<(), String> {
    let ws = Workspace { mask: mask.cloned(), floor: Some(FloorRemoval::new(0.005)), ..Workspace::default() };
    let objects = match ws.validate(depth.width(), depth.height()).and_then(|()| ws.object_mask(depth, k)) {
        Ok(m) => m,
        Err(_) => Mask::filled(depth.width(), depth.height(), true),
    };
    let _ = two_finger::detect(depth, k, Some(&objects), &config.two_finger);
    let _ = suction::detect(depth, k, Some(&objects), &config.suction);
    Ok(())
}

/// Values that break readers: zero, one, the extremes of each width, signs, NaN and infinity.
const EXTREME_WORDS: [u64; 12] = [
    0,
    1,
    0xFF,
    0x7F,
    0x80,
    0xFFFF,
    0x7FFF_FFFF,
    0x8000_0000,
    0xFFFF_FFFF,
    0x7FC0_0000, // f32 NaN
    0x7F80_0000, // f32 +inf
    u64::MAX,
];

/// Text tokens that break parsers where a number was.
const EXTREME_TOKENS: [&str; 22] = [
    "0",
    "-0",
    "-1",
    "1e308",
    "-1e308",
    "1e-320",
    "nan",
    "NaN",
    "inf",
    "-inf",
    ".nan",
    ".inf",
    "18446744073709551616",
    "4294967296",
    "99999999",
    "65536",
    "\"x\"",
    "[]",
    "{}",
    "true",
    "null",
    "1.5",
];

/// One to four stacked mutations of `seed` (mostly one).
pub(super) fn mutate(rng: &mut ChaCha8Rng, seed: &[u8], target: Target) -> Vec<u8> {
    let mut b = seed.to_vec();
    // Mostly one mutation (a reader's checks are met one at a time), sometimes up to four.
    let n = [1, 1, 1, 2, 2, 3, 4][rng.random_range(0..7)];
    for _ in 0..n {
        if target.is_text() {
            // Text: mostly edits that keep it text (a reader's UTF-8 check is met by a few byte edits).
            match rng.random_range(0..20) {
                0..=6 => number_token(rng, &mut b),
                7..=12 => line_edit(rng, &mut b),
                13 | 14 => truncate(rng, &mut b),
                15 | 16 => splice(rng, &mut b),
                17 | 18 => ascii_flips(rng, &mut b),
                _ => bit_flips(rng, &mut b),
            }
        } else {
            match rng.random_range(0..9) {
                0 => bit_flips(rng, &mut b),
                1 => truncate(rng, &mut b),
                2 | 3 => word_extreme(rng, &mut b),
                4 => number_token(rng, &mut b),
                5 => splice(rng, &mut b),
                6 => random_bytes(rng, &mut b),
                _ => float_specials(rng, &mut b),
            }
        }
    }
    if matches!(target, Target::Png16 | Target::Mask | Target::DatasetDepth | Target::DatasetInstances)
        && rng.random_bool(0.8)
    {
        fix_png_crcs(&mut b);
    }
    b
}

fn bit_flips(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    if b.is_empty() {
        return;
    }
    for _ in 0..rng.random_range(1..=8) {
        let i = rng.random_range(0..b.len());
        b[i] ^= 1 << rng.random_range(0..8);
    }
}

/// Flips low bits of ASCII bytes only, so that the text stays ASCII.
fn ascii_flips(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    if b.is_empty() {
        return;
    }
    for _ in 0..rng.random_range(1..=4) {
        let i = rng.random_range(0..b.len());
        if b[i].is_ascii() {
            b[i] ^= 1 << rng.random_range(0..7);
        }
    }
}

fn truncate(rng: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    let len = if rng.random_bool(0.5) { rng.random_range(0..=b.len().min(128)) } else { rng.random_range(0..=b.len()) };
    b.truncate(len);
}

/// An offset in the header (first 64 bytes), the trailer (last 256: a TIFF's IFD is written last) or
/// anywhere.
fn header_offset(rng: &mut ChaCha8Rng, len: usize) -> usize {
    match rng.random_range(0..3) {
        0 => rng.random_range(0..len.min(64)),
        1 => len - rng.random_range(1..=len.min(256)),
        _ => rng.random_range(0..len),
    }
}

fn word_extreme(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    if b.is_empty() {
        return;
    }
    let width = [1usize, 2, 4, 8][rng.random_range(0..4)];
    let at = header_offset(rng, b.len());
    let v = if rng.random_bool(0.8) { EXTREME_WORDS[rng.random_range(0..EXTREME_WORDS.len())] } else { rng.next_u64() };
    let bytes = if rng.random_bool(0.5) { v.to_le_bytes() } else { v.to_be_bytes() };
    let src = if rng.random_bool(0.5) { &bytes[..width] } else { &bytes[8 - width..] };
    for (k, &x) in src.iter().enumerate() {
        if let Some(slot) = b.get_mut(at + k) {
            *slot = x;
        }
    }
}

/// Replaces an ASCII number (digits, sign, point, exponent) with an extreme token.
fn number_token(rng: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    let mut spans = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let mut s = i;
            if s > 0 && b[s - 1] == b'-' {
                s -= 1;
            }
            let mut e = i;
            while e < b.len() && (b[e].is_ascii_digit() || matches!(b[e], b'.' | b'e' | b'E' | b'+' | b'-')) {
                e += 1;
            }
            spans.push((s, e));
            i = e;
        } else {
            i += 1;
        }
        if spans.len() > 4096 {
            break;
        }
    }
    if spans.is_empty() {
        return;
    }
    let (s, e) = spans[rng.random_range(0..spans.len())];
    let tok = EXTREME_TOKENS[rng.random_range(0..EXTREME_TOKENS.len())];
    b.splice(s..e, tok.bytes());
}

/// Deletes, duplicates or inserts a chunk.
fn splice(rng: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    if b.is_empty() {
        return;
    }
    let s = rng.random_range(0..b.len());
    let e = (s + rng.random_range(1..=64)).min(b.len());
    match rng.random_range(0..3) {
        0 => {
            b.drain(s..e);
        }
        1 => {
            let chunk: Vec<u8> = b[s..e].to_vec();
            let at = rng.random_range(0..=b.len());
            b.splice(at..at, chunk);
        }
        _ => {
            let chunk: Vec<u8> = (0..rng.random_range(1..=32)).map(|_| rng.random()).collect();
            b.splice(s..s, chunk);
        }
    }
}

fn random_bytes(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    if b.is_empty() {
        return;
    }
    for _ in 0..rng.random_range(1..=16) {
        let i = rng.random_range(0..b.len());
        b[i] = rng.random();
    }
}

/// Writes NaN, infinities, negative, denormal or huge f32 values at 4-aligned offsets (the payload of
/// float images).
fn float_specials(rng: &mut ChaCha8Rng, b: &mut [u8]) {
    const SPECIALS: [f32; 8] = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -1.0, 1e-42, 3.0e38, 0.0, -0.0];
    if b.len() < 4 {
        return;
    }
    for _ in 0..rng.random_range(1..=32) {
        let at = rng.random_range(0..b.len() / 4) * 4;
        let v = SPECIALS[rng.random_range(0..SPECIALS.len())];
        let bytes = if rng.random_bool(0.5) { v.to_le_bytes() } else { v.to_be_bytes() };
        b[at..at + 4].copy_from_slice(&bytes);
    }
}

/// Deletes, duplicates or adds a line (an unknown key, a wrong type, a repeated key).
fn line_edit(rng: &mut ChaCha8Rng, b: &mut Vec<u8>) {
    let text = String::from_utf8_lossy(b).into_owned();
    let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
    if lines.is_empty() {
        return;
    }
    let i = rng.random_range(0..lines.len());
    match rng.random_range(0..4) {
        0 => {
            lines.remove(i);
        }
        1 => {
            let l = lines[i].clone();
            lines.insert(i, l);
        }
        2 => {
            lines.insert(i, ["bogus_key = 1", "[bogus]", "\"bogus\": 1,", "  - 1", "x"][rng.random_range(0..5)].into())
        }
        _ => {
            if let Some(eq) = lines[i].find(['=', ':']) {
                let tok = EXTREME_TOKENS[rng.random_range(0..EXTREME_TOKENS.len())];
                lines[i] = format!("{} {tok}", &lines[i][..=eq]);
            }
        }
    }
    *b = (lines.join("\n") + "\n").into_bytes();
}

/// Recomputes every chunk's CRC of a PNG whose chunk layout is still readable, so that a mutation
/// reaches the decoder's checks of the content instead of stopping at the CRC.
fn fix_png_crcs(b: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= b.len() {
        let len = u32::from_be_bytes(b[at..at + 4].try_into().unwrap()) as usize;
        let end = match (at + 8).checked_add(len) {
            Some(e) if e + 4 <= b.len() => e,
            _ => return,
        };
        let crc = crc32(&b[at + 4..end]);
        b[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// CRC-32 (IEEE, PNG's), bit by bit: the seeds are a few kilobytes.
fn crc32(data: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &x in data {
        c ^= x as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 { 0xEDB8_8320 ^ (c >> 1) } else { c >> 1 };
        }
    }
    !c
}

#[cfg(test)]
mod tests {
    #[test]
    fn crc32_of_iend_is_pngs() {
        assert_eq!(super::crc32(b"IEND"), 0xAE42_6082);
    }
}
