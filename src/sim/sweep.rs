//! Exact linear casts, distances and contacts between the convex shapes of a simulated scene, for
//! the judge.
//!
//! parry 0.31's shape casts between two support-map shapes (`cast_shapes`) run a GJK iteration that
//! stops millimetres from the answer on a fair share of the judge's queries. A finger (a box) cast
//! at a nugget's hull came back more than 0.1 mm off on 2 859 of 6 085 casts, by up to 22 mm, and
//! 409 of 8 000 casts reported a contact for a finger passing beside the hull; box against box, 824
//! of 7 459 were off by more than 0.1 mm, the worst by 35 mm (`cargo run --release --example
//! parry_cast_errors`). Its `contact` misjudges overlap on about one box pair in a hundred. The
//! judge reads contacts, normals and collisions from these queries, so they must be right to the
//! micrometre: with parry's casts, 10 of 80 top nugget grasps and 10 of 80 potato ones that hold
//! were judged to fail (mostly `slip`, from a normal read off the wrong facet), and one of each the
//! other way round (seed-100 scenes).
//!
//! Every shape the scenes use is a convex hull of points grown by a radius ([`Rounded`]): boxes and
//! hulls (radius 0), capsules (a segment), balls (a point), rounded boxes (the inner box), and
//! cylinders, which are taken as prisms on a regular polygon of [`CYLINDER_SIDES`] sides inscribed in
//! the circle (at most 0.22 % of the radius inside it: 0.03 mm for a soap bottle's neck). Compounds
//! are lists of such parts. Two of them touch where the origin meets their Minkowski difference
//! `B - A`: the hull of the pairwise point differences grown by the sum of the radii. Moving `A` by
//! `t dir` meets `B` at the first `t` where the ray `t dir` enters that set, so a cast is one ray
//! cast onto the difference's facets (offset by the radius, with their edges as cylinders and
//! vertices as balls), and a distance is the origin's distance to it. Each hull vertex remembers
//! which pair of points it came from, so the contact point is the same combination of `B`'s points.
//!
//! The cost is a quickhull per pair of parts (about 0.2 ms for a finger against a potato's 72-point
//! hull), which is why the scene query filters pairs by bounding boxes first.

use std::collections::HashMap;

use parry3d::math::{Pose, Vector};
use parry3d::shape::Shape;

/// Sides of the polygon a cylinder's cross-section is taken as (see the module docs).
pub const CYLINDER_SIDES: usize = 48;

/// A convex shape in the world frame: the convex hull of `points`, grown by `radius`.
#[derive(Clone, Debug)]
pub struct Rounded {
    /// The hull's points (not necessarily all vertices of it), world frame.
    pub points: Vec<Vector>,
    /// Radius the hull is grown by (metres).
    pub radius: f32,
    /// World bounding box of the grown hull: lower corner.
    pub mins: Vector,
    /// Upper corner.
    pub maxs: Vector,
}

impl Rounded {
    /// The hull of `points` (at least one) grown by `radius`.
    pub fn new(points: Vec<Vector>, radius: f32) -> Rounded {
        let lo = points.iter().fold(Vector::splat(f32::INFINITY), |m, p| m.min(*p));
        let hi = points.iter().fold(Vector::splat(f32::NEG_INFINITY), |m, p| m.max(*p));
        Rounded { points, radius, mins: lo - Vector::splat(radius), maxs: hi + Vector::splat(radius) }
    }

    /// The mean of its points.
    pub fn centroid(&self) -> Vector {
        mean(&self.points)
    }

    /// This part translated by `shift`.
    pub fn translated(&self, shift: Vector) -> Rounded {
        Rounded {
            points: self.points.iter().map(|p| *p + shift).collect(),
            radius: self.radius,
            mins: self.mins + shift,
            maxs: self.maxs + shift,
        }
    }

    /// Whether the bounding boxes of `self` (grown by `margin`) and `other` overlap.
    pub fn boxes_within(&self, other: &Rounded, margin: f32) -> bool {
        (self.mins - Vector::splat(margin)).cmple(other.maxs).all()
            && (self.maxs + Vector::splat(margin)).cmpge(other.mins).all()
    }
}

/// The convex parts of `shape` placed at `pose`, or `None` for a shape this module does not know
/// (the caller then asks parry).
pub fn convex_parts(shape: &dyn Shape, pose: &Pose) -> Option<Vec<Rounded>> {
    let mut parts = Vec::new();
    push_parts(shape, pose, &mut parts).then_some(parts)
}

fn push_parts(shape: &dyn Shape, pose: &Pose, out: &mut Vec<Rounded>) -> bool {
    let place = |pts: &[Vector]| pts.iter().map(|p| pose.transform_point(*p)).collect::<Vec<_>>();
    if let Some(c) = shape.as_cuboid() {
        out.push(Rounded::new(place(&box_corners(c.half_extents)), 0.0));
    } else if let Some(rc) = shape.as_round_cuboid() {
        out.push(Rounded::new(place(&box_corners(rc.inner_shape.half_extents)), rc.border_radius));
    } else if let Some(p) = shape.as_convex_polyhedron() {
        out.push(Rounded::new(place(p.points()), 0.0));
    } else if let Some(rp) = shape.as_round_convex_polyhedron() {
        out.push(Rounded::new(place(rp.inner_shape.points()), rp.border_radius));
    } else if let Some(c) = shape.as_capsule() {
        out.push(Rounded::new(place(&[c.segment.a, c.segment.b]), c.radius));
    } else if let Some(b) = shape.as_ball() {
        out.push(Rounded::new(vec![pose.translation], b.radius));
    } else if let Some(c) = shape.as_cylinder() {
        // parry's cylinder axis is its local y.
        let ring = (0..CYLINDER_SIDES).map(|k| {
            let phi = std::f32::consts::TAU * k as f32 / CYLINDER_SIDES as f32;
            (c.radius * phi.cos(), c.radius * phi.sin())
        });
        let pts: Vec<Vector> =
            ring.flat_map(|(x, z)| [Vector::new(x, -c.half_height, z), Vector::new(x, c.half_height, z)]).collect();
        out.push(Rounded::new(place(&pts), 0.0));
    } else if let Some(compound) = shape.as_compound() {
        return compound.shapes().iter().all(|(part_pose, part)| push_parts(part.as_ref(), &(*pose * *part_pose), out));
    } else {
        return false;
    }
    true
}

