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
//! 5. **Random dropouts** with `random_dropout_prob` (specular glints, decoding failures).
//! 6. **Noise**: Gaussian with standard deviation `noise_std_at_1m * z^2` (triangulation error grows
//!    with the square of the distance).
//! 7. **Quantisation** to multiples of `quantisation` metres, as a uint16 depth image stores them.
//!
//! The random draws come from a ChaCha8 stream per image row seeded from `(seed, row)`, so a frame
//! is identical for the same seed whatever the number of threads.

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
            max_incidence_deg: 75.0,
            steep_dropout_prob: 0.9,
            baseline: [0.10, 0.0, 0.0],
            edge_jump: 0.01,
            edge_dropout_prob: 0.3,
            random_dropout_prob: 0.001,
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
                if r_rand < self.random_dropout_prob {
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
