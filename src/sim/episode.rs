//! Bin-clearing episodes: how the paper counted tries (section 5.1).
//!
//! The robot observes the bin, the estimator proposes grasps, the robot tries the best one, and the
//! judge decides it against the truth. On success the object leaves the bin, the rest settle (physics)
//! and the bin is observed again; on failure the bin is observed again as it is (a new frame: the
//! sensor noise changes with the frame's seed). The episode ends when the bin is empty, the estimator
//! finds no grasp, `max_tries` is reached, or after `max_consecutive_failures` failures in a row (a real
//! cell gives up and calls an operator). Success rate = successes / tries, as in the paper's tables.
//!
//! A failed grasp would often be proposed again on the next frame (the scene did not change). A real
//! cell remembers where it failed until the scene changes: here a candidate within `retry_radius` of a
//! point that already failed since the last successful pick is skipped in favour of the next-ranked
//! one.
//!
//! Every try is executed with the robot's placement error ([`RobotError`]): a hand-eye offset drawn
//! once per episode and a fresh per-try error, both from the episode's seed. A failed try that had
//! lifted the object (it swung out of the fingers, was pulled back by what rested on it, or the seal
//! let go under load: [`FailureReason::lifted_then_dropped`]) drops it from `lift_height` above
//! where it lay, and the pile re-settles; other failures leave the pile as it was (the judge has no
//! model of what a grasp that never held pushes aside).

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::judge::{
    judge_suction_placed, judge_two_finger_placed, FailureReason, JudgeParams, Placement, RobotError, Verdict,
};
use super::pile::Pile;
use super::scene::{Camera, Scene};
use super::sensor::SensorModel;
use crate::depth::{DepthMap, Intrinsics};
use crate::error::{Error, Result};
use crate::grasp::{SuctionGrasp, TwoFingerGrasp};
use crate::separation::too_close;

/// A grasp of either hand, so that one loop serves both.
#[derive(Clone, Debug, PartialEq)]
pub enum Candidate {
    /// A two-finger grasp.
    TwoFinger(TwoFingerGrasp),
    /// A suction grasp.
    Suction(SuctionGrasp),
}

impl Candidate {
    /// Judges this grasp against the true `scene` seen by `camera`, executed with `placement`.
    pub fn judge(&self, scene: &Scene, camera: &Camera, p: &JudgeParams, placement: &Placement) -> Verdict {
        match self {
            Candidate::TwoFinger(g) => judge_two_finger_placed(g, scene, camera, p, placement),
            Candidate::Suction(g) => judge_suction_placed(g, scene, camera, p, placement),
        }
    }

    /// The grasp point in the camera frame (metres).
    pub fn position(&self) -> [f64; 3] {
        match self {
            Candidate::TwoFinger(g) => g.position,
            Candidate::Suction(g) => g.position,
        }
    }

    /// The estimator's rank (1 = best).
    pub fn rank(&self) -> usize {
        match self {
            Candidate::TwoFinger(g) => g.rank,
            Candidate::Suction(g) => g.rank,
        }
    }
}

/// Limits of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EpisodeOptions {
    /// Most tries in one episode.
    pub max_tries: usize,
    /// The cell gives up after this many failures in a row.
    pub max_consecutive_failures: usize,
    /// A candidate this close (m, camera frame) to a point that failed since the last successful pick
    /// is skipped.
    pub retry_radius: f64,
}

impl Default for EpisodeOptions {
    fn default() -> Self {
        EpisodeOptions { max_tries: 100, max_consecutive_failures: 5, retry_radius: 0.01 }
    }
}

impl EpisodeOptions {
    /// Checks the limits; the error names the `episode.<field>` key.
    pub fn validate(&self) -> Result<()> {
        if self.max_tries == 0 {
            return Err(Error::param("episode.max_tries", "must be >= 1"));
        }
        if self.max_consecutive_failures == 0 {
            return Err(Error::param("episode.max_consecutive_failures", "must be >= 1"));
        }
        if !(self.retry_radius.is_finite() && self.retry_radius >= 0.0) {
            return Err(Error::param(
                "episode.retry_radius",
                format!("must be finite and >= 0, got {}", self.retry_radius),
            ));
        }
        Ok(())
    }
}

