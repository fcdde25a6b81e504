//! The objective: (parameters, scenes) -> metrics -> one score the tuner maximises.
//!
//! For each scene the estimator runs on the sensor's (noisy) depth map with the object mask a real
//! cell would have ([`workspace::bin_workspace`]: the bin's geometry, not the truth ids), and its
//! grasps are judged against the best truth the scene carries:
//! - geometry (`truth.json` / a simulated pile): the physical judges of [`crate::sim::judge`];
//! - suction labels (suction only): the contact pixel's label, unknown pixels are not counted;
//! - an instance mask: the weaker mask judges.
//!
//! [`Objective`] says what is scored per scene:
//! - `Top1`: 1 if the rank-1 grasp succeeds, else 0 (the robot tries the best grasp first);
//! - `TopK { k }`: the fraction of the first `k` ranks that succeed (over the grasps returned, at
//!   most `k`);
//! - `Clearing`: a bin-clearing episode ([`crate::sim::episode`]) from the scene's pile (geometry
//!   only), scored `successes / (tries + objects left)`: every object left in the bin counts as one
//!   more failed try, so that neither failed tries nor giving up early pays.
//!
//! Every judged grasp is executed with the robot's placement error ([`RobotError`], seeded per scene
//! and try; `RobotError::perfect()` for the planned pose exactly).
//!
//! **A frame with no grasp is a failed try** with reason [`FailureReason::NoGrasp`] (score 0) in the
//! top-k objectives: otherwise a tuner could win by making the estimator refuse every hard frame. A
//! clearing episode reports its two headline figures apart: success per try (successes / tries
//! actually made, the paper's figure) and objects removed (the share of the pile taken out); an
//! episode that stops with objects left is charged through the second, not through a made-up try.
//!
//! The score ([`Metrics::score`]) is the mean per-scene score. Evaluation is deterministic for given
//! options and independent of the number of threads: scenes are evaluated independently (in parallel
//! with rayon when asked), each from its own seed derived from the options' seed and the scene's name,
//! and the results are combined in scene order. Only the measured detection times vary.

mod workspace;

use std::cell::RefCell;
use std::collections::BTreeMap;
use std::time::Instant;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::{CellHands, Config};
use crate::dataset::{LoadedScene, SuctionLabel, INSTANCE_NOTHING};
use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::{Error, Result};
use crate::params::{ParamSpec, ParamValue, Tunable};
use crate::pose::PoseDesc;
use crate::sim::episode::{
    frame_seed, run_episode, Candidate, EpisodeCell, EpisodeEnd, EpisodeEvent, EpisodeOptions, NoGraspView, TryView,
};
use crate::sim::judge::{
    judge_suction_labels, judge_suction_mask, judge_two_finger_mask, FailureReason, JudgeParams, Placement, RobotError,
    Verdict,
};
use crate::sim::render::NOTHING;
use crate::sim::{BinSpec, Cell, Hand, Pile, SensorModel, SimFrame};
use crate::suction::SuctionParams;
use crate::two_finger::TwoFingerParams;

pub use workspace::bin_workspace;

/// The parameters of one estimator.
#[derive(Clone, Debug, PartialEq)]
pub enum HandParams {
    /// The two-finger estimator's parameters.
    TwoFinger(TwoFingerParams),
    /// The suction estimator's parameters.
    Suction(SuctionParams),
}

impl HandParams {
    /// The parameters of `hand` in `config`: the one place a hand picks its table of a config
    /// (`detect`, `eval`, `tune` and the Python bindings all choose through it).
    pub fn of(config: &Config, hand: Hand) -> HandParams {
        match hand {
            Hand::TwoFinger => HandParams::TwoFinger(config.two_finger.clone()),
            Hand::Suction => HandParams::Suction(config.suction.clone()),
        }
    }

