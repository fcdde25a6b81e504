//! [`SuctionParams`]: every setting of the suction estimator, in metres and degrees, with defaults for
//! the paper's objects (flat cable, hand-soap bottle, mayonnaise packet, grooved plastic part, hinge)
//! seen by a depth camera 0.6 - 1.0 m above the bin, and the [`Tunable`] description a tuner searches.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hand::SuctionHand;
use crate::params::{check_range, ParamKind, ParamSpec, ParamValue, Tunable};

/// The metric that orders pixels (and candidates) of equal grade score (paper section 4.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TieBreak {
    /// Nearer to the flat area's centroid first.
    CentroidDistance,
    /// Lower normal variance (flatter) first.
    NormalVariance,
    /// Smaller angle between approach and camera axis first.
    ApproachAngle,
}

impl TieBreak {
    /// Every choice, as written in configs.
    pub const CHOICES: [&'static str; 3] = ["centroid_distance", "normal_variance", "approach_angle"];

    /// The config name of this choice.
    pub fn name(self) -> &'static str {
        match self {
            TieBreak::CentroidDistance => "centroid_distance",
            TieBreak::NormalVariance => "normal_variance",
            TieBreak::ApproachAngle => "approach_angle",
        }
    }

    /// Parses a config name; the error names `suction.tie_break`.
    pub fn parse(s: &str) -> Result<TieBreak> {
        match s {
            "centroid_distance" => Ok(TieBreak::CentroidDistance),
            "normal_variance" => Ok(TieBreak::NormalVariance),
            "approach_angle" => Ok(TieBreak::ApproachAngle),
            _ => Err(Error::param(
                "suction.tie_break",
                format!("unknown choice `{s}`, expected one of {:?}", TieBreak::CHOICES),
            )),
        }
    }
}

