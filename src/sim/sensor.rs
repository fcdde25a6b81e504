//! A structured-light depth sensor model applied on top of the clean rendering.
//!
//! Effects, in the order applied to each pixel that sees a surface:
//! 1. **Range**: readings outside `[min_range, max_range]` are lost.
//! 2. **Projector shadow**: the pattern comes from a projector offset from the camera by
//!    `baseline` (camera frame). A point the projector cannot see (a ray from the point toward the
//!    projector hits something) is not lit and gives no reading: the one-sided holes beside every
//!    tall object that real Ensenso / RealSense frames show.
//! 3. **Steep surfaces**: where the angle between the viewing ray and the surface normal exceeds
//!    `max_incidence_deg`, the pattern is too stretched to decode; dropped with `steep_dropout_prob`.
//! 4. **Depth edges**: a pixel whose 4-neighbour depth differs by more than `edge_jump` mixes two
//!    surfaces in the decoding window; dropped with `edge_dropout_prob`.
//! 5. **Holes**: round patches (radius `hole_radius_px`, `hole_density` per pixel) and single
//!    pixels (`random_dropout_prob`) where decoding fails: speckle, glints, dark spots.
//! 6. **Noise**: Gaussian with standard deviation `noise_std_at_1m * z^2` (triangulation error grows
//!    with the square of the distance).
//! 7. **Quantisation** to multiples of `quantisation` metres, as a uint16 depth image stores them.
//!
//! The random draws come from a ChaCha8 stream per image row seeded from `(seed, row)`, and the
//! hole centres from a hash of `(seed, pixel)`, so a frame is identical for the same seed whatever
//! the number of threads.
//!
//! **Calibration of the dropouts** against the real SR300 frames in `data/arc-robot-vision`
//! (three frames, each with its empty-tote background). They lose 24-38 % of their pixels, but most
//! of that is out of range: where the empty tote's frame reads nothing either (beyond the tote, far
//! or dark surfaces; 25-35 % of each image, 48-94 % missing there), which has no counterpart in the
//! simulated bin. Comparable are the pixels where the background reads (the tote floor and walls,
//! with the objects on them) and, in simulation, the bin's area (walls included):
//!
//! | invalid pixels (%) | real: suction / jaw 0 / jaw 1 | before (75 deg, no holes) | now |
//! |---|---|---|---|
//! | where comparable | 12.2 / 8.9 / 3.9 | 16-23 | 6.5-14 |
//! | on and within 5 px of objects | 12.0 / 14.2 / 16.4 | 6.5-16 | 8.7-17 |
//! | bare floor and walls (> 5 px from objects) | 12.4 / 8.1 / 2.8 | 18-32 | 5.7-8.6 |
//! | ... in holes of 1-4 px (near objects) | 0.1 / 0.8 / 0.8 | 0.8-2.3 | 0.4-1.0 |
//! | ... in holes of 5-50 px (near objects) | 1.0 / 4.1 / 3.9 | 0.7-3.1 | 2.1-6.1 |
//! | ... in holes of 51-500 px (near objects) | 2.9 / 7.5 / 11.8 | 1.8-5.9 | 4.5-7.5 |
//!
//! (simulated: 20 nuggets, bananas, soap bottles, mayonnaise packets and hinges, pile and sensor
//! seed 7). The real holes are connected patches of 5-500 pixels and 2-5 px wide bands along object
//! outlines, not isolated pixels; the tote's walls read. So: holes of radius 1.5-6 px at a density of
//! 0.001 per pixel, edge pixels lost with probability 0.8 (a contiguous band, not a speckled line),
//! isolated dropouts down from 0.1 % to 0.03 %, and surfaces lost beyond 82 degrees of incidence
//! (at 75 the bin's vertical walls, seen at 73-80 degrees, were a speckled band covering a fifth of
//! the bin). Large patches where a whole object does not read (dark or shiny material, up to 10 %
//! of the tote in the suction frame) are not modelled.

use parry3d::math::Vector;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::render::{pixel_direction, RayCaster, Rendering, NOTHING};
use super::scene::{Camera, Scene};
use crate::depth::DepthMap;
use crate::error::{Error, Result};

