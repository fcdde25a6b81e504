//! Ray casts that are exact where parry's are not.
//!
//! parry casts rays onto rounded shapes (`RoundShape<Cuboid>`) with a support-map (GJK) iteration
//! whose tolerance leaves about one ray in a hundred millimetres off the surface: 160 of 20 000 rays
//! cast from 5 cm onto the flat face of a soap bottle's rounded box (8 mm border) missed it by more
//! than 0.1 mm, the worst by 3.4 mm. The suction judge casts 48 rim rays per grasp, so one grasp in
//! three in the middle of a flat face "leaked" over a groove that is not there.
//!
//! A rounded box is the union of three slabs (the inner box grown by the border radius along one
//! axis), twelve edge cylinders and eight corner balls, and each has a closed-form ray intersection:
//! the first hit over the 23 is exact. A cylinder is the intersection of a slab and an infinite
//! cylinder, also cast in closed form: parry's cast reported a hit 4 mm beyond a cap's rim for a ray
//! that misses (and normals up to 20 degrees off near a rim). Compounds holding either are cast part
//! by part; every other shape goes to parry, whose cuboids, balls and
//! capsules are exact (the tests check them against closed forms too).
//!
//! Convex hulls are not: parry 0.31 casts onto them with the same GJK iteration, which on the
//! nuggets' and potatoes' hulls stops millimetres short of (or past) the surface on some rays and
//! even reports hits for rays passing millimetres off the hull (its point containment test agrees
//! with those phantom hits; the proofs are in the tests). [`cast_ray_and_get_normal`] still hands
//! hulls to parry; [`ConvexPlanes`] casts onto a placed hull exactly, in one pass over its facets'
//! planes, for callers casting many rays at it (the renderer, and the judge's scene query, which
//! builds them per hull at its first ray). Moving shapes (the judge's fingers) are cast exactly by
//! [`crate::sim::sweep`].

use parry3d::glamx::{BVec4A, Vec4};
use parry3d::math::{Pose, Vector};
use parry3d::query::{Ray, RayIntersection};
use parry3d::shape::{ConvexPolyhedron, FeatureId, Shape};

/// The first intersection of `ray` with `shape` at `pose` within `max_toi` (see the module docs),
/// with the outward normal. With `solid`, a ray starting inside hits at 0 (normal zero).
pub(super) fn cast_ray_and_get_normal(
    shape: &dyn Shape,
    pose: &Pose,
    ray: &Ray,
    max_toi: f32,
    solid: bool,
) -> Option<RayIntersection> {
    if solid {
        if let Some(rc) = shape.as_round_cuboid() {
            let local = ray.inverse_transform_by(pose);
            let (t, n) = round_box_cast(rc.inner_shape.half_extents, rc.border_radius, &local, max_toi)?;
            return Some(RayIntersection::new(t, pose.rotation * n, FeatureId::Unknown));
        }
        if let Some(cyl) = shape.as_cylinder() {
            let local = ray.inverse_transform_by(pose);
            let (t, n) = cylinder_cast(cyl.half_height, cyl.radius, &local, max_toi)?;
            return Some(RayIntersection::new(t, pose.rotation * n, FeatureId::Unknown));
        }
        if let Some(c) = shape.as_compound() {
            if holds(shape, |s| s.as_round_cuboid().is_some() || s.as_cylinder().is_some()) {
                let mut best: Option<RayIntersection> = None;
                for (part_pose, part) in c.shapes() {
                    let limit = best.map_or(max_toi, |b| b.time_of_impact);
                    let at = *pose * *part_pose;
                    if let Some(hit) = cast_ray_and_get_normal(part.as_ref(), &at, ray, limit, solid) {
                        if best.is_none_or(|b| hit.time_of_impact < b.time_of_impact) {
                            best = Some(hit);
                        }
                    }
                }
                return best;
            }
        }
    }
    shape.cast_ray_and_get_normal(pose, ray, max_toi, solid)
}

/// [`cast_ray_and_get_normal`] without the normal (parry's times of impact are exact but for the
/// rounded box).
pub(super) fn cast_ray(shape: &dyn Shape, pose: &Pose, ray: &Ray, max_toi: f32, solid: bool) -> Option<f32> {
    if solid && holds(shape, |s| s.as_round_cuboid().is_some() || s.as_cylinder().is_some()) {
        return cast_ray_and_get_normal(shape, pose, ray, max_toi, solid).map(|h| h.time_of_impact);
    }
    shape.cast_ray(pose, ray, max_toi, solid)
}

/// Whether `is` holds for `shape` or, when it is a compound, for one of its parts.
fn holds(shape: &dyn Shape, is: impl Fn(&dyn Shape) -> bool) -> bool {
    is(shape) || shape.as_compound().is_some_and(|c| c.shapes().iter().any(|(_, s)| is(s.as_ref())))
}

