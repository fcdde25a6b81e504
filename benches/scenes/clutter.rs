//! The cluttered bench scene shared by `benches/suction.rs` and `examples/detect_batch_bench.rs`
//! (included by `#[path]`): both measure on the same frames.

use grasptune::sim::Scene;
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// 15 boxes and plates scattered over a 0.5 x 0.35 m area, some tilted up to 25 degrees.
pub(crate) fn cluttered_scene(seed: u64) -> Scene {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut scene = Scene::new().with_floor();
    for id in 1..=15u32 {
        let plate = rng.random_bool(0.4);
        let sx = rng.random_range(0.04..0.14f32);
        let sy = rng.random_range(0.03..0.10f32);
        let sz = if plate { rng.random_range(0.005..0.015f32) } else { rng.random_range(0.02..0.08f32) };
        let x = rng.random_range(-0.25..0.25f32);
        let y = rng.random_range(-0.17..0.17f32);
        let z = rng.random_range(0.0..0.06f32) + sz / 2.0;
        let yaw = rng.random_range(0.0..std::f32::consts::PI);
        let tilt_x = rng.random_range(-25f32..25.0).to_radians() * rng.random_range(0.0..1.0f32).round();
        let tilt_y = rng.random_range(-15f32..15.0).to_radians();
        let rotation =
            Rotation::from_rotation_z(yaw) * Rotation::from_rotation_x(tilt_x) * Rotation::from_rotation_y(tilt_y);
        let pose = Pose::from_parts(Vector::new(x, y, z), rotation);
        scene = scene.with(id, SharedShape::cuboid(sx / 2.0, sy / 2.0, sz / 2.0), pose);
    }
    scene
}