/// Parameters of the sensor model (see the module documentation for what each does).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorModel {
    /// Depth noise standard deviation at 1 m (m); it scales with z^2.
    pub noise_std_at_1m: f32,
    /// Depth quantisation step (m); 0 = none.
    pub quantisation: f32,
    /// Largest angle between viewing ray and surface normal that still decodes (degrees).
    pub max_incidence_deg: f32,
    /// Probability that a pixel steeper than `max_incidence_deg` is lost.
    pub steep_dropout_prob: f32,
    /// Projector position in the camera frame (m); all zeros disables shadows.
    pub baseline: [f32; 3],
    /// Depth jump to a 4-neighbour (m) above which a pixel counts as on a depth edge.
    pub edge_jump: f32,
    /// Probability that a depth-edge pixel is lost.
    pub edge_dropout_prob: f32,
    /// Probability that any pixel is lost.
    pub random_dropout_prob: f32,
    /// Expected number of holes (small round patches where decoding fails: speckle, glints,
    /// dark spots) starting per pixel.
    pub hole_density: f32,
    /// Smallest and largest hole radius (pixels); each hole's radius is drawn uniformly between them.
    pub hole_radius_px: [f32; 2],
    /// Nearest valid reading (m).
    pub min_range: f32,
    /// Farthest valid reading (m).
    pub max_range: f32,
}

impl Default for SensorModel {
    /// A stereo structured-light sensor like the paper's Ensenso X36 at 0.8 m (1 mm noise at 1 m,
    /// millimetre output, 100 mm baseline) - in the range of the ARC RealSense frames as well.
    fn default() -> Self {
        SensorModel {
            noise_std_at_1m: 0.001,
            quantisation: 0.001,
            max_incidence_deg: 82.0,
            steep_dropout_prob: 0.9,
            baseline: [0.10, 0.0, 0.0],
            edge_jump: 0.01,
            edge_dropout_prob: 0.8,
            random_dropout_prob: 0.0003,
            hole_density: 0.001,
            hole_radius_px: [1.5, 6.0],
            min_range: 0.2,
            max_range: 3.0,
        }
    }
}

impl SensorModel {
    /// A perfect sensor: no noise, no dropouts, no quantisation (the rendering's depth as is).
    pub fn ideal() -> SensorModel {
        SensorModel {
            noise_std_at_1m: 0.0,
            quantisation: 0.0,
            max_incidence_deg: 90.0,
            steep_dropout_prob: 0.0,
            baseline: [0.0; 3],
            edge_jump: f32::INFINITY,
            edge_dropout_prob: 0.0,
            random_dropout_prob: 0.0,
            hole_density: 0.0,
            hole_radius_px: [1.0, 1.0],
            min_range: 0.0,
            max_range: f32::INFINITY,
        }
    }

    /// Checks every field's range; the error names the field.
    pub fn validate(&self) -> Result<()> {
        let nonneg = [
            ("sensor.noise_std_at_1m", self.noise_std_at_1m),
            ("sensor.quantisation", self.quantisation),
            ("sensor.edge_jump", self.edge_jump),
            ("sensor.min_range", self.min_range),
            ("sensor.max_range", self.max_range),
        ];
        for (name, v) in nonneg {
            if v.is_nan() || v < 0.0 {
                return Err(Error::param(name, format!("must be non-negative, got {v}")));
            }
        }
        if !(0.0..=90.0).contains(&self.max_incidence_deg) {
            return Err(Error::param("sensor.max_incidence_deg", "must be in [0, 90] degrees"));
        }
        for (name, p) in [
            ("sensor.steep_dropout_prob", self.steep_dropout_prob),
            ("sensor.edge_dropout_prob", self.edge_dropout_prob),
            ("sensor.random_dropout_prob", self.random_dropout_prob),
        ] {
            if !(0.0..=1.0).contains(&p) {
                return Err(Error::param(name, format!("must be a probability in [0, 1], got {p}")));
            }
        }
        if !(0.0..=0.01).contains(&self.hole_density) {
            return Err(Error::param(
                "sensor.hole_density",
                format!("must be in [0, 0.01] per pixel, got {}", self.hole_density),
            ));
        }
        let [r0, r1] = self.hole_radius_px;
        if !(r0.is_finite() && r1.is_finite() && r0 >= 0.0 && r0 <= r1 && r1 <= 50.0) {
            return Err(Error::param(
                "sensor.hole_radius_px",
                format!("must be [min, max] with 0 <= min <= max <= 50, got {:?}", self.hole_radius_px),
            ));
        }
        if self.baseline.iter().any(|v| !v.is_finite()) {
            return Err(Error::param("sensor.baseline", "must be finite"));
        }
        if self.min_range > self.max_range {
            return Err(Error::param("sensor.min_range", "must not exceed max_range"));
        }
        Ok(())
    }

