//! [`TwoFingerParams`]: every setting of the two-finger estimator, in metres and degrees.
//!
//! The defaults suit the paper's objects (chicken nuggets, potatoes, bananas, power cables: 8-80 mm
//! across) seen by a depth camera 0.6-1.0 m above the bin, with a parallel gripper of 20 mm wide,
//! 10 mm thick fingers and a stroke of up to 85 mm.
//!
//! Hand geometry (finger width / thickness, opening range and widths) is fixed by the hardware and is
//! therefore not in the tuner's search space; the detection thresholds and score weights are.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hand::TwoFingerHand;
use crate::params::{check_range, ParamSpec, ParamValue, Tunable};

/// Settings of the two-finger estimator (config table `[two_finger]`).
///
/// Every length is in metres, every angle in degrees. A TOML table may give any subset of the keys;
/// the others keep their defaults; an unknown key is an error.
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TwoFingerParams {
    /// The gripper this config plans for (table `[two_finger.hand]`): fingers, stroke, body, force.
    /// The judge simulates the same hand; it is hardware, never tuned.
    pub hand: TwoFingerHand,
    /// Angular step between the searched closing directions (degrees). The depth map is rotated to
    /// `k * angle_step_deg` for every k with the angle in [0, 180). Default 15 (12 directions).
    pub angle_step_deg: f64,
    /// Minimum depth jump (metres) between two neighbouring samples of the working grid (one working
    /// pixel, about `working_resolution` apart) for an edge: the paper's edge-intensity threshold.
    /// Neighbouring steps of at least half this, in the same direction, join the edge (hysteresis),
    /// so an edge smeared over a few pixels by the sensor is still one edge. Default 0.004.
    pub edge_threshold: f64,
    /// How far (metres) on each side of an edge to look for where the depth settles: the edge's top
    /// is the nearest reading within this distance on the near side, its bottom the farthest reading
    /// within it on the far side. Default 0.004.
    pub edge_settle: f64,
    /// Longest run of missing readings (metres along the row) that an edge may bridge. Real sensors
    /// leave holes right at object borders (shadows); a wider hole breaks the row. The exposure
    /// metric looks across holes up to this long too. Default 0.006.
    pub max_hole: f64,
    /// How deep (metres) below the top of an edge the finger tips must go. Within the finger's
    /// footprint every reading must be deeper than `z_top + insertion_depth`. Default 0.015.
    pub insertion_depth: f64,
    /// How much deeper (metres) than `insertion_depth` the finger tips may go where both fingers'
    /// footprints are free: a round object (potato, banana) is widest at mid-height, and fingers
    /// stopping above that press on a surface tilted upward, out of the friction cone, so it
    /// slips. The tips go down to `tip_clearance` above the nearest reading under either finger,
    /// at most this much below `z_top + insertion_depth`. 0 = the paper's fixed depth. Default 0.02
    /// (with the default 15 mm insertion, 35 mm: within a 40 mm finger).
    pub extra_insertion_depth: f64,
    /// Gap (metres) kept between a finger tip and the nearest reading under it when the tips go deeper
    /// than `insertion_depth` (sensor noise, quantisation, robot accuracy). Default 0.004.
    pub tip_clearance: f64,
    /// Total extra opening (metres) beyond the object width, half on each side: the hand opens to at
    /// least `object_width + clearance`, and the free space checked for each finger starts
    /// `clearance / 2` outside the contact. Default 0.004: the measured width already overestimates
    /// the true one (the working grid keeps each block's nearest reading, and a contact sits half a
    /// sample outside its edge: +4.9 mm median, +2.7 mm at the 10th percentile over 95 judged potato
    /// grasps), so 4 mm more leaves about 3 mm a side in nine grasps of ten, three sigma of the
    /// robot's 1 mm placement error. At 0.01 (and the tuner's 0.012) potatoes wider than 68-70 mm
    /// were never paired with the 85 mm stroke, and clearing episodes ended with them left in the
    /// bin. A margin against the robot's error, not a detection threshold: not tuned (top-1
    /// scoring cannot see the objects a wider margin leaves behind).
    pub clearance: f64,
    /// Widest object (metres, the object width at the finger tips) a grasp may close on: the
    /// product's own width, not the hand's. Two thin objects lying side by side with no gap between
    /// them (cables, nuggets) read as one object as wide as both, and the fingers close on the pair
    /// (`two_objects`); a limit a little above one object's width keeps such pairs out. Default
    /// 0.1, wider than the default hand opens (85 mm): no limit. Tunable 0.008-0.1 (log scale).
    pub max_object_width: f64,
    /// Minimum convex-portion height (metres), `min(z_bottom_L, z_bottom_R) - max(z_top_L, z_top_R)`.
    /// Default 0.008.
    pub min_convex_height: f64,
    /// Smallest finger-tip depth below the gripped portion's top, as a fraction of the object width
    /// at the tips. A round object is widest near mid-height, and the tips must reach that far or the
    /// fingers press on a surface that faces up and out of the friction cone (the object squeezes out
    /// upward). Where neighbours or the bin floor stop the tips higher, the pair is dropped. On
    /// simulated potatoes, tips less than 0.3 widths down slipped 9 times in 13, deeper ones once
    /// in 26. Default 0.35 (80 scenes each: potato 72 -> 81 %, nugget 59 -> 64 %); 0 = any depth (the
    /// paper).
    pub min_insertion_ratio: f64,
    /// Grasps whose centres are closer than this (metres, 3-D camera frame) and whose closing
    /// directions differ by less than `merge_angle_deg` are merged (the best one is kept). Default 0.01.
    pub merge_radius: f64,
    /// Angle (degrees) below which two nearby grasps count as the same. Default 20 (a little more than
    /// the default step, so that neighbouring directions on one object merge).
    pub merge_angle_deg: f64,
    /// Weight of proximity (nearness to the camera) in the score. Default 1.
    pub weight_proximity: f64,
    /// Weight of the convex-portion height in the score. Default 1.
    pub weight_height: f64,
    /// Weight of the gripped portion's linearity in the score. Default 2: on real frames, ragged or
    /// oblique contacts (noise, corners) are the commonest bad grasp, and proximity and height alone
    /// would rank a near noisy spike first.
    pub weight_linearity: f64,
    /// Weight of the gripped surface's exposure in the score (see
    /// `exposure.rs`): an object with another lying on it is pinned. Default 2: once
    /// the exposure looked across the sensor's shadows (the hole a structured-light sensor leaves
    /// beside an object lying on another; before, the lower object never saw the upper one), top-1 on
    /// simulated piles (three sets of 80 scenes, seeds 100/200/300) went banana 218 -> 224 of 240
    /// (`slip` 9 -> 4, `pinned` 9 -> 8), potato 205 -> 206, nugget 187 and cable 217 unchanged;
    /// 0 = not measured.
    pub weight_exposure: f64,
    /// Weight of the grasp's centrality on the gripped surface (see
    /// `exposure.rs`): a long object gripped near one end swings out of the fingers.
    /// Default 1.
    pub weight_centrality: f64,
    /// Weight of the gripped top's levelness across the fingers (see
    /// `levelness.rs`): a long object tilted up a wall or across another slips or
    /// turns out of the grip. Default 1: on simulated bananas (two sets of 80 scenes, seeds 100 and
    /// 200) top-1 went 136 -> 145 of 160 (`slip` 15 -> 5), nuggets 129 -> 127, potatoes 136 -> 138,
    /// cables 146 -> 145; 0 = not measured (the paper's metrics and ours above only).
    pub weight_levelness: f64,
    /// Largest angle (degrees) between a contact edge, fitted over the finger's width, and the normal
    /// to the closing line. A finger pressing on a surface more oblique than the friction cone
    /// (`atan(mu)`: 27 deg for mu = 0.5, 31 deg for 0.6) pushes the object sideways out of the grip;
    /// such sides are no candidates. The linearity's squareness term still prefers the squarer of
    /// the rest. Default 20 (margin for the fit's noise); 90 = no limit, as in the paper.
    pub max_contact_angle_deg: f64,
    /// Residual (metres, rms of the contact edge about its fitted line) at which an edge's
    /// straightness drops to 1/2. Default 0.002.
    pub linearity_tolerance: f64,
    /// Size (metres) of one sample of the working grid at the scene's typical (median object) depth.
    /// The depth map is min-pooled (nearest reading, conservative for collisions) by the real factor
    /// that makes one sample this size, so the cost does not grow with sensor resolution; where one
    /// pixel is already coarser, the map is used as it is. 0 = work at the sensor's resolution.
    /// Default 0.002.
    pub working_resolution: f64,
    /// Least distance (metres, 3-D between grasp centres) between two returned grasps: of two closer
    /// ones only the better is kept, so the fallbacks a cell tries after a failure lie elsewhere,
    /// not a few pixels beside the grasp that failed. Default 0.02 (a finger width: a grasp that
    /// close closes on the same spot of the same object); 0 = keep every merged grasp. Not tuned:
    /// top-1 scoring cannot see the fallbacks.
    pub min_separation: f64,
    /// Largest tilt (degrees) of the approach away from the optical axis, about the closing line,
    /// that the estimator may plan where the whole hand does not fit straight down (a bin wall or a
    /// taller neighbour inside the body's footprint). Tilts are tried in 10-degree steps, smallest
    /// first, each way: the contacts and the squeeze stay where they were, the body swings away.
    /// Default 30: within the wrist range of any six-axis arm, and the 30-degree limit common in
    /// bin-picking cells (beyond it the wrist nears the wall it avoids). Not tuned: it is what the
    /// robot can do, not a threshold. 0 = straight down only, the paper's hand.
    pub max_tilt_deg: f64,
    /// At most this many ranked grasps are returned (after merging). Default 1000.
    pub max_candidates: usize,
}

