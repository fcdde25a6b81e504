//! Scene-wide geometric queries the judges share: the first body along a ray, the first body a moving
//! shape meets, and the mass / centre of mass of a body.
//!
//! Everything is in the world frame. Bodies are pre-filtered by their AABBs so that a query on a pile
//! of a few dozen objects stays cheap (a judge call is a few hundred such queries). Shapes made of
//! convex parts the [`sweep`] module knows (all the scenes' shapes) are cast and touched exactly
//! there; parry's GJK answers for the rest, and is millimetres off on a share of them (see
//! [`sweep`]).

use std::cell::OnceCell;

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::{Pose, Vector};
use parry3d::query::{cast_shapes, contact, intersection_test, Ray, RayCast, ShapeCastOptions};
use parry3d::shape::Shape;

use crate::sim::raycast::{self, ConvexPlanes};
use crate::sim::scene::{Body, Scene};
use crate::sim::sweep::{self, Flat, Rounded};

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
    /// Each body's convex parts placed in the world, `None` for a shape [`sweep`] does not know.
    parts: Vec<Option<Vec<Rounded>>>,
    /// The facet planes of the bodies that are convex hulls, built at their first ray: parry's ray
    /// casts onto hulls are millimetres off (see [`raycast`]).
    hull_planes: Vec<OnceCell<Option<ConvexPlanes>>>,
}

/// Two bodies' nearest points, from the first toward the second (see [`SceneQuery::touching`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Touch {
    /// The first body's surface point nearest the second (deepest into it when they overlap).
    pub point: Vector,
    /// Unit direction from the first body toward the second.
    pub normal: Vector,
}

