//! Generating a synthetic dataset: piles of one object type, observed through the sensor model, with
//! their exact truth, written in the layout of [`super`].
//!
//! Scene `i` of a dataset with master seed `S` uses pile seed `mix(S, i, 0)` and sensor seed
//! `mix(S, i, 1)` (splitmix64 of the three), so any one scene can be regenerated on its own and two
//! datasets with different master seeds share no scene. Scene files are written before
//! `dataset.toml`: a killed run leaves a folder that [`super::Dataset::open`] refuses, not a
//! truncated dataset.

use std::path::Path;
use std::sync::Arc;

use super::images::{write_depth_png, InstanceMask};
use super::meta::{DatasetMeta, GeneratorInfo, FORMAT_VERSION};
use super::truth::TruthRecord;
use super::{files, Dataset};
use crate::error::{Error, Result};
use crate::fsutil::write_atomic;
use crate::sim::bin::BinSpec;
use crate::sim::objects::default_pile_size;
use crate::sim::pile::Pile;
use crate::sim::sensor::SensorModel;
use crate::sim::shape_desc::PoseDesc;
use crate::sim::{Cell, ObjectKind, Part};

/// Everything [`synth_with`] needs.
#[derive(Clone, Debug)]
pub struct SynthOptions {
    /// Object type.
    pub kind: ObjectKind,
    /// Number of scenes.
    pub scenes: usize,
    /// Objects dropped per scene.
    pub objects_per_scene: usize,
    /// Master seed.
    pub seed: u64,
    /// The bin, camera and physics.
    pub bin: BinSpec,
    /// The sensor model.
    pub sensor: SensorModel,
    /// Metres per unit of `depth.png`.
    pub depth_scale: f64,
    /// Metres per unit of `clean_depth.png`.
    pub clean_depth_scale: f64,
    /// The command line recorded in `dataset.toml` (default: the `grasptune synth` equivalent).
    pub command: Option<String>,
    /// A user's part to pile instead of `kind` (then `kind` is unused). Without `fixed_pile_size`,
    /// scene `i` holds `part.pile_size(scene_seed(seed, i, 3))` objects (as `eval --part` makes
    /// it) and `objects_per_scene` records the most.
    pub part: Option<Arc<Part>>,
    /// Every pile holds `objects_per_scene` objects (always, for the built-in types).
    pub fixed_pile_size: bool,
    /// Files copied into the dataset folder beside `dataset.toml` (name, bytes): the cell and part
    /// files it was made with, so that the dataset is reproducible alone.
    pub copies: Vec<(String, Vec<u8>)>,
}

impl SynthOptions {
    /// Defaults for everything but the four numbers that define a dataset.
    pub fn new(kind: ObjectKind, scenes: usize, objects_per_scene: usize, seed: u64) -> SynthOptions {
        SynthOptions {
            kind,
            scenes,
            objects_per_scene,
            seed,
            bin: BinSpec::default(),
            sensor: SensorModel::default(),
            depth_scale: 0.001,
            clean_depth_scale: 0.0001,
            command: None,
            copies: Vec::new(),
            part: None,
            fixed_pile_size: true,
        }
    }
}

/// What `grasptune synth --object TYPE | --part PART.toml [--cell CELL.toml]` asks for: the one
/// place its flags become [`SynthOptions`], for the CLI and the Python `synth` alike.
#[derive(Clone, Debug, Default)]
pub struct SynthRequest<'a> {
    /// A built-in object type (exactly one of `object` and `part`).
    pub object: Option<ObjectKind>,
    /// A user's part file.
    pub part: Option<&'a Path>,
    /// A cell file (default: the built-in cell); a copy goes into the dataset as `cell.toml`.
    pub cell: Option<&'a Path>,
    /// Number of scenes.
    pub scenes: usize,
    /// Objects per pile (default: the type's typical pile size; for a part, drawn per scene from
    /// its `objects_per_pile`).
    pub objects: Option<usize>,
    /// Master seed.
    pub seed: u64,
}

impl SynthRequest<'_> {
    /// The options that write this dataset into `out`, with the `grasptune synth` command that
    /// does the same recorded in `dataset.toml`. Part and cell files are read (and checked) here.
    pub fn options(&self, out: &Path) -> Result<SynthOptions> {
        // Exactly one of object and part, checked before the part file is read.
        let (part, objects, flag) = match (self.part, self.object) {
            (Some(path), None) => {
                let p = Arc::new(Part::load(path)?);
                (Some(p.clone()), self.objects.unwrap_or(p.objects_per_pile[1]), format!("--part {}", path.display()))
            }
            (None, Some(kind)) => {
                (None, self.objects.unwrap_or_else(|| default_pile_size(kind)), format!("--object {kind}"))
            }
            _ => return Err(Error::OneOf { names: vec!["synth.object".into(), "synth.part".into()] }),
        };
        let mut opts = SynthOptions::new(self.object.unwrap_or(ObjectKind::Nugget), self.scenes, objects, self.seed);
        let mut command = String::from("grasptune synth");
        if let Some(path) = self.cell {
            let cell = Cell::load(path)?;
            opts.bin = cell.bin.clone();
            opts.sensor = cell.sensor.clone();
            opts.copies.push(("cell.toml".into(), cell.text.into_bytes()));
            command += &format!(" --cell {}", path.display());
        }
        if let Some(p) = &part {
            opts.copies.push(("part.toml".into(), p.copy_text.clone().into_bytes()));
            opts.copies.push(p.mesh_file.clone());
            opts.fixed_pile_size = self.objects.is_some();
        }
        let objects_flag = if opts.fixed_pile_size { format!(" --objects {objects}") } else { String::new() };
        command +=
            &format!(" {flag} --scenes {}{objects_flag} --seed {} --out {}", self.scenes, self.seed, out.display());
        opts.command = Some(command);
        opts.part = part;
        Ok(opts)
    }
}

