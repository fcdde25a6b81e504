//! `grasptune synth`: write a simulated dataset (physics piles, rendered sensor depth, ground truth).

use std::path::PathBuf;

use clap::Args;
use grasptune::dataset::{synth_with, SynthRequest};
use grasptune::sim::ObjectKind;
use grasptune::{Error, Result};

use super::progress::bar;

/// Flags of `synth`.
#[derive(Args, Debug)]
pub(super) struct SynthArgs {
    /// Object type: nugget, potato, banana, cable, flat_cable, soap_bottle, mayo_packet, plastic_part, hinge.
    #[arg(long, value_name = "TYPE", conflicts_with = "part", required_unless_present = "part")]
    pub object: Option<ObjectKind>,
    /// Your own part (see parts/README.md) instead of a built-in type; copies of the part and its
    /// mesh are written into the dataset.
    #[arg(long, value_name = "PART.toml")]
    pub part: Option<PathBuf>,
    /// Number of scenes.
    #[arg(long, default_value_t = 20, value_name = "N")]
    pub scenes: usize,
    /// Objects per pile (default: the type's typical pile size).
    #[arg(long, value_name = "N")]
    pub objects: Option<usize>,
    /// Master seed: the same seed writes the same dataset, byte for byte.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The cell (camera, sensor, bin) to make the scenes in (default: the built-in cell,
    /// `cells/paper.toml`); a copy is written into the dataset as `cell.toml`.
    #[arg(long, value_name = "CELL.toml")]
    pub cell: Option<PathBuf>,
    /// Output folder (must not hold a dataset yet).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
}

/// Runs `synth`.
pub(super) fn run(args: SynthArgs) -> Result<()> {
    if args.out.join("dataset.toml").exists() {
        // Checked again by the library before it writes; here before the part and cell are read.
        return Err(Error::AlreadyExists {
            path: args.out.clone(),
            what: "a dataset".into(),
            name: "synth.out".into(),
        });
    }
    let request = SynthRequest {
        object: args.object,
        part: args.part.as_deref(),
        cell: args.cell.as_deref(),
        scenes: args.scenes,
        objects: args.objects,
        seed: args.seed,
    };
    let opts = request.options(&args.out)?;
    let what = opts.part.as_ref().map_or_else(|| opts.kind.name().to_string(), |p| p.name.clone());
    let objects = opts.objects_per_scene;
    let pb = bar(args.scenes as u64, &format!("synth {what}"));
    let ds = synth_with(&opts, &args.out, Some(&|_| pb.inc(1)))?;
    pb.finish_and_clear();
    let each =
        if opts.fixed_pile_size { format!("{objects} objects each") } else { format!("up to {objects} objects each") };
    println!("wrote {} scenes of {what} ({each}) to {}", ds.len(), args.out.display());
    Ok(())
}