impl<'a> SceneQuery<'a> {
    pub(crate) fn new(scene: &'a Scene) -> SceneQuery<'a> {
        let aabbs = scene.bodies.iter().map(|b| b.shape.compute_aabb(&b.pose)).collect();
        let parts = scene.bodies.iter().map(|b| sweep::convex_parts(b.shape.as_ref(), &b.pose)).collect();
        let hull_planes = scene.bodies.iter().map(|_| OnceCell::new()).collect();
        SceneQuery { scene, aabbs, parts, hull_planes }
    }

    /// The body at `index`.
    pub(crate) fn body(&self, index: usize) -> &Body {
        &self.scene.bodies[index]
    }

    /// The first body a ray from `origin` along the unit `dir` meets within `max_dist` (solid bodies: a
    /// ray starting inside a body hits it at 0).
    pub(crate) fn cast_ray(&self, origin: Vector, dir: Vector, max_dist: f32) -> Option<Hit> {
        let ray = Ray::new(origin, dir);
        let mut best: Option<Hit> = None;
        for (i, body) in self.scene.bodies.iter().enumerate() {
            let limit = best.map_or(max_dist, |h| h.toi);
            if self.aabbs[i].cast_local_ray(&ray, limit, true).is_none() {
                continue;
            }
            let planes = body
                .shape
                .as_convex_polyhedron()
                .and_then(|poly| self.hull_planes[i].get_or_init(|| ConvexPlanes::new(poly, &body.pose)).as_ref());
            let hit = match planes {
                Some(planes) => planes.cast(&ray, limit),
                None => raycast::cast_ray_and_get_normal(body.shape.as_ref(), &body.pose, &ray, limit, true)
                    .map(|inter| (inter.time_of_impact, inter.normal)),
            };
            if let Some((toi, normal)) = hit.filter(|(toi, _)| best.is_none_or(|h| *toi < h.toi)) {
                best = Some(Hit { index: i, id: body.id, toi, point: ray.point_at(toi), normal });
            }
        }
        best
    }

    /// The world-frame bounding box of body `index`.
    pub(crate) fn aabb(&self, index: usize) -> &Aabb {
        &self.aabbs[index]
    }

    /// The first body that `shape` at `pose`, translated along the unit `dir`, meets within
    /// `max_dist`, skipping the bodies for which `skip(index)` is true. A shape that already overlaps a
    /// body hits it at 0.
    pub(crate) fn cast_shape(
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
        let moving = sweep::convex_parts(shape, pose);
        let mut best: Option<Hit> = None;
        for (i, body) in self.scene.bodies.iter().enumerate() {
            if skip(i) || !swept.intersects(&self.aabbs[i]) {
                continue;
            }
            if let (Some(moving), Some(fixed)) = (&moving, &self.parts[i]) {
                let limit = best.map_or(max_dist, |b| b.toi);
                if let Ok(hit) = first_contact(moving, dir, fixed, limit) {
                    if let Some(s) = hit.filter(|s| best.is_none_or(|b| s.toi < b.toi)) {
                        best = Some(Hit { index: i, id: body.id, toi: s.toi, point: s.point, normal: s.normal });
                    }
                    continue;
                }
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
    /// Touching counts as overlapping.
    pub(crate) fn overlapping(&self, shape: &dyn Shape, pose: &Pose, skip: impl Fn(usize) -> bool) -> Option<usize> {
        let aabb = shape.compute_aabb(pose);
        let parts = sweep::convex_parts(shape, pose);
        self.scene.bodies.iter().enumerate().position(|(i, body)| {
            !skip(i)
                && aabb.intersects(&self.aabbs[i])
                && match (&parts, &self.parts[i]) {
                    (Some(a), Some(b)) if let Ok(c) = nearest(a, b, 0.0) => c.is_some(),
                    _ => intersection_test(pose, shape, &body.pose, body.shape.as_ref()).is_ok_and(|i| i.intersecting),
                }
        })
    }

    /// Bodies `i` and `j` when their surfaces are at most `touch` apart (or overlap): body `i`'s
    /// point nearest `j` and the direction toward `j`.
    pub(crate) fn touching(&self, i: usize, j: usize, touch: f32) -> Option<Touch> {
        if !self.aabbs[i].loosened(touch).intersects(&self.aabbs[j]) {
            return None;
        }
        match (&self.parts[i], &self.parts[j]) {
            (Some(a), Some(b)) if let Ok(c) = nearest(a, b, touch) => {
                c.map(|c| Touch { point: c.point_a, normal: c.normal })
            }
            _ => {
                let (a, b) = (self.body(i), self.body(j));
                // Pairs parry cannot put in contact count as not touching.
                contact(&a.pose, a.shape.as_ref(), &b.pose, b.shape.as_ref(), touch)
                    .ok()
                    .flatten()
                    .map(|c| Touch { point: c.point1, normal: c.normal1 })
            }
        }
    }
}

/// The first contact of a body's `moving` parts, translated along the unit `dir`, with another
/// body's `fixed` parts within `max_toi`.
fn first_contact(
    moving: &[Rounded],
    dir: Vector,
    fixed: &[Rounded],
    max_toi: f32,
) -> Result<Option<sweep::Sweep>, Flat> {
    let mut best: Option<sweep::Sweep> = None;
    for m in moving {
        for f in fixed {
            let limit = best.map_or(max_toi, |b| b.toi);
            if let Some(s) = sweep::cast(m, dir, f, limit)? {
                if best.is_none_or(|b| s.toi < b.toi) {
                    best = Some(s);
                }
            }
        }
    }
    Ok(best)
}

/// The nearest pair of parts of two bodies (`a`'s part first), among those at most `margin` apart;
/// `None` when none are.
fn nearest(a: &[Rounded], b: &[Rounded], margin: f32) -> Result<Option<sweep::Closest>, Flat> {
    let mut best: Option<sweep::Closest> = None;
    for pa in a {
        for pb in b.iter().filter(|pb| pa.boxes_within(pb, margin)) {
            if let Some(c) = sweep::closest_within(pa, pb, margin)? {
                if best.is_none_or(|b| c.distance < b.distance) {
                    best = Some(c);
                }
            }
        }
    }
    Ok(best)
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
