//! The workspace a real cell knows: its bin, not its objects.
//!
//! A pixel is an object candidate when its measured point (deprojected through the camera pose) lies
//! more than `floor_margin` above the bin floor and at least `wall_margin` inside the inner walls.
//! This uses only the bin geometry and the camera, never the truth instance ids, so the estimators
//! see exactly what they would see on a robot: the floor and the walls are never offered as objects,
//! but sensor noise is (a floor pixel reading a few mm too near, a hole next to an object).
//!
//! Objects thinner than `floor_margin` that lie directly on the floor (a 1 mm flat cable) are not in
//! the workspace: a depth sensor with millimetre noise cannot tell them from the floor either.

use parry3d::math::Vector;

use crate::depth::{DepthMap, Mask};
use crate::sim::{BinSpec, Camera};

/// The object mask of `depth` seen by `camera` above the bin `bin` (world frame: z up, floor top at 0,
/// bin centred on the origin). Pixels without a reading are never objects.
pub fn bin_workspace(depth: &DepthMap, camera: &Camera, bin: &BinSpec, floor_margin: f64, wall_margin: f64) -> Mask {
    let k = camera.intrinsics;
    let (w, h) = (depth.width(), depth.height());
    let half_x = bin.inner_size[0] as f64 / 2.0 - wall_margin;
    let half_y = bin.inner_size[1] as f64 / 2.0 - wall_margin;
    let mut mask = Mask::filled(w, h, false);
    for v in 0..h {
        for u in 0..w {
            let z = depth.at(u, v);
            if !z.is_finite() || z <= 0.0 {
                continue;
            }
            let [x, y, zc] = k.deproject(u as f64, v as f64, z as f64);
            let p = camera.camera_to_world(Vector::new(x as f32, y as f32, zc as f32));
            let inside = (p.x as f64).abs() < half_x && (p.y as f64).abs() < half_y;
            if inside && p.z as f64 > floor_margin {
                mask.set(u, v, true);
            }
        }
    }
    mask
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::Intrinsics;
    use crate::sim::{render, Scene};

    #[test]
    fn floor_and_walls_are_excluded_and_a_box_inside_is_kept() {
        let bin = BinSpec {
            inner_size: [0.2, 0.16],
            intrinsics: Intrinsics::new(160, 120, 150.0, 150.0, 79.5, 59.5).unwrap(),
            ..BinSpec::default()
        };
        let camera = bin.camera();
        let mut scene = bin.environment_scene();
        scene.bodies.extend(Scene::new().with_box_on_floor(1, [0.03, 0.0], [0.04, 0.04, 0.02], 0.0).bodies);
        let r = render(&scene, &camera);
        let mask = bin_workspace(&r.depth, &camera, &bin, 0.003, 0.003);
        for (i, &m) in mask.data().iter().enumerate() {
            assert_eq!(m, r.instance[i] == 1, "pixel {i}: mask {m}, instance {}", r.instance[i]);
        }
    }
}