/// Why an episode ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EpisodeEnd {
    /// The bin is empty.
    Cleared,
    /// The estimator found no grasp (or only ones that already failed) with objects left.
    NoGrasp,
    /// `max_tries` was reached.
    TryLimit,
    /// `max_consecutive_failures` failures in a row.
    GaveUp,
}

/// One try of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TryRecord {
    /// The frame's sensor seed.
    pub frame_seed: u64,
    /// The estimator's rank of the grasp tried (1 unless better ones had failed before).
    pub rank: usize,
    /// The judge's verdict.
    pub verdict: Verdict,
    /// Objects in the bin before the try.
    pub objects_before: usize,
}

/// The outcome of an episode.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeResult {
    /// Grasp tries made.
    pub tries: usize,
    /// Objects picked.
    pub successes: usize,
    /// Every try, in order.
    pub log: Vec<TryRecord>,
    /// Ids of the objects left in the bin.
    pub remaining: Vec<u32>,
    /// Why the episode ended.
    pub end: EpisodeEnd,
    /// Frames the estimator saw (tries plus a final frame without a usable grasp, if any).
    pub frames: usize,
    /// Wall-clock time of each detector call (ms); not deterministic, never part of a score.
    pub detect_ms: Vec<f64>,
}

impl EpisodeResult {
    /// Successes / tries (the paper's success rate); `None` without tries.
    pub fn success_rate(&self) -> Option<f64> {
        (self.tries > 0).then(|| self.successes as f64 / self.tries as f64)
    }
}

/// The seed of frame `i` of an episode seeded `seed` (SplitMix64 of the pair: frames are independent
/// and a different episode seed gives different noise on every frame).
pub fn frame_seed(seed: u64, i: usize) -> u64 {
    let mut z = seed ^ (i as u64).wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// What an episode needs from a bin: observe it, take an object out, let the rest settle. [`Pile`]
/// is the physics bin; tests may use static scenes.
pub trait Bin {
    /// The true scene.
    fn scene(&self) -> &Scene;
    /// The camera.
    fn camera(&self) -> &Camera;
    /// The sensor's depth map of the current state, with noise drawn from `seed`.
    fn observe_depth(&self, sensor: &SensorModel, seed: u64) -> DepthMap;
    /// Removes object `id` (a successful pick) and lets the others settle.
    fn pick(&mut self, id: u32);
    /// Drops object `id` from `height` metres above where it lies (a pick that lifted it and then
    /// lost it) and lets the bin settle.
    fn drop_back(&mut self, id: u32, height: f32);
    /// Ids of the objects left.
    fn object_ids(&self) -> Vec<u32>;
}

impl Bin for Pile {
    fn scene(&self) -> &Scene {
        &self.scene
    }
    fn camera(&self) -> &Camera {
        &self.camera
    }
    fn observe_depth(&self, sensor: &SensorModel, seed: u64) -> DepthMap {
        self.observe(sensor, seed).depth
    }
    fn pick(&mut self, id: u32) {
        if self.remove_object(id) {
            #[cfg(feature = "sim")]
            self.settle();
        }
    }
    fn drop_back(&mut self, id: u32, height: f32) {
        if self.raise_object(id, height) {
            #[cfg(feature = "sim")]
            self.settle();
        }
    }
    fn object_ids(&self) -> Vec<u32> {
        Pile::object_ids(self)
    }
}

/// What a caller of [`run_episode`] is shown of each try as it happens (for overlays and progress).
pub struct TryView<'a> {
    /// The try's index in the episode (0-based).
    pub index: usize,
    /// The frame the estimator saw.
    pub depth: &'a DepthMap,
    /// The grasp tried.
    pub candidate: &'a Candidate,
    /// Its verdict.
    pub verdict: &'a Verdict,
}