/// Scene seed `j` (0 = pile, 1 = sensor) of scene `i` under master seed `seed`.
pub fn scene_seed(seed: u64, i: usize, j: u64) -> u64 {
    let mut x = seed ^ (i as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ j.wrapping_mul(0xD1B5_4A32_D192_ED03);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Generates `n_scenes` piles of `objects_per_scene` objects of `kind` into the new folder `out`,
/// with the default bin and sensor, calling `progress(i)` after scene `i` is written.
pub fn synth(
    kind: ObjectKind,
    n_scenes: usize,
    objects_per_scene: usize,
    seed: u64,
    out: &Path,
    progress: Option<&dyn Fn(usize)>,
) -> Result<Dataset> {
    synth_with(&SynthOptions::new(kind, n_scenes, objects_per_scene, seed), out, progress)
}

/// [`synth`] with every option.
pub fn synth_with(opts: &SynthOptions, out: &Path, progress: Option<&dyn Fn(usize)>) -> Result<Dataset> {
    if opts.scenes == 0 || opts.scenes > 10_000 {
        return Err(Error::param("synth.scenes", format!("{} scenes: must be in 1..=10000", opts.scenes)));
    }
    if opts.objects_per_scene == 0 {
        return Err(Error::param("synth.objects", "at least one object per scene"));
    }
    opts.bin.validate()?;
    opts.sensor.validate()?;
    let command = opts.command.clone().unwrap_or_else(|| {
        format!(
            "grasptune synth --object {} --scenes {} --objects {} --seed {} --out {}",
            opts.kind,
            opts.scenes,
            opts.objects_per_scene,
            opts.seed,
            out.display()
        )
    });
    let (object, hand, what) = match &opts.part {
        Some(p) => (None, p.hand, p.name.clone()),
        None => (Some(opts.kind), opts.kind.hand(), opts.kind.name().to_string()),
    };
    let meta = DatasetMeta {
        format_version: FORMAT_VERSION,
        object,
        hand,
        units: "m".into(),
        depth_scale: opts.depth_scale,
        clean_depth_scale: Some(opts.clean_depth_scale),
        intrinsics: Some(opts.bin.intrinsics),
        camera_pose: Some(PoseDesc::from_pose(&opts.bin.camera().pose)),
        description: Some(format!(
            "Simulated bin of {what} ({hand} hand): physics pile, ray-cast depth, structured-light sensor model"
        )),
        bin: Some(opts.bin.clone()),
        sensor: Some(opts.sensor.clone()),
        generator: Some(GeneratorInfo {
            name: env!("CARGO_PKG_NAME").into(),
            version: env!("CARGO_PKG_VERSION").into(),
            command,
            seed: opts.seed,
            objects_per_scene: opts.objects_per_scene,
        }),
        workspace: None,
    };
    let meta_path = out.join("dataset.toml");
    meta.validate(&meta_path)?;
    if meta_path.exists() || out.join("scenes").exists() {
        return Err(Error::AlreadyExists {
            path: out.to_path_buf(),
            what: "a dataset".into(),
            name: "synth.out".into(),
        });
    }
    for i in 0..opts.scenes {
        let (pile_seed, sensor_seed) = (scene_seed(opts.seed, i, 0), scene_seed(opts.seed, i, 1));
        let pile = match &opts.part {
            Some(part) => {
                let n = if opts.fixed_pile_size {
                    opts.objects_per_scene
                } else {
                    part.pile_size(scene_seed(opts.seed, i, crate::tuning::scenes::PILE_SIZE_STREAM))
                };
                Pile::generate_part(part, n, &opts.bin, pile_seed)?
            }
            None => Pile::generate(opts.kind, opts.objects_per_scene, &opts.bin, pile_seed)?,
        };
        let frame = pile.observe(&opts.sensor, sensor_seed);
        let dir = out.join("scenes").join(format!("{i:04}"));
        write_depth_png(&dir.join(files::DEPTH), &frame.depth, opts.depth_scale)?;
        write_depth_png(&dir.join(files::CLEAN_DEPTH), &frame.truth.depth, opts.clean_depth_scale)?;
        let k = frame.intrinsics;
        InstanceMask::from_rendered(k.width, k.height, &frame.truth.instance)?
            .write_png(&dir.join(files::INSTANCES))?;
        let record = TruthRecord::from_pile(&pile, pile_seed, sensor_seed);
        write_atomic(&dir.join(files::TRUTH), record.to_json().as_bytes())?;
        if let Some(p) = progress {
            p(i);
        }
    }
    for (name, bytes) in &opts.copies {
        write_atomic(&out.join(name), bytes)?;
    }
    write_atomic(&meta_path, meta.to_toml()?.as_bytes())?;
    Dataset::open(out)
}
