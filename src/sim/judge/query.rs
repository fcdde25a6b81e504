//! Scene-wide geometric queries the judges share: the first body along a ray, the first body a moving
//! shape meets, and the mass / centre of mass of a body.
//!
//! Everything is in the world frame. Bodies are pre-filtered by their AABBs so that a query on a pile
//! of a few dozen objects stays cheap (a judge call is a few hundred such queries).

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Vector};
use parry3d::query::{cast_shapes, intersection_test, Ray, RayCast, ShapeCastOptions};
use parry3d::shape::Shape;

use crate::sim::raycast;
use crate::sim::scene::{Body, Scene};

/// Where a ray or a moving shape first meets a body.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Hit {
    /// Index of the body in `scene.bodies`.
    pub index: usize,
    /// Instance id of that body.
    pub id: u32,
    /// Distance travelled (metres: the ray direction / velocity is a unit vector).
    pub toi: f32,
    /// Contact point on the body, world frame.
    pub point: Vector,
    /// Outward unit surface normal of the body at the contact, world frame.
    pub normal: Vector,
}

/// The scene with its bodies' world AABBs, computed once per judge call.
pub(crate) struct SceneQuery<'a> {
    pub scene: &'a Scene,
    aabbs: Vec<Aabb>,
}

impl<'a> SceneQuery<'a> {
    pub fn new(scene: &'a Scene) -> SceneQuery<'a> {
        let aabbs = scene.bodies.iter().map(|b| b.shape.compute_aabb(&b.pose)).collect();
        SceneQuery { scene, aabbs }
    }

    /// The body at `index`.
    pub fn body(&self, index: usize) -> &Body {
        &self.scene.bodies[index]
    }

    /// The first body a ray from `origin` along the unit `dir` meets within `max_dist` (solid bodies: a
    /// ray starting inside a body hits it at 0).
    pub fn cast_ray(&self, origin: Vector, dir: Vector, max_dist: f32) -> Option<Hit> {
        let ray = Ray::new(origin, dir);
        let mut best: Option<Hit> = None;
        for (i, body) in self.scene.bodies.iter().enumerate() {
            let limit = best.map_or(max_dist, |h| h.toi);
            if self.aabbs[i].cast_local_ray(&ray, limit, true).is_none() {
                continue;
            }
            if let Some(inter) = raycast::cast_ray_and_get_normal(body.shape.as_ref(), &body.pose, &ray, limit, true) {
                if best.is_none_or(|h| inter.time_of_impact < h.toi) {
                    best = Some(Hit {
                        index: i,
                        id: body.id,
                        toi: inter.time_of_impact,
                        point: ray.point_at(inter.time_of_impact),
                        normal: inter.normal,
                    });
                }
            }
        }
        best
    }

    /// The world-frame bounding box of body `index`.
    pub fn aabb(&self, index: usize) -> &Aabb {
        &self.aabbs[index]
    }

    /// The first body that `shape` at `pose`, translated along the unit `dir`, meets within
    /// `max_dist`, skipping the bodies for which `skip(index)` is true. A shape that already overlaps a
    /// body hits it at 0.
    pub fn cast_shape(
        &self,
        shape: &dyn Shape,
        pose: &Pose,
        dir: Vector,
        max_dist: f32,
        skip: impl Fn(usize) -> bool,
    ) -> Option<Hit> {
        let start = shape.compute_aabb(pose);
        let end = shape.compute_aabb(&Pose::from_parts(pose.translation + dir * max_dist, pose.rotation));
        let swept = start.merged(&end);
        let options = ShapeCastOptions::with_max_time_of_impact(max_dist);
        let mut best: Option<Hit> = None;
        for (i, body) in self.scene.bodies.iter().enumerate() {
            if skip(i) || !swept.intersects(&self.aabbs[i]) {
                continue;
            }
            let hit = match cast_shapes(pose, dir, shape, &body.pose, Vector::ZERO, body.shape.as_ref(), options) {
                Ok(Some(h)) => {
                    Some((h.time_of_impact, body.pose.transform_point(h.witness2), body.pose.rotation * h.normal2))
                }
                Ok(None) => None,
                // Shape pairs parry cannot cast: fall back to overlap tests along the path, 1 mm apart.
                Err(_) => self.sampled_cast(shape, pose, dir, max_dist, body),
            };
            if let Some((toi, point, normal)) = hit {
                if best.is_none_or(|b| toi < b.toi) {
                    best = Some(Hit { index: i, id: body.id, toi, point, normal: normal.normalize_or_zero() });
                }
            }
        }
        best
    }

    fn sampled_cast(
        &self,
        shape: &dyn Shape,
        pose: &Pose,
        dir: Vector,
        max_dist: f32,
        body: &Body,
    ) -> Option<(f32, Vector, Vector)> {
        let steps = (max_dist / 0.001).ceil().max(1.0) as usize;
        (0..=steps).map(|k| max_dist * k as f32 / steps as f32).find_map(|t| {
            let p = Pose::from_parts(pose.translation + dir * t, pose.rotation);
            match intersection_test(&p, shape, &body.pose, body.shape.as_ref()) {
                Ok(i) if i.intersecting => Some((t, p.translation, -dir)),
                _ => None,
            }
        })
    }

    /// Whether `shape` at `pose` overlaps any body (other than the skipped ones); returns the first.
    pub fn overlapping(&self, shape: &dyn Shape, pose: &Pose, skip: impl Fn(usize) -> bool) -> Option<usize> {
        let aabb = shape.compute_aabb(pose);
        self.scene.bodies.iter().enumerate().position(|(i, body)| {
            !skip(i)
                && aabb.intersects(&self.aabbs[i])
                && intersection_test(pose, shape, &body.pose, body.shape.as_ref()).is_ok_and(|i| i.intersecting)
        })
    }
}

/// Mass (kg) and world centre of mass of a body: from its [`crate::sim::ObjectProps`] when it has them,
/// else from its shape at `default_density` (kg/m^3).
pub(crate) fn mass_and_com(body: &Body, default_density: f32) -> (f32, Vector) {
    match &body.props {
        Some(p) => (p.mass, body.pose.transform_point(p.local_com)),
        None => {
            let mp = body.shape.mass_properties(default_density);
            let mass = if mp.inv_mass > 0.0 { 1.0 / mp.inv_mass } else { 0.0 };
            (mass, body.pose.transform_point(mp.local_com))
        }
    }
}

/// Two unit vectors completing the unit `n` to a right-handed orthonormal basis `(e1, e2, n)`.
pub(crate) fn orthonormal_basis(n: Vector) -> (Vector, Vector) {
    let helper = if n.x.abs() < 0.9 { Vector::X } else { Vector::Y };
    let e1 = n.cross(helper).normalize();
    let e2 = n.cross(e1);
    (e1, e2)
}
