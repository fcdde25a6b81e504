//! Serialisable descriptions of the simulator's shapes and poses.
//!
//! A parry [`SharedShape`] cannot be written to disk, so every object and environment body keeps a
//! small [`ShapeDesc`] beside it from which the exact same shape is rebuilt: the primitives are
//! stored by their defining numbers (half extents, radii, end points) and convex hulls by their input
//! points, and parry rebuilds them deterministically. `f32` values round-trip exactly through JSON
//! (serde_json prints the shortest representation that reads back to the same bits), so a scene
//! read from `truth.json` renders byte for byte like the one that was written.

use parry3d::math::{Pose, Vector};
use parry3d::shape::SharedShape;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

pub use crate::pose::PoseDesc;

/// One part of a compound shape: a primitive at a pose in the compound's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartDesc {
    /// Pose of the part in the compound's frame.
    pub pose: PoseDesc,
    /// The part (a primitive or a convex hull; compounds do not nest).
    pub shape: ShapeDesc,
}

/// A shape by its defining numbers. All lengths in metres.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum ShapeDesc {
    /// A box centred at the origin.
    Cuboid {
        /// Half extents along x, y, z.
        half_extents: [f32; 3],
    },
    /// A box with rounded edges; `half_extents` are the OUTER half extents (border included).
    RoundCuboid {
        /// Outer half extents along x, y, z.
        half_extents: [f32; 3],
        /// Radius of the rounded edges and corners.
        border_radius: f32,
    },
    /// A segment `a`-`b` swept by a ball of `radius`.
    Capsule {
        /// First end point of the axis.
        a: [f32; 3],
        /// Second end point of the axis.
        b: [f32; 3],
        /// Radius.
        radius: f32,
    },
    /// A cylinder along the local y axis, centred at the origin.
    Cylinder {
        /// Half of the length along y.
        half_height: f32,
        /// Radius.
        radius: f32,
    },
    /// The convex hull of `points`.
    ConvexHull {
        /// The hull's input points (interior points are allowed).
        points: Vec<[f32; 3]>,
    },
    /// A union of parts, each at its own pose.
    Compound {
        /// The parts (at least one; no nested compounds).
        parts: Vec<PartDesc>,
    },
    /// A user's part (`PART.toml`): its closed triangle mesh, which the camera sees, and its convex
    /// decomposition, the shape of physics and of the judge's contact queries.
    Mesh {
        /// Vertices (m, body frame).
        vertices: Vec<[f32; 3]>,
        /// Triangles (vertex indices, counter-clockwise seen from outside).
        triangles: Vec<[u32; 3]>,
        /// The convex pieces, each by its points.
        hulls: Vec<Vec<[f32; 3]>>,
    },
}

fn check_positive(what: &str, values: &[f32]) -> Result<()> {
    if values.iter().all(|v| v.is_finite() && *v > 0.0) {
        Ok(())
    } else {
        Err(Error::param(format!("shape.{what}"), format!("must be finite and positive, got {values:?}")))
    }
}

impl ShapeDesc {
    /// Builds the parry shape. Invalid numbers (non-positive sizes, a degenerate hull, a nested or
    /// empty compound) are errors, never panics.
    pub fn to_shape(&self) -> Result<SharedShape> {
        match self {
            ShapeDesc::Cuboid { half_extents: h } => {
                check_positive("half_extents", h)?;
                Ok(SharedShape::cuboid(h[0], h[1], h[2]))
            }
            ShapeDesc::RoundCuboid { half_extents: h, border_radius: r } => {
                check_positive("half_extents", h)?;
                check_positive("border_radius", &[*r])?;
                if h.iter().any(|v| *v <= *r) {
                    return Err(Error::param("shape.border_radius", "must be smaller than every half extent"));
                }
                Ok(SharedShape::round_cuboid(h[0] - r, h[1] - r, h[2] - r, *r))
            }
            ShapeDesc::Capsule { a, b, radius } => {
                check_positive("radius", &[*radius])?;
                if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
                    return Err(Error::param("shape.capsule", "non-finite end point"));
                }
                Ok(SharedShape::capsule(Vector::from(*a), Vector::from(*b), *radius))
            }
            ShapeDesc::Cylinder { half_height, radius } => {
                check_positive("cylinder", &[*half_height, *radius])?;
                Ok(SharedShape::cylinder(*half_height, *radius))
            }
            ShapeDesc::ConvexHull { points } => {
                if points.len() < 4 || points.iter().flatten().any(|v| !v.is_finite()) {
                    return Err(Error::param("shape.points", "a convex hull needs at least 4 finite points"));
                }
                let pts: Vec<Vector> = points.iter().map(|p| Vector::from(*p)).collect();
                let (lo, hi) = pts.iter().fold((pts[0], pts[0]), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
                if (hi - lo).min_element() <= 0.0 {
                    return Err(Error::param("shape.points", "degenerate convex hull (flat or collinear points)"));
                }
                SharedShape::convex_hull(&pts)
                    .ok_or_else(|| Error::param("shape.points", "degenerate convex hull (flat or collinear points)"))
            }
            ShapeDesc::Compound { parts } => {
                if parts.is_empty() {
                    return Err(Error::param("shape.parts", "a compound needs at least one part"));
                }
                let mut built = Vec::with_capacity(parts.len());
                for part in parts {
                    if matches!(part.shape, ShapeDesc::Compound { .. }) {
                        return Err(Error::param("shape.parts", "compounds do not nest"));
                    }
                    built.push((part.pose.to_pose()?, part.shape.to_shape()?));
                }
                Ok(SharedShape::compound(built))
            }
            ShapeDesc::Mesh { hulls, .. } => {
                if hulls.is_empty() {
                    return Err(Error::param("shape.hulls", "a mesh part needs at least one hull"));
                }
                let mut built = Vec::with_capacity(hulls.len());
                for points in hulls {
                    built.push((Pose::IDENTITY, ShapeDesc::ConvexHull { points: points.clone() }.to_shape()?));
                }
                Ok(SharedShape::compound(built))
            }
        }
    }

