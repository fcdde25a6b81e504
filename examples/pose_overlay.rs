//! The README's picture of `detect --camera-pose`: the ARC 2017 parallel-jaw frame (about 30
//! degrees off vertical) with its two-finger top 5, without the pose (the paper's assumption: the
//! hand comes along the optical axis) and with it (the search in the gravity-aligned view, the hand
//! coming down along gravity), and that gravity-aligned view itself with the same grasps as the
//! estimator found them there. Three panels side by side, written atomically.
//!
//! ```text
//! cargo run --release --example pose_overlay -- [OUT.png] [DATA_DIR]
//! cargo run --release --example pose_overlay -- docs/pose_overlay.png ../shared/data/arc-robot-vision/parallel-jaw
//! ```
//!
//! The workspace is what the CLI gets from `--background background-0.depth.png --roi
//! 170,40,500,360` (the tote's inside without its near wall), the same for both runs.

use std::path::{Path, PathBuf};

use grasptune::depth::{read_depth, read_intrinsics, ReadOptions, Workspace};
use grasptune::gravity::{self, AlignedView};
use grasptune::pose::PoseDesc;
use grasptune::report::overlay::{annotate, save_png, two_finger_overlay, FingerShape};
use grasptune::two_finger::{self, TwoFingerParams};
use image::RgbImage;

fn main() -> grasptune::Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = PathBuf::from(args.first().map_or("docs/pose_overlay.png", String::as_str));
    let dir = PathBuf::from(args.get(1).map_or("../shared/data/arc-robot-vision/parallel-jaw", String::as_str));
    let opts = ReadOptions { depth_scale: 0.0001, ..ReadOptions::default() };
    let depth = read_depth(&dir.join("input-0.depth.png"), &opts)?;
    let k = read_intrinsics(&dir.join("camera-0.intrinsics.txt"), Some((depth.width(), depth.height())))?;
    let pose = PoseDesc::load(&dir.join("camera-0.pose.txt"))?;
    let ws = Workspace {
        background: Some(read_depth(&dir.join("background-0.depth.png"), &opts)?),
        roi: Some([170, 40, 500, 360]),
        ..Workspace::default()
    };
    let objects = ws.object_mask(&depth, &k)?;
    let p = TwoFingerParams::default();
    let finger = FingerShape { width: p.hand.finger_width, thickness: p.hand.finger_thickness };

    let mut plain = two_finger::detect(&depth, &k, Some(&objects), &p)?.grasps;
    plain.truncate(5);
    let mut posed = gravity::detect_two_finger(&depth, &k, Some(&objects), &p, Some(&pose))?.grasps;
    posed.truncate(5);
    let view = AlignedView::build(&depth, &k, Some(&objects), &pose)?;
    let mut in_view = two_finger::detect(&view.depth, &view.intrinsics, Some(&view.objects), &p)?.grasps;
    in_view.truncate(5);

    let mut a = two_finger_overlay(&depth, &k, Some(&objects), &plain, finger);
    annotate(&mut a, 4.0, 4.0, "no pose: approach along the optical axis");
    let mut b = two_finger_overlay(&depth, &k, Some(&objects), &posed, finger);
    annotate(&mut b, 4.0, 4.0, "--camera-pose: approach along gravity");
    let mut c = two_finger_overlay(&view.depth, &view.intrinsics, Some(&view.objects), &in_view, finger);
    annotate(&mut c, 4.0, 4.0, "the gravity-aligned view searched");
    for (name, gs) in [("no pose", &plain), ("pose", &posed)] {
        for g in gs.iter() {
            println!(
                "{name} #{}: u {:.0} v {:.0} score {:.3} approach (camera) {:?} world {:?}",
                g.rank, g.u, g.v, g.score, g.approach, g.position_world
            );
        }
    }
    save_png(&side_by_side(&[a, b, c]), Path::new(&out))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// The panels left to right, top-aligned, on black.
fn side_by_side(panels: &[RgbImage]) -> RgbImage {
    let w = panels.iter().map(|p| p.width()).sum::<u32>();
    let h = panels.iter().map(|p| p.height()).max().unwrap_or(1);
    let mut out = RgbImage::new(w, h);
    let mut x0 = 0;
    for p in panels {
        image::imageops::replace(&mut out, p, i64::from(x0), 0);
        x0 += p.width();
    }
    out
}
