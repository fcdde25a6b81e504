//! The gravity-aligned view of a frame: its points reprojected into a virtual pinhole camera that
//! looks straight down world -z (see the module docs of [`super`] for the choices).

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::{Error, Result};
use crate::pose::PoseDesc;

/// No source pixel (a virtual pixel without a reading).
pub const NO_SOURCE: u32 = u32::MAX;

/// Nearest a point may be to the virtual camera along its axis (metres): nearer ones (or behind
/// it) cannot be projected stably and are dropped.
const MIN_VIRTUAL_DEPTH: f64 = 0.01;

/// The virtual image is at most this many times the original's width and height: points that
/// project farther from the workspace centre are dropped (they are more than a whole original
/// image away from the objects, and a camera near horizontal would otherwise ask for an unbounded
/// image).
const MAX_SIZE_FACTOR: usize = 2;

/// A frame seen from the virtual downward camera.
#[derive(Clone, Debug)]
pub struct AlignedView {
    /// Depth along the virtual camera's axis, i.e. height below the virtual camera (metres, `NaN`
    /// = no reading).
    pub depth: DepthMap,
    /// The virtual camera's intrinsics (square pixels, the real `fx`).
    pub intrinsics: Intrinsics,
    /// The workspace carried over: a virtual pixel is an object iff its source pixel was.
    pub objects: Mask,
    /// Per virtual pixel (row-major), the index `v * width + u` of the original pixel whose point
    /// it shows, or [`NO_SOURCE`].
    pub source: Vec<u32>,
    /// How many virtual pixels were filled as sampling gaps.
    pub filled: usize,
    /// Virtual camera to world.
    pub virtual_to_world: Isometry3<f64>,
    /// Real camera to world.
    pub camera_to_world: Isometry3<f64>,
}

/// The pose as an `f64` isometry (the quaternion normalised).
pub fn isometry(pose: &PoseDesc) -> Isometry3<f64> {
    let r = pose.rotation_matrix();
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_fn(|i, j| r[i][j]));
    let t = pose.translation_f64();
    Isometry3::from_parts(Translation3::new(t[0], t[1], t[2]), UnitQuaternion::from_rotation_matrix(&rot))
}