    /// The shape the camera sees when it is not [`ShapeDesc::to_shape`]'s: a mesh part's triangle
    /// mesh (the hulls only bound it). `None` for every other shape.
    pub fn render_shape(&self) -> Result<Option<SharedShape>> {
        let ShapeDesc::Mesh { vertices, triangles, .. } = self else { return Ok(None) };
        if vertices.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::param("shape.vertices", "non-finite vertex"));
        }
        let pts: Vec<Vector> = vertices.iter().map(|v| Vector::from(*v)).collect();
        SharedShape::trimesh(pts, triangles.clone())
            .map(Some)
            .map_err(|e| Error::param("shape.triangles", format!("not a triangle mesh: {e:?}")))
    }

    /// A mesh part's mass properties at total `mass`, from the closed mesh (not the hulls); `None`
    /// for every other shape (their own shape's are right).
    pub fn mesh_mass_properties(&self, mass: f32) -> Option<parry3d::mass_properties::MassProperties> {
        let ShapeDesc::Mesh { vertices, triangles, .. } = self else { return None };
        Some(super::part::mesh_mass_properties(vertices, triangles, mass))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d::math::Rotation;

    #[test]
    fn pose_round_trips_through_json_exactly() {
        let pose =
            Pose::from_parts(Vector::new(0.1234567, -0.3, 1e-7), Rotation::from_euler(glam_order(), 0.3, 1.1, -2.0));
        let desc = PoseDesc::from_pose(&pose);
        let json = serde_json::to_string(&desc).unwrap();
        let back: PoseDesc = serde_json::from_str(&json).unwrap();
        assert_eq!(back, desc);
        let p2 = back.to_pose().unwrap();
        assert_eq!(p2.translation, pose.translation);
        assert_eq!(p2.rotation, pose.rotation);
    }

    fn glam_order() -> parry3d::glamx::EulerRot {
        parry3d::glamx::EulerRot::XYZ
    }

    #[test]
    fn invalid_descriptions_are_errors() {
        assert!(ShapeDesc::Cuboid { half_extents: [0.1, -1.0, 0.1] }.to_shape().is_err());
        assert!(ShapeDesc::RoundCuboid { half_extents: [0.1, 0.01, 0.1], border_radius: 0.02 }.to_shape().is_err());
        let flat =
            ShapeDesc::ConvexHull { points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 1.0, 0.0]] };
        assert!(flat.to_shape().is_err());
        assert!(ShapeDesc::Compound { parts: vec![] }.to_shape().is_err());
        let bad_q = PoseDesc { translation: [0.0; 3], rotation: [0.0, 0.0, 0.0, 2.0] };
        assert!(bad_q.to_pose().is_err());
    }

    #[test]
    fn round_cuboid_half_extents_are_outer_extents() {
        let s = ShapeDesc::RoundCuboid { half_extents: [0.03, 0.02, 0.09], border_radius: 0.01 }.to_shape().unwrap();
        let aabb = s.compute_local_aabb();
        assert!((aabb.maxs.x - 0.03).abs() < 1e-6 && (aabb.maxs.z - 0.09).abs() < 1e-6, "{aabb:?}");
    }
}
