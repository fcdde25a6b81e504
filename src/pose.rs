//! Rigid poses: the one description of a pose ([`PoseDesc`]) that simulated bodies, a cell's
//! camera and a real camera's `--camera-pose FILE` all use, and the readers of pose files.
//!
//! A camera pose is **camera to world**: a camera-frame point `p` (x right, y down, z forward) is
//! the world point `R p + t`, world z up (against gravity). Two file formats (`docs/formats.md`):
//! - the ARC 2017 4x4 text matrix (`camera-N.pose.txt`): four rows of four whitespace-separated
//!   numbers, `[R t; 0 0 0 1]`;
//! - TOML or JSON `{translation = [x, y, z], rotation = [qx, qy, qz, qw]}` (metres, a unit
//!   quaternion), the cell file's `[camera] pose` table.
//!
//! What is refused, each with a one-line error naming the file: a non-finite number, a matrix row
//! count or row length other than four, a last row other than `0 0 0 1`, a 3x3 part that is not a
//! rotation (any entry of `R^T R - I` above [`ROTATION_TOLERANCE`] or `|det R - 1|` above it: a
//! reflection or a scaled matrix), a quaternion whose norm is off 1 by more than
//! [`QUATERNION_TOLERANCE`].

use std::path::Path;

use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Largest pose file read (bytes): a pose is one line or four.
const MAX_POSE_BYTES: u64 = 64 * 1024;

/// How far a matrix may be from a rotation: the largest entry of `R^T R - I` and `|det R - 1|`.
/// Calibrated poses written with 8-9 significant digits (the ARC files) are within 1e-6; 1e-3
/// still catches a scaled, sheared or mirrored matrix (any of those is off by 1e-2 or more).
pub const ROTATION_TOLERANCE: f64 = 1e-3;

/// How far a quaternion's norm may be from 1. A quaternion is stored as given (not renormalised)
/// in the simulator, so that round trips are exact; 1e-3 lets 4-digit hand-typed values through.
pub const QUATERNION_TOLERANCE: f64 = 1e-3;

/// A rigid body pose: translation (metres) and rotation as a unit quaternion `[x, y, z, w]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseDesc {
    /// Translation in metres.
    pub translation: [f32; 3],
    /// Unit quaternion `[x, y, z, w]`.
    pub rotation: [f32; 4],
}

impl PoseDesc {
    /// The identity pose.
    pub const IDENTITY: PoseDesc = PoseDesc { translation: [0.0; 3], rotation: [0.0, 0.0, 0.0, 1.0] };

    /// The description of `pose` (exact: the same floats).
    pub fn from_pose(pose: &Pose) -> PoseDesc {
        let t = pose.translation;
        let q = pose.rotation;
        PoseDesc { translation: [t.x, t.y, t.z], rotation: [q.x, q.y, q.z, q.w] }
    }

    /// Checks that the numbers are finite and the quaternion's norm is within
    /// [`QUATERNION_TOLERANCE`] of 1; the error says which.
    pub fn validate(&self) -> Result<()> {
        let all = self.translation.iter().chain(self.rotation.iter());
        if all.clone().any(|v| !v.is_finite()) {
            return Err(Error::param("pose", "non-finite translation or rotation"));
        }
        let norm = self.rotation.iter().map(|&v| f64::from(v) * f64::from(v)).sum::<f64>().sqrt();
        if (norm - 1.0).abs() > QUATERNION_TOLERANCE {
            return Err(Error::param(
                "pose.rotation",
                format!("quaternion [qx, qy, qz, qw] has norm {norm:.6}, not 1 (tolerance {QUATERNION_TOLERANCE})"),
            ));
        }
        Ok(())
    }

    /// The simulator's pose, after [`PoseDesc::validate`] (the quaternion is used as stored, not
    /// renormalised, so that round trips are exact).
    pub fn to_pose(&self) -> Result<Pose> {
        self.validate()?;
        let [x, y, z, w] = self.rotation;
        Ok(Pose::from_parts(Vector::from(self.translation), Rotation::from_xyzw(x, y, z, w)))
    }

