//! The grasps the estimators return: the JSON fields of the contract (`docs/contract.md`).

use serde::{Deserialize, Serialize};

/// A two-finger grasp. Field names and units are the output contract.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TwoFingerGrasp {
    /// 1 = best.
    pub rank: usize,
    /// Column of the grasp centre in the original image (pixels).
    pub u: f64,
    /// Row of the grasp centre in the original image (pixels).
    pub v: f64,
    /// Grasp centre in the camera frame (metres): midway between the fingers, at the depth where the
    /// finger tips close (the convex portion's bottom limit).
    pub position: [f64; 3],
    /// Overall score (higher is better).
    pub score: f64,
    /// Direction of the closing line in the image plane, from +u toward +v, radians in [0, pi).
    pub angle: f64,
    /// Hand opening to use (metres), one of the hand's widths.
    pub opening_width: f64,
    /// Height of the convex portion the fingers grip (metres).
    pub convex_height: f64,
    /// Straightness and parallelism of the contact edges over the finger width, in [0, 1].
    pub linearity: f64,
    /// Distance between the two contact edges (metres), i.e. the object's width at the grip.
    #[serde(default)]
    pub object_width: f64,
    /// Depth of the top of the gripped portion (metres, camera z).
    #[serde(default)]
    pub z_top: f64,
    /// The score's normalised parts, each in [0, 1]: proximity, convex height, linearity.
    #[serde(default)]
    pub score_parts: ScoreParts,
    /// Unit direction the hand moves along to reach the grasp (camera frame, from the flange toward
    /// the finger tips). The estimators always write it; absent (grasps written before the field
    /// existed) means the optical axis, `[0, 0, 1]`: see [`TwoFingerGrasp::approach_dir`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach: Option<[f64; 3]>,
    /// Unit closing direction (camera frame, from the first finger toward the second), perpendicular
    /// to `approach`. The estimators always write it; absent means `angle` turned into the image
    /// plane: see [`TwoFingerGrasp::closing_dir`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closing: Option<[f64; 3]>,
    /// Grasp centre in the world frame (metres, world z up): only with a camera pose
    /// (`detect --camera-pose`, a tilted cell), see [`crate::gravity`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_world: Option<[f64; 3]>,
    /// Unit direction the hand moves along to reach the grasp, in the world frame (about
    /// `[0, 0, -1]`: down, along gravity): only with a camera pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach_world: Option<[f64; 3]>,
    /// Unit closing direction in the world frame: only with a camera pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub closing_world: Option<[f64; 3]>,
}

impl TwoFingerGrasp {
    /// The approach, `[0, 0, 1]` (the optical axis) where the grasp does not carry one.
    pub fn approach_dir(&self) -> [f64; 3] {
        self.approach.unwrap_or([0.0, 0.0, 1.0])
    }

    /// The closing direction; where the grasp does not carry one, the image direction `angle`
    /// turned into the camera frame with the focal lengths `fx`, `fy` (pixels): `(cos / fx, sin /
    /// fy, 0)`, normalised.
    pub fn closing_dir(&self, fx: f64, fy: f64) -> [f64; 3] {
        self.closing.unwrap_or_else(|| image_direction(self.angle, fx, fy))
    }
}

/// The camera-frame unit direction of the image direction `angle` (radians, from +u toward +v) for
/// focal lengths `fx`, `fy` (pixels): a step `(cos, sin)` in pixels is `(cos / fx, sin / fy)` in
/// metres per metre of depth.
pub fn image_direction(angle: f64, fx: f64, fy: f64) -> [f64; 3] {
    let (x, y) = (angle.cos() / fx, angle.sin() / fy);
    let n = x.hypot(y);
    [x / n, y / n, 0.0]
}

/// The normalised parts that make a two-finger grasp's score.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ScoreParts {
    /// Nearness to the camera, normalised over the frame's candidates.
    pub proximity: f64,
    /// Convex height, normalised.
    pub height: f64,
    /// Linearity, in [0, 1].
    pub linearity: f64,
    /// Exposure of the gripped surface, in [0, 1]: the fraction of its outline that steps down to
    /// what lies beyond (1 = nothing lies on it or stands taller beside it).
    #[serde(default = "one")]
    pub exposure: f64,
    /// Centrality on the gripped surface, in [0, 1]: 1 at its middle, 0 toward its ends (where a
    /// long object swings out of the fingers).
    #[serde(default = "one")]
    pub centrality: f64,
    /// Levelness of the gripped top across the fingers, in [0, 1]: 1 level, 0 vertical (a long
    /// object tilted up a wall or across another slips out); 1 when not measured (weight 0).
    #[serde(default = "one")]
    pub levelness: f64,
}

/// The default of a score part older files lack: 1, no evidence against the grasp.
fn one() -> f64 {
    1.0
}

/// A suction grasp. Field names and units are the output contract.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuctionGrasp {
    /// 1 = best.
    pub rank: usize,
    /// Column of the contact point (pixels).
    pub u: f64,
    /// Row of the contact point (pixels).
    pub v: f64,
    /// Contact point in the camera frame (metres).
    pub position: [f64; 3],
    /// Grade score (#A - #C over the metrics; higher is better).
    pub score: f64,
    /// Unit vector along which the tool moves into the surface (camera frame).
    pub approach: [f64; 3],
    /// Label of the flat region the grasp lies on.
    pub region: u32,
    /// Area of that region (square metres).
    pub area: f64,
    /// Distance from the contact to the region's centroid (metres).
    #[serde(default)]
    pub centroid_distance: f64,
    /// Normal variance at the contact (1 - |mean n|^2, dimensionless).
    #[serde(default)]
    pub normal_variance: f64,
    /// Angle between the approach and the camera axis (radians).
    #[serde(default)]
    pub approach_angle: f64,
    /// How far the contact lies behind the top of the pile (the frame's nearest flat point), along the
    /// camera axis (metres).
    #[serde(default)]
    pub depth_below_top: f64,
    /// How far the contact lies inside its flat area: the distance to the nearest non-flat pixel, dropout
    /// holes filled (metres).
    #[serde(default)]
    pub edge_distance: f64,
    /// Contact point in the world frame (metres, world z up): only with a camera pose
    /// (`detect --camera-pose`, a tilted cell), see [`crate::gravity`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub position_world: Option<[f64; 3]>,
    /// Unit vector along which the tool moves into the surface, in the world frame: only with a
    /// camera pose.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub approach_world: Option<[f64; 3]>,
}