impl Default for TwoFingerParams {
    fn default() -> Self {
        TwoFingerParams {
            hand: TwoFingerHand::default(),
            angle_step_deg: 15.0,
            edge_threshold: 0.004,
            edge_settle: 0.004,
            max_hole: 0.006,
            insertion_depth: 0.015,
            extra_insertion_depth: 0.02,
            tip_clearance: 0.004,
            clearance: 0.004,
            max_object_width: 0.1,
            min_convex_height: 0.008,
            min_insertion_ratio: 0.35,
            merge_radius: 0.01,
            merge_angle_deg: 20.0,
            weight_proximity: 1.0,
            weight_height: 1.0,
            weight_linearity: 2.0,
            weight_exposure: 2.0,
            weight_centrality: 1.0,
            weight_levelness: 1.0,
            max_contact_angle_deg: 20.0,
            linearity_tolerance: 0.002,
            working_resolution: 0.002,
            min_separation: 0.02,
            max_tilt_deg: 30.0,
            max_candidates: 1000,
        }
    }
}

impl TwoFingerParams {
    /// The approach tilts (radians) tried where the hand does not fit straight down, in the order
    /// tried: 10, -10, 20, -20, ... degrees up to `max_tilt_deg`.
    pub fn approach_tilts(&self) -> Vec<f64> {
        let steps = (self.max_tilt_deg / 10.0 + 1e-9).floor() as usize;
        (1..=steps).flat_map(|k| [k as f64 * 10.0, -(k as f64) * 10.0]).map(f64::to_radians).collect()
    }