/// What a caller of [`run_episode`] is shown of the frame that ended an episode on
/// [`EpisodeEnd::NoGrasp`]: the estimator's candidates were all within `retry_radius` of a spot that
/// failed since the pile last changed (or there were none).
pub struct NoGraspView<'a> {
    /// How many tries the episode made before this frame.
    pub tries: usize,
    /// The frame the estimator saw.
    pub depth: &'a DepthMap,
    /// The candidates it returned, every one excluded (best first).
    pub excluded: &'a [Candidate],
    /// The grasp positions (camera frame, metres) that failed since the pile last changed.
    pub failed_here: &'a [[f64; 3]],
    /// Objects still in the bin.
    pub objects_left: usize,
}

/// What [`run_episode`] reports as it goes.
pub enum EpisodeEvent<'a> {
    /// A try was judged.
    Try(TryView<'a>),
    /// The episode ends: no candidate left to try on this frame.
    NoGrasp(NoGraspView<'a>),
}

/// The simulated cell an episode runs in: the judge (with its hands), the robot's errors, the sensor
/// and the episode's limits.
#[derive(Clone, Copy)]
pub struct EpisodeCell<'a> {
    /// The judge and the hands it simulates.
    pub judge: &'a JudgeParams,
    /// The robot's placement and hand-eye errors.
    pub robot: &'a RobotError,
    /// The sensor that observes the bin.
    pub sensor: &'a SensorModel,
    /// The episode's limits.
    pub options: &'a EpisodeOptions,
}

