//! `eval --overlays DIR`: one PNG per scene with the estimator's top grasps drawn on the sensor depth
//! and the judge's verdict written beside each (`ok` or the failure reason), so that an engineer sees
//! *why* grasps fail, not only how often.

use std::path::Path;

use grasptune::depth::{write_depth_npy, Mask};
use grasptune::fsutil::write_atomic;
use grasptune::objective::bin_workspace;
use grasptune::objective::{judge_candidate, EvalOptions, EvalScene, HandParams};
use grasptune::report::overlay::{annotate, save_png, suction_overlay, two_finger_overlay, FingerShape};
use grasptune::sim::episode::{Candidate, NoGraspView, TryView};
use grasptune::{Error, Result};
use rayon::prelude::*;

/// How many ranks each overlay draws and judges.
pub(super) const RANKS: usize = 5;

/// Writes `<dir>/<scene>.png` for every scene: the top [`RANKS`] grasps of `params` with their verdicts.
pub(super) fn write(scenes: &[EvalScene], params: &HandParams, options: &EvalOptions, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    scenes.par_iter().try_for_each(|scene| {
        let img = overlay(scene, params, options)?;
        save_png(&img, &dir.join(format!("{}.png", scene.name)))
    })
}

/// Writes `<dir>/<try>.png` (the try's index, from 1, zero-padded to three digits): the grasp a
/// clearing try made, drawn on the frame the estimator saw, with its verdict and the try's number.
pub(super) fn write_try(scene: &EvalScene, t: &TryView<'_>, params: &HandParams, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let k = &scene.intrinsics;
    let (mut img, (u, v)) = match (t.candidate, params) {
        (Candidate::TwoFinger(g), HandParams::TwoFinger(p)) => {
            let finger = FingerShape { width: p.hand.finger_width, thickness: p.hand.finger_thickness };
            (two_finger_overlay(t.depth, k, None, std::slice::from_ref(g), finger), (g.u, g.v))
        }
        (Candidate::Suction(g), HandParams::Suction(p)) => {
            (suction_overlay(t.depth, k, None, &[], std::slice::from_ref(g), p.hand.cup_radius), (g.u, g.v))
        }
        _ => return Err(Error::param("hand", "a clearing try's grasp is not for the evaluated hand")),
    };
    let verdict = if t.verdict.success { "ok" } else { t.verdict.reason.map_or("failed", |r| r.name()) };
    annotate(&mut img, u, v, verdict);
    annotate(&mut img, 4.0, 4.0, &format!("try {} (rank {})", t.index + 1, t.candidate.rank()));
    save_png(&img, &dir.join(format!("{:03}.png", t.index + 1)))
}

/// Writes `<dir>/<tries + 1>-no-grasp.png`: the frame that ended a clearing episode with objects
/// left, with the bin workspace the estimator was given (dimmed outside) and the candidates it
/// returned (all excluded: each within `retry_radius` of a spot that failed since the pile changed).
/// Beside it, the frame itself (`...-no-grasp.npy`, metres) and the workspace mask
/// (`...-no-grasp-mask.png`, 255 = may hold objects), so that `detect --depth F.npy --mask M.png`
/// with the scene's intrinsics reruns the estimator on exactly what it saw.
pub(super) fn write_no_grasp(
    scene: &EvalScene,
    f: &NoGraspView<'_>,
    params: &HandParams,
    options: &EvalOptions,
    dir: &Path,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let k = &scene.intrinsics;
    let mask = scene
        .pile
        .as_ref()
        .map(|p| bin_workspace(f.depth, &p.camera, &p.bin, options.floor_margin, options.wall_margin));
    let shown: Vec<&Candidate> = f.excluded.iter().take(RANKS).collect();
    let mut img = match params {
        HandParams::TwoFinger(p) => {
            let finger = FingerShape { width: p.hand.finger_width, thickness: p.hand.finger_thickness };
            let grasps: Vec<_> = shown
                .iter()
                .filter_map(|c| match c {
                    Candidate::TwoFinger(g) => Some(g.clone()),
                    Candidate::Suction(_) => None,
                })
                .collect();
            two_finger_overlay(f.depth, k, mask.as_ref(), &grasps, finger)
        }
        HandParams::Suction(p) => {
            let grasps: Vec<_> = shown
                .iter()
                .filter_map(|c| match c {
                    Candidate::Suction(g) => Some(g.clone()),
                    Candidate::TwoFinger(_) => None,
                })
                .collect();
            suction_overlay(f.depth, k, mask.as_ref(), &[], &grasps, p.hand.cup_radius)
        }
    };
    for c in &shown {
        let [u, v] = k.project(c.position());
        annotate(&mut img, u, v, "excluded");
    }
    for spot in f.failed_here {
        let [u, v] = k.project(*spot);
        annotate(&mut img, u, v, "x failed");
    }
    let what = format!(
        "no grasp after {} tries: {} objects left, {} candidates excluded",
        f.tries,
        f.objects_left,
        f.excluded.len()
    );
    annotate(&mut img, 4.0, 4.0, &what);
    let stem = format!("{:03}-no-grasp", f.tries + 1);
    write_depth_npy(&dir.join(format!("{stem}.npy")), f.depth)?;
    if let Some(m) = &mask {
        save_mask_png(m, &dir.join(format!("{stem}-mask.png")))?;
    }
    save_png(&img, &dir.join(format!("{stem}.png")))
}