fn box_corners(h: Vector) -> [Vector; 8] {
    std::array::from_fn(|k| {
        let s = |bit: usize| if k & bit == 0 { -1.0 } else { 1.0 };
        Vector::new(s(1) * h.x, s(2) * h.y, s(4) * h.z)
    })
}

/// Where a moving part first meets a static one.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// Distance travelled along the unit direction; 0 when the parts overlap at the start.
    pub toi: f32,
    /// The contact point on the static part's surface (world frame). At the start of an overlap:
    /// the static part's point nearest to the moving one's (inside it).
    pub point: Vector,
    /// Outward unit normal of the static part there (`-dir` at the start of an overlap).
    pub normal: Vector,
}

/// The first contact of `moving`, translated along the unit `dir`, with `fixed` within `max_toi`:
/// `Ok(None)` for none, `Err(Flat)` for a pair of flat parts (not two segments) this cannot cast.
pub fn cast(moving: &Rounded, dir: Vector, fixed: &Rounded, max_toi: f32) -> Result<Option<Sweep>, Flat> {
    let swept_lo = moving.mins.min(moving.mins + dir * max_toi);
    let swept_hi = moving.maxs.max(moving.maxs + dir * max_toi);
    if !(swept_lo.cmple(fixed.maxs).all() && swept_hi.cmpge(fixed.mins).all()) {
        return Ok(None);
    }
    // The quickhull below is the cost; most pairs a scene query offers pass beside each other,
    // which a separating axis across the path shows (it stays separating as the part moves).
    let across = fixed.centroid() - moving.centroid();
    if let Some(u) = (across - dir * across.dot(dir)).try_normalize() {
        if gap_along(moving, fixed, u) > 0.0 {
            return Ok(None);
        }
    }
    let diff = Difference::new(moving, fixed).ok_or(Flat)?;
    let Some((toi, on_core, normal)) = diff.cast(dir, max_toi) else { return Ok(None) };
    // At the start of an overlap the normal is `-dir`, not the fixed part's: its core point stands.
    let outward = if toi == 0.0 { Vector::ZERO } else { normal };
    Ok(Some(Sweep { toi, point: diff.fixed_point(&on_core, fixed, outward), normal }))
}

/// Two parts whose difference is flat but not that of two segments (two coplanar polygons): no
/// scene builds one; the caller asks parry.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Flat;

/// The nearest points of two parts: their distance (negative: how deep they overlap) and the
/// direction from `a` toward `b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Closest {
    /// Signed distance (metres): the gap between the surfaces, or minus the depth of the overlap
    /// (the shortest translation that separates them).
    pub distance: f32,
    /// The point of `a`'s surface nearest `b` (deepest into `b` when they overlap), world frame.
    pub point_a: Vector,
    /// Unit direction from `a` toward `b`: the outward normal of `a` at `point_a`, the direction
    /// in which `b` moves away from `a` the fastest.
    pub normal: Vector,
}

/// The nearest points of parts `a` and `b` when they are at most `margin` apart (or overlap),
/// else `None`: a quick separating axis spares the hull of pairs clearly farther apart.
pub fn closest_within(a: &Rounded, b: &Rounded, margin: f32) -> Result<Option<Closest>, Flat> {
    if let Some(u) = (b.centroid() - a.centroid()).try_normalize() {
        if gap_along(a, b, u) > margin {
            return Ok(None);
        }
    }
    closest(a, b).map(|c| (c.distance <= margin).then_some(c))
}

/// How far apart the parts' projections onto the unit `u` are, radii included: a lower bound on
/// their distance when positive.
fn gap_along(a: &Rounded, b: &Rounded, u: Vector) -> f32 {
    let ((a_lo, a_hi), (b_lo, b_hi)) = (span(&a.points, u), span(&b.points, u));
    (b_lo - a_hi).max(a_lo - b_hi) - a.radius - b.radius
}

/// The least and greatest projection of `points` onto `u`.
fn span(points: &[Vector], u: Vector) -> (f32, f32) {
    points.iter().map(|p| p.dot(u)).fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)))
}

/// The mean of `points` (the origin for none).
fn mean(points: &[Vector]) -> Vector {
    points.iter().copied().sum::<Vector>() / points.len().max(1) as f32
}

/// The nearest points of parts `a` and `b` (see [`Flat`] for the error).
pub fn closest(a: &Rounded, b: &Rounded) -> Result<Closest, Flat> {
    let diff = Difference::new(a, b).ok_or(Flat)?;
    let (inside, core) = diff.nearest_boundary();
    let c = core.position(&diff.verts);
    let len = c.length();
    // c = b - a for the nearest pair of core points; from inside, b leaves a the other way. Cores
    // that touch (a box resting on another) have no direction between them: the facet plane the
    // origin is farthest outside of (least inside) gives it, as a separating axis.
    let normal = if len < 1e-6 {
        diff.normals.iter().zip(&diff.offsets).max_by(|a, b| (-a.1).total_cmp(&-b.1)).map_or(Vector::Z, |(n, _)| -*n)
    } else if inside {
        -c / len
    } else {
        c / len
    };
    let distance = if inside { -len - diff.radius } else { len - diff.radius };
    let on_a = core.combine(&diff.pairs, |_, j| a.points[j]);
    Ok(Closest { distance, point_a: on_a + normal * a.radius, normal })
}

/// A point of a hull as a combination of at most three of its vertices: `(vertex, weight)`.
#[derive(Clone, Copy, Debug)]
struct Combination([(usize, f32); 3]);

impl Combination {
    fn vertex(v: usize) -> Self {
        Combination([(v, 1.0), (v, 0.0), (v, 0.0)])
    }

    fn position(&self, verts: &[Vector]) -> Vector {
        self.0.iter().map(|&(v, w)| verts[v] * w).sum()
    }

    /// The same combination of the source points `point(i, j)` of each vertex's pair.
    fn combine(&self, pairs: &[(usize, usize)], point: impl Fn(usize, usize) -> Vector) -> Vector {
        self.0.iter().map(|&(v, w)| point(pairs[v].0, pairs[v].1) * w).sum()
    }
}

/// The Minkowski difference `fixed - moving` of two parts: a core (a solid hull with outward
/// facet planes `normals[k] . x <= offsets[k]`, or a flat polygon, a segment or a point) grown by
/// `radius`.
struct Difference {
    verts: Vec<Vector>,
    /// For each vertex, the (fixed point, moving point) indices it is the difference of.
    pairs: Vec<(usize, usize)>,
    /// The core's surface triangles (a flat polygon's, once per side).
    tris: Vec<[usize; 3]>,
    normals: Vec<Vector>,
    offsets: Vec<f32>,
    /// The core's edges (a solid's: the creases between its facets).
    edges: Vec<(usize, usize)>,
    /// A solid's edges' two facet normals: the edge's cylinder holds the surface only where its
    /// normal lies between them (nowhere, for a diagonal across a flat face).
    wedges: Vec<(Vector, Vector)>,
    /// Whether the core has an inside (a solid hull).
    solid: bool,
    radius: f32,
}