/// Runs a bin-clearing episode on `bin` (consumed: it is emptied as objects are picked). `detector`
/// returns ranked candidates for a depth map (best first); `on_event` sees every try as it is judged
/// and the frame that ends the episode on [`EpisodeEnd::NoGrasp`].
/// Deterministic for a given `seed` when the detector is.
pub fn run_episode<B: Bin>(
    mut bin: B,
    detector: &dyn Fn(&DepthMap, &Intrinsics) -> Vec<Candidate>,
    cell: EpisodeCell<'_>,
    seed: u64,
    on_event: &mut dyn FnMut(EpisodeEvent<'_>),
) -> EpisodeResult {
    let (judge, sensor, options) = (cell.judge, cell.sensor, cell.options);
    let hand_eye = cell.robot.hand_eye(seed);
    let mut log = Vec::new();
    let mut detect_ms = Vec::new();
    let mut failed_here: Vec<[f64; 3]> = Vec::new();
    let mut successes = 0;
    let mut consecutive = 0;
    let mut frames = 0;
    let end = loop {
        let objects = bin.object_ids();
        if objects.is_empty() {
            break EpisodeEnd::Cleared;
        }
        if log.len() >= options.max_tries {
            break EpisodeEnd::TryLimit;
        }
        if consecutive >= options.max_consecutive_failures {
            break EpisodeEnd::GaveUp;
        }
        let fseed = frame_seed(seed, frames);
        let depth = bin.observe_depth(sensor, fseed);
        let started = Instant::now();
        let candidates = detector(&depth, &bin.camera().intrinsics);
        detect_ms.push(started.elapsed().as_secs_f64() * 1e3);
        frames += 1;
        let pick = candidates
            .iter()
            .position(|c| !too_close(&failed_here, |f: &[f64; 3]| *f, c.position(), options.retry_radius));
        let Some(pick) = pick else {
            on_event(EpisodeEvent::NoGrasp(NoGraspView {
                tries: log.len(),
                depth: &depth,
                excluded: &candidates,
                failed_here: &failed_here,
                objects_left: objects.len(),
            }));
            break EpisodeEnd::NoGrasp;
        };
        let candidate = &candidates[pick];
        let placement = cell.robot.placement(&hand_eye, frame_seed(fseed, usize::MAX));
        let verdict = candidate.judge(bin.scene(), bin.camera(), judge, &placement);
        on_event(EpisodeEvent::Try(TryView { index: log.len(), depth: &depth, candidate, verdict: &verdict }));
        log.push(TryRecord { frame_seed: fseed, rank: candidate.rank(), verdict, objects_before: objects.len() });
        match (verdict.success, verdict.object) {
            (true, Some(id)) => {
                successes += 1;
                consecutive = 0;
                failed_here.clear();
                bin.pick(id);
            }
            (_, object) => {
                consecutive += 1;
                failed_here.push(candidate.position());
                if let (Some(id), Some(true)) = (object, verdict.reason.map(FailureReason::lifted_then_dropped)) {
                    // The pile changed: the failed spots are no longer where they were.
                    failed_here.clear();
                    bin.drop_back(id, judge.lift_height as f32);
                }
            }
        }
    };
    EpisodeResult { tries: log.len(), successes, log, remaining: bin.object_ids(), end, frames, detect_ms }
}

/// The failures of an episode by reason.
pub fn failure_counts(result: &EpisodeResult) -> std::collections::BTreeMap<FailureReason, usize> {
    let mut m = std::collections::BTreeMap::new();
    for r in result.log.iter().filter_map(|t| t.verdict.reason) {
        *m.entry(r).or_insert(0) += 1;
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::judge::RobotError;
    use crate::sim::scene::ENVIRONMENT;
    use crate::sim::ObjectKind;
    use crate::sim::{ObjectProps, Scene};
    use parry3d::math::Vector;

    /// A static bin: boxes on a floor, picked boxes vanish, nothing settles; drops are recorded.
    struct StaticBin {
        scene: Scene,
        camera: Camera,
        drops: std::rc::Rc<std::cell::RefCell<Vec<u32>>>,
    }

    /// An episode in a cell with the default judge, a perfect robot and an ideal sensor.
    fn run(
        bin: StaticBin,
        detector: &dyn Fn(&DepthMap, &Intrinsics) -> Vec<Candidate>,
        options: &EpisodeOptions,
        seed: u64,
    ) -> EpisodeResult {
        let (judge, robot, sensor) = (JudgeParams::default(), RobotError::perfect(), SensorModel::ideal());
        let cell = EpisodeCell { judge: &judge, robot: &robot, sensor: &sensor, options };
        run_episode(bin, detector, cell, seed, &mut |_| {})
    }

    impl Bin for StaticBin {
        fn scene(&self) -> &Scene {
            &self.scene
        }
        fn camera(&self) -> &Camera {
            &self.camera
        }
        fn observe_depth(&self, _: &SensorModel, _: u64) -> DepthMap {
            crate::sim::render(&self.scene, &self.camera).depth
        }
        fn pick(&mut self, id: u32) {
            self.scene.bodies.retain(|b| b.id != id);
        }
        fn drop_back(&mut self, id: u32, _: f32) {
            self.drops.borrow_mut().push(id);
        }
        fn object_ids(&self) -> Vec<u32> {
            self.scene.bodies.iter().filter(|b| b.id != ENVIRONMENT).map(|b| b.id).collect()
        }
    }

    fn three_boxes() -> StaticBin {
        let mut scene = Scene::new().with_floor();
        for (i, x) in [-0.1f32, 0.0, 0.1].into_iter().enumerate() {
            scene = scene.with_box_on_floor(i as u32 + 1, [x, 0.0], [0.04, 0.04, 0.04], 0.0);
        }
        for b in scene.bodies.iter_mut().filter(|b| b.id != ENVIRONMENT) {
            b.props = Some(ObjectProps {
                kind: Some(ObjectKind::Potato),
                mass: 0.05,
                local_com: Vector::ZERO,
                friction: 0.5,
                mass_properties: None,
            });
        }
        let k = Intrinsics::new(160, 120, 150.0, 150.0, 79.5, 59.5).unwrap();
        StaticBin { scene, camera: Camera::looking_down(k, 0.8), drops: Default::default() }
    }

    /// A stand-in detector that knows where the boxes are: a centred suction grasp on the nearest
    /// box top it sees, plus a bad one on the floor ranked first when `floor_first`.
    fn oracle(floor_first: bool) -> impl Fn(&DepthMap, &Intrinsics) -> Vec<Candidate> {
        move |depth: &DepthMap, k: &Intrinsics| {
            let mut out = Vec::new();
            let grasp = |u: f64, z: f64, rank| {
                let p = k.deproject(u, 59.0, z);
                Candidate::Suction(SuctionGrasp {
                    rank,
                    u,
                    v: 59.0,
                    position: p,
                    score: 1.0,
                    approach: [0.0, 0.0, 1.0],
                    region: 1,
                    area: 0.0016,
                    centroid_distance: 0.0,
                    normal_variance: 0.0,
                    approach_angle: 0.0,
                    depth_below_top: 0.0,
                    edge_distance: 0.0,
                    position_world: None,
                    approach_world: None,
                })
            };
            if floor_first {
                out.push(grasp(5.0, 0.8, 1));
            }
            for x in [-0.1f64, 0.0, 0.1] {
                let u = 79.5 + x * 150.0 / 0.76;
                if (depth.at(u.round() as usize, 59) - 0.76).abs() < 1e-3 {
                    out.push(grasp(u, 0.76, out.len() + 1));
                }
            }
            out
        }
    }

    #[test]
    fn an_oracle_detector_clears_the_bin_one_pick_per_try() {
        let r = run(three_boxes(), &oracle(false), &EpisodeOptions::default(), 7);
        assert_eq!((r.tries, r.successes, r.end), (3, 3, EpisodeEnd::Cleared));
        assert!(r.remaining.is_empty());
        assert_eq!(r.success_rate(), Some(1.0));
    }

    #[test]
    fn a_failed_point_is_not_retried_until_the_scene_changes() {
        let r = run(three_boxes(), &oracle(true), &EpisodeOptions::default(), 7);
        // The floor grasp fails once, then is skipped; after each success it is tried (and fails) again.
        assert_eq!(r.successes, 3);
        assert_eq!(r.tries, 6);
        assert_eq!(failure_counts(&r).get(&FailureReason::PickedFloor), Some(&3));
        assert!(r.log.iter().filter(|t| t.verdict.success).all(|t| t.rank == 2));
    }

    #[test]
    fn the_cell_gives_up_after_consecutive_failures_and_respects_the_try_limit() {
        let only_floor = |_: &DepthMap, k: &Intrinsics| {
            let mut c = oracle(true)(&DepthMap::filled(160, 120, 0.8).unwrap(), k);
            c.truncate(1);
            c
        };
        let opts = EpisodeOptions { retry_radius: 0.0, max_consecutive_failures: 3, ..EpisodeOptions::default() };
        let r = run(three_boxes(), &only_floor, &opts, 1);
        assert_eq!((r.tries, r.successes, r.end), (3, 0, EpisodeEnd::GaveUp));
        let opts = EpisodeOptions { retry_radius: 0.0, max_tries: 2, ..EpisodeOptions::default() };
        let r = run(three_boxes(), &only_floor, &opts, 1);
        assert_eq!((r.tries, r.end), (2, EpisodeEnd::TryLimit));
        let r = run(three_boxes(), &|_: &DepthMap, _: &Intrinsics| Vec::new(), &opts, 1);
        assert_eq!((r.tries, r.end, r.remaining.len()), (0, EpisodeEnd::NoGrasp, 3));
    }

    #[test]
    fn a_pick_that_lifted_its_object_and_lost_it_drops_it_back_and_one_that_slipped_does_not() {
        // 5 kg boxes: the 20 mm cup's seal (12 N) cannot lift them, so every try `drops`.
        let mut bin = three_boxes();
        for b in bin.scene.bodies.iter_mut().filter(|b| b.id != ENVIRONMENT) {
            b.props.as_mut().unwrap().mass = 5.0;
        }
        let drops = bin.drops.clone();
        let opts = EpisodeOptions { max_consecutive_failures: 2, ..EpisodeOptions::default() };
        let r = run(bin, &oracle(false), &opts, 3);
        assert_eq!(failure_counts(&r).get(&FailureReason::Drops), Some(&2), "{:?}", r.log);
        assert_eq!(drops.borrow().len(), 2, "each dropped object falls back into the bin");
        assert!(FailureReason::Pinned.lifted_then_dropped() && FailureReason::Unstable.lifted_then_dropped());
        assert!(!FailureReason::Slip.lifted_then_dropped() && !FailureReason::Leak.lifted_then_dropped());
    }

    #[test]
    fn frame_seeds_differ_between_frames_and_episodes() {
        assert_ne!(frame_seed(1, 0), frame_seed(1, 1));
        assert_ne!(frame_seed(1, 0), frame_seed(2, 0));
        assert_eq!(frame_seed(5, 3), frame_seed(5, 3));
    }
}