    /// The searched closing directions in radians: `k * angle_step` for every k with the angle in [0, pi).
    pub fn angles(&self) -> Vec<f64> {
        let step = self.angle_step_deg;
        // The small tolerance keeps 180 itself out when the step divides 180 exactly.
        let count = ((180.0 / step) - 1e-9).ceil().max(1.0) as usize;
        (0..count).map(|k| (k as f64 * step).to_radians()).collect()
    }

    /// The opening to use for an object `object_width` wide: the smallest supported width
    /// >= `object_width + clearance`, or `None` when the hand cannot open that far.
    ///
    /// A binary search in the sorted widths: pairing is done once, snapping is a lookup, so the cost
    /// of the search does not depend (beyond a logarithm) on how many widths the hand supports.
    pub fn snap_opening(&self, object_width: f64) -> Option<f64> {
        let needed = object_width + self.clearance;
        if needed > self.hand.max_opening {
            return None;
        }
        if self.hand.opening_widths.is_empty() {
            return Some(needed.max(self.hand.min_opening));
        }
        let i = self.hand.opening_widths.partition_point(|&w| w < needed);
        self.hand.opening_widths.get(i).copied()
    }

    fn key(name: &str) -> String {
        format!("{}.{name}", Self::TABLE)
    }
}

/// Names of the numeric fields reachable by [`Tunable::get`] / [`Tunable::set`].
impl TwoFingerParams {
    fn field(&mut self, name: &str) -> Option<&mut f64> {
        Some(match name {
            "angle_step_deg" => &mut self.angle_step_deg,
            "edge_threshold" => &mut self.edge_threshold,
            "edge_settle" => &mut self.edge_settle,
            "max_hole" => &mut self.max_hole,
            "insertion_depth" => &mut self.insertion_depth,
            "extra_insertion_depth" => &mut self.extra_insertion_depth,
            "tip_clearance" => &mut self.tip_clearance,
            "clearance" => &mut self.clearance,
            "max_object_width" => &mut self.max_object_width,
            "min_convex_height" => &mut self.min_convex_height,
            "min_insertion_ratio" => &mut self.min_insertion_ratio,
            "merge_radius" => &mut self.merge_radius,
            "merge_angle_deg" => &mut self.merge_angle_deg,
            "weight_proximity" => &mut self.weight_proximity,
            "weight_height" => &mut self.weight_height,
            "weight_linearity" => &mut self.weight_linearity,
            "weight_exposure" => &mut self.weight_exposure,
            "weight_centrality" => &mut self.weight_centrality,
            "weight_levelness" => &mut self.weight_levelness,
            "max_contact_angle_deg" => &mut self.max_contact_angle_deg,
            "linearity_tolerance" => &mut self.linearity_tolerance,
            "working_resolution" => &mut self.working_resolution,
            "min_separation" => &mut self.min_separation,
            "max_tilt_deg" => &mut self.max_tilt_deg,
            // The hand's scalars, as `hand.finger_width` or plainly `finger_width`.
            other => return self.hand.field(other.strip_prefix("hand.").unwrap_or(other)),
        })
    }