impl Difference {
    /// `None` when the core is flat but not the difference of two segments (no scene shape is).
    fn new(moving: &Rounded, fixed: &Rounded) -> Option<Difference> {
        let radius = moving.radius + fixed.radius;
        let mut pts = Vec::with_capacity(fixed.points.len() * moving.points.len());
        let mut pairs = Vec::with_capacity(pts.capacity());
        for (i, f) in fixed.points.iter().enumerate() {
            for (j, m) in moving.points.iter().enumerate() {
                pts.push(*f - *m);
                pairs.push((i, j));
            }
        }
        if moving.points.len() <= 2 && fixed.points.len() <= 2 {
            return Some(Difference::of_segments(pts, pairs, radius));
        }
        Difference::hull(&pts, &pairs, radius)
    }

    /// The difference of two segments (or points: a segment degenerates to one): a parallelogram,
    /// a segment when they are parallel, or a point. `pts` are in (fixed, moving) order.
    fn of_segments(pts: Vec<Vector>, pairs: Vec<(usize, usize)>, radius: f32) -> Difference {
        let flat = |verts, pairs, tris: Vec<[usize; 3]>, normals: Vec<Vector>, offsets, edges| Difference {
            verts,
            pairs,
            tris,
            normals,
            offsets,
            edges,
            wedges: vec![],
            solid: false,
            radius,
        };
        let tiny = 1e-9;
        if pts.len() == 4 {
            // fixed i, moving j at index 2 i + j: going 00, 01, 11, 10 walks around the parallelogram.
            let ring = [pts[0], pts[1], pts[3], pts[2]];
            let ring_pairs = vec![pairs[0], pairs[1], pairs[3], pairs[2]];
            let (e1, e2) = (ring[1] - ring[0], ring[3] - ring[0]);
            let n = e1.cross(e2);
            // Not parallel: the sine of their angle above 1e-6.
            if e1.length() > tiny && e2.length() > tiny && n.length() > 1e-6 * e1.length() * e2.length() {
                let n = n.normalize();
                let o = n.dot(ring[0]);
                return flat(
                    ring.to_vec(),
                    ring_pairs,
                    vec![[0, 1, 2], [0, 2, 3], [0, 2, 1], [0, 3, 2]],
                    vec![n, n, -n, -n],
                    vec![o, o, -o, -o],
                    vec![(0, 1), (1, 2), (2, 3), (3, 0)],
                );
            }
        }
        // Parallel segments, a segment and a point, or two points: the extremes along the spread.
        let axis = pts.iter().map(|p| *p - pts[0]).max_by(|a, b| a.length_squared().total_cmp(&b.length_squared()));
        let axis = axis.unwrap_or(Vector::ZERO);
        if axis.length() <= tiny {
            return flat(vec![pts[0]], vec![pairs[0]], vec![], vec![], vec![], vec![]);
        }
        let along = |k: &usize| pts[*k].dot(axis);
        let lo = (0..pts.len()).min_by(|a, b| along(a).total_cmp(&along(b))).unwrap_or(0);
        let hi = (0..pts.len()).max_by(|a, b| along(a).total_cmp(&along(b))).unwrap_or(0);
        flat(vec![pts[lo], pts[hi]], vec![pairs[lo], pairs[hi]], vec![], vec![], vec![], vec![(0, 1)])
    }

