//! Regenerates the shipped datasets under `datasets/<type>/`, times one pile, and writes colourised
//! previews.
//!
//! ```text
//! cargo run --release --example make_datasets -- datasets            # all nine types (see datasets/README.md)
//! cargo run --release --example make_datasets -- --time              # time one 20-object pile at 640x480
//! cargo run --release --example make_datasets -- --preview /tmp/piles # one colourised depth PNG per type
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use grasptune::dataset::{synth_with, SynthOptions};
use grasptune::depth::DepthMap;
use grasptune::sim::{BinSpec, ObjectKind, Pile, SensorModel};

/// Scenes per shipped dataset, and the master seed of type `i` (`SEED + i`).
const SCENES: usize = 4;
const SEED: u64 = 2024;

/// Objects per shipped scene: fewer than the default pile sizes keeps the files small while still
/// stacking objects on each other.
fn shipped_objects(kind: ObjectKind) -> usize {
    match kind {
        ObjectKind::Nugget => 20,
        ObjectKind::Potato => 12,
        ObjectKind::Banana => 8,
        ObjectKind::Cable => 6,
        ObjectKind::FlatCable => 12,
        ObjectKind::SoapBottle => 6,
        ObjectKind::MayoPacket => 15,
        ObjectKind::PlasticPart => 12,
        ObjectKind::Hinge => 15,
    }
}

fn turbo(t: f32) -> [u8; 3] {
    // A compact approximation of the turbo colour map (near = red, far = blue).
    let t = t.clamp(0.0, 1.0);
    let r = 0.1357 + t * (4.5974 - t * (42.3277 - t * (130.5887 - t * (150.5666 - t * 58.1375))));
    let g = 0.0914 + t * (2.1856 + t * (4.8052 - t * (14.0195 - t * (4.2109 + t * 2.7747))));
    let b = 0.1067 + t * (12.5925 - t * (60.1097 - t * (109.0745 - t * (88.5066 - t * 26.8183))));
    [(r.clamp(0.0, 1.0) * 255.0) as u8, (g.clamp(0.0, 1.0) * 255.0) as u8, (b.clamp(0.0, 1.0) * 255.0) as u8]
}

fn write_preview(path: &Path, depth: &DepthMap, near: f32, far: f32) {
    let mut img = image::RgbImage::new(depth.width() as u32, depth.height() as u32);
    for (i, px) in img.pixels_mut().enumerate() {
        let z = depth.data()[i];
        *px = image::Rgb(if z.is_finite() { turbo(1.0 - (z - near) / (far - near)) } else { [0, 0, 0] });
    }
    img.save(path).expect("preview written");
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let bin = BinSpec::default();
    if args.first().map(String::as_str) == Some("--time") {
        for kind in ObjectKind::ALL {
            let t0 = Instant::now();
            let pile = Pile::generate(kind, 20, &bin, 1).expect("pile");
            let t1 = Instant::now();
            let truth = pile.render();
            let tr = Instant::now();
            let frame = pile.observe(&SensorModel::default(), 1);
            let t2 = Instant::now();
            let t2 = t2 - (tr - t1);
            println!("  render alone {:.1} ms", (tr - t1).as_secs_f64() * 1e3);
            let _ = truth;
            println!(
                "{kind:>12}: 20 dropped, {} in bin; physics {:6.1} ms, render + sensor {:6.1} ms, total {:6.1} ms; valid {:.1} %",
                pile.object_ids().len(),
                (t1 - t0).as_secs_f64() * 1e3,
                (t2 - t1).as_secs_f64() * 1e3,
                (t2 - t0).as_secs_f64() * 1e3,
                100.0 * frame.depth.valid_count() as f64 / frame.depth.data().len() as f64
            );
        }
        return;
    }
    if args.first().map(String::as_str) == Some("--preview") {
        let dir = PathBuf::from(args.get(1).map(String::as_str).unwrap_or("/tmp/piles"));
        std::fs::create_dir_all(&dir).expect("preview folder");
        for kind in ObjectKind::ALL {
            let pile = Pile::generate(kind, shipped_objects(kind), &bin, 7).expect("pile");
            let frame = pile.observe(&SensorModel::default(), 7);
            let near = bin.camera_height - bin.wall_height - 0.02;
            write_preview(&dir.join(format!("{kind}.png")), &frame.depth, near, bin.camera_height + 0.005);
            write_preview(&dir.join(format!("{kind}_clean.png")), &frame.truth.depth, near, bin.camera_height + 0.005);
            println!("{kind}: {} objects -> {}", pile.object_ids().len(), dir.join(format!("{kind}.png")).display());
        }
        return;
    }
    let root = PathBuf::from(args.first().map(String::as_str).unwrap_or("datasets"));
    for (i, kind) in ObjectKind::ALL.into_iter().enumerate() {
        let out = root.join(kind.name());
        let mut opts = SynthOptions::new(kind, SCENES, shipped_objects(kind), SEED + i as u64);
        opts.command = Some(format!(
            "grasptune synth --object {kind} --scenes {SCENES} --objects {} --seed {} --out datasets/{kind}",
            shipped_objects(kind),
            SEED + i as u64
        ));
        let t0 = Instant::now();
        let ds = synth_with(&opts, &out, Some(&|s| eprint!("\r{kind}: scene {}/{SCENES}", s + 1))).expect("synth");
        eprintln!("\r{kind}: {} scenes in {:.1} s -> {}", ds.len(), t0.elapsed().as_secs_f64(), out.display());
    }
}
