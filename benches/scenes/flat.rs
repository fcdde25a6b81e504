//! Bench frames dominated by one large flat area, shared by `benches/suction.rs` and
//! `benches/two_finger.rs` (included by `#[path]`): issue 26's slow case. Every frame is seen from
//! 0.8 m with no workspace (every pixel with a reading is an object, so the floor is one huge flat
//! region), as `detect` without `--workspace` sees it.

use grasptune::depth::{DepthMap, Intrinsics};
use grasptune::sim::{render, Camera, Scene};
use parry3d::math::{Pose, Rotation, Vector};
use parry3d::shape::SharedShape;

/// Camera height above the floor (m).
pub(crate) const FLAT_HEIGHT: f32 = 0.8;

/// The flat scenes by name: an empty floor, a 30 x 20 x 5 cm lid on the floor, two touching discs
/// (radius 6 cm, 2 cm thick) lying on the floor.
pub(crate) fn flat_scenes() -> Vec<(&'static str, Scene)> {
    let disc = |id: u32, x: f32, scene: Scene| {
        // parry's cylinder axis is its local y: turned about x, the disc lies flat.
        let pose = Pose::from_parts(Vector::new(x, 0.0, 0.01), Rotation::from_rotation_x(std::f32::consts::FRAC_PI_2));
        scene.with(id, SharedShape::cylinder(0.01, 0.06), pose)
    };
    vec![
        ("floor", Scene::new().with_floor()),
        ("lid", Scene::new().with_floor().with_box_on_floor(1, [0.02, -0.01], [0.30, 0.20, 0.05], 10.0)),
        ("discs", disc(2, 0.06, disc(1, -0.06, Scene::new().with_floor()))),
    ]
}

/// Intrinsics with the horizontal field of view of 640 px at fx = 600.
pub(crate) fn flat_intrinsics(width: usize, height: usize) -> Intrinsics {
    let f = 600.0 * width as f64 / 640.0;
    Intrinsics::new(width, height, f, f, (width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0).unwrap()
}

/// `scene` rendered looking straight down from [`FLAT_HEIGHT`] at `width x height`.
pub(crate) fn flat_frame(scene: &Scene, width: usize, height: usize) -> (DepthMap, Intrinsics) {
    let k = flat_intrinsics(width, height);
    (render(scene, &Camera::looking_down(k, FLAT_HEIGHT)).depth, k)
}
