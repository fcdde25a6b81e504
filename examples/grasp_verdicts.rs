//! The top-k two-finger grasps of synthetic scenes, each with its score parts and the judge's
//! verdict, as CSV on stdout: the table behind "which metric predicts a failure".
//!
//! ```text
//! cargo run --release --example grasp_verdicts -- potato 80 10 [CONFIG.toml] > potato.csv
//! ```
//!
//! Scenes are those of `grasptune eval --object TYPE --scenes N --scene-seed 100` (the README's
//! figures). Columns: scene, rank (0 = top-1), ok (1/0), reason (`ok` or the failure), score, the
//! five normalised parts, object width, opening, convex height, the gripped portion's top and the
//! finger-tip depth (metres), the tip depth below the top in object widths, and the grasp's support
//! (raw candidates merged into it: rows and neighbouring angles).
//!
//! On the default config (80 scenes, top-10), the finding that set the current work: at least one
//! of the ten grasps succeeds in 97-99 % of scenes of every type, so the candidates are there and
//! the ranking is what loses; proximity is higher on failed grasps than on good ones (potato 0.60
//! vs 0.43, nugget 0.56 vs 0.41) and linearity lower, but a logistic model over the five parts and
//! the insertion ratio re-ranks to about the same top-1 (cross-validated by scene halves), so the
//! parts carry too little of what decides a slip.

use std::io::Write;
use std::path::Path;

use grasptune::config::Config;
use grasptune::objective::{judge_candidate, EvalOptions};
use grasptune::sim::episode::Candidate;
use grasptune::sim::{Hand, ObjectKind};
use grasptune::tuning::{build_scenes, SceneSource};
use grasptune::two_finger;

const SCENE_SEED: u64 = 100;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: grasp_verdicts TYPE SCENES TOP_K [CONFIG.toml]";
    let kind: ObjectKind = args.first().expect(usage).parse().expect("TYPE: one of the nine object types");
    assert_eq!(kind.hand(), Hand::TwoFinger, "{kind} is a suction type; this table is for the two-finger hand");
    let scenes: usize = args.get(1).expect(usage).parse().expect("SCENES: a count");
    let top_k: usize = args.get(2).expect(usage).parse().expect("TOP_K: a count");
    let config = Config::load_for(args.get(3).map(Path::new), Some(kind)).expect("config");
    let eval = EvalOptions::default();
    let source = SceneSource::Synthetic { kind, scenes, objects: None, seed: SCENE_SEED };
    let set = build_scenes(&source, &eval, &|_| {}).expect("synthetic scenes");
    let params = config.two_finger;
    // A closed pipe (`| head`) ends the table quietly.
    let mut out = std::io::stdout().lock();
    let header = "scene,rank,ok,reason,score,proximity,height,linearity,exposure,centrality,object_width,opening,convex_height,z_top,z_tip,tip_below_top_widths,support";
    if writeln!(out, "{header}").is_err() {
        return;
    }
    for scene in &set.scenes {
        let found =
            two_finger::detect(&scene.depth, &scene.intrinsics, scene.workspace.as_ref(), &params).expect("detect");
        for (rank, (g, support)) in found.grasps.iter().zip(&found.support).take(top_k).enumerate() {
            let candidate = Candidate::TwoFinger(g.clone());
            let Some(verdict) = judge_candidate(scene, &candidate, &eval.judge).expect("judge") else { continue };
            let p = &g.score_parts;
            let reason = verdict.reason.map_or_else(|| "ok".to_string(), |r| r.to_string());
            let line = writeln!(
                out,
                "{},{rank},{},{reason},{:.4},{:.3},{:.3},{:.3},{:.3},{:.3},{:.4},{:.4},{:.4},{:.4},{:.4},{:.3},{support}",
                scene.name,
                u8::from(verdict.success),
                g.score,
                p.proximity,
                p.height,
                p.linearity,
                p.exposure,
                p.centrality,
                g.object_width,
                g.opening_width,
                g.convex_height,
                g.z_top,
                g.position[2],
                (g.position[2] - g.z_top) / g.object_width,
            );
            if line.is_err() {
                return;
            }
        }
    }
}