    fn unknown(name: &str) -> Error {
        if name.ends_with("opening_widths") {
            Error::param(Self::key(name), "is a list and cannot be read or set as one number")
        } else {
            Error::param(Self::key(name), "unknown parameter")
        }
    }
}

impl Tunable for TwoFingerParams {
    const TABLE: &'static str = "two_finger";

    fn search_space() -> Vec<ParamSpec> {
        vec![
            ParamSpec::float("angle_step_deg", 5.0, 45.0, "deg", "step between searched closing directions"),
            ParamSpec::log_float(
                "edge_threshold",
                0.001,
                0.02,
                "m",
                "depth jump between neighbouring samples for an edge",
            ),
            ParamSpec::float("edge_settle", 0.001, 0.012, "m", "search distance for an edge's top and bottom"),
            ParamSpec::float("max_hole", 0.0, 0.02, "m", "longest hole an edge may bridge"),
            ParamSpec::float("insertion_depth", 0.005, 0.04, "m", "finger-tip depth below the edge top"),
            ParamSpec::float(
                "extra_insertion_depth",
                0.0,
                0.04,
                "m",
                "how much deeper the tips may go where the fingers are free",
            ),
            ParamSpec::float("tip_clearance", 0.001, 0.015, "m", "gap kept above the nearest reading under a tip"),
            ParamSpec::log_float("max_object_width", 0.008, 0.1, "m", "widest object a grasp may close on"),
            ParamSpec::float("min_convex_height", 0.002, 0.03, "m", "minimum convex-portion height"),
            ParamSpec::float("min_insertion_ratio", 0.0, 0.6, "", "least tip depth below the top, in object widths"),
            ParamSpec::float("merge_radius", 0.002, 0.03, "m", "distance below which grasps merge"),
            ParamSpec::float("merge_angle_deg", 5.0, 45.0, "deg", "angle below which nearby grasps merge"),
            ParamSpec::float("weight_proximity", 0.0, 4.0, "", "score weight of nearness to the camera"),
            ParamSpec::float("weight_height", 0.0, 4.0, "", "score weight of convex-portion height"),
            ParamSpec::float("weight_linearity", 0.0, 4.0, "", "score weight of contact-edge linearity"),
            ParamSpec::float("weight_exposure", 0.0, 4.0, "", "score weight of the gripped surface's exposure"),
            ParamSpec::float("weight_centrality", 0.0, 4.0, "", "score weight of nearness to the surface's middle"),
            ParamSpec::float("weight_levelness", 0.0, 4.0, "", "score weight of a level top across the fingers"),
            ParamSpec::float("max_contact_angle_deg", 5.0, 90.0, "deg", "most oblique contact edge a finger takes"),
            ParamSpec::log_float("linearity_tolerance", 0.0005, 0.01, "m", "edge residual halving straightness"),
            ParamSpec::float("working_resolution", 0.001, 0.004, "m", "size of one working-grid sample"),
        ]
    }

    fn get(&self, name: &str) -> Result<ParamValue> {
        if name == "max_candidates" {
            return Ok(ParamValue::Num(self.max_candidates as f64));
        }
        let mut copy = self.clone();
        copy.field(name).map(|v| ParamValue::Num(*v)).ok_or_else(|| Self::unknown(name))
    }

    fn set(&mut self, name: &str, value: ParamValue) -> Result<()> {
        let x = value.num(&Self::key(name))?;
        if name == "max_candidates" {
            if !(x.is_finite() && x >= 0.0) {
                return Err(Error::param(Self::key(name), format!("must be a non-negative integer, got {x}")));
            }
            self.max_candidates = x.round() as usize;
            return Ok(());
        }
        let slot = self.field(name).ok_or_else(|| Self::unknown(name))?;
        *slot = x;
        Ok(())
    }

