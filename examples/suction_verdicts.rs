//! The top-k suction grasps of synthetic scenes, each with its metrics and the judge's verdict, as
//! CSV on stdout: the suction counterpart of `grasp_verdicts`.
//!
//! ```text
//! cargo run --release --example suction_verdicts -- soap_bottle 80 5 [CONFIG.toml] > soap.csv
//! ```
//!
//! Scenes are those of `grasptune eval --object TYPE --scenes N --scene-seed 100` (the README's
//! figures); the judge simulates the config's cup. Columns: scene, rank (0 = top-1), ok (1/0),
//! reason (`ok` or the failure), score, region area (m^2), the five graded metrics (metres, radians).

use std::io::Write;
use std::path::Path;

use grasptune::config::Config;
use grasptune::objective::{judge_candidate, EvalOptions, HandParams};
use grasptune::sim::episode::Candidate;
use grasptune::sim::{Hand, ObjectKind};
use grasptune::suction;
use grasptune::tuning::{build_scenes, SceneSource};

const SCENE_SEED: u64 = 100;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: suction_verdicts TYPE SCENES TOP_K [CONFIG.toml]";
    let kind: ObjectKind = args.first().expect(usage).parse().expect("TYPE: one of the nine object types");
    assert_eq!(kind.hand(), Hand::Suction, "{kind} is a two-finger type; this table is for the suction hand");
    let scenes: usize = args.get(1).expect(usage).parse().expect("SCENES: a count");
    let top_k: usize = args.get(2).expect(usage).parse().expect("TOP_K: a count");
    let config = Config::load_for(args.get(3).map(Path::new), Some(kind)).expect("config");
    let eval = EvalOptions::default();
    let source = SceneSource::Synthetic { kind, scenes, objects: None, seed: SCENE_SEED };
    let set = build_scenes(&source, &eval, &|_| {}).expect("synthetic scenes");
    let params = config.suction;
    let judge = eval.for_hand(&HandParams::Suction(params.clone())).judge;
    // A closed pipe (`| head`) ends the table quietly.
    let mut out = std::io::stdout().lock();
    let header = "scene,rank,ok,reason,score,area,centroid_distance,normal_variance,approach_angle,depth_below_top,edge_distance";
    if writeln!(out, "{header}").is_err() {
        return;
    }
    for scene in &set.scenes {
        let found =
            suction::detect(&scene.depth, &scene.intrinsics, scene.workspace.as_ref(), &params).expect("detect");
        for (rank, g) in found.grasps.iter().take(top_k).enumerate() {
            let candidate = Candidate::Suction(g.clone());
            let Some(verdict) = judge_candidate(scene, &candidate, &judge).expect("judge") else { continue };
            let reason = verdict.reason.map_or_else(|| "ok".to_string(), |r| r.to_string());
            let line = writeln!(
                out,
                "{},{rank},{},{reason},{},{:.5},{:.4},{:.6},{:.4},{:.4},{:.4}",
                scene.name,
                u8::from(verdict.success),
                g.score,
                g.area,
                g.centroid_distance,
                g.normal_variance,
                g.approach_angle,
                g.depth_below_top,
                g.edge_distance,
            );
            if line.is_err() {
                return;
            }
        }
    }
}