/// Writes `mask` as an 8-bit PNG (255 = set), atomically, in the format `detect --mask` reads.
fn save_mask_png(mask: &Mask, path: &Path) -> Result<()> {
    let raw = mask.data().iter().map(|&set| if set { 255 } else { 0 }).collect();
    let img =
        image::GrayImage::from_raw(mask.width() as u32, mask.height() as u32, raw).expect("buffer has the mask's size");
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)
        .map_err(|e| Error::format(path, format!("cannot encode PNG: {e}")))?;
    write_atomic(path, &bytes)
}

fn overlay(scene: &EvalScene, params: &HandParams, options: &EvalOptions) -> Result<image::RgbImage> {
    let (mut img, labels) = labelled_candidates(scene, params, options)?;
    for (u, v, text) in &labels {
        annotate(&mut img, *u, *v, text);
    }
    if labels.is_empty() {
        annotate(&mut img, 4.0, 4.0, "no grasp");
    }
    Ok(img)
}

/// A verdict written beside a grasp: the grasp's input pixel (u, v) and the text.
type Label = (f64, f64, String);

/// The top [`RANKS`] candidates of `params` on `scene` drawn on its depth, and for each its pixel and
/// the judge's verdict: `ok`, the failure reason, or `unknown` (no truth to judge against).
fn labelled_candidates(
    scene: &EvalScene,
    params: &HandParams,
    options: &EvalOptions,
) -> Result<(image::RgbImage, Vec<Label>)> {
    // The judge simulates the hand the config plans for (a soap bottle's 30 mm cup), as `evaluate`
    // does: judged with the default cup, the overlays' verdicts disagreed with the eval report.
    let options = options.for_hand(params);
    let (depth, k, objects) = (&scene.depth, &scene.intrinsics, scene.workspace.as_ref());
    let pose = scene.camera_pose();
    let (img, candidates) = match params {
        HandParams::TwoFinger(p) => {
            let mut grasps = grasptune::gravity::detect_two_finger(depth, k, objects, p, pose.as_ref())?.grasps;
            grasps.truncate(RANKS);
            let finger = FingerShape { width: p.hand.finger_width, thickness: p.hand.finger_thickness };
            let img = two_finger_overlay(depth, k, objects, &grasps, finger);
            (img, grasps.into_iter().map(Candidate::TwoFinger).collect::<Vec<_>>())
        }
        HandParams::Suction(p) => {
            let det = grasptune::gravity::detect_suction(depth, k, objects, p, pose.as_ref())?;
            let grasps: Vec<_> = det.grasps.into_iter().take(RANKS).collect();
            let img = suction_overlay(depth, k, objects, &det.regions, &grasps, p.hand.cup_radius);
            (img, grasps.into_iter().map(Candidate::Suction).collect())
        }
    };
    let labels = candidates
        .iter()
        .enumerate()
        .map(|(rank, c)| {
            let (u, v) = match c {
                Candidate::TwoFinger(g) => (g.u, g.v),
                Candidate::Suction(g) => (g.u, g.v),
            };
            let text = match judge_candidate(scene, c, &options.judge, &options.placement(scene, rank))? {
                Some(v) if v.success => "ok".to_string(),
                Some(v) => v.reason.map_or("failed", |r| r.name()).to_string(),
                None => "unknown".to_string(),
            };
            Ok((u, v, text))
        })
        .collect::<Result<Vec<_>>>()?;
    Ok((img, labels))
}

#[cfg(test)]
mod tests {
    use super::*;
    use grasptune::config::Config;
    use grasptune::objective::evaluate;
    use grasptune::sim::ObjectKind;
    use grasptune::tuning::{build_scenes, SceneSource};

    /// The overlay's rank-1 label is the verdict `eval` counts for the scene. Soap bottles are picked
    /// with their own 30 mm cup; judged with the default 20 mm cup, rank-1 bottles "dropped" in the
    /// overlays that the eval report counted as pinned or successful.
    #[test]
    fn rank_one_label_is_the_verdict_eval_counts() {
        let kind = ObjectKind::SoapBottle;
        let source = SceneSource::Synthetic { kind, scenes: 6, objects: None, seed: 100 };
        let options = EvalOptions::default();
        let set = build_scenes(&source, &options, &|_| ()).unwrap();
        let params = HandParams::Suction(Config::load_for(None, Some(kind)).unwrap().suction);
        let metrics = evaluate(&set.scenes, &params, &options, false).unwrap();
        for (scene, result) in set.scenes.iter().zip(&metrics.per_scene) {
            let (_, labels) = labelled_candidates(scene, &params, &options).unwrap();
            let v = &result.verdicts[0];
            let counted = if v.success { "ok" } else { v.reason.map_or("failed", |r| r.name()) };
            let label = labels.first().map_or("no_grasp", |l| l.2.as_str());
            assert_eq!(label, counted, "scene {}", scene.name);
        }
    }
}