    fn validate(&self) -> Result<()> {
        let t = Self::TABLE;
        check_range(t, "angle_step_deg", self.angle_step_deg, 0.5, 90.0)?;
        check_range(t, "edge_threshold", self.edge_threshold, 1e-4, 0.5)?;
        check_range(t, "edge_settle", self.edge_settle, 0.0, 0.1)?;
        check_range(t, "max_hole", self.max_hole, 0.0, 0.1)?;
        self.hand.validate(t)?;
        check_range(t, "insertion_depth", self.insertion_depth, 1e-4, 0.2)?;
        check_range(t, "extra_insertion_depth", self.extra_insertion_depth, 0.0, 0.2)?;
        check_range(t, "tip_clearance", self.tip_clearance, 0.0, 0.1)?;
        check_range(t, "clearance", self.clearance, 0.0, 0.1)?;
        check_range(t, "max_object_width", self.max_object_width, 1e-3, 1.0)?;
        check_range(t, "min_convex_height", self.min_convex_height, 0.0, 0.5)?;
        check_range(t, "min_insertion_ratio", self.min_insertion_ratio, 0.0, 5.0)?;
        check_range(t, "merge_radius", self.merge_radius, 0.0, 0.5)?;
        check_range(t, "merge_angle_deg", self.merge_angle_deg, 0.0, 90.0)?;
        check_range(t, "weight_proximity", self.weight_proximity, 0.0, 100.0)?;
        check_range(t, "weight_height", self.weight_height, 0.0, 100.0)?;
        check_range(t, "weight_linearity", self.weight_linearity, 0.0, 100.0)?;
        check_range(t, "weight_exposure", self.weight_exposure, 0.0, 100.0)?;
        check_range(t, "weight_centrality", self.weight_centrality, 0.0, 100.0)?;
        check_range(t, "weight_levelness", self.weight_levelness, 0.0, 100.0)?;
        let weights = self.weight_proximity
            + self.weight_height
            + self.weight_linearity
            + self.weight_exposure
            + self.weight_centrality
            + self.weight_levelness;
        if weights <= 0.0 {
            return Err(Error::param(Self::key("weight_proximity"), "the six score weights must not all be zero"));
        }
        check_range(t, "max_contact_angle_deg", self.max_contact_angle_deg, 0.0, 90.0)?;
        check_range(t, "linearity_tolerance", self.linearity_tolerance, 1e-5, 0.1)?;
        check_range(t, "working_resolution", self.working_resolution, 0.0, 0.05)?;
        check_range(t, "min_separation", self.min_separation, 0.0, 1.0)?;
        check_range(t, "max_tilt_deg", self.max_tilt_deg, 0.0, 60.0)?;
        check_range(t, "max_candidates", self.max_candidates as f64, 1.0, 1e7)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::TwoFingerHand;

    #[test]
    fn defaults_are_valid_and_every_searchable_name_round_trips() {
        let mut p = TwoFingerParams::default();
        p.validate().unwrap();
        for spec in TwoFingerParams::search_space() {
            let v = p.get(spec.name).unwrap();
            p.set(spec.name, v.clone()).unwrap();
            assert_eq!(p.get(spec.name).unwrap(), v, "{}", spec.name);
            if let crate::params::ParamKind::Float { low, high, .. } = spec.kind {
                let ParamValue::Num(x) = v else { panic!() };
                assert!(low <= x && x <= high, "default of {} outside its search range", spec.name);
            }
        }
        assert!(p.get("nope").is_err());
    }

    #[test]
    fn default_angles_are_twelve_steps_of_fifteen_degrees() {
        let a = TwoFingerParams::default().angles();
        assert_eq!(a.len(), 12);
        assert!((a[11] - 165f64.to_radians()).abs() < 1e-12);
        let p = TwoFingerParams { angle_step_deg: 40.0, ..Default::default() };
        assert_eq!(p.angles().len(), 5); // 0, 40, 80, 120, 160
    }

    #[test]
    fn opening_snaps_up_to_the_next_supported_width() {
        let p = TwoFingerParams::default();
        assert_eq!(p.snap_opening(0.025), Some(0.03)); // 0.025 + 0.004 clearance -> 0.03
        assert_eq!(p.snap_opening(0.03), Some(0.04));
        assert_eq!(p.snap_opening(0.078), Some(0.085)); // the full stroke
        assert_eq!(p.snap_opening(0.082), None); // needs 0.086 > the stroke
        let continuous = TwoFingerParams {
            hand: TwoFingerHand { opening_widths: vec![], ..TwoFingerHand::default() },
            ..Default::default()
        };
        assert!((continuous.snap_opening(0.03).unwrap() - 0.034).abs() < 1e-12);
        assert_eq!(continuous.snap_opening(0.082), None);
    }
}