/// First entry `t >= 0` of `ray` (local frame) into the solid cylinder along local y (half height
/// `hh`, radius `r`) within `max_toi`, and the outward normal there (zero for a ray starting inside,
/// at 0). The cylinder is the intersection of the slab `|y| <= hh` and the infinite cylinder
/// `x^2 + z^2 <= r^2`: the ray enters it at the later of its two entries, if before the earlier exit.
fn cylinder_cast(hh: f32, r: f32, ray: &Ray, max_toi: f32) -> Option<(f32, Vector)> {
    let (o, d) = (ray.origin, ray.dir);
    let inside_radially = o.x * o.x + o.z * o.z <= r * r;
    if o.y.abs() <= hh && inside_radially {
        return Some((0.0, Vector::ZERO));
    }
    // The slab between the caps.
    let (slab_in, slab_out) = if d.y.abs() < 1e-12 {
        if o.y.abs() > hh {
            return None;
        }
        (f32::NEG_INFINITY, f32::INFINITY)
    } else {
        let (t1, t2) = ((-hh - o.y) / d.y, (hh - o.y) / d.y);
        (t1.min(t2), t1.max(t2))
    };
    // The infinite cylinder around the axis.
    let a = d.x * d.x + d.z * d.z;
    let (side_in, side_out) = if a < 1e-12 {
        if !inside_radially {
            return None;
        }
        (f32::NEG_INFINITY, f32::INFINITY)
    } else {
        let b = o.x * d.x + o.z * d.z;
        let disc = b * b - a * (o.x * o.x + o.z * o.z - r * r);
        if disc < 0.0 {
            return None;
        }
        let q = disc.sqrt();
        ((-b - q) / a, (-b + q) / a)
    };
    let (enter, exit) = (slab_in.max(side_in), slab_out.min(side_out));
    if enter > exit || enter < 0.0 || enter > max_toi {
        return None;
    }
    let normal = if slab_in >= side_in {
        Vector::Y * -d.y.signum()
    } else {
        let p = o + d * enter;
        Vector::new(p.x, 0.0, p.z).normalize_or_zero()
    };
    Some((enter, normal))
}

/// Signed distance from `p` to the box of half extents `h` grown by `r` (negative inside), and its
/// gradient (the outward normal of the nearest surface point).
fn round_box_sdf(h: Vector, r: f32, p: Vector) -> (f32, Vector) {
    let q = p.abs() - h;
    let outside = q.max(Vector::ZERO);
    let sign = Vector::new(p.x.signum(), p.y.signum(), p.z.signum());
    if outside.length_squared() > 0.0 {
        (outside.length() - r, (outside * sign).normalize())
    } else {
        // Inside the inner box: the nearest face is the axis of largest q.
        let axis = if q.x >= q.y && q.x >= q.z {
            Vector::X
        } else if q.y >= q.z {
            Vector::Y
        } else {
            Vector::Z
        };
        (q.max_element() - r, axis * sign)
    }
}

/// First entry `t >= 0` of `ray` (local frame) into the rounded box (inner half extents `h`, border
/// `r`) within `max_toi`, and the outward normal there. A ray starting inside hits at 0.
fn round_box_cast(h: Vector, r: f32, ray: &Ray, max_toi: f32) -> Option<(f32, Vector)> {
    let (o, d) = (ray.origin, ray.dir);
    if round_box_sdf(h, r, o).0 <= 0.0 {
        return Some((0.0, Vector::ZERO));
    }
    // Outside the union, so outside every piece: the union's first hit is the earliest entry.
    let mut best = f32::INFINITY;
    for axis in 0..3 {
        let mut half = h;
        half[axis] += r;
        if let Some(t) = box_entry(half, o, d) {
            best = best.min(t);
        }
    }
    for axis in 0..3 {
        let (b, c) = ((axis + 1) % 3, (axis + 2) % 3);
        for (sb, sc) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            if let Some(t) = cylinder_entry(o, d, axis, [b, c], [sb * h[b], sc * h[c]], h[axis], r) {
                best = best.min(t);
            }
        }
    }
    for k in 0..8 {
        let corner = Vector::new(
            if k & 1 == 0 { -h.x } else { h.x },
            if k & 2 == 0 { -h.y } else { h.y },
            if k & 4 == 0 { -h.z } else { h.z },
        );
        if let Some(t) = ball_entry(o - corner, d, r) {
            best = best.min(t);
        }
    }
    (best <= max_toi).then(|| (best, round_box_sdf(h, r, o + d * best).1))
}

/// Entry `t >= 0` of the ray `o + t d` into the centred box of half extents `half` (slab test), for
/// an origin outside it.
fn box_entry(half: Vector, o: Vector, d: Vector) -> Option<f32> {
    let (mut enter, mut exit) = (0.0f32, f32::INFINITY);
    for i in 0..3 {
        if d[i].abs() < 1e-12 {
            if o[i].abs() > half[i] {
                return None;
            }
            continue;
        }
        let (t0, t1) = ((-half[i] - o[i]) / d[i], (half[i] - o[i]) / d[i]);
        enter = enter.max(t0.min(t1));
        exit = exit.min(t0.max(t1));
    }
    (enter <= exit).then_some(enter)
}

/// Entry `t >= 0` into the cylinder of radius `r` whose axis runs along coordinate `axis` through
/// the point `centre` of the plane of coordinates `plane`, over `|x_axis| <= half_len`. Only the
/// curved side: entries through its caps lie in the neighbouring slabs and balls.
fn cylinder_entry(
    o: Vector,
    d: Vector,
    axis: usize,
    plane: [usize; 2],
    centre: [f32; 2],
    half_len: f32,
    r: f32,
) -> Option<f32> {
    let (ox, oy) = (o[plane[0]] - centre[0], o[plane[1]] - centre[1]);
    let (dx, dy) = (d[plane[0]], d[plane[1]]);
    let a = dx * dx + dy * dy;
    if a < 1e-12 {
        return None;
    }
    let t = smaller_root(a, ox * dx + oy * dy, ox * ox + oy * oy - r * r)?;
    ((o[axis] + t * d[axis]).abs() <= half_len).then_some(t)
}