/// Parameters of [`crate::suction::detect`]. Lengths in metres, angles in degrees.
///
/// Every field has a default (`#[serde(default)]`), so a config may set only a few keys; unknown keys
/// are refused. Call [`Tunable::validate`] before use ([`crate::suction::detect`] does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuctionParams {
    /// The suction tool this config plans for (table `[suction.hand]`): cup, bellows, vacuum, shaft.
    /// The judge simulates the same hand; it is hardware, never tuned.
    pub hand: SuctionHand,
    /// Side of a working pixel (m): the depth map is block-averaged (NaN-aware) by an integer factor
    /// chosen so that a pixel spans about this much at the objects' median depth. 0 = keep the input
    /// resolution. Default 0.002 (2 mm: finer than any feature a 20 mm cup can feel).
    pub working_resolution: f64,
    /// Side of the square window over which a plane is fitted for each pixel's normal (m). Default 0.010.
    pub normal_window: f64,
    /// Side of the square window over which the normal variance is taken (m). Default 0.010.
    pub variance_window: f64,
    /// A pixel is flat when its normal variance `1 - |mean n|^2` is below this. Default 0.004
    /// (about 3.6 degrees RMS spread of the normals).
    pub variance_threshold: f64,
    /// A stricter flatness threshold (see [`crate::suction`]): the regions segmented at this variance
    /// rank first; those of the regular `variance_threshold` follow where they hold none of their
    /// candidates. On a hinge opened almost flat, the two leaves and the seam between them are one
    /// region at the regular level, and the centroid grade puts the cup on the seam (where it leaks);
    /// in noisy frames the seam is not flat at the strict level and each leaf is its own region
    /// (README, "Two flatness levels"). A strict region must span one variance window: smaller ones
    /// are specks of low noise, and the regular level's region stands for their face. 0 (or any
    /// value at or above `variance_threshold`) = one level only. Default 0.002.
    pub strict_variance_threshold: f64,
    /// Watershed core distance (m): flat pixels farther than this from any non-flat pixel seed the
    /// regions that are grown back; narrower necks split. Default 0.006.
    pub erosion_depth: f64,
    /// Enclosed islands of non-flat pixels up to this area (m^2), a sensor dropout or a speck of noise
    /// inside a face, count as flat for the watershed, so that they do not cut one face into several
    /// regions (the regions still hold flat pixels only). Default 0.0005 (a 25 mm disc: the sensor's
    /// holes with the ring of disturbed normals around them). 0 = the paper's plain watershed.
    pub hole_fill_area: f64,
    /// How far (m) a measured point inside the cup's footprint may lie off the cup's plane (above it:
    /// would lift the cup; below it: a groove that leaks). Default 0.0015.
    pub seal_tolerance: f64,
    /// Fraction of the points under the cup (or in the tool body) that may break the seal or
    /// collision rules: what sensor noise puts beyond `seal_tolerance` on a truly flat face. A groove
    /// 3 mm wide under a 20 mm cup is about a fifth of the footprint. Default 0.08; 0 = every point.
    pub seal_outlier_fraction: f64,
    /// Grade A when the distance to the region's centroid is at most this (m). Default 0.010.
    pub centroid_distance_a: f64,
    /// Grade C when the distance to the region's centroid exceeds this (m). Default 0.030.
    pub centroid_distance_c: f64,
    /// Grade A when the normal variance is at most this. Default 0.0005.
    pub variance_a: f64,
    /// Grade C when the normal variance exceeds this. Default 0.002.
    pub variance_c: f64,
    /// Grade A when the approach is within this angle of the camera axis (degrees). Default 10.
    pub approach_angle_a_deg: f64,
    /// Grade C when the approach is farther than this from the camera axis (degrees). Default 30.
    pub approach_angle_c_deg: f64,
    /// Grade A when the point lies at most this far behind the top of the pile (the nearest flat point
    /// of the frame) along the camera axis (m). Default 0.015.
    pub depth_below_top_a: f64,
    /// Grade C when the point lies farther than this behind the top of the pile (m). Default 0.04: an
    /// object that deep in a pile is usually held down by the ones above it.
    pub depth_below_top_c: f64,
    /// Grade A when the pixel lies at least this far inside its flat area (m; distance to the nearest
    /// non-flat pixel, dropout holes filled). Default 0.012: the whole 20 mm cup on flat surface.
    pub edge_distance_a: f64,
    /// Grade C when the pixel lies less than this far inside its flat area (m). Default 0.006: the
    /// rim would reach over the edge, where a rounded border or a fold breaks the seal.
    pub edge_distance_c: f64,
    /// Grade A when the pixel's flat region covers at least this area (m^2). Default 0.003 (a 55 mm
    /// square). A large flat region is an object lying face up with most of that face in view: the
    /// cup sits well inside the face, the object is seldom under others, and the region's centroid
    /// lies near the object's middle. In simulated soap-bottle piles, candidates on regions below
    /// 1000 mm^2 succeeded 43 % of the time, on regions above 3000 mm^2 90 % (the small ones are
    /// bottles on their side, partly covered, or a fragment of a face near one end).
    pub region_area_a: f64,
    /// Grade C when the pixel's flat region covers less than this area (m^2). Default 0.001 (a 32 mm
    /// square). A hinge leaf (35-50 x 20-30 mm) grades C or B, never A.
    pub region_area_c: f64,
    /// Pixels whose approach is farther than this from the camera axis are never tried (degrees):
    /// what the arm can reach. Default 45.
    pub max_approach_angle_deg: f64,
    /// Metric that orders pixels of equal score. Default `centroid_distance`.
    pub tie_break: TieBreak,
    /// At most this many poses are checked for interference per region (best first). Default 200.
    pub max_trials: usize,
    /// Least distance (metres, 3-D between cup centres) between two returned grasps: of two closer
    /// ones (two flat regions of one face, split by a crease or found at both flatness levels) only
    /// the better is kept, so a cell's fallback after a failed pick lies elsewhere. Default 0.010,
    /// one radius of the default cup; 0 = keep every region's grasp. Not tuned.
    pub min_separation: f64,
    /// The noise floor of the flatness threshold and the seal tolerance: `variance_threshold` is
    /// raised, where it is lower, to the normal variance that all but this share of a
    /// plane's pixels stay under at the depth noise measured in the frame itself, and
    /// `seal_tolerance` to the distance from a plane that all but this share of its points stay
    /// within (a threshold below what noise alone gives cannot tell a flat face from a noisy one).
    /// `strict_variance_threshold` keeps its value (see `suction::detect`). Default 0.05; 0 = the
    /// paper's fixed thresholds. Not tuned: it follows the sensor, not the objects.
    pub noise_floor_share: f64,
}