    /// The config table these parameters are (`two_finger`, `suction`).
    pub fn table(&self) -> &'static str {
        match self {
            HandParams::TwoFinger(_) => TwoFingerParams::TABLE,
            HandParams::Suction(_) => SuctionParams::TABLE,
        }
    }

    /// The estimator's searchable parameters (what a tuner may vary).
    pub fn search_space(&self) -> Vec<ParamSpec> {
        match self {
            HandParams::TwoFinger(_) => TwoFingerParams::search_space(),
            HandParams::Suction(_) => SuctionParams::search_space(),
        }
    }

    /// The value of the searchable parameter `name`.
    pub fn get(&self, name: &str) -> Result<ParamValue> {
        match self {
            HandParams::TwoFinger(p) => p.get(name),
            HandParams::Suction(p) => p.get(name),
        }
    }

    /// The hand these parameters are for.
    pub fn hand(&self) -> Hand {
        match self {
            HandParams::TwoFinger(_) => Hand::TwoFinger,
            HandParams::Suction(_) => Hand::Suction,
        }
    }

    /// Checks the parameters; the error names the key.
    pub fn validate(&self) -> Result<()> {
        match self {
            HandParams::TwoFinger(p) => p.validate(),
            HandParams::Suction(p) => p.validate(),
        }
    }

    /// Runs the estimator; the grasps come ranked, best first.
    pub fn detect(&self, depth: &DepthMap, k: &Intrinsics, objects: Option<&Mask>) -> Result<Vec<Candidate>> {
        self.detect_posed(depth, k, objects, None)
    }

    /// Runs the estimator seen from the camera-to-world `pose` (in the gravity-aligned frame,
    /// [`crate::gravity`]; `None` = [`HandParams::detect`]); the grasps come ranked, best first.
    pub fn detect_posed(
        &self,
        depth: &DepthMap,
        k: &Intrinsics,
        objects: Option<&Mask>,
        pose: Option<&PoseDesc>,
    ) -> Result<Vec<Candidate>> {
        Ok(match self {
            HandParams::TwoFinger(p) => crate::gravity::detect_two_finger(depth, k, objects, p, pose)?
                .grasps
                .into_iter()
                .map(Candidate::TwoFinger)
                .collect(),
            HandParams::Suction(p) => crate::gravity::detect_suction(depth, k, objects, p, pose)?
                .grasps
                .into_iter()
                .map(Candidate::Suction)
                .collect(),
        })
    }
}

/// What is scored per scene (see the module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Objective {
    /// Success of the rank-1 grasp.
    Top1,
    /// Fraction of successes among the first `k` ranks.
    TopK {
        /// How many ranks are judged.
        k: usize,
    },
    /// Success rate of a bin-clearing episode (scenes with geometry only).
    Clearing,
}

/// Everything besides the estimator's parameters that an evaluation depends on.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EvalOptions {
    /// What is scored.
    pub objective: Objective,
    /// The judge (its hands are replaced by the config's, see [`EvalOptions::for_hand`]).
    pub judge: JudgeParams,
    /// The robot's placement and hand-eye errors.
    pub robot: RobotError,
    /// The sensor of clearing episodes (top-k scoring uses each scene's stored depth).
    pub sensor: SensorModel,
    /// Limits of clearing episodes.
    pub episode: EpisodeOptions,
    /// Seed of the clearing episodes' sensor noise.
    pub seed: u64,
    /// Workspace: points less than this above the bin floor are not objects (m).
    pub floor_margin: f64,
    /// Workspace: points less than this inside the bin walls are not objects (m).
    pub wall_margin: f64,
    /// The bin and camera that synthetic scenes are made in (a cell file's, see
    /// [`EvalOptions::in_cell`]; default the built-in cell's).
    pub bin: BinSpec,
    /// The hands a cell file names: the base of the configs evaluated in it.
    pub hands: CellHands,
}

impl Default for EvalOptions {
    fn default() -> Self {
        EvalOptions {
            objective: Objective::Top1,
            judge: JudgeParams::default(),
            robot: RobotError::default(),
            sensor: SensorModel::default(),
            episode: EpisodeOptions::default(),
            seed: 0,
            floor_margin: 0.003,
            wall_margin: 0.003,
            bin: BinSpec::default(),
            hands: CellHands::default(),
        }
    }
}