/// Entry `t >= 0` of `o + t d` (unit `d`) into the ball of radius `r` at the origin.
fn ball_entry(o: Vector, d: Vector, r: f32) -> Option<f32> {
    smaller_root(d.length_squared(), o.dot(d), o.length_squared() - r * r)
}

/// The smaller root of `a t^2 + 2 b t + c` when it is `>= 0` (an origin outside the surface, `c > 0`,
/// moving toward it).
fn smaller_root(a: f32, b: f32, c: f32) -> Option<f32> {
    let disc = b * b - a * c;
    if disc < 0.0 || c < 0.0 {
        return None;
    }
    // The numerically stable form of (-b - sqrt(disc)) / a for b < 0.
    let t = if b < 0.0 { c / (-b + disc.sqrt()) } else { return None };
    Some(t)
}

/// A convex hull placed in the world as the intersection of its facets' half-spaces, for exact
/// ray casts in closed form (Kay-Kajiya slabs): a ray enters the hull at the latest of its entries
/// into the half-spaces it crosses inward and leaves at the earliest exit, and hits it when it
/// enters before it leaves.
///
/// The planes come from a triangulation of the hull (parry's quickhull again on the hull's
/// vertices), not from [`ConvexPolyhedron::faces`]: parry merges adjacent triangles whose normals
/// are within about 1.5 degrees into one face and keeps the first triangle's normal, so a merged
/// face of a nugget is off its vertices by up to 0.3 mm. Each plane's offset is the hull's support
/// along its normal (the largest `n . p` over all vertices), so every half-space contains the hull
/// whatever the rounding, and the triangle's own vertices put it on the hull's surface.
///
/// The planes are turned into the world frame once, so a ray needs no inverse transform per piece;
/// they stay anchored at the hull's origin (`centre`), so that the offsets keep their local size
/// (centimetres) and the ray origin is taken relative to it before the dot products (no cancellation
/// between metre-sized terms). They are stored four at a time, one SIMD lane each.
pub(super) struct ConvexPlanes {
    centre: Vector,
    /// Per group of four planes: normal x, y, z and offset, lane `k` being plane `4 * group + k`.
    /// Padding lanes have a zero normal and offset 1: never crossed, never left.
    groups: Vec<[Vec4; 4]>,
    /// World normal of each plane.
    normals: Vec<Vector>,
    /// The normal reported for a ray starting inside, `None` for parry's GJK convention
    /// (`-dir / |dir|`).
    inside_normal: Option<Vector>,
}

impl ConvexPlanes {
    /// The planes of `poly` placed at `pose`; `None` when its vertices cannot be triangulated again
    /// (a degenerate hull: leave it to parry).
    pub(super) fn new(poly: &ConvexPolyhedron, pose: &Pose) -> Option<ConvexPlanes> {
        let pts = poly.points();
        let (verts, tris) = parry3d::transformation::try_convex_hull(pts).ok()?;
        let inner = pts.iter().copied().sum::<Vector>() / pts.len() as f32;
        let mut normals = Vec::with_capacity(tris.len());
        let mut offsets = Vec::with_capacity(tris.len());
        for t in &tris {
            let [a, b, c] = t.map(|i| verts[i as usize]);
            // A sliver has no normal (and the planes around it close the hull).
            let Some(mut n) = (b - a).cross(c - a).try_normalize() else { continue };
            // Outward whatever the winding: away from a point inside.
            if n.dot(a - inner) < 0.0 {
                n = -n;
            }
            normals.push(pose.rotation * n);
            offsets.push(pts.iter().map(|p| n.dot(*p)).fold(f32::NEG_INFINITY, f32::max));
        }
        if normals.len() < 4 {
            return None;
        }
        Some(ConvexPlanes::from_planes(normals, offsets, pose.translation, None))
    }

    /// The six faces of the box of half extents `half` at `pose`. parry's cuboid cast is exact, but
    /// goes through a dynamic dispatch, an inverse transform of the ray and a generic line clip;
    /// this gives the same hits up to rounding (the same slabs, in the world frame), with parry's
    /// zero normal for a ray starting inside.
    pub(super) fn cuboid(half: Vector, pose: &Pose) -> ConvexPlanes {
        let axes = [Vector::X, Vector::Y, Vector::Z];
        let normals = axes.iter().flat_map(|a| [*a, -*a]).map(|n| pose.rotation * n).collect();
        let offsets = (0..6).map(|i| half[i / 2]).collect();
        ConvexPlanes::from_planes(normals, offsets, pose.translation, Some(Vector::ZERO))
    }

    /// Planes `normals[i] . (x - centre) <= offsets[i]` (world normals), grouped four by four.
    fn from_planes(normals: Vec<Vector>, offsets: Vec<f32>, centre: Vector, inside_normal: Option<Vector>) -> Self {
        // Pad the last group with planes that nothing crosses (zero normal, positive offset).
        let plane = |k: usize| normals.get(k).map_or((Vector::ZERO, 1.0), |n| (*n, offsets[k]));
        let groups = (0..normals.len().div_ceil(4))
            .map(|g| {
                let p: [(Vector, f32); 4] = std::array::from_fn(|k| plane(4 * g + k));
                let column = |f: fn(&(Vector, f32)) -> f32| Vec4::from_array(p.each_ref().map(f));
                [column(|(n, _)| n.x), column(|(n, _)| n.y), column(|(n, _)| n.z), column(|(_, o)| *o)]
            })
            .collect();
        ConvexPlanes { centre, groups, normals, inside_normal }
    }