impl Default for SuctionParams {
    fn default() -> Self {
        SuctionParams {
            hand: SuctionHand::default(),
            working_resolution: 0.002,
            normal_window: 0.010,
            variance_window: 0.010,
            variance_threshold: 0.004,
            strict_variance_threshold: 0.002,
            erosion_depth: 0.006,
            hole_fill_area: 0.0005,
            seal_tolerance: 0.0015,
            seal_outlier_fraction: 0.08,
            centroid_distance_a: 0.010,
            centroid_distance_c: 0.030,
            variance_a: 0.0005,
            variance_c: 0.002,
            approach_angle_a_deg: 10.0,
            approach_angle_c_deg: 30.0,
            depth_below_top_a: 0.015,
            depth_below_top_c: 0.04,
            edge_distance_a: 0.012,
            edge_distance_c: 0.006,
            region_area_a: 0.003,
            region_area_c: 0.001,
            max_approach_angle_deg: 45.0,
            tie_break: TieBreak::CentroidDistance,
            max_trials: 200,
            min_separation: 0.010,
            noise_floor_share: 0.05,
        }
    }
}

/// The searchable parameters. The A and C ranges of each metric do not overlap, so that every sample
/// of the space is valid.
const SPACE: [ParamSpec; 23] = [
    ParamSpec::float("working_resolution", 0.001, 0.004, "m", "side of a working pixel"),
    ParamSpec::float("normal_window", 0.004, 0.03, "m", "plane-fit window side"),
    ParamSpec::float("variance_window", 0.004, 0.03, "m", "normal-variance window side"),
    ParamSpec::log_float("variance_threshold", 2e-4, 0.05, "", "flat when normal variance is below"),
    // Up to the regular default: above `variance_threshold` the strict level is skipped (one level).
    ParamSpec::float("strict_variance_threshold", 0.0, 0.004, "", "stricter flatness ranked first (0 = off)"),
    ParamSpec::float("erosion_depth", 0.001, 0.03, "m", "watershed core distance"),
    ParamSpec::float("hole_fill_area", 0.0, 0.002, "m^2", "largest enclosed hole the watershed fills"),
    ParamSpec::float("seal_tolerance", 0.0005, 0.005, "m", "cup footprint deviation allowed"),
    ParamSpec::float("seal_outlier_fraction", 0.0, 0.2, "", "fraction of footprint points that may deviate"),
    ParamSpec::float("centroid_distance_a", 0.002, 0.02, "m", "grade A distance to centroid"),
    ParamSpec::float("centroid_distance_c", 0.02, 0.08, "m", "grade C distance to centroid"),
    ParamSpec::log_float("variance_a", 1e-5, 1e-3, "", "grade A normal variance"),
    ParamSpec::log_float("variance_c", 1e-3, 0.05, "", "grade C normal variance"),
    ParamSpec::float("approach_angle_a_deg", 2.0, 15.0, "deg", "grade A approach angle"),
    ParamSpec::float("approach_angle_c_deg", 15.0, 45.0, "deg", "grade C approach angle"),
    ParamSpec::float("depth_below_top_a", 0.002, 0.03, "m", "grade A depth below the pile's top"),
    ParamSpec::float("depth_below_top_c", 0.03, 0.15, "m", "grade C depth below the pile's top"),
    ParamSpec::float("edge_distance_a", 0.006, 0.03, "m", "grade A distance inside the flat area (at least)"),
    ParamSpec::float("edge_distance_c", 0.0, 0.006, "m", "grade C distance inside the flat area (below)"),
    ParamSpec::float("region_area_a", 0.002, 0.012, "m^2", "grade A flat region area (at least)"),
    ParamSpec::float("region_area_c", 0.0, 0.002, "m^2", "grade C flat region area (below)"),
    ParamSpec::float("max_approach_angle_deg", 20.0, 70.0, "deg", "steepest approach tried"),
    ParamSpec {
        name: "tie_break",
        kind: ParamKind::Categorical { choices: Vec::new() }, // filled in search_space()
        unit: "",
        doc: "metric ordering equal scores",
    },
];