impl EvalOptions {
    /// These options in `cell`: its bin and camera, sensor, robot errors and hands.
    pub fn in_cell(&self, cell: &Cell) -> EvalOptions {
        EvalOptions {
            bin: cell.bin.clone(),
            sensor: cell.sensor.clone(),
            robot: cell.robot.clone(),
            hands: CellHands { two_finger: cell.two_finger_hand.clone(), suction: cell.suction_hand.clone() },
            ..self.clone()
        }
    }

    /// These options with the judge simulating the hand `params` plan for: the config's
    /// [`TwoFingerHand`](crate::hand::TwoFingerHand) or [`SuctionHand`](crate::hand::SuctionHand),
    /// the very struct the estimator planned with (a config for a 30 mm cup is judged with a 30 mm
    /// cup, one for 10 mm fingers with 10 mm fingers).
    pub fn for_hand(&self, params: &HandParams) -> EvalOptions {
        let mut options = self.clone();
        match params {
            HandParams::TwoFinger(p) => options.judge.two_finger = p.hand.clone(),
            HandParams::Suction(p) => options.judge.suction = p.hand.clone(),
        }
        options
    }

    /// Where the robot puts the grasp ranked `rank` (0 = the best) of `scene`'s frame: the scene's
    /// hand-eye offset and that rank's placement error, both seeded by the scene and `seed`. The one
    /// rule for every top-k judgement (eval, its overlays, `judge`).
    pub fn placement(&self, scene: &EvalScene, rank: usize) -> Placement {
        let seed = scene.seed(self.seed);
        self.robot.placement(&self.robot.hand_eye(seed), frame_seed(seed, rank))
    }

    /// Checks every part; the error names the key.
    pub fn validate(&self) -> Result<()> {
        if let Objective::TopK { k: 0 } = self.objective {
            return Err(Error::param("objective.k", "must be >= 1"));
        }
        self.judge.validate()?;
        self.robot.validate()?;
        self.sensor.validate()?;
        self.bin.validate()?;
        self.episode.validate()?;
        for (name, m) in [("floor_margin", self.floor_margin), ("wall_margin", self.wall_margin)] {
            if !m.is_finite() {
                return Err(Error::param(name, format!("must be finite, got {m}")));
            }
        }
        Ok(())
    }
}

/// One scene ready for evaluation: the sensor depth, the workspace and the truth to judge against.
#[derive(Clone)]
pub struct EvalScene {
    /// Scene name (the dataset folder, or a name given to a simulated frame); seeds its episode.
    pub name: String,
    /// The sensor's depth map.
    pub depth: DepthMap,
    /// Its intrinsics.
    pub intrinsics: Intrinsics,
    /// The object mask given to the estimator; `None` = every pixel with a reading. Set from the bin
    /// geometry when the scene has a pile; callers may set it for real frames.
    pub workspace: Option<Mask>,
    /// Exact geometry (the pile the frame was rendered from).
    pub pile: Option<Pile>,
    /// Instance id per pixel (0 = environment, `u32::MAX` = nothing).
    pub instances: Option<Vec<u32>>,
    /// Suction label per pixel: 0 bad, 128 good, 255 unknown.
    pub suction_labels: Option<Vec<u8>>,
}

impl EvalScene {
    /// From a simulated observation of `pile`.
    pub fn from_sim(name: impl Into<String>, pile: &Pile, frame: &SimFrame, options: &EvalOptions) -> EvalScene {
        let workspace = bin_workspace(&frame.depth, &pile.camera, &pile.bin, options.floor_margin, options.wall_margin);
        EvalScene {
            name: name.into(),
            depth: frame.depth.clone(),
            intrinsics: frame.intrinsics,
            workspace: Some(workspace),
            pile: Some(pile.clone()),
            instances: Some(frame.truth.instance.clone()),
            suction_labels: None,
        }
    }