    /// The first intersection of `ray` with the hull within `max_toi` and the outward normal of the
    /// facet entered there, with parry's conventions for a solid cast: a ray starting inside (or on
    /// the surface) hits at 0 with the normal `-dir / |dir|` for a hull, as parry's GJK cast reports
    /// it, and zero for a box.
    pub(super) fn cast(&self, ray: &Ray, max_toi: f32) -> Option<(f32, Vector)> {
        let (t_in, t_out, plane) = self.clip(ray, max_toi);
        // parry does not cast a ray without a direction.
        if t_in > t_out || t_out < 0.0 || t_in > max_toi || ray.dir == Vector::ZERO {
            None
        } else if t_in <= 0.0 {
            Some((0.0, self.inside_normal.unwrap_or_else(|| -ray.dir.normalize())))
        } else {
            Some((t_in, self.normals[plane]))
        }
    }

    /// Where the line `origin + t dir` enters and leaves the hull's half-spaces (`enter > exit` for
    /// a miss; exit `-inf` when it runs outside a face parallel to it) and the plane it enters
    /// last. Gives up with an infinite entry as soon as the entry passes `max_toi`.
    fn clip(&self, ray: &Ray, max_toi: f32) -> (f32, f32, usize) {
        let o = ray.origin - self.centre;
        let (ox, oy, oz) = (Vec4::splat(o.x), Vec4::splat(o.y), Vec4::splat(o.z));
        let (dx, dy, dz) = (Vec4::splat(ray.dir.x), Vec4::splat(ray.dir.y), Vec4::splat(ray.dir.z));
        let (zero, limit) = (Vec4::ZERO, Vec4::splat(max_toi));
        let mut enter = Vec4::NEG_INFINITY;
        let mut exit = Vec4::INFINITY;
        // Per lane, the index (a float, exact) of the plane that set `enter`.
        let mut entered = Vec4::ZERO;
        let mut index = Vec4::new(0.0, 1.0, 2.0, 3.0);
        let mut outside_parallel = BVec4A::FALSE;
        for [nx, ny, nz, off] in &self.groups {
            // Inside the half-space `n . (x - centre) <= off` while `t (n . dir) <= num`. A lane
            // not crossing its plane (den = 0) may divide to NaN, but is never selected.
            let num = *off - (*nx * ox + *ny * oy + *nz * oz);
            let den = *nx * dx + *ny * dy + *nz * dz;
            let t = num / den;
            let later = den.cmplt(zero) & t.cmpgt(enter);
            enter = Vec4::select(later, t, enter);
            entered = Vec4::select(later, index, entered);
            exit = Vec4::select(den.cmpgt(zero), exit.min(t), exit);
            outside_parallel |= den.cmpeq(zero) & num.cmplt(zero);
            index += Vec4::splat(4.0);
            // `enter` only grows: once past `max_toi` the ray cannot hit in time.
            if enter.cmpgt(limit).any() {
                return (f32::INFINITY, f32::NEG_INFINITY, 0);
            }
        }
        let t_in = enter.max_element();
        let t_out = if outside_parallel.any() { f32::NEG_INFINITY } else { exit.min_element() };
        let lane = enter.cmpeq(Vec4::splat(t_in)).bitmask().trailing_zeros() as usize;
        (t_in, t_out, entered.to_array()[lane & 3] as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Rotation;
    use parry3d::shape::SharedShape;

    fn pose() -> Pose {
        Pose::from_parts(Vector::new(0.01, 0.02, 0.05), Rotation::from_rotation_x(0.3) * Rotation::from_rotation_z(0.2))
    }

    /// Rays from `start` above the local +y face, straight down, over `(x, z)` in the given extents;
    /// returns the worst error against the face at `face`.
    fn worst_face_error(shape: &dyn Shape, face: f32, extent: (f32, f32), start: f32) -> f32 {
        let pose = pose();
        let mut worst = 0.0f32;
        for k in 0..4000usize {
            let x = extent.0 * (-1.0 + 2.0 * ((k * 7919) % 1000) as f32 / 1000.0);
            let z = extent.1 * (-1.0 + 2.0 * ((k * 104_729) % 1000) as f32 / 1000.0);
            let ray = Ray::new(pose * Vector::new(x, start, z), pose.rotation * Vector::NEG_Y);
            let hit = cast_ray_and_get_normal(shape, &pose, &ray, 1.0, true).expect("a ray onto the face hits");
            worst = worst.max((hit.time_of_impact - (start - face)).abs());
            assert!((hit.normal - pose.rotation * Vector::Y).length() < 1e-4, "{:?} at ({x}, {z})", hit.normal);
        }
        worst
    }

    #[test]
    fn rays_onto_a_rounded_box_face_hit_it_exactly() {
        let s = SharedShape::round_cuboid(0.025, 0.017, 0.085, 0.008);
        // The outer face is at y = 0.017 + 0.008; its flat part spans the inner half extents.
        assert!(worst_face_error(s.as_ref(), 0.025, (0.025, 0.085), 0.05) < 2e-6);
        let compound = SharedShape::compound(vec![
            (Pose::IDENTITY, s.clone()),
            (Pose::translation(0.0, 0.0, 0.12), SharedShape::cuboid(0.01, 0.01, 0.01)),
        ]);
        assert!(worst_face_error(compound.as_ref(), 0.025, (0.025, 0.085), 0.05) < 2e-6);
    }

    /// Whether `p` (local frame) lies in the solid cylinder along y grown by `eps`.
    fn in_cylinder(hh: f32, r: f32, p: Vector, eps: f32) -> bool {
        p.y.abs() <= hh + eps && (p.x * p.x + p.z * p.z).sqrt() <= r + eps
    }

    proptest::proptest! {
        /// A hit lies on the cylinder's surface with the outward normal of the face it is on, and
        /// nothing of the ray before it is inside; a miss passes outside all along (dense samples).
        #[test]
        fn cylinder_casts_are_exact(
            ox in -0.08f32..0.08, oy in -0.08f32..0.08, oz in -0.08f32..0.08,
            tx in -0.04f32..0.04, ty in -0.06f32..0.06, tz in -0.04f32..0.04,
        ) {
            let (hh, r) = (0.05f32, 0.03f32);
            let o = Vector::new(ox, oy, oz);
            proptest::prop_assume!(!in_cylinder(hh, r, o, 1e-4));
            let d = (Vector::new(tx, ty, tz) - o).normalize();
            let ray = Ray::new(o, d);
            let hit = cylinder_cast(hh, r, &ray, 1.0);
            let first_inside = (0..20_000).map(|k| k as f32 * 1e-5).find(|&t| in_cylinder(hh, r, o + d * t, -1e-5));
            match hit {
                Some((t, n)) => {
                    let p = o + d * t;
                    let on_cap = (p.y.abs() - hh).abs() < 1e-5 && (p.x * p.x + p.z * p.z).sqrt() <= r + 1e-5;
                    let on_side = ((p.x * p.x + p.z * p.z).sqrt() - r).abs() < 1e-5 && p.y.abs() <= hh + 1e-5;
                    proptest::prop_assert!(on_cap || on_side, "hit {:?} off the surface", p);
                    proptest::prop_assert!(n.dot(d) <= 1e-6, "normal {:?} faces along the ray", n);
                    if let Some(ti) = first_inside {
                        proptest::prop_assert!(ti >= t - 2e-5, "inside at {} before the hit at {}", ti, t);
                    }
                }
                None => proptest::prop_assert!(first_inside.is_none(), "missed, inside at {:?}", first_inside),
            }
        }
    }

    #[test]
    fn parrys_phantom_cylinder_hit_is_a_miss() {
        // A ray that passes 4 mm beyond a cap's rim (found by the renderer's culling test): parry's
        // cast reports a hit at 0.7737 whose point lies outside the cylinder.
        let scene = crate::sim::scene::Scene::new().with_lying_cylinder(3, [-0.1, 0.0], 0.03, 0.2, 45.0);
        let body = &scene.bodies[0];
        let ray = Ray::new(Vector::new(-0.14675312, 0.28593108, 0.8), Vector::new(-0.06260766, -0.3021776, -1.0));
        assert!(cast_ray_and_get_normal(body.shape.as_ref(), &body.pose, &ray, 100.0, true).is_none());
        assert!(cast_ray(body.shape.as_ref(), &body.pose, &ray, 100.0, true).is_none());
        // A ray straight down onto its top hits at the camera height minus the diameter.
        let down = Ray::new(Vector::new(-0.1, 0.0, 0.8), Vector::NEG_Z);
        let hit = cast_ray_and_get_normal(body.shape.as_ref(), &body.pose, &down, 100.0, true).unwrap();
        assert!((hit.time_of_impact - 0.74).abs() < 1e-6 && (hit.normal - Vector::Z).length() < 1e-5);
    }

    #[test]
    fn the_other_shapes_parry_casts_exactly_enough() {
        assert!(
            worst_face_error(SharedShape::cuboid(0.025, 0.025, 0.085).as_ref(), 0.025, (0.024, 0.084), 0.05) < 2e-6
        );
        assert!(worst_face_error(SharedShape::cylinder(0.02, 0.03).as_ref(), 0.02, (0.015, 0.015), 0.05) < 2e-6);
        let pts: Vec<Vector> = (0..8)
            .map(|i| {
                let s = |bit: usize, v: f32| if i & bit == 0 { -v } else { v };
                Vector::new(s(1, 0.03), s(2, 0.01), s(4, 0.05))
            })
            .collect();
        let hull = SharedShape::convex_hull(&pts).unwrap();
        assert!(worst_face_error(hull.as_ref(), 0.01, (0.029, 0.049), 0.05) < 2e-6);
    }

    /// Brute force: march along the ray in 0.01 mm steps until the signed distance turns negative.
    fn marched(h: Vector, r: f32, ray: &Ray, max_toi: f32) -> Option<f32> {
        let step = 1e-5;
        (0..=(max_toi / step) as usize)
            .map(|k| k as f32 * step)
            .find(|&t| round_box_sdf(h, r, ray.point_at(t)).0 <= 0.0)
    }

    #[test]
    fn edges_and_corners_match_marching_along_the_ray() {
        let (h, r) = (Vector::new(0.02, 0.01, 0.03), 0.006);
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        };
        for _ in 0..300 {
            // From a random point on a sphere of 8 cm toward a random point near the box.
            let from = Vector::new(next(), next(), next()).normalize() * 0.08;
            let to = Vector::new(next() * 0.03, next() * 0.02, next() * 0.04);
            let ray = Ray::new(from, (to - from).normalize());
            let exact = round_box_cast(h, r, &ray, 0.2).map(|h| h.0);
            let brute = marched(h, r, &ray, 0.2);
            match (exact, brute) {
                (Some(a), Some(b)) => assert!((a - b).abs() < 2e-5, "{a} vs {b} for {ray:?}"),
                (None, None) => {}
                // A ray grazing the surface within a marching step may go either way.
                (a, b) => {
                    let t = a.or(b).unwrap();
                    assert!(round_box_sdf(h, r, ray.point_at(t)).0.abs() < 1e-4, "{a:?} vs {b:?} for {ray:?}")
                }
            }
        }
    }

    /// A xorshift stream of uniform numbers in [-1, 1) (tests only).
    struct Stream(u64);

    impl Stream {
        fn next(&mut self) -> f32 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 40) as f32 / (1u64 << 24) as f32 * 2.0 - 1.0
        }