    /// The solid hull of `pts`, or `None` when it is flat.
    fn hull(pts: &[Vector], pairs: &[(usize, usize)], radius: f32) -> Option<Difference> {
        let (verts, tris) = parry3d::transformation::try_convex_hull(pts).ok()?;
        let index: HashMap<[u32; 3], usize> =
            pts.iter().enumerate().rev().map(|(k, p)| (p.to_array().map(f32::to_bits), k)).collect();
        let source = |v: &Vector| {
            index.get(&v.to_array().map(f32::to_bits)).copied().unwrap_or_else(|| {
                // quickhull copies its input points; this is only a safety net.
                let gap = |k: usize| (pts[k] - *v).length_squared();
                (0..pts.len()).min_by(|&a, &b| gap(a).total_cmp(&gap(b))).unwrap_or(0)
            })
        };
        let vert_pairs = verts.iter().map(|v| pairs[source(v)]).collect();
        let inner = mean(&verts);
        let (mut normals, mut offsets, mut kept) = (Vec::new(), Vec::new(), Vec::new());
        let mut thinnest = f32::INFINITY;
        for t in &tris {
            let [a, b, c] = t.map(|i| verts[i as usize]);
            // A sliver has no normal (and the facets around it close the hull).
            let Some(mut n) = (b - a).cross(c - a).try_normalize() else { continue };
            if n.dot(a - inner) < 0.0 {
                n = -n;
            }
            // Each plane's offset is the hull's support along it: every plane contains the hull.
            let (lo, hi) = span(&verts, n);
            thinnest = thinnest.min(hi - lo);
            normals.push(n);
            offsets.push(hi);
            kept.push(t.map(|i| i as usize));
        }
        let extent = verts.iter().map(|p| (*p - inner).length()).fold(0.0, f32::max);
        if normals.len() < 4 || thinnest <= extent * 1e-4 {
            return None;
        }
        // The hull's edges (every triangle's, diagonals across a flat face too: leaving them out
        // would leave a gap of the radius times the crease angle between two facets nearly
        // coplanar) with their two facets' normals.
        let mut sides: HashMap<(usize, usize), Vec<usize>> = HashMap::new();
        for (k, t) in kept.iter().enumerate() {
            for (u, v) in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                sides.entry((u.min(v), u.max(v))).or_default().push(k);
            }
        }
        let mut creases: Vec<((usize, usize), (Vector, Vector))> = sides
            .into_iter()
            .filter_map(|(e, ks)| {
                let first = normals[*ks.first()?];
                let other = ks.iter().map(|&k| normals[k]).min_by(|a, b| a.dot(first).total_cmp(&b.dot(first)))?;
                Some((e, (first, other)))
            })
            .collect();
        creases.sort_unstable_by_key(|(e, _)| *e);
        let (edges, wedges) = creases.into_iter().unzip();
        Some(Difference { verts, pairs: vert_pairs, tris: kept, normals, offsets, edges, wedges, solid: true, radius })
    }

    /// Whether the origin is inside the core (only a solid has an inside), and the core's boundary
    /// point nearest the origin.
    fn nearest_boundary(&self) -> (bool, Combination) {
        let inside = self.solid && self.offsets.iter().all(|o| *o >= 0.0);
        let on_tris = self.tris.iter().map(|t| closest_on_triangle(Vector::ZERO, t.map(|i| self.verts[i]), *t));
        let on_edges =
            self.edges.iter().map(|&(u, v)| closest_on_segment(Vector::ZERO, self.verts[u], self.verts[v], u, v));
        let on_vertex = std::iter::once((self.verts[0], Combination::vertex(0)));
        let best = on_tris
            .chain(on_edges)
            .chain(on_vertex)
            .min_by(|a, b| a.0.length_squared().total_cmp(&b.0.length_squared()))
            .map_or(Combination::vertex(0), |(_, comb)| comb);
        (inside, best)
    }

    /// The first `t` in `[0, max_toi]` where the ray `t dir` enters the grown core: `t`, the core
    /// point nearest the entry, and the outward normal there.
    fn cast(&self, dir: Vector, max_toi: f32) -> Option<(f32, Combination, Vector)> {
        // Every plane grown by the radius contains the grown core: a ray that misses their
        // intersection misses it, and enters it no earlier.
        let (t_lo, t_hi, plane) = self.clip(dir, self.radius);
        if t_lo > t_hi || t_hi < 0.0 || t_lo > max_toi {
            return None;
        }
        if self.solid && self.radius == 0.0 {
            let Some(k) = plane.filter(|_| t_lo > 0.0) else {
                return Some((0.0, self.nearest_boundary().1, -dir));
            };
            // The entry point is on plane k; its facet (or a coplanar one) holds it.
            return Some((t_lo, self.nearest_on_facets(dir * t_lo), self.normals[k]));
        }
        let (inside, core) = self.nearest_boundary();
        if inside || core.position(&self.verts).length() <= self.radius {
            return Some((0.0, core, -dir));
        }
        self.cast_grown(dir, max_toi)
    }

    /// The grown core's entry as the first hit over its pieces: each facet pushed out by the radius,
    /// each edge as a cylinder, each vertex as a ball (the origin is outside all of them).
    fn cast_grown(&self, dir: Vector, max_toi: f32) -> Option<(f32, Combination, Vector)> {
        let r = self.radius;
        // The earliest piece: its time, core point, and the edge it is on (if one).
        let mut best: Option<(f32, Combination, Option<usize>)> = None;
        let mut offer = |t: f32, comb: Combination, edge: Option<usize>| {
            if (0.0..=max_toi).contains(&t) && best.is_none_or(|(b, _, _)| t < b) {
                best = Some((t, comb, edge));
            }
        };
        for (k, tri) in self.tris.iter().enumerate() {
            let n = self.normals[k];
            let nd = n.dot(dir);
            if nd >= 0.0 {
                continue;
            }
            let corners = tri.map(|i| self.verts[i]);
            let t = (n.dot(corners[0]) + r) / nd;
            let foot = dir * t - n * r;
            if let Some(w) = barycentric_inside(foot, corners) {
                offer(t, Combination([(tri[0], w[0]), (tri[1], w[1]), (tri[2], w[2])]), None);
            }
        }
        for (k, &(u, v)) in self.edges.iter().enumerate() {
            let (a, e) = (self.verts[u], self.verts[v] - self.verts[u]);
            let len2 = e.length_squared();
            if len2 == 0.0 {
                continue;
            }
            // Across the edge, the ray runs from -a (perpendicular part) along the perpendicular part
            // of dir: it enters the infinite cylinder around the edge where that is r from it.
            let perp = |x: Vector| x - e * (x.dot(e) / len2);
            if let Some(t) = entry_within(perp(-a), perp(dir), r) {
                let s = (dir * t - a).dot(e) / len2;
                if (0.0..=1.0).contains(&s) {
                    offer(t, Combination([(u, 1.0 - s), (v, s), (v, 0.0)]), Some(k));
                }
            }
        }
        for (k, v) in self.verts.iter().enumerate() {
            if let Some(t) = entry_within(-*v, dir, r) {
                offer(t, Combination::vertex(k), None);
            }
        }
        let (t, comb, edge) = best?;
        let normal = (dir * t - comb.position(&self.verts)).normalize_or(-dir);
        // An edge's cylinder ties with a facet pushed out beside it (they touch along the crease);
        // a rounding that lets the cylinder win a hit on the facet's side takes the facet's normal
        // and foot.
        if let Some(&(n1, n2)) = edge.and_then(|k| self.wedges.get(k)) {
            let spread = n1.dot(n2);
            if normal.dot(n1) < spread || normal.dot(n2) < spread {
                let facet = if normal.dot(n1) >= normal.dot(n2) { n1 } else { n2 };
                return Some((t, self.nearest_on_facets(dir * t - facet * r), facet));
            }
        }
        Some((t, comb, normal))
    }

    /// Where the line `t dir` enters and leaves the facet planes pushed out by `grow`, and the
    /// plane it enters last (`enter > exit` for a miss).
    fn clip(&self, dir: Vector, grow: f32) -> (f32, f32, Option<usize>) {
        let (mut t_in, mut t_out, mut plane) = (f32::NEG_INFINITY, f32::INFINITY, None);
        for (k, (n, o)) in self.normals.iter().zip(&self.offsets).enumerate() {
            let (nd, o) = (n.dot(dir), o + grow);
            if nd < 0.0 {
                let t = o / nd;
                if t > t_in {
                    (t_in, plane) = (t, Some(k));
                }
            } else if nd > 0.0 {
                t_out = t_out.min(o / nd);
            } else if o < 0.0 {
                return (f32::INFINITY, f32::NEG_INFINITY, None);
            }
        }
        (t_in, t_out, plane)
    }

    /// The point of the core's facets nearest `p` (on the surface), as a combination of vertices.
    fn nearest_on_facets(&self, p: Vector) -> Combination {
        self.tris
            .iter()
            .map(|t| closest_on_triangle(p, t.map(|i| self.verts[i]), *t))
            .min_by(|a, b| (a.0 - p).length_squared().total_cmp(&(b.0 - p).length_squared()))
            .map(|(_, comb)| comb)
            .unwrap_or(Combination::vertex(0))
    }

    /// The fixed part's surface point for a core point: its points combined as the core point's
    /// vertices are, pushed out by its own radius along `normal` (outward of the fixed part).
    fn fixed_point(&self, core: &Combination, fixed: &Rounded, normal: Vector) -> Vector {
        core.combine(&self.pairs, |i, _| fixed.points[i]) + normal * fixed.radius
    }
}

