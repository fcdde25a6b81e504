//! Ray-cast rendering of a [`Scene`] through a pinhole [`Camera`] (parry3d does the ray casting).
//!
//! The result is the clean ground truth: metric depth along the camera z axis, the instance id seen at
//! each pixel and the true surface normal there. The sensor model (noise, dropouts, quantisation) is
//! applied on top by the simulator, never here.

use parry3d::bounding_volume::Aabb;
use parry3d::math::Vector;
use parry3d::query::{Ray, RayCast};
use rayon::prelude::*;

use super::scene::{Camera, Scene};
use crate::depth::DepthMap;

/// What the camera sees, without sensor effects.
#[derive(Clone, Debug)]
pub struct Rendering {
    /// Depth along the camera z axis (metres); `NaN` where the ray hits nothing.
    pub depth: DepthMap,
    /// Instance id per pixel: 0 = environment, `u32::MAX` = nothing hit.
    pub instance: Vec<u32>,
    /// Unit surface normal per pixel in the camera frame, pointing toward the camera side
    /// (`[0; 3]` where nothing is hit).
    pub normal: Vec<[f32; 3]>,
}

/// Instance id of a pixel whose ray hits nothing.
pub const NOTHING: u32 = u32::MAX;

/// Renders `scene` as seen by `camera`. Rows are cast in parallel.
pub fn render(scene: &Scene, camera: &Camera) -> Rendering {
    let k = camera.intrinsics;
    let (w, h) = (k.width, k.height);
    let aabbs: Vec<Aabb> = scene.bodies.iter().map(|b| b.shape.compute_aabb(&b.pose)).collect();
    let origin = camera.pose.translation;
    let rot = camera.pose.rotation;
    let max_toi = 100.0;

    let rows: Vec<(Vec<f32>, Vec<u32>, Vec<[f32; 3]>)> = (0..h)
        .into_par_iter()
        .map(|v| {
            let mut depth = vec![f32::NAN; w];
            let mut inst = vec![NOTHING; w];
            let mut normal = vec![[0.0f32; 3]; w];
            for u in 0..w {
                // With the camera-frame direction's z = 1, the time of impact is the depth itself.
                let dir_cam = Vector::new(((u as f64 - k.cx) / k.fx) as f32, ((v as f64 - k.cy) / k.fy) as f32, 1.0);
                let ray = Ray::new(origin, rot * dir_cam);
                let mut best = max_toi;
                let mut hit = None;
                for (i, body) in scene.bodies.iter().enumerate() {
                    match aabbs[i].cast_local_ray(&ray, best, true) {
                        Some(t) if t < best => {}
                        _ => continue,
                    }
                    if let Some(inter) = body.shape.cast_ray_and_get_normal(&body.pose, &ray, best, true) {
                        if inter.time_of_impact < best && inter.time_of_impact > 0.0 {
                            best = inter.time_of_impact;
                            hit = Some((i, inter.normal));
                        }
                    }
                }
                if let Some((i, n)) = hit {
                    depth[u] = best;
                    inst[u] = scene.bodies[i].id;
                    let mut nc = rot.inverse() * n;
                    if nc.dot(dir_cam) > 0.0 {
                        nc = -nc;
                    }
                    let nc = nc.normalize_or_zero();
                    normal[u] = [nc.x, nc.y, nc.z];
                }
            }
            (depth, inst, normal)
        })
        .collect();

    let mut depth = Vec::with_capacity(w * h);
    let mut instance = Vec::with_capacity(w * h);
    let mut normal = Vec::with_capacity(w * h);
    for (d, i, n) in rows {
        depth.extend(d);
        instance.extend(i);
        normal.extend(n);
    }
    Rendering { depth: DepthMap::new(w, h, depth).expect("rendered size matches intrinsics"), instance, normal }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::Intrinsics;

    fn camera() -> Camera {
        Camera::looking_down(Intrinsics::new(160, 120, 150.0, 150.0, 79.5, 59.5).unwrap(), 0.8)
    }

    #[test]
    fn floor_seen_from_above_is_at_camera_height() {
        let r = render(&Scene::new().with_floor(), &camera());
        for &z in r.depth.data() {
            assert!((z - 0.8).abs() < 1e-5, "{z}");
        }
        assert!(r.instance.iter().all(|&i| i == 0));
        let n = r.normal[60 * 160 + 80];
        assert!((n[2] + 1.0).abs() < 1e-5, "normal faces the camera: {n:?}");
    }

    #[test]
    fn box_top_is_nearer_by_its_height_and_has_its_footprint() {
        // 40 mm x 100 mm x 40 mm box: top at 0.76 m; at 0.76 m one pixel spans 0.76/150 m.
        let scene = Scene::new().with_floor().with_box_on_floor(1, [0.0, 0.0], [0.04, 0.1, 0.04], 0.0);
        let r = render(&scene, &camera());
        assert!((r.depth.at(80, 60) - 0.76).abs() < 1e-5);
        assert_eq!(r.instance[60 * 160 + 80], 1);
        let half_width_px = 0.02 * 150.0 / 0.76; // ~3.9 px along u
        let cols: Vec<usize> = (0..160).filter(|&u| r.instance[60 * 160 + u] == 1).collect();
        let width_px = cols.len() as f64;
        assert!((width_px - 2.0 * half_width_px).abs() <= 1.5, "{width_px}");
    }

    #[test]
    fn tilted_camera_sees_the_floor_farther_at_the_top_of_the_image() {
        let k = Intrinsics::new(64, 48, 60.0, 60.0, 31.5, 23.5).unwrap();
        let cam = Camera::looking_at(k, [0.0, -0.5, 0.8], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]);
        let r = render(&Scene::new().with_floor(), &cam);
        assert!(r.depth.at(32, 0) > r.depth.at(32, 47));
    }
}