/// Generates by-name access to the float fields (one list, so `get` and `set` cannot disagree).
macro_rules! float_fields {
    ($($field:ident),* $(,)?) => {
        impl SuctionParams {
            fn float_value(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($field) => Some(self.$field),)*
                    _ => None,
                }
            }

            fn float_field(&mut self, name: &str) -> Option<&mut f64> {
                match name {
                    $(stringify!($field) => Some(&mut self.$field),)*
                    _ => None,
                }
            }
        }
    };
}

float_fields!(
    working_resolution,
    normal_window,
    variance_window,
    variance_threshold,
    strict_variance_threshold,
    erosion_depth,
    hole_fill_area,
    seal_tolerance,
    seal_outlier_fraction,
    centroid_distance_a,
    centroid_distance_c,
    variance_a,
    variance_c,
    approach_angle_a_deg,
    approach_angle_c_deg,
    depth_below_top_a,
    depth_below_top_c,
    edge_distance_a,
    edge_distance_c,
    region_area_a,
    region_area_c,
    min_separation,
    max_approach_angle_deg,
    noise_floor_share,
);

fn unknown(name: &str) -> Error {
    Error::param(format!("suction.{name}"), "no such parameter")
}

impl Tunable for SuctionParams {
    const TABLE: &'static str = "suction";

    fn search_space() -> Vec<ParamSpec> {
        SPACE
            .iter()
            .cloned()
            .map(|mut s| {
                if s.name == "tie_break" {
                    s.kind = ParamKind::Categorical { choices: TieBreak::CHOICES.to_vec() };
                }
                s
            })
            .collect()
    }

    fn get(&self, name: &str) -> Result<ParamValue> {
        match name {
            "tie_break" => Ok(ParamValue::Cat(self.tie_break.name().to_string())),
            "max_trials" => Ok(ParamValue::Num(self.max_trials as f64)),
            _ => self
                .float_value(name)
                .or_else(|| self.hand.clone().field(name.strip_prefix("hand.").unwrap_or(name)).map(|x| *x))
                .map(ParamValue::Num)
                .ok_or_else(|| unknown(name)),
        }
    }

    fn set(&mut self, name: &str, value: ParamValue) -> Result<()> {
        let key = format!("suction.{name}");
        match name {
            "tie_break" => match value {
                ParamValue::Cat(s) => self.tie_break = TieBreak::parse(&s)?,
                ParamValue::Num(x) => return Err(Error::param(key, format!("expected a choice, got {x}"))),
            },
            "max_trials" => {
                let x = value.num(&key)?;
                if !(x.is_finite() && x >= 1.0) {
                    return Err(Error::param(key, format!("must be a count >= 1, got {x}")));
                }
                self.max_trials = x.round() as usize;
            }
            _ => {
                let x = value.num(&key)?;
                let slot = match self.float_field(name) {
                    Some(slot) => slot,
                    // The hand's scalars, as `hand.cup_radius` or plainly `cup_radius`.
                    None => self.hand.field(name.strip_prefix("hand.").unwrap_or(name)).ok_or_else(|| unknown(name))?,
                };
                *slot = x;
            }
        }
        Ok(())
    }