/// The point of segment `[a, b]` (vertex indices `u`, `v`) nearest `p`, with its vertex weights.
fn closest_on_segment(p: Vector, a: Vector, b: Vector, u: usize, v: usize) -> (Vector, Combination) {
    let e = b - a;
    let s = if e.length_squared() > 0.0 { ((p - a).dot(e) / e.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
    (a + e * s, Combination([(u, 1.0 - s), (v, s), (v, 0.0)]))
}

/// The first `t >= 0` where `from + t along` comes within `r` of the origin (`from` farther).
///
/// Solved from the closest approach, not the expanded quadratic: `|from|^2 - r^2` cancels to
/// nothing for a path passing near the origin, and its rounding (~1e-7 of `|from|^2`) would move a
/// tangent hit by micrometres (the square root of it), where this stays at the rounding of `from`.
fn entry_within(from: Vector, along: Vector, r: f32) -> Option<f32> {
    let speed2 = along.length_squared();
    if speed2 == 0.0 {
        return None;
    }
    let t_near = -from.dot(along) / speed2;
    let miss2 = (from + along * t_near).length_squared();
    if miss2 > r * r {
        return None;
    }
    let t = t_near - ((r * r - miss2) / speed2).sqrt();
    (t >= 0.0).then_some(t)
}

/// Barycentric weights of `p` (assumed on the triangle's plane) when it lies inside the triangle,
/// or outside by a rounding (a millionth of the weights): a point on a diagonal between two
/// coplanar triangles must not fall between them (the diagonal's cylinder holds no surface, see
/// `Difference::wedges`).
fn barycentric_inside(p: Vector, [a, b, c]: [Vector; 3]) -> Option<[f32; 3]> {
    let (v0, v1, v2) = (b - a, c - a, p - a);
    let (d00, d01, d11, d20, d21) = (v0.dot(v0), v0.dot(v1), v1.dot(v1), v2.dot(v0), v2.dot(v1));
    let denom = d00 * d11 - d01 * d01;
    if denom <= 0.0 {
        return None;
    }
    let v = (d11 * d20 - d01 * d21) / denom;
    let w = (d00 * d21 - d01 * d20) / denom;
    let u = 1.0 - v - w;
    let slack = -1e-6;
    (u >= slack && v >= slack && w >= slack).then_some([u, v, w])
}

/// The point of triangle `[a, b, c]` (vertex indices `idx`) nearest `p`, with its vertex weights
/// (Ericson, Real-Time Collision Detection, 5.1.5).
fn closest_on_triangle(p: Vector, [a, b, c]: [Vector; 3], idx: [usize; 3]) -> (Vector, Combination) {
    let comb = |wa: f32, wb: f32, wc: f32| Combination([(idx[0], wa), (idx[1], wb), (idx[2], wc)]);
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, comb(1.0, 0.0, 0.0));
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, comb(0.0, 1.0, 0.0));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, comb(1.0 - v, v, 0.0));
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, comb(0.0, 0.0, 1.0));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, comb(1.0 - w, 0.0, w));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, comb(0.0, 1.0 - w, w));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (a + ab * v + ac * w, comb(1.0 - v - w, v, w))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::raycast::{self, ConvexPlanes};
    use parry3d::bounding_volume::BoundingVolume;
    use parry3d::math::Rotation;
    use parry3d::query::Ray;
    use parry3d::shape::{ConvexPolyhedron, SharedShape};
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    // No part pair in these tests is flat (see `Flat`).
    fn cast(moving: &Rounded, dir: Vector, fixed: &Rounded, max_toi: f32) -> Option<Sweep> {
        super::cast(moving, dir, fixed, max_toi).expect("not flat")
    }

    fn closest(a: &Rounded, b: &Rounded) -> Closest {
        super::closest(a, b).expect("not flat")
    }

    fn rotation(rng: &mut ChaCha8Rng) -> Rotation {
        Rotation::from_scaled_axis(Vector::new(
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
            rng.random_range(-3.0..3.0),
        ))
    }

    fn vector(rng: &mut ChaCha8Rng, size: f32) -> Vector {
        Vector::new(rng.random_range(-size..size), rng.random_range(-size..size), rng.random_range(-size..size))
    }

    /// A box at a random pose near `centre`.
    fn random_box(rng: &mut ChaCha8Rng, centre: Vector) -> (Vector, Pose) {
        let half =
            Vector::new(rng.random_range(0.002..0.04), rng.random_range(0.002..0.04), rng.random_range(0.002..0.04));
        (half, Pose::from_parts(centre + vector(rng, 0.01), rotation(rng)))
    }

    /// A start `back` metres from near `centre` and a random direction that passes near it.
    fn approach(rng: &mut ChaCha8Rng, centre: Vector, back: f32) -> (Vector, Vector) {
        let dir = vector(rng, 1.0).try_normalize().unwrap_or(Vector::X);
        let aim = centre + vector(rng, 0.04);
        (aim - dir * back, dir)
    }

    fn corners_at(half: Vector, pose: &Pose) -> Vec<Vector> {
        box_corners(half).iter().map(|p| pose.transform_point(*p)).collect()
    }

    /// The exact entry and exit times of a box sweep: over the 15 separating axes of two boxes, the
    /// times where their projections overlap.
    fn sat_sweep(a: &[Vector], ra: Rotation, dir: Vector, b: &[Vector], rb: Rotation) -> (f32, f32) {
        let (xa, xb) =
            ([ra * Vector::X, ra * Vector::Y, ra * Vector::Z], [rb * Vector::X, rb * Vector::Y, rb * Vector::Z]);
        let mut axes: Vec<Vector> = xa.iter().chain(&xb).copied().collect();
        axes.extend(xa.iter().flat_map(|u| xb.iter().filter_map(move |v| u.cross(*v).try_normalize())));
        let (mut lo, mut hi) = (0.0f32, f32::INFINITY);
        for l in axes {
            let span = |pts: &[Vector]| {
                pts.iter()
                    .map(|p| p.dot(l))
                    .fold((f32::INFINITY, f32::NEG_INFINITY), |(lo, hi), x| (lo.min(x), hi.max(x)))
            };
            let ((amin, amax), (bmin, bmax), v) = (span(a), span(b), dir.dot(l));
            if v.abs() < 1e-9 {
                if amin > bmax || amax < bmin {
                    return (1.0, 0.0);
                }
                continue;
            }
            let (t1, t2) = ((bmax - amin) / v, (bmin - amax) / v);
            lo = lo.max(t1.min(t2));
            hi = hi.min(t1.max(t2));
        }
        (lo, hi)
    }

    /// The first contact of a moving convex polytope with a static one from their features: the
    /// moving vertices as rays onto the static hull, the static vertices as rays (backwards) onto
    /// the moving one, and every pair of edges (triangulation edges count: they lie on the surface).
    /// Edge parameters are accepted 1e-6 past their ends, so this never misses a contact the
    /// exact answer has.
    fn feature_sweep(a: &[Vector], dir: Vector, b: &[Vector], max_toi: f32) -> Option<f32> {
        let hull = |pts: &[Vector]| {
            let poly = ConvexPolyhedron::from_convex_hull(pts).expect("a solid hull");
            let (verts, tris) = parry3d::transformation::convex_hull(pts);
            let edges: Vec<(Vector, Vector)> = tris
                .iter()
                .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])])
                .map(|(u, v)| (verts[u as usize], verts[v as usize]))
                .collect();
            (ConvexPlanes::new(&poly, &Pose::IDENTITY).expect("planes"), edges)
        };
        let ((pa, ea), (pb, eb)) = (hull(a), hull(b));
        let mut best = f32::INFINITY;
        for v in a {
            if let Some((t, _)) = pb.cast(&Ray::new(*v, dir), max_toi) {
                best = best.min(t);
            }
        }
        for v in b {
            if let Some((t, _)) = pa.cast(&Ray::new(*v, -dir), max_toi) {
                best = best.min(t);
            }
        }
        for (p0, p1) in &ea {
            for (q0, q1) in &eb {
                // p0 + s (p1 - p0) + t dir = q0 + u (q1 - q0): three equations in (s, u, t).
                let m = parry3d::math::Mat3::from_cols(*p1 - *p0, *q0 - *q1, dir);
                let det = m.determinant();
                if det.abs() < 1e-12 {
                    continue;
                }
                let x = m.inverse() * (*q0 - *p0);
                let within = |s: f32| (-1e-6..=1.0 + 1e-6).contains(&s);
                if within(x.x) && within(x.y) && (0.0..=max_toi).contains(&x.z) {
                    best = best.min(x.z);
                }
            }
        }
        (best <= max_toi).then_some(best)
    }

    fn random_hull(rng: &mut ChaCha8Rng, centre: Vector) -> Vec<Vector> {
        let scale =
            Vector::new(rng.random_range(0.01..0.04), rng.random_range(0.01..0.04), rng.random_range(0.005..0.03));
        let rot = rotation(rng);
        (0..rng.random_range(8..40))
            .map(|_| centre + rot * (vector(rng, 1.0).normalize_or(Vector::X) * scale))
            .collect()
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(512))]

        /// Box against box: the same contact time as the separating-axis sweep (exact for boxes),
        /// within 1e-5 m, or within 1e-6 m across the contact face for a path nearly parallel to it
        /// (which turns a rounding of the face's offset into a longer stretch of path), and the same hit or miss but for grazing paths (an overlap shorter than
        /// 1e-5 m). The contact point is on the static box's surface and the normal is one of its
        /// face normals, or perpendicular to one of its edges at an edge or vertex contact.
        #[test]
        fn box_casts_match_the_separating_axis_sweep(seed in 0u64..u64::MAX) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let centre = Vector::new(0.1, -0.2, 0.35);
            let (hb, pb) = random_box(&mut rng, centre);
            let (ha, pa0) = random_box(&mut rng, Vector::ZERO);
            let (start, dir) = approach(&mut rng, centre, 0.1);
            let pa = Pose::from_parts(start + pa0.translation, pa0.rotation);
            let (a, b) = (corners_at(ha, &pa), corners_at(hb, &pb));
            let (lo, hi) = sat_sweep(&a, pa.rotation, dir, &b, pb.rotation);
            let max_toi = 0.2;
            let ours = cast(&Rounded::new(a, 0.0), dir, &Rounded::new(b, 0.0), max_toi);
            let exact = (lo <= hi && lo <= max_toi).then_some(lo);
            match (ours, exact) {
                (Some(s), Some(t)) => {
                    // A path at a grazing angle to the face it meets stretches a rounding of the
                    // face's offset into a long run of path: past 1e-5 m, the time must still be
                    // right to 1e-6 m across the face (seed 8168211175322178305: 0.24 deg, 11.6 um
                    // along the path, 0.05 um across).
                    let across = (s.toi - t).abs() * dir.dot(s.normal).abs();
                    proptest::prop_assert!(
                        (s.toi - t).abs() <= 1e-5 || across <= 1e-6,
                        "toi {} vs exact {} ({across} m across the face)",
                        s.toi,
                        t
                    );
                    let local = pb.inverse_transform_point(s.point);
                    let outside = (local.abs() - hb).max_element();
                    proptest::prop_assert!(outside.abs() <= 2e-6, "contact {local:?} off the box {hb:?} by {outside}");
                    if s.toi > 0.0 {
                        let n = pb.rotation.inverse() * s.normal;
                        // Outward: at the contact, the normal points to where the box is not.
                        proptest::prop_assert!(n.dot(local) > 0.0, "normal {n:?} at {local:?}");
                    }
                }
                (None, None) => {}
                _ => proptest::prop_assert!(hi - lo < 1e-5, "ours {ours:?}, exact {exact:?} ({lo}..{hi})"),
            }
        }

        /// Box against a random hull: the same contact time as the feature-pair sweep, within
        /// 1e-5 m (as for boxes). A miss where the reference hits must be grazing (the hull grown by 1e-5 m is
        /// hit); the reference accepts edges a hair past their ends, so it sees every hit ours does.
        /// The box starts clear of the hull (the reference cannot see an overlap without a vertex
        /// inside).
        #[test]
        fn hull_casts_match_the_feature_pairs(seed in 0u64..u64::MAX) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let centre = Vector::new(-0.3, 0.05, 0.2);
            let b = random_hull(&mut rng, centre);
            let (ha, pa0) = random_box(&mut rng, Vector::ZERO);
            // Hull and box are within 0.07 m of their centres, the aim within 0.07 m of the hull's.
            let (start, dir) = approach(&mut rng, centre, 0.25);
            let a = corners_at(ha, &Pose::from_parts(start + pa0.translation, pa0.rotation));
            let max_toi = 0.4;
            let (moving, fixed) = (Rounded::new(a.clone(), 0.0), Rounded::new(b.clone(), 0.0));
            let ours = cast(&moving, dir, &fixed, max_toi);
            let reference = feature_sweep(&a, dir, &b, max_toi);
            match (ours, reference) {
                (Some(s), Some(t)) => proptest::prop_assert!((s.toi - t).abs() <= 1e-5, "toi {} vs {}", s.toi, t),
                (None, None) => {}
                (Some(s), None) => proptest::prop_assert!(false, "ours hits at {}, the features miss", s.toi),
                (None, Some(t)) => {
                    let grown = Rounded::new(b, 1e-5);
                    proptest::prop_assert!(cast(&moving, dir, &grown, max_toi).is_some(), "missed a hit at {t}");
                }
            }
        }

        /// A ball against a box is a ray from its centre onto the box grown by its radius (a rounded
        /// box, cast in closed form by `raycast`): the same time, normal, and contact point (the
        /// hit pulled back onto the box).
        #[test]
        fn ball_against_box_is_a_ray_onto_the_rounded_box(seed in 0u64..u64::MAX) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let centre = Vector::new(0.2, 0.1, 0.3);
            let (hb, pb) = random_box(&mut rng, centre);
            let r = rng.random_range(0.001f32..0.02);
            let (start, dir) = approach(&mut rng, centre, 0.1);
            let rounded = SharedShape::round_cuboid(hb.x, hb.y, hb.z, r);
            let max_toi = 0.2;
            let ray = Ray::new(start, dir);
            let reference = raycast::cast_ray_and_get_normal(rounded.as_ref(), &pb, &ray, max_toi, true);
            let ours = cast(&Rounded::new(vec![start], r), dir, &Rounded::new(corners_at(hb, &pb), 0.0), max_toi);
            match (ours, reference) {
                (Some(s), Some(h)) if h.time_of_impact > 0.0 => {
                    proptest::prop_assert!((s.toi - h.time_of_impact).abs() <= 1e-5, "toi {} vs {}", s.toi, h.time_of_impact);
                    // Normals at an edge or corner turn by the hits' roundings (the reference's
                    // quadratic loses micrometres on tangent paths) over the radius.
                    let turn = 1e-3 + 2e-6 / r;
                    proptest::prop_assert!(s.normal.angle_between(h.normal) < turn, "normal {:?} vs {:?}", s.normal, h.normal);
                    let on_box = ray.point_at(h.time_of_impact) - h.normal * r;
                    proptest::prop_assert!((s.point - on_box).length() <= 1e-5 + turn * r, "point {:?} vs {:?}", s.point, on_box);
                }
                (Some(s), Some(_)) => proptest::prop_assert_eq!(s.toi, 0.0),
                (None, None) => {}
                (ours, reference) => {
                    // Only a path grazing the rounded box by a hair may differ.
                    let grown = raycast::cast_ray_and_get_normal(
                        SharedShape::round_cuboid(hb.x, hb.y, hb.z, r + 1e-5).as_ref(), &pb, &ray, max_toi, true);
                    let shrunk = raycast::cast_ray_and_get_normal(
                        SharedShape::round_cuboid(hb.x, hb.y, hb.z, r - 1e-5).as_ref(), &pb, &ray, max_toi, true);
                    proptest::prop_assert!(grown.is_some() && shrunk.is_none(), "ours {ours:?}, reference {reference:?}");
                }
            }
        }

        /// Capsule against capsule (segments: their difference is flat, see `FLAT_SPREAD`): the
        /// moving capsule's first contact is the earliest over balls spaced 0.05 mm along its segment
        /// (each a ray onto the static capsule grown by the ball's radius, exact in parry). The
        /// balls' union lies inside the capsule, so they meet it no earlier; they are at most
        /// 1e-4 m later (a ball chain's waist) but on grazing paths, and ours at most 1e-5 later
        /// (roundings, as for boxes).
        #[test]
        fn capsule_casts_match_a_chain_of_balls(seed in 0u64..u64::MAX) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let centre = Vector::new(0.0, 0.3, 0.1);
            let (q0, q1) = (centre + vector(&mut rng, 0.05), centre + vector(&mut rng, 0.05));
            let (ra, rb) = (rng.random_range(0.003f32..0.02), rng.random_range(0.003f32..0.02));
            let (start, dir) = approach(&mut rng, centre, 0.1);
            let (p0, p1) = (start + vector(&mut rng, 0.03), start + vector(&mut rng, 0.03));
            let max_toi = 0.2;
            let ours = cast(&Rounded::new(vec![p0, p1], ra), dir, &Rounded::new(vec![q0, q1], rb), max_toi);
            let grown = SharedShape::capsule(q0, q1, ra + rb);
            let steps = ((p1 - p0).length() / 5e-5).ceil().max(1.0) as usize;
            let reference = (0..=steps)
                .filter_map(|k| {
                    let ray = Ray::new(p0 + (p1 - p0) * (k as f32 / steps as f32), dir);
                    raycast::cast_ray(grown.as_ref(), &Pose::IDENTITY, &ray, max_toi, true)
                })
                .min_by(f32::total_cmp);
            match (ours, reference) {
                (Some(s), Some(t)) => {
                    proptest::prop_assert!(s.toi <= t + 1e-5 && s.toi >= t - 1e-4, "toi {} vs chain {}", s.toi, t);
                }
                (None, None) => {}
                (Some(s), None) => {
                    // A hit the chain misses grazes: the capsules just touch along the path.
                    let touch = cast(&Rounded::new(vec![p0, p1], ra - 1e-4), dir, &Rounded::new(vec![q0, q1], rb), max_toi);
                    proptest::prop_assert!(touch.is_none(), "ours hits at {}, the chain misses", s.toi);
                }
                (None, Some(t)) => proptest::prop_assert!(false, "ours misses, the chain hits at {t}"),
            }
        }

        /// The nearest points agree with the cast: moving the first part along the normal by the
        /// distance (back out by the depth when they overlap) brings the parts to touching, and a
        /// cast along the normal meets the second part at the distance, where the nearest point
        /// arrives. For box against ball the distance is the
        /// closed form (the ball centre's distance to the box, less the radius).
        #[test]
        fn closest_agrees_with_the_cast_and_the_closed_form(seed in 0u64..u64::MAX) {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let centre = Vector::new(0.1, 0.1, 0.1);
            let b = Rounded::new(random_hull(&mut rng, centre), 0.0);
            let near = centre + vector(&mut rng, 0.04);
            let (ha, pa) = random_box(&mut rng, near);
            let a = Rounded::new(corners_at(ha, &pa), rng.random_range(0.0f32..0.005));
            let c = closest(&a, &b);
            let moved = a.translated(c.normal * c.distance);
            let after = closest(&moved, &b);
            proptest::prop_assert!(after.distance.abs() <= 2e-6, "{c:?} then {after:?}");
            if c.distance > 1e-4 {
                // Straight at the nearest point, the path may touch the bare hull there only (a
                // vertex or an edge seen edge-on); grown by 0.01 mm, it is hit head-on.
                let grown = Rounded::new(b.points.clone(), 1e-5);
                let s = cast(&a, c.normal, &grown, 1.0);
                proptest::prop_assert!(s.is_some_and(|s| (s.toi - (c.distance - 1e-5)).abs() <= 2e-6), "{c:?}, cast {s:?}");
                // The point on a is where the contact happens, carried along.
                let s = s.unwrap();
                proptest::prop_assert!((c.point_a + c.normal * c.distance - s.point).length() <= 1e-4, "{c:?}, cast {s:?}");
            }
            let (hb, pb) = random_box(&mut rng, centre);
            let r = rng.random_range(0.001f32..0.02);
            let ball = Rounded::new(vec![centre + vector(&mut rng, 0.06)], r);
            let local = pb.inverse_transform_point(ball.points[0]);
            let q = local.abs() - hb;
            let exact = q.max(Vector::ZERO).length() + q.max_element().min(0.0) - r;
            let ours = closest(&ball, &Rounded::new(corners_at(hb, &pb), 0.0));
            proptest::prop_assert!((ours.distance - exact).abs() <= 2e-6, "{} vs {exact}", ours.distance);
        }
    }

    /// Two balls: the difference is a single point; casts and distances are closed forms.
    #[test]
    fn balls_against_balls_are_closed_forms() {
        let a = Rounded::new(vec![Vector::new(0.0, 0.0, 0.0)], 0.01);
        let b = Rounded::new(vec![Vector::new(0.1, 0.0, 0.0)], 0.02);
        let c = closest(&a, &b);
        assert!((c.distance - 0.07).abs() < 1e-7 && c.normal == Vector::X, "{c:?}");
        assert!((c.point_a - Vector::new(0.01, 0.0, 0.0)).length() < 1e-7);
        let s = cast(&a, Vector::X, &b, 1.0).expect("head on");
        assert!((s.toi - 0.07).abs() < 1e-6 && (s.normal + Vector::X).length() < 1e-6, "{s:?}");
        assert!((s.point - Vector::new(0.08, 0.0, 0.0)).length() < 1e-6, "{s:?}");
        assert!(cast(&a, Vector::Y, &b, 1.0).is_none());
        let overlapping = closest(&a, &Rounded::new(vec![Vector::new(0.02, 0.0, 0.0)], 0.02));
        assert!((overlapping.distance + 0.01).abs() < 1e-7, "{overlapping:?}");
    }

    /// A box resting exactly on another (the judge's neighbours on an object): touching, with the
    /// direction from the lower box toward the upper one straight up, from the facet between them.
    #[test]
    fn a_box_resting_on_another_touches_it_straight_up() {
        let bar = Rounded::new(corners_at(Vector::new(0.05, 0.02, 0.015), &Pose::translation(0.0, 0.0, 0.015)), 0.0);
        let cube = Rounded::new(corners_at(Vector::splat(0.02), &Pose::translation(0.03, 0.0, 0.05)), 0.0);
        let c = closest(&bar, &cube);
        assert!(c.distance.abs() < 1e-7, "{c:?}");
        assert!((c.normal - Vector::Z).length() < 1e-6, "{c:?}");
        assert!((c.point_a.z - 0.03).abs() < 1e-6 && c.point_a.x >= 0.01 - 1e-6, "{c:?}");
        let down = closest(&cube, &bar);
        assert!((down.normal + Vector::Z).length() < 1e-6, "{down:?}");
    }

    /// Every shape the scenes build has parts, placed where parry puts the shape.
    #[test]
    fn the_scenes_shapes_have_parts_where_parry_has_them() {
        let pose =
            Pose::from_parts(Vector::new(0.1, 0.2, 0.3), Rotation::from_scaled_axis(Vector::new(0.3, -0.5, 0.7)));
        let shapes = [
            SharedShape::cuboid(0.01, 0.02, 0.03),
            SharedShape::round_cuboid(0.01, 0.02, 0.03, 0.005),
            SharedShape::capsule(Vector::new(0.0, 0.0, -0.02), Vector::new(0.01, 0.0, 0.02), 0.004),
            SharedShape::cylinder(0.03, 0.012),
            SharedShape::ball(0.02),
            SharedShape::convex_hull(&[Vector::ZERO, Vector::X * 0.02, Vector::Y * 0.03, Vector::Z * 0.01]).unwrap(),
            SharedShape::compound(vec![
                (Pose::translation(0.0, 0.0, 0.05), SharedShape::ball(0.01)),
                (Pose::IDENTITY, SharedShape::cuboid(0.01, 0.01, 0.01)),
            ]),
        ];
        for shape in shapes {
            let parts = convex_parts(shape.as_ref(), &pose).expect("parts");
            // parry bounds a compound by its local box turned: compare with its parts' boxes.
            let aabb = match shape.as_compound() {
                Some(c) => c
                    .shapes()
                    .iter()
                    .map(|(p, s)| s.compute_aabb(&(pose * *p)))
                    .reduce(|a, b| a.merged(&b))
                    .expect("parts"),
                None => shape.compute_aabb(&pose),
            };
            let lo = parts.iter().fold(Vector::splat(f32::INFINITY), |m, p| m.min(p.mins));
            let hi = parts.iter().fold(Vector::splat(f32::NEG_INFINITY), |m, p| m.max(p.maxs));
            // Boxes of the parts: the shape's own box for straight shapes, within a cylinder's
            // polygon and a ball's corners otherwise.
            assert!((lo - aabb.mins).abs().max_element() < 0.003, "{shape:?}: {lo:?} vs {:?}", aabb.mins);
            assert!((hi - aabb.maxs).abs().max_element() < 0.003, "{shape:?}: {hi:?} vs {:?}", aabb.maxs);
        }
        assert!(convex_parts(SharedShape::halfspace(Vector::Z).as_ref(), &pose).is_none());
    }
}