    /// The rotation as a 3x3 matrix in `f64` (the quaternion normalised first), row-major:
    /// `m[i][j]` is world axis `i`'s component of camera axis `j`.
    pub fn rotation_matrix(&self) -> [[f64; 3]; 3] {
        let [x, y, z, w] = self.rotation.map(f64::from);
        let q = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(w, x, y, z));
        let r = q.to_rotation_matrix();
        let m = r.matrix();
        std::array::from_fn(|i| std::array::from_fn(|j| m[(i, j)]))
    }

    /// The translation in `f64`.
    pub fn translation_f64(&self) -> [f64; 3] {
        self.translation.map(f64::from)
    }

    /// The pose of a 4x4 homogeneous matrix `[R t; 0 0 0 1]` (row-major), checked as the module
    /// docs say; the error says what is wrong.
    pub fn from_matrix(m: &[[f64; 4]; 4]) -> Result<PoseDesc> {
        if m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(Error::param("pose", "the matrix has a non-finite entry"));
        }
        if m[3] != [0.0, 0.0, 0.0, 1.0] {
            return Err(Error::param("pose", format!("the last row is {:?}, not [0, 0, 0, 1]", m[3])));
        }
        let r = Matrix3::from_fn(|i, j| m[i][j]);
        let err = (r.transpose() * r - Matrix3::identity()).abs().max();
        let det = r.determinant();
        if err > ROTATION_TOLERANCE || (det - 1.0).abs() > ROTATION_TOLERANCE {
            return Err(Error::param(
                "pose",
                format!(
                    "the 3x3 part is not a rotation: max |R^T R - I| = {err:.2e}, det = {det:.6} (tolerance {ROTATION_TOLERANCE})"
                ),
            ));
        }
        // The nearest rotation (within the tolerance, the matrix itself to ~1e-3).
        let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix(&r));
        let q = q.quaternion();
        Ok(PoseDesc {
            translation: [m[0][3] as f32, m[1][3] as f32, m[2][3] as f32],
            rotation: [q.i as f32, q.j as f32, q.k as f32, q.w as f32],
        })
    }

    /// The 4x4 homogeneous matrix (row-major) of this pose.
    pub fn to_matrix(&self) -> [[f64; 4]; 4] {
        let r = self.rotation_matrix();
        let t = self.translation_f64();
        let mut m = [[0.0; 4]; 4];
        for i in 0..3 {
            m[i][..3].copy_from_slice(&r[i]);
            m[i][3] = t[i];
        }
        m[3][3] = 1.0;
        m
    }

    /// A camera-frame point in the world frame.
    pub fn transform_point(&self, p: [f64; 3]) -> [f64; 3] {
        let r = self.rotation_matrix();
        let t = self.translation_f64();
        let v = Matrix3::from_fn(|i, j| r[i][j]) * Vector3::from(p) + Vector3::from(t);
        [v.x, v.y, v.z]
    }

    /// A camera-frame direction in the world frame.
    pub fn transform_vector(&self, d: [f64; 3]) -> [f64; 3] {
        let r = self.rotation_matrix();
        std::array::from_fn(|i| r[i][0] * d[0] + r[i][1] * d[1] + r[i][2] * d[2])
    }

    /// Reads a camera-to-world pose file (either format of the module docs); every error names the
    /// file and what is wrong in one line.
    pub fn load(path: &Path) -> Result<PoseDesc> {
        let len = std::fs::metadata(path).map_err(|e| Error::io(path, e))?.len();
        if len > MAX_POSE_BYTES {
            return Err(Error::format(path, format!("{len} bytes: a pose file is at most {MAX_POSE_BYTES}")));
        }
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        PoseDesc::parse(&text).map_err(|reason| Error::format(path, reason))
    }

    /// Parses pose text: a 4x4 matrix when every token is a number, JSON when it starts with `{`,
    /// else TOML. The error is one line without the file name.
    pub fn parse(text: &str) -> std::result::Result<PoseDesc, String> {
        let trimmed = text.trim_start();
        let numeric = !trimmed.is_empty() && text.split_whitespace().all(|t| t.parse::<f64>().is_ok());
        let desc = if numeric {
            let m = parse_matrix(text)?;
            return PoseDesc::from_matrix(&m).map_err(|e| reason_of(&e));
        } else if trimmed.starts_with('{') {
            serde_json::from_str::<PoseDesc>(text).map_err(|e| format!("not a pose JSON object: {e}"))?
        } else {
            toml::from_str::<PoseDesc>(text)
                .map_err(|e| format!("neither a 4x4 matrix nor a pose table: {}", e.message().replace('\n', " ")))?
        };
        desc.validate().map_err(|e| reason_of(&e))?;
        Ok(desc)
    }
}

/// The reason of a parameter error, without the `parameter `pose`:` prefix (the file is named
/// instead).
fn reason_of(e: &Error) -> String {
    match e {
        Error::InvalidParameter { name, reason } => format!("{name}: {reason}"),
        other => other.to_string(),
    }
}

/// Four non-empty lines of four numbers each (blank lines are skipped).
fn parse_matrix(text: &str) -> std::result::Result<[[f64; 4]; 4], String> {
    let rows: Vec<Vec<f64>> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| l.split_whitespace().map(|t| t.parse::<f64>().expect("checked numeric")).collect())
        .collect();
    if rows.len() != 4 {
        return Err(format!("a 4x4 pose matrix has 4 rows, this one has {}", rows.len()));
    }
    let mut m = [[0.0; 4]; 4];
    for (i, row) in rows.iter().enumerate() {
        if row.len() != 4 {
            return Err(format!("row {} of the 4x4 pose matrix has {} numbers, not 4", i + 1, row.len()));
        }
        m[i].copy_from_slice(row);
    }
    Ok(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_matrix_round_trips_through_the_quaternion() {
        // 30 degrees about world x after looking down: a tilted camera.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let m = [[1.0, 0.0, 0.0, 0.1], [0.0, -c, s, -0.2], [0.0, -s, -c, 0.7], [0.0, 0.0, 0.0, 1.0]];
        let back = PoseDesc::from_matrix(&m).unwrap().to_matrix();
        for i in 0..4 {
            for j in 0..4 {
                assert!((back[i][j] - m[i][j]).abs() < 1e-6, "{i},{j}: {} vs {}", back[i][j], m[i][j]);
            }
        }
    }

    #[test]
    fn non_rotations_are_refused_with_the_reason() {
        let mirror = [[-1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
        assert!(PoseDesc::from_matrix(&mirror).unwrap_err().to_string().contains("det"));
        let scaled = [[1.01, 0.0, 0.0, 0.0], [0.0, 1.01, 0.0, 0.0], [0.0, 0.0, 1.01, 0.0], [0.0, 0.0, 0.0, 1.0]];
        assert!(PoseDesc::from_matrix(&scaled).unwrap_err().to_string().contains("not a rotation"));
        let mut nan = mirror;
        nan[0][3] = f64::NAN;
        assert!(PoseDesc::from_matrix(&nan).unwrap_err().to_string().contains("non-finite"));
        let q = PoseDesc { translation: [0.0; 3], rotation: [0.0, 0.0, 0.0, 1.1] };
        assert!(q.validate().unwrap_err().to_string().contains("norm"));
    }
}