    /// From a dataset scene, with all the truth it carries.
    pub fn from_loaded(scene: &LoadedScene, options: &EvalOptions) -> EvalScene {
        let pile = scene.truth.geometry.as_ref().map(|g| g.to_pile());
        let by_bin = pile
            .as_ref()
            .map(|p| bin_workspace(&scene.depth, &p.camera, &p.bin, options.floor_margin, options.wall_margin));
        // The dataset's own [workspace] (a recorded dataset's only one) narrows the bin's.
        let workspace = match (by_bin, &scene.workspace) {
            (Some(bin), Some(own)) => Some(bin.and(own).expect("both masks are of the scene's size")),
            (bin, own) => bin.or_else(|| own.clone()),
        };
        let instances = scene
            .truth
            .instances
            .as_ref()
            .map(|m| m.ids.iter().map(|&i| if i == INSTANCE_NOTHING { NOTHING } else { u32::from(i) }).collect());
        let suction_labels = scene.truth.suction_labels.as_ref().map(|l| {
            l.labels
                .iter()
                .map(|l| match l {
                    SuctionLabel::Bad => 0u8,
                    SuctionLabel::Good => 128,
                    SuctionLabel::Unknown => 255,
                })
                .collect()
        });
        EvalScene {
            name: scene.name.clone(),
            depth: scene.depth.clone(),
            intrinsics: scene.intrinsics,
            workspace,
            pile,
            instances,
            suction_labels,
        }
    }

    /// The camera pose the estimators search from: a tilted cell's camera (the pile's
    /// `bin.camera_pose`); `None` for the built-in downward camera and for scenes without geometry,
    /// which the estimators see as the paper does.
    pub fn camera_pose(&self) -> Option<PoseDesc> {
        self.pile.as_ref().and_then(|p| p.bin.camera_pose)
    }

    /// The seed of this scene's episode and robot errors: the options' seed mixed with a hash of the
    /// name (FNV-1a), so that it does not depend on the scene's position in a list.
    pub fn seed(&self, seed: u64) -> u64 {
        let h = self.name.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
        frame_seed(seed ^ h, 0)
    }
}

/// The outcome on one scene.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneResult {
    /// Scene name.
    pub name: String,
    /// The per-scene score in [0, 1] (what racing compares); meaningless when `counted` is false.
    pub score: f64,
    /// False when the scene could not be scored (its only truth is an unknown suction label).
    pub counted: bool,
    /// Grasp tries judged (top-k: a frame without a grasp counts as one failed try; clearing: the
    /// tries the robot made).
    pub tries: usize,
    /// Successful tries.
    pub successes: usize,
    /// Grasps the estimator returned on the scene's frame (top-k) or its first frame (clearing).
    pub grasps_found: usize,
    /// Frames on which the estimator found no usable grasp.
    pub no_grasp_frames: usize,
    /// The verdict of every try, in order.
    pub verdicts: Vec<Verdict>,
    /// Detection time per frame (ms; wall clock, not deterministic).
    pub detect_ms: Vec<f64>,
    /// Clearing only: objects left in the bin and why the episode ended.
    pub episode: Option<(usize, EpisodeEnd)>,
    /// Clearing only: objects in the bin when the episode began.
    #[serde(default)]
    pub objects: usize,
}

/// Bin-clearing figures over a set of episodes.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClearingTotals {
    /// Episodes run.
    pub episodes: usize,
    /// Objects in the bins at the start.
    pub objects: usize,
    /// Objects taken out.
    pub objects_removed: usize,
    /// Tries made.
    pub tries: usize,
    /// Successful tries (= objects removed).
    pub successes: usize,
    /// Successes / tries: the paper's success rate (0 with no tries).
    pub success_per_try: f64,
    /// Objects removed / objects: the share of the bin emptied.
    pub objects_removed_share: f64,
    /// How the episodes ended, by end name (`cleared`, `no_grasp`, `try_limit`, `gave_up`).
    pub ends: BTreeMap<String, usize>,
}

/// Metrics over a set of scenes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Mean per-scene score over the counted scenes: what the tuner maximises.
    pub score: f64,
    /// Successes / tries of the judged top-k grasps (top-k objectives; 0 with no tries).
    pub top1_success: f64,
    /// Tries behind `top1_success`.
    pub top1_tries: usize,
    /// Successes / tries over all clearing episodes (`None` for top-k objectives).
    pub clearing_success: Option<f64>,
    /// Tries over all clearing episodes.
    pub clearing_tries: usize,
    /// The clearing episodes' totals (`None` for top-k objectives).
    pub clearing: Option<ClearingTotals>,
    /// Frames with no usable grasp.
    pub no_grasp_frames: usize,
    /// Failed tries by reason name ([`FailureReason::name`]).
    pub failures: BTreeMap<String, usize>,
    /// Median detection time per frame (ms).
    pub ms_per_frame: f64,
    /// The per-scene outcomes, in the order of the scenes given.
    pub per_scene: Vec<SceneResult>,
}