/// The virtual camera's rotation (camera to world): its z axis is world -z; its x axis is the
/// real camera's x axis laid flat (so the view keeps the original's left and right), or world x
/// when the real x axis is (nearly) vertical.
pub fn downward_rotation(camera_to_world: &Isometry3<f64>) -> Rotation3<f64> {
    let real_x = camera_to_world.rotation * Vector3::x();
    let flat = Vector3::new(real_x.x, real_x.y, 0.0);
    let x = if flat.norm() > 1e-3 { flat.normalize() } else { Vector3::x() };
    let z = -Vector3::z();
    let y = z.cross(&x);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

impl AlignedView {
    /// Reprojects `depth` (seen with `k` from `pose`, camera to world) into the downward virtual
    /// camera, carrying `objects` (`None` = every pixel with a reading) along.
    pub fn build(depth: &DepthMap, k: &Intrinsics, objects: Option<&Mask>, pose: &PoseDesc) -> Result<AlignedView> {
        k.validate()?;
        k.check_size(depth.width(), depth.height())?;
        pose.validate()?;
        if let Some(m) = objects {
            m.check_size(depth.width(), depth.height(), "object mask vs depth image")?;
        }
        let (w, h) = (depth.width(), depth.height());
        let camera_to_world = isometry(pose);
        let is_object = |i: usize| objects.is_none_or(|m| m.data()[i]);

        // Every reading in the world frame.
        let mut world: Vec<(u32, Point3<f64>)> = Vec::with_capacity(depth.valid_count());
        for (i, &z) in depth.data().iter().enumerate() {
            if z.is_nan() {
                continue;
            }
            let p = k.deproject((i % w) as f64, (i / w) as f64, f64::from(z));
            world.push((i as u32, camera_to_world * Point3::from(p)));
        }

        // Centred over the objects (every reading when no pixel is an object), at the real
        // camera's distance from them: the same metres per pixel there as the original image.
        let centre_of = |pts: &mut dyn Iterator<Item = &Point3<f64>>| {
            let (mut sum, mut n) = (Vector3::zeros(), 0usize);
            for p in pts {
                sum += p.coords;
                n += 1;
            }
            (n > 0).then(|| Point3::from(sum / n as f64))
        };
        let centre = centre_of(&mut world.iter().filter(|(i, _)| is_object(*i as usize)).map(|(_, p)| p))
            .or_else(|| centre_of(&mut world.iter().map(|(_, p)| p)))
            .unwrap_or_else(|| camera_to_world * Point3::new(0.0, 0.0, 1.0));
        let height = (camera_to_world.translation.vector - centre.coords).norm().max(MIN_VIRTUAL_DEPTH * 10.0);
        let rotation = downward_rotation(&camera_to_world);
        let origin = Translation3::new(centre.x, centre.y, centre.z + height);
        let virtual_to_world = Isometry3::from_parts(origin, UnitQuaternion::from_rotation_matrix(&rotation));
        let world_to_virtual = virtual_to_world.inverse();

        // Project (principal point at the centre for now), then size the image to the points.
        let f = k.fx;
        let (max_u, max_v) = ((MAX_SIZE_FACTOR * w) as f64, (MAX_SIZE_FACTOR * h) as f64);
        let mut projected: Vec<(u32, f64, f64, f64)> = Vec::with_capacity(world.len());
        let (mut lo_u, mut lo_v, mut hi_u, mut hi_v) =
            (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (i, p) in &world {
            let q = world_to_virtual * p;
            if q.z < MIN_VIRTUAL_DEPTH {
                continue;
            }
            let (u, v) = (f * q.x / q.z, f * q.y / q.z);
            if u.abs() > max_u / 2.0 || v.abs() > max_v / 2.0 {
                continue;
            }
            lo_u = lo_u.min(u);
            lo_v = lo_v.min(v);
            hi_u = hi_u.max(u);
            hi_v = hi_v.max(v);
            projected.push((*i, u, v, q.z));
        }
        if projected.is_empty() {
            return Err(Error::Usage(
                "camera pose: no reading of the frame lies below the downward virtual camera".into(),
            ));
        }
        let (cx, cy) = (-lo_u.round() + 1.0, -lo_v.round() + 1.0);
        let vw = (hi_u.round() + cx) as usize + 2;
        let vh = (hi_v.round() + cy) as usize + 2;
        let intrinsics = Intrinsics::new(vw, vh, f, f, cx, cy)?;

        // Z-buffer: the nearest point wins its pixel.
        let mut z = vec![f32::NAN; vw * vh];
        let mut source = vec![NO_SOURCE; vw * vh];
        for &(i, u, v, d) in &projected {
            let (pu, pv) = ((u + cx).round() as usize, (v + cy).round() as usize);
            let j = pv * vw + pu;
            let d = d as f32;
            if z[j].is_nan() || d < z[j] {
                z[j] = d;
                source[j] = i;
            }
        }
        let filled = fill_sampling_gaps(&mut z, &mut source, vw, vh, w);
        let depth_v = DepthMap::new(vw, vh, z)?;
        let data: Vec<bool> = source.iter().map(|&s| s != NO_SOURCE && is_object(s as usize)).collect();
        let objects_v = Mask::new(vw, vh, data)?;
        Ok(AlignedView {
            depth: depth_v,
            intrinsics,
            objects: objects_v,
            source,
            filled,
            virtual_to_world,
            camera_to_world,
        })
    }

    /// A virtual-camera point in the world frame.
    pub fn virtual_to_world_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.virtual_to_world * Point3::from(p);
        [q.x, q.y, q.z]
    }

    /// A world point in the real camera's frame.
    pub fn world_to_camera_point(&self, p: [f64; 3]) -> [f64; 3] {
        let q = self.camera_to_world.inverse_transform_point(&Point3::from(p));
        [q.x, q.y, q.z]
    }

    /// A virtual-camera direction in the world frame.
    pub fn virtual_to_world_vector(&self, d: [f64; 3]) -> [f64; 3] {
        let q = self.virtual_to_world.rotation * Vector3::from(d);
        [q.x, q.y, q.z]
    }

    /// A world direction in the real camera's frame.
    pub fn world_to_camera_vector(&self, d: [f64; 3]) -> [f64; 3] {
        let q = self.camera_to_world.rotation.inverse_transform_vector(&Vector3::from(d));
        [q.x, q.y, q.z]
    }
}

/// Longest run of empty pixels along a row or column that [`fill_sampling_gaps`] fills.
pub const MAX_GAP: usize = 2;

/// Fills the splat's own sampling gaps: a run of at most [`MAX_GAP`] pixels without a reading,
/// along a row or a column, between two pixels with readings that come from original pixels at
/// most `MAX_GAP + 1` apart (Chebyshev): the surface between them was measured, the run is empty
/// only because the resampling put no point there (the view samples a surface more finely than the
/// tilted original where the original saw it obliquely). Each pixel of the run takes the nearer of
/// the two ends, source included, as the z-buffer would have. A real gap (an occlusion shadow
/// behind an object, a dropout region, the space between two objects) has ends from original
/// pixels farther apart, or is longer, and stays empty. The ends are looked up in the unfilled
/// splat, so fills never chain. `w` is the original width. Returns how many pixels were filled.
pub fn fill_sampling_gaps(z: &mut [f32], source: &mut [u32], vw: usize, vh: usize, w: usize) -> usize {
    let src = source.to_vec();
    let zz = z.to_vec();
    let close = |a: u32, b: u32| {
        let (a, b) = (a as usize, b as usize);
        let reach = MAX_GAP + 1;
        (a % w).abs_diff(b % w) <= reach && (a / w).abs_diff(b / w) <= reach
    };
    // The nearest pixel with a reading from (u, v) stepping by (du, dv), within MAX_GAP steps.
    let end = |u: usize, v: usize, du: isize, dv: isize| -> Option<usize> {
        (1..=MAX_GAP as isize + 1).find_map(|s| {
            let (x, y) = (u as isize + du * s, v as isize + dv * s);
            if x < 0 || y < 0 || x >= vw as isize || y >= vh as isize {
                return Some(None);
            }
            let j = y as usize * vw + x as usize;
            (src[j] != NO_SOURCE).then_some(Some(j))
        })?
    };
    let mut filled = 0;
    for v in 0..vh {
        for u in 0..vw {
            let j = v * vw + u;
            if src[j] != NO_SOURCE {
                continue;
            }
            let mut best: Option<usize> = None;
            for (du, dv) in [(1isize, 0isize), (0, 1)] {
                let (Some(a), Some(b)) = (end(u, v, -du, -dv), end(u, v, du, dv)) else { continue };
                // The run between the ends is at most MAX_GAP long.
                let span = if du != 0 { b % vw - a % vw } else { b / vw - a / vw };
                if span > MAX_GAP + 1 || !close(src[a], src[b]) {
                    continue;
                }
                let near = if zz[a] <= zz[b] { a } else { b };
                if best.is_none_or(|k| zz[near] < zz[k]) {
                    best = Some(near);
                }
            }
            if let Some(k) = best {
                z[j] = zz[k];
                source[j] = src[k];
                filled += 1;
            }
        }
    }
    filled
}
