//! Grasps found in the gravity-aligned view, mapped back to the original camera and the world.

use super::view::{AlignedView, NO_SOURCE};
use crate::depth::Intrinsics;
use crate::grasp::{SuctionGrasp, TwoFingerGrasp};

/// The pixel of camera-frame point `p` in the original image (`None` behind the camera).
fn project(k: &Intrinsics, p: [f64; 3]) -> Option<[f64; 2]> {
    (p[2] > 0.0).then(|| k.project(p))
}

/// The image-plane direction (radians from +u toward +v, in [0, pi)) of the camera-frame
/// direction `d` at the point `p`: the direction in which `p + t d` moves across the image.
pub fn image_angle(k: &Intrinsics, p: [f64; 3], d: [f64; 3]) -> f64 {
    // The derivative of the projection: d(u)/dt = fx (dx z - x dz) / z^2, likewise v.
    let z = p[2];
    let du = k.fx * (d[0] * z - p[0] * d[2]);
    let dv = k.fy * (d[1] * z - p[1] * d[2]);
    let a = if du.abs() + dv.abs() > 1e-12 { dv.atan2(du) } else { 0.0 };
    a.rem_euclid(std::f64::consts::PI) % std::f64::consts::PI
}

/// A unit vector (or the input when it has no length).
fn unit(d: [f64; 3]) -> [f64; 3] {
    let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
    if n > 0.0 {
        d.map(|x| x / n)
    } else {
        d
    }
}

/// The two-finger grasp `g` found in `view`, in the original camera (`u, v, position, angle,
/// approach, closing, z_top`) and the world (`position_world, approach_world, closing_world`).
/// `None` when its position lies behind the original camera (it cannot be drawn or reported
/// there: no measured point is).
pub fn two_finger_back(view: &AlignedView, k: &Intrinsics, g: &TwoFingerGrasp) -> Option<TwoFingerGrasp> {
    let vk = &view.intrinsics;
    let approach_w = unit(view.virtual_to_world_vector(g.approach_dir()));
    let closing_w = unit(view.virtual_to_world_vector(g.closing_dir(vk.fx, vk.fy)));
    let position_w = view.virtual_to_world_point(g.position);
    let position = view.world_to_camera_point(position_w);
    let [u, v] = project(k, position)?;
    // The top of the gripped portion lies up the approach line from the tips.
    let rise = g.z_top - g.position[2];
    let top_w = std::array::from_fn(|i| position_w[i] + rise * approach_w[i]);
    let closing = view.world_to_camera_vector(closing_w);
    Some(TwoFingerGrasp {
        u,
        v,
        position,
        angle: image_angle(k, position, closing),
        z_top: view.world_to_camera_point(top_w)[2],
        approach: Some(view.world_to_camera_vector(approach_w)),
        closing: Some(closing),
        position_world: Some(position_w),
        approach_world: Some(approach_w),
        closing_world: Some(closing_w),
        ..g.clone()
    })
}

/// The suction grasp `g` found in `view`, in the original camera (`u, v, position, approach,
/// approach_angle`: now to the original optical axis) and the world (`position_world,
/// approach_world`). `None` when its position lies behind the original camera.
pub fn suction_back(view: &AlignedView, k: &Intrinsics, g: &SuctionGrasp) -> Option<SuctionGrasp> {
    let approach_w = unit(view.virtual_to_world_vector(g.approach));
    let position_w = view.virtual_to_world_point(g.position);
    let position = view.world_to_camera_point(position_w);
    let [u, v] = project(k, position)?;
    let approach = view.world_to_camera_vector(approach_w);
    Some(SuctionGrasp {
        u,
        v,
        position,
        approach,
        approach_angle: approach[2].clamp(-1.0, 1.0).acos(),
        position_world: Some(position_w),
        approach_world: Some(approach_w),
        ..g.clone()
    })
}

/// Suction region labels per virtual pixel carried to the original pixels that the virtual ones
/// show (`width x height` of the original; 0 where no virtual pixel shows an original one).
pub fn regions_back(view: &AlignedView, regions: &[u32], width: usize, height: usize) -> Vec<u32> {
    let mut out = vec![0u32; width * height];
    for (&s, &r) in view.source.iter().zip(regions) {
        if s != NO_SOURCE && r != 0 {
            out[s as usize] = r;
        }
    }
    out
}