/// The verdict of grasp `c` on `scene` against its best truth for the hand, executed with
/// `placement` where the truth is geometry; `Ok(None)` when the truth cannot say (an unknown
/// suction label).
pub fn judge_candidate(
    scene: &EvalScene,
    c: &Candidate,
    judge: &JudgeParams,
    placement: &Placement,
) -> Result<Option<Verdict>> {
    let (w, h) = (scene.depth.width(), scene.depth.height());
    if let Some(pile) = &scene.pile {
        return Ok(Some(c.judge(&pile.scene, &pile.camera, judge, placement)));
    }
    match c {
        Candidate::Suction(g) => {
            if let Some(labels) = &scene.suction_labels {
                return judge_suction_labels(g, labels, w, h);
            }
            if let Some(ids) = &scene.instances {
                return judge_suction_mask(g, ids, w, h, &scene.intrinsics, judge.suction.cup_radius).map(Some);
            }
        }
        Candidate::TwoFinger(g) => {
            if let Some(ids) = &scene.instances {
                return judge_two_finger_mask(g, ids, w, h, &scene.intrinsics).map(Some);
            }
        }
    }
    Err(Error::param("scene", format!("scene `{}` has no truth to judge {} grasps against", scene.name, c_hand(c))))
}

fn c_hand(c: &Candidate) -> Hand {
    match c {
        Candidate::TwoFinger(_) => Hand::TwoFinger,
        Candidate::Suction(_) => Hand::Suction,
    }
}