    /// The sensor's depth map of `scene`, given its clean rendering `truth` through `camera`.
    pub fn apply(&self, scene: &Scene, camera: &Camera, truth: &Rendering, seed: u64) -> DepthMap {
        let k = camera.intrinsics;
        let (w, h) = (k.width, k.height);
        let clean = truth.depth.data();
        let caster = RayCaster::new(scene);
        let projector = camera.camera_to_world(Vector::from(self.baseline));
        let shadows = self.baseline.iter().any(|v| *v != 0.0);
        // Shadow rays run from a surface point to the projector: bin the pieces by where a view
        // from the projector (the camera's orientation and intrinsics) sees them.
        let culling = shadows.then(|| caster.view_culling(projector, camera.pose.rotation, k, 8));
        let cos_limit = self.max_incidence_deg.to_radians().cos();
        let rot = camera.pose.rotation;
        let origin = camera.pose.translation;

        let holes = self.holes(w, h, seed);
        let mut out = vec![f32::NAN; w * h];
        out.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            let mut rng = ChaCha8Rng::seed_from_u64(row_seed(seed, v));
            for (u, out_z) in row.iter_mut().enumerate() {
                let i = v * w + u;
                let z = clean[i];
                // Draw the same number of numbers per pixel whatever happens, so that one
                // pixel's fate does not shift the random stream of the rest of the row.
                let (r_steep, r_edge, r_rand): (f32, f32, f32) = (rng.random(), rng.random(), rng.random());
                let noise: f32 = StandardNormal.sample(&mut rng);
                if truth.instance[i] == NOTHING || !z.is_finite() || z < self.min_range || z > self.max_range {
                    continue;
                }
                let dir = pixel_direction(camera, u, v);
                let n = Vector::from(truth.normal[i]);
                let cos_incidence = n.dot(-dir.normalize()).abs();
                if cos_incidence < cos_limit && r_steep < self.steep_dropout_prob {
                    continue;
                }
                if r_edge < self.edge_dropout_prob && self.on_depth_edge(clean, w, h, u, v) {
                    continue;
                }
                if r_rand < self.random_dropout_prob || holes[i] {
                    continue;
                }
                if let Some(culling) = &culling {
                    let p = origin + rot * (dir * z);
                    let start = p + rot * n * 1e-4;
                    if caster.blocked_towards(culling, start) {
                        continue;
                    }
                }
                let mut zn = z + noise * self.noise_std_at_1m * z * z;
                if self.quantisation > 0.0 {
                    zn = (zn / self.quantisation).round() * self.quantisation;
                }
                *out_z = zn;
            }
        });
        DepthMap::new(w, h, out).expect("sensor output has the rendering's size")
    }

    /// The pixels inside holes: hole centres are drawn per pixel from a hash of `(seed, u, v)`
    /// (not from the row streams, so that a hole can reach into the rows around it), then each
    /// disc is painted.
    fn holes(&self, w: usize, h: usize, seed: u64) -> Vec<bool> {
        let mut mask = vec![false; w * h];
        if self.hole_density <= 0.0 {
            return mask;
        }
        let [r0, r1] = self.hole_radius_px;
        let unit = |x: u64| (x >> 40) as f32 / (1u64 << 24) as f32;
        for v in 0..h {
            for u in 0..w {
                let x = row_seed(seed ^ 0x05EE_D0F4_01E5, v * w + u);
                if unit(x) >= self.hole_density {
                    continue;
                }
                let r = r0 + (r1 - r0) * unit(row_seed(x, 1));
                let reach = r.floor() as i64;
                for dv in -reach..=reach {
                    for du in -reach..=reach {
                        let (uu, vv) = (u as i64 + du, v as i64 + dv);
                        if (du * du + dv * dv) as f32 <= r * r
                            && uu >= 0
                            && vv >= 0
                            && (uu as usize) < w
                            && (vv as usize) < h
                        {
                            mask[vv as usize * w + uu as usize] = true;
                        }
                    }
                }
            }
        }
        mask
    }

    fn on_depth_edge(&self, clean: &[f32], w: usize, h: usize, u: usize, v: usize) -> bool {
        let z = clean[v * w + u];
        let jump = |uu: usize, vv: usize| {
            let zz = clean[vv * w + uu];
            !zz.is_finite() || (zz - z).abs() > self.edge_jump
        };
        (u > 0 && jump(u - 1, v))
            || (u + 1 < w && jump(u + 1, v))
            || (v > 0 && jump(u, v - 1))
            || (v + 1 < h && jump(u, v + 1))
    }
}

/// A well-mixed seed for row `v` of a frame with `seed` (splitmix64 finaliser).
fn row_seed(seed: u64, v: usize) -> u64 {
    let mut x = seed ^ (v as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}
