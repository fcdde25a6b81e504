//! `eval --overlays DIR`: one PNG per scene with the estimator's top grasps drawn on the sensor depth
//! and the judge's verdict written beside each (`ok` or the failure reason), so that an engineer sees
//! *why* grasps fail, not only how often.

use std::path::Path;

use grasptune::objective::{judge_candidate, EvalOptions, EvalScene, HandParams};
use grasptune::report::overlay::{annotate, save_png, suction_overlay, two_finger_overlay, FingerShape};
use grasptune::sim::episode::Candidate;
use grasptune::{suction, two_finger, Error, Result};
use rayon::prelude::*;

/// How many ranks each overlay draws and judges.
pub const RANKS: usize = 5;

/// Writes `<dir>/<scene>.png` for every scene: the top [`RANKS`] grasps of `params` with their verdicts.
pub fn write(scenes: &[EvalScene], params: &HandParams, options: &EvalOptions, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    scenes.par_iter().try_for_each(|scene| {
        let img = overlay(scene, params, options)?;
        save_png(&img, &dir.join(format!("{}.png", scene.name)))
    })
}

fn overlay(scene: &EvalScene, params: &HandParams, options: &EvalOptions) -> Result<image::RgbImage> {
    let (depth, k, objects) = (&scene.depth, &scene.intrinsics, scene.workspace.as_ref());
    let (mut img, candidates) = match params {
        HandParams::TwoFinger(p) => {
            let mut grasps = two_finger::detect(depth, k, objects, p)?.grasps;
            grasps.truncate(RANKS);
            let finger = FingerShape { width: p.finger_width, thickness: p.finger_thickness };
            let img = two_finger_overlay(depth, k, objects, &grasps, finger);
            (img, grasps.into_iter().map(Candidate::TwoFinger).collect::<Vec<_>>())
        }
        HandParams::Suction(p) => {
            let det = suction::detect(depth, k, objects, p)?;
            let grasps: Vec<_> = det.grasps.into_iter().take(RANKS).collect();
            let img = suction_overlay(depth, k, objects, &det.regions, &grasps, p.cup_radius);
            (img, grasps.into_iter().map(Candidate::Suction).collect())
        }
    };
    for c in &candidates {
        let (u, v) = match c {
            Candidate::TwoFinger(g) => (g.u, g.v),
            Candidate::Suction(g) => (g.u, g.v),
        };
        let text = match judge_candidate(scene, c, &options.judge)? {
            Some(v) if v.success => "ok".to_string(),
            Some(v) => v.reason.map_or("failed", |r| r.name()).to_string(),
            None => "unknown".to_string(),
        };
        annotate(&mut img, u, v, &text);
    }
    if candidates.is_empty() {
        annotate(&mut img, 4.0, 4.0, "no grasp");
    }
    Ok(img)
}