    fn validate(&self) -> Result<()> {
        let t = Self::TABLE;
        self.hand.validate(t)?;
        let ranges: [(&str, f64, f64, f64); 24] = [
            ("working_resolution", self.working_resolution, 0.0, 0.02),
            ("normal_window", self.normal_window, 1e-4, 0.2),
            ("variance_window", self.variance_window, 1e-4, 0.2),
            ("variance_threshold", self.variance_threshold, 1e-9, 1.0),
            ("strict_variance_threshold", self.strict_variance_threshold, 0.0, 1.0),
            ("erosion_depth", self.erosion_depth, 0.0, 0.2),
            ("hole_fill_area", self.hole_fill_area, 0.0, 0.1),
            ("seal_tolerance", self.seal_tolerance, 1e-5, 0.05),
            ("seal_outlier_fraction", self.seal_outlier_fraction, 0.0, 0.5),
            ("centroid_distance_a", self.centroid_distance_a, 0.0, 1.0),
            ("centroid_distance_c", self.centroid_distance_c, 0.0, 1.0),
            ("variance_a", self.variance_a, 0.0, 1.0),
            ("variance_c", self.variance_c, 0.0, 1.0),
            ("approach_angle_a_deg", self.approach_angle_a_deg, 0.0, 90.0),
            ("approach_angle_c_deg", self.approach_angle_c_deg, 0.0, 90.0),
            ("depth_below_top_a", self.depth_below_top_a, 0.0, 1.0),
            ("depth_below_top_c", self.depth_below_top_c, 0.0, 1.0),
            ("edge_distance_a", self.edge_distance_a, 0.0, 1.0),
            ("edge_distance_c", self.edge_distance_c, 0.0, 1.0),
            ("region_area_a", self.region_area_a, 0.0, 1.0),
            ("region_area_c", self.region_area_c, 0.0, 1.0),
            ("max_approach_angle_deg", self.max_approach_angle_deg, 0.0, 89.0),
            ("min_separation", self.min_separation, 0.0, 1.0),
            ("noise_floor_share", self.noise_floor_share, 0.0, 0.5),
        ];
        for (name, value, low, high) in ranges {
            check_range(t, name, value, low, high)?;
        }
        if self.max_trials == 0 || self.max_trials > 100_000 {
            return Err(Error::param("suction.max_trials", format!("must be in [1, 100000], got {}", self.max_trials)));
        }
        // Grade A must be at least as good as grade C: smaller is better for every metric but the
        // distance inside the flat area and the region's area.
        for (a_name, a, c_name, c, smaller_is_better) in [
            ("centroid_distance_a", self.centroid_distance_a, "centroid_distance_c", self.centroid_distance_c, true),
            ("variance_a", self.variance_a, "variance_c", self.variance_c, true),
            (
                "approach_angle_a_deg",
                self.approach_angle_a_deg,
                "approach_angle_c_deg",
                self.approach_angle_c_deg,
                true,
            ),
            ("depth_below_top_a", self.depth_below_top_a, "depth_below_top_c", self.depth_below_top_c, true),
            ("edge_distance_a", self.edge_distance_a, "edge_distance_c", self.edge_distance_c, false),
            ("region_area_a", self.region_area_a, "region_area_c", self.region_area_c, false),
        ] {
            if (smaller_is_better && a > c) || (!smaller_is_better && a < c) {
                return Err(Error::param(
                    format!("suction.{a_name}"),
                    format!("grade A threshold {a} is worse than the grade C threshold suction.{c_name} = {c}"),
                ));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_valid_and_every_search_sample_bound_is_valid() {
        SuctionParams::default().validate().unwrap();
        for corner in [false, true] {
            let mut p = SuctionParams::default();
            for spec in SuctionParams::search_space() {
                let v = match spec.kind {
                    ParamKind::Float { low, high, .. } => ParamValue::Num(if corner { high } else { low }),
                    ParamKind::Int { low, high } => ParamValue::Num(if corner { high } else { low } as f64),
                    ParamKind::Categorical { choices } => ParamValue::Cat(choices[corner as usize].to_string()),
                };
                p.set(spec.name, v.clone()).unwrap();
                assert_eq!(p.get(spec.name).unwrap(), v);
            }
            p.validate().unwrap();
        }
    }

    #[test]
    fn unknown_names_and_choices_are_errors_naming_the_key() {
        let mut p = SuctionParams::default();
        assert!(p.get("nope").unwrap_err().to_string().contains("suction.nope"));
        assert!(p.set("nope", ParamValue::Num(1.0)).unwrap_err().to_string().contains("suction.nope"));
        let e = p.set("tie_break", ParamValue::Cat("height".into())).unwrap_err();
        assert!(e.to_string().contains("suction.tie_break"), "{e}");
    }
}