/// Sees an evaluation as it goes: every clearing try (with its frame) and every finished scene.
/// Called from rayon's worker threads when the evaluation is parallel.
pub trait EvalObserver: Sync {
    /// A clearing try on `scene` was judged.
    fn on_try(&self, _scene: &EvalScene, _try: &TryView<'_>) {}
    /// A clearing episode on `scene` ends on a frame where no candidate was left to try.
    fn on_no_grasp(&self, _scene: &EvalScene, _frame: &NoGraspView<'_>) {}
    /// A scene is done.
    fn on_scene(&self, _result: &SceneResult) {}
}

/// The observer that sees nothing.
struct Unobserved;

impl EvalObserver for Unobserved {}

/// Evaluates `params` on one scene. Errors: invalid parameters or options, a scene without truth for
/// the hand, `Clearing` on a scene without geometry, or a detector error.
pub fn evaluate_scene(scene: &EvalScene, params: &HandParams, options: &EvalOptions) -> Result<SceneResult> {
    evaluate_scene_observed(scene, params, options, &Unobserved)
}

fn evaluate_scene_observed(
    scene: &EvalScene,
    params: &HandParams,
    options: &EvalOptions,
    observer: &dyn EvalObserver,
) -> Result<SceneResult> {
    let options = &options.for_hand(params);
    let result = match options.objective {
        Objective::Top1 => evaluate_top_k(scene, params, options, 1),
        Objective::TopK { k } => evaluate_top_k(scene, params, options, k.max(1)),
        Objective::Clearing => evaluate_clearing(scene, params, options, observer),
    }?;
    observer.on_scene(&result);
    Ok(result)
}

fn evaluate_top_k(scene: &EvalScene, params: &HandParams, options: &EvalOptions, k: usize) -> Result<SceneResult> {
    let started = Instant::now();
    let grasps =
        params.detect_posed(&scene.depth, &scene.intrinsics, scene.workspace.as_ref(), scene.camera_pose().as_ref())?;
    let detect_ms = vec![started.elapsed().as_secs_f64() * 1e3];
    let mut result = SceneResult {
        name: scene.name.clone(),
        score: 0.0,
        counted: true,
        tries: 0,
        successes: 0,
        grasps_found: grasps.len(),
        no_grasp_frames: 0,
        verdicts: Vec::new(),
        detect_ms,
        episode: None,
        objects: 0,
    };
    if grasps.is_empty() {
        result.tries = 1;
        result.no_grasp_frames = 1;
        result.verdicts.push(Verdict::failure(FailureReason::NoGrasp, None));
        return Ok(result);
    }
    for (rank, c) in grasps.iter().take(k).enumerate() {
        if let Some(v) = judge_candidate(scene, c, &options.judge, &options.placement(scene, rank))? {
            result.tries += 1;
            result.successes += usize::from(v.success);
            result.verdicts.push(v);
        }
    }
    result.counted = result.tries > 0;
    result.score = if result.counted { result.successes as f64 / result.tries as f64 } else { 0.0 };
    Ok(result)
}

fn evaluate_clearing(
    scene: &EvalScene,
    params: &HandParams,
    options: &EvalOptions,
    observer: &dyn EvalObserver,
) -> Result<SceneResult> {
    let pile = scene.pile.clone().ok_or_else(|| {
        Error::param("objective", format!("clearing needs scene geometry, and scene `{}` has none", scene.name))
    })?;
    let (camera, bin) = (pile.camera, pile.bin.clone());
    let objects = pile.object_ids().len();
    let first_error: RefCell<Option<Error>> = RefCell::new(None);
    let first_count: RefCell<Option<usize>> = RefCell::new(None);
    let detector = |depth: &DepthMap, k: &Intrinsics| -> Vec<Candidate> {
        if first_error.borrow().is_some() {
            return Vec::new();
        }
        let mask = bin_workspace(depth, &camera, &bin, options.floor_margin, options.wall_margin);
        match params.detect_posed(depth, k, Some(&mask), bin.camera_pose.as_ref()) {
            Ok(c) => {
                first_count.borrow_mut().get_or_insert(c.len());
                c
            }
            Err(e) => {
                *first_error.borrow_mut() = Some(e);
                Vec::new()
            }
        }
    };
    let cell = EpisodeCell {
        judge: &options.judge,
        robot: &options.robot,
        sensor: &options.sensor,
        options: &options.episode,
    };
    let ep = run_episode(pile, &detector, cell, scene.seed(options.seed), &mut |e| match e {
        EpisodeEvent::Try(t) => observer.on_try(scene, &t),
        EpisodeEvent::NoGrasp(f) => observer.on_no_grasp(scene, &f),
    });
    if let Some(e) = first_error.into_inner() {
        return Err(e);
    }
    let remaining = ep.remaining.len();
    Ok(SceneResult {
        name: scene.name.clone(),
        score: ep.successes as f64 / (ep.tries + remaining).max(1) as f64,
        counted: true,
        tries: ep.tries,
        successes: ep.successes,
        grasps_found: first_count.into_inner().unwrap_or(0),
        no_grasp_frames: usize::from(ep.end == EpisodeEnd::NoGrasp),
        verdicts: ep.log.iter().map(|t| t.verdict).collect(),
        detect_ms: ep.detect_ms,
        episode: Some((remaining, ep.end)),
        objects,
    })
}

/// Evaluates `params` on every scene (in parallel over scenes when `parallel`) and combines the
/// results in scene order. Errors as [`evaluate_scene`]; an empty scene list is an error.
///
/// Three potatoes dropped into the simulated bin, observed once, the default two-finger parameters
/// judged on their best grasp (top-1, with the robot's placement error):
///
/// ```
/// use grasptune::objective::{evaluate, EvalOptions, EvalScene, HandParams};
/// use grasptune::sim::{BinSpec, ObjectKind, Pile, SensorModel};
/// use grasptune::two_finger::TwoFingerParams;
///
/// let options = EvalOptions::default();
/// let pile = Pile::generate(ObjectKind::Potato, 3, &BinSpec::default(), 1)?;
/// let frame = pile.observe(&SensorModel::default(), 2);
/// let scene = EvalScene::from_sim("0000", &pile, &frame, &options);
/// let params = HandParams::TwoFinger(TwoFingerParams::default());
/// let metrics = evaluate(&[scene], &params, &options, false)?;
/// assert_eq!(metrics.top1_tries, 1);
/// assert!((0.0..=1.0).contains(&metrics.top1_success));
/// # Ok::<(), grasptune::Error>(())
/// ```
pub fn evaluate(scenes: &[EvalScene], params: &HandParams, options: &EvalOptions, parallel: bool) -> Result<Metrics> {
    evaluate_observed(scenes, params, options, parallel, &Unobserved)
}

/// [`evaluate`], showing every clearing try and every finished scene to `observer` as they happen.
pub fn evaluate_observed(
    scenes: &[EvalScene],
    params: &HandParams,
    options: &EvalOptions,
    parallel: bool,
    observer: &dyn EvalObserver,
) -> Result<Metrics> {
    if scenes.is_empty() {
        return Err(Error::param("scenes", "nothing to evaluate: no scenes"));
    }
    params.validate()?;
    options.validate()?;
    let one = |s: &EvalScene| evaluate_scene_observed(s, params, options, observer);
    let per_scene: Vec<SceneResult> = if parallel {
        scenes.par_iter().map(one).collect::<Result<_>>()?
    } else {
        scenes.iter().map(one).collect::<Result<_>>()?
    };
    Ok(combine(per_scene, options.objective))
}

/// The snake_case name of an episode end, as reports write it.
pub fn end_name(end: EpisodeEnd) -> &'static str {
    match end {
        EpisodeEnd::Cleared => "cleared",
        EpisodeEnd::NoGrasp => "no_grasp",
        EpisodeEnd::TryLimit => "try_limit",
        EpisodeEnd::GaveUp => "gave_up",
    }
}

/// Combines per-scene results into [`Metrics`].
pub fn combine(per_scene: Vec<SceneResult>, objective: Objective) -> Metrics {
    let counted: Vec<&SceneResult> = per_scene.iter().filter(|s| s.counted).collect();
    let score =
        if counted.is_empty() { 0.0 } else { counted.iter().map(|s| s.score).sum::<f64>() / counted.len() as f64 };
    let tries: usize = per_scene.iter().map(|s| s.tries).sum();
    let successes: usize = per_scene.iter().map(|s| s.successes).sum();
    let rate = if tries > 0 { successes as f64 / tries as f64 } else { 0.0 };
    let mut failures = BTreeMap::new();
    for r in per_scene.iter().flat_map(|s| s.verdicts.iter()).filter_map(|v| v.reason) {
        *failures.entry(r.name().to_string()).or_insert(0) += 1;
    }
    let mut times: Vec<f64> = per_scene.iter().flat_map(|s| s.detect_ms.iter().copied()).collect();
    times.sort_by(f64::total_cmp);
    let ms_per_frame = match times.len() {
        0 => 0.0,
        n if n % 2 == 1 => times[n / 2],
        n => (times[n / 2 - 1] + times[n / 2]) / 2.0,
    };
    let clearing = (objective == Objective::Clearing).then(|| {
        let objects: usize = per_scene.iter().map(|s| s.objects).sum();
        let mut ends = BTreeMap::new();
        for (_, end) in per_scene.iter().filter_map(|s| s.episode) {
            *ends.entry(end_name(end).to_string()).or_insert(0) += 1;
        }
        ClearingTotals {
            episodes: per_scene.len(),
            objects,
            objects_removed: successes,
            tries,
            successes,
            success_per_try: rate,
            objects_removed_share: if objects > 0 { successes as f64 / objects as f64 } else { 0.0 },
            ends,
        }
    });
    let is_clearing = clearing.is_some();
    Metrics {
        score,
        top1_success: if is_clearing { 0.0 } else { rate },
        top1_tries: if is_clearing { 0 } else { tries },
        clearing_success: is_clearing.then_some(rate),
        clearing_tries: if is_clearing { tries } else { 0 },
        clearing,
        no_grasp_frames: per_scene.iter().map(|s| s.no_grasp_frames).sum(),
        failures,
        ms_per_frame,
        per_scene,
    }
}