        fn vector(&mut self) -> Vector {
            Vector::new(self.next(), self.next(), self.next())
        }
    }

    /// A random hull of `n` points (an ellipsoid-ish cloud of a few centimetres, some interior
    /// points) at a random pose.
    fn random_hull(rng: &mut Stream, n: usize) -> (SharedShape, Pose) {
        let axes = Vector::new(0.03, 0.02, 0.015) + rng.vector().abs() * 0.02;
        let pts: Vec<Vector> = (0..n).map(|_| rng.vector() * axes).collect();
        let axis = rng.vector().try_normalize().unwrap_or(Vector::Z);
        let pose = Pose::from_parts(rng.vector() * 0.2, Rotation::from_axis_angle(axis, 3.0 * rng.next()));
        (SharedShape::convex_hull(&pts).expect("a random cloud spans a volume"), pose)
    }

    /// Whether `n` is an outward normal of the hull at `p`: `p` is (within `tol`) the hull's
    /// farthest point along it.
    fn supports(poly: &ConvexPolyhedron, pose: &Pose, p: Vector, n: Vector, tol: f32) -> bool {
        let local = pose.inverse_transform_point(p);
        let ln = pose.rotation.inverse() * n;
        let support = poly.points().iter().map(|q| ln.dot(*q)).fold(f32::NEG_INFINITY, f32::max);
        (support - ln.dot(local)).abs() <= tol
    }

    /// How far `p` (world) is from the surface of the hull when it lies on one of the triangles of
    /// a triangulation of it (barycentric coordinates above -1e-4, so edges and corners count),
    /// with that triangle's outward world normal; `None` when it is on none. A point on the surface
    /// is on the hull, so a cast whose hit passes this and never enters before the hull (every
    /// plane of [`ConvexPlanes`] contains it) is exact. The triangulation is checked to be convex.
    fn on_surface(poly: &ConvexPolyhedron, pose: &Pose, p: Vector) -> Option<(f32, Vector)> {
        let (v, tris) = parry3d::transformation::try_convex_hull(poly.points()).unwrap();
        let p = pose.inverse_transform_point(p).as_dvec3();
        let mut best: Option<(f32, Vector)> = None;
        for t in &tris {
            let [a, b, c] = t.map(|i| v[i as usize].as_dvec3());
            let n = (b - a).cross(c - a);
            assert!(poly.points().iter().all(|q| n.normalize().dot(q.as_dvec3() - a) <= 1e-7), "not convex");
            let area = n.length_squared();
            let bary = [(b - p).cross(c - p).dot(n) / area, (c - p).cross(a - p).dot(n) / area];
            if bary[0].min(bary[1]).min(1.0 - bary[0] - bary[1]) > -1e-4 {
                let dist = (p - a).dot(n.normalize()).abs() as f32;
                if best.is_none_or(|(d, _)| dist < d) {
                    best = Some((dist, pose.rotation * n.normalize().as_vec3()));
                }
            }
        }
        best
    }

    /// Random rays at the hull: from outside (8-20 cm away, not unit, like the renderer's) toward a
    /// point within 4 cm of its centre, through one of its vertices (edges and corners, grazing),
    /// and from inside (a convex combination of the vertices, so strictly inside).
    fn random_ray(rng: &mut Stream, k: usize, centre: Vector, vertices: &[Vector]) -> Ray {
        match k % 3 {
            0 => {
                let from = centre + rng.vector().normalize_or(Vector::X) * (0.14 + 0.06 * rng.next());
                let to = centre + rng.vector() * 0.04;
                Ray::new(from, (to - from) * (1.0 + 0.5 * rng.next().abs()))
            }
            1 => {
                let v = vertices[(rng.0 % vertices.len() as u64) as usize];
                let from = centre + rng.vector().normalize_or(Vector::X) * 0.2;
                Ray::new(from, (v - from).normalize())
            }
            _ => {
                let w: Vec<f32> = vertices.iter().map(|_| rng.next().abs() + 0.01).collect();
                let inside = vertices.iter().zip(&w).map(|(v, w)| *v * *w).sum::<Vector>() / w.iter().sum::<f32>();
                Ray::new(inside, rng.vector().normalize_or(Vector::X))
            }
        }
    }

    /// How far from the surface parry's GJK cast may stop (m): its `eps_tol` is 1.2e-6, measured to
    /// its simplex, and it is seen to stop up to 2e-6 outside.
    const GJK_TOL: f32 = 3e-6;

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]

        /// The closed-form hull cast on random hulls and rays (see `random_ray`), proved exact and
        /// compared with parry's GJK cast.
        ///
        /// Exact: every plane contains the hull (its offset is the hull's support), so the ray
        /// cannot meet the hull before the cast's entry, nor at all when it misses; a hit on the
        /// hull's surface (within 1e-6 m of a triangle of its vertices) is then the first one. Its
        /// normal is the facet's, wherever the hit is inside a facet.
        ///
        /// Against parry: the same hit or miss, toi within 1e-5 relative (or 3e-6 m across the
        /// surface, GJK's own tolerance), normals within 0.5 degree or ours a normal of the hull at the hit (edges,
        /// corners, and faces where parry's normal is degrees off), except for grazing rays (either
        /// answer when our chord through the hull, or parry's hit off it, is under 1e-5 m) and
        /// where parry's hit is provably off the hull. parry 0.31's GJK ray
        /// cast is off by up to millimetres on about one ray in ten from outside and a few in a
        /// hundred aimed at vertices, mostly stopping short in front of the hull (the stagnation
        /// exit of `minkowski_ray_cast`); it also reports hits for rays passing millimetres off the
        /// hull and now and then misses from inside.
        #[test]
        fn closed_form_hull_casts_are_exact_and_agree_with_parry(seed in 1u64.., n in 5usize..60) {
            let mut rng = Stream(seed);
            let (shape, pose) = random_hull(&mut rng, n);
            let poly = shape.as_convex_polyhedron().unwrap();
            let planes = ConvexPlanes::new(poly, &pose).unwrap();
            let vertices: Vec<Vector> = poly.points().iter().map(|p| pose * *p).collect();
            let tol = 1e-6;
            for (plane, normal) in planes.normals.iter().enumerate() {
                let off = planes.groups[plane / 4][3].to_array()[plane % 4];
                let support =
                    vertices.iter().map(|v| normal.dot(*v - pose.translation)).fold(f32::NEG_INFINITY, f32::max);
                proptest::prop_assert!((support - off).abs() <= tol, "plane {} is not the hull's support", plane);
            }
            for k in 0..60 {
                let ray = random_ray(&mut rng, k, pose.translation, &vertices);
                let max_toi = 1.0;
                let ours = planes.cast(&ray, max_toi);
                let theirs =
                    shape.cast_ray_and_get_normal(&pose, &ray, max_toi, true).map(|h| (h.time_of_impact, h.normal));
                let (t_in, t_out, _) = planes.clip(&ray, f32::INFINITY);
                let grazing = (t_out - t_in).abs() <= 1e-5 / ray.dir.length();
                // Whether `n` is an outward normal of the hull at the point of `t`.
                let normal_at = |t: f32, n: Vector| supports(poly, &pose, ray.point_at(t), n, tol);
                if k % 3 == 2 {
                    proptest::prop_assert_eq!(ours, Some((0.0, -ray.dir.normalize())), "from inside");
                } else if let Some((t, n)) = ours {
                    let surface = on_surface(poly, &pose, ray.point_at(t));
                    proptest::prop_assert!(
                        surface.is_some_and(|(d, _)| d <= tol),
                        "hit {} off the surface by {:?}",
                        t,
                        surface
                    );
                    let on_edge = planes.normals.iter().filter(|p| normal_at(t, **p)).count() >= 2;
                    let facet = surface.unwrap().1;
                    let right = if on_edge { normal_at(t, n) } else { n.angle_between(facet) < 0.1f32.to_radians() };
                    proptest::prop_assert!(right, "normal {:?} vs the facet's {:?} at {}", n, facet, t);
                }
                // 1e-5 relative, or GJK's own stopping distance from the surface (`GJK_TOL`), which
                // is across the surface: along an oblique ray it is longer.
                let len = ray.dir.length();
                let cos = ours.map_or(1.0, |(_, n)| n.dot(ray.dir / len).abs());
                let close = |ta: f32, tb: f32| (ta - tb).abs() * len <= (1e-5 * tb * len).max(GJK_TOL / cos);
                // How far the point of `t` is outside the hull, beyond its farthest plane.
                let beyond = |t: f32| {
                    let o = ray.point_at(t) - pose.translation;
                    let off = |i: usize| planes.groups[i / 4][3].to_array()[i % 4];
                    planes.normals.iter().enumerate().map(|(i, n)| n.dot(o) - off(i)).fold(f32::NEG_INFINITY, f32::max)
                };
                // Grazing rays may go either way: ours hits through a chord under 1e-5 m, or
                // parry's hit is within 1e-5 m of the hull.
                let agree = match (ours, theirs) {
                    (Some((ta, _)), Some((tb, _))) => close(ta, tb),
                    (None, None) => true,
                    (Some(_), None) => grazing,
                    (None, Some((t, _))) => beyond(t) <= 1e-5,
                };
                if agree {
                    if let (Some((t, n)), Some((_, m))) = (ours, theirs) {
                        // Apart, ours must be a normal of the hull there: parry's then is one
                        // too (an edge, a corner) or is not (GJK reports its last search
                        // direction, which can be degrees off the face it stopped on).
                        let right = n.angle_between(m) < 0.5f32.to_radians() || normal_at(t, n);
                        proptest::prop_assert!(right, "normal {:?} vs parry {:?} at {}", n, m, t);
                    }
                } else if let Some((t, _)) = theirs.filter(|h| ours.is_none_or(|o| h.0 < o.0)) {
                    // parry's hit is before ours (or ours misses): it must be provably outside the
                    // hull, beyond one of its planes. (A later hit is wrong as ours is exact.)
                    let outside = beyond(t) > tol;
                    proptest::prop_assert!(outside, "parry {:?} vs ours {:?}: on the hull", theirs, ours);
                }
            }
        }
    }

    proptest::proptest! {
        /// Boxes as planes agree with parry's (exact) cuboid cast up to rounding: the same hit or
        /// miss but for rays grazing an edge (chord under 1e-6 m), hits within 1e-6 m across the
        /// face (a few roundings of metre-sized coordinates; parry turns the ray into the box's
        /// frame, this turns the box into the world's), the
        /// same face normal unless the hit is on an edge (entries into two faces within 1e-6).
        #[test]
        fn box_planes_agree_with_parrys_cuboid(
            half in proptest::array::uniform3(0.005f32..0.3), seed in 1u64.., inside in 0usize..4,
        ) {
            let mut rng = Stream(seed);
            let half = Vector::from(half);
            let axis = rng.vector().try_normalize().unwrap_or(Vector::Z);
            let pose = Pose::from_parts(rng.vector() * 0.5, Rotation::from_axis_angle(axis, 3.0 * rng.next()));
            let shape = SharedShape::cuboid(half.x, half.y, half.z);
            let planes = ConvexPlanes::cuboid(half, &pose);
            for _ in 0..40 {
                let from = match inside {
                    0 => pose * (rng.vector() * half * 0.99),
                    _ => rng.vector().normalize_or(Vector::X) * 1.5,
                };
                let to = pose * (rng.vector() * half * 1.2);
                let ray = Ray::new(from, (to - from) * (0.5 + rng.next().abs()));
                let ours = planes.cast(&ray, 10.0);
                let theirs =
                    shape.cast_ray_and_get_normal(&pose, &ray, 10.0, true).map(|h| (h.time_of_impact, h.normal));
                let (t_in, t_out, _) = planes.clip(&ray, f32::INFINITY);
                let len = ray.dir.length();
                match (ours, theirs) {
                    (Some((t, n)), Some((s, m))) => {
                        let across = (t - s).abs() * n.dot(ray.dir).abs();
                        proptest::prop_assert!(across <= 1e-6, "toi {} vs parry {}", t, s);
                        // Entries into the faces at the hit: two near `t` is an edge.
                        let o = ray.point_at(t) - pose.translation;
                        let on_face = |(p, i): (&Vector, usize)| (p.dot(o) - half[i / 2]).abs() < 1e-6;
                        let edge = planes.normals.iter().zip(0..).filter(|f| on_face(*f)).count() >= 2;
                        let same = n == m || (n - m).length() < 1e-5;
                        proptest::prop_assert!(same || edge, "normal {:?} vs parry {:?}", n, m);
                    }
                    (None, None) => {}
                    (a, b) => {
                        let grazing = (t_out - t_in).abs() * len <= 1e-6;
                        proptest::prop_assert!(grazing, "ours {:?} vs parry {:?}", a, b)
                    }
                }
            }
        }
    }

    #[test]
    fn a_box_hull_is_hit_at_its_face_with_the_face_normal() {
        let h = Vector::new(0.03, 0.01, 0.05);
        let corners: Vec<Vector> = (0..8)
            .map(|i| {
                Vector::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                )
            })
            .collect();
        let hull = SharedShape::convex_hull(&corners).unwrap();
        let pose = Pose::translation(0.1, 0.2, 0.3);
        let planes = ConvexPlanes::new(hull.as_convex_polyhedron().unwrap(), &pose).unwrap();
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let mut dir = Vector::ZERO;
                dir[axis] = -sign;
                // From 20 cm off the face, slightly off its centre.
                let from = pose.translation + Vector::new(0.003, -0.002, 0.004) - dir * 0.2;
                let (t, n) = planes.cast(&Ray::new(from, dir), 1.0).expect("a ray at a face hits it");
                let off = Vector::new(0.003, -0.002, 0.004)[axis] * sign;
                assert!((t - (0.2 - h[axis] + off)).abs() < 1e-6, "axis {axis} sign {sign}: {t}");
                assert!((n + dir).length() < 1e-6, "axis {axis} sign {sign}: {n:?}");
                // Beyond reach, and from inside.
                assert!(planes.cast(&Ray::new(from, dir), 0.2 - h[axis] + off - 1e-4).is_none());
                assert_eq!(planes.cast(&Ray::new(pose.translation, dir), 1.0), Some((0.0, -dir)));
            }
        }
        // Parallel to a face, just outside it: a miss.
        assert!(planes.cast(&Ray::new(pose.translation + Vector::new(-0.2, 0.0101, 0.0), Vector::X), 1.0).is_none());
    }
}
