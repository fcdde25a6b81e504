//! The tote finder (`--bin auto`): the bin's floor and walls found in one depth frame, and the
//! pixels inside it.
//!
//! Algorithm (camera frame, metres; every random choice from one seeded ChaCha8 generator):
//! 1. Lift the selected pixels to 3D on a regular grid of about `4 x` [`SCORING_POINTS`] points.
//! 2. The floor: the plane nothing lies behind ([`ransac_plane`], the same scoring as
//!    `--remove-floor`).
//! 3. The reference point: where the ray through the middle of the selection (the image, or the
//!    ROI and mask's bounding box) meets the floor. It stands for "the inside of the tote": a
//!    picking camera is aimed at its tote. (Not the floor's median: a table around the tote, in
//!    the floor's plane, may hold most of the floor in view.)
//! 4. The walls, one at a time, by RANSAC on the points above the floor that no earlier candidate
//!    took: three points sampled close together in the image (a wall is a band in the image, so
//!    three points drawn from the whole frame would rarely lie on one), the plane through them
//!    kept only if it is within `max_wall_slope_deg` of perpendicular to the floor (sloped tote
//!    walls), scored by its inliers, refined by least squares. A candidate must reach
//!    `min_wall_height` above the floor and have the reference point clearly on one side of it
//!    (that side is the inside). Among the candidates a wall is one that
//!    - ends at the tote's rim: all walls of a tote end there, so the rim height is the candidates'
//!      support-weighted median height, and a wall's top lies no more than [`RIM_DEPTH`] + the fit
//!      threshold above it and at least half as high (an object's side face in the pile is lower;
//!      a surface beyond the tote that reaches above its rim, another tote's side, is no wall of
//!      it: on the ARC parallel-jaw views without their empty frames such planes, 7-15 cm above the
//!      rim, were found first beside the tote and its side walls' inner faces stayed in the mask);
//!    - faces another way than every better supported wall (a second plane on the same side, a rail
//!      behind the wall or the outer face of the rim, changes nothing).
//!
//!    At most four walls; walls outside the view are simply not found and the image border bounds
//!    the tote there.
//! 5. A wall the camera sees from outside (a tilted camera looking over the near wall sees its
//!    outer face) is moved inward past its rim: the horizontal points at the wall's top height just
//!    inside the face are the rim's top, and the inside begins beyond them.
//! 6. A pixel is inside the tote when its point is more than `margin` above the floor and more than
//!    `margin` inside every wall, and not in a wall's rim band (within [`RIM_REACH`] of the wall and
//!    [`RIM_DEPTH`] of its top) or base band (as near the wall, less than [`BASE_HEIGHT`] above the
//!    floor: the fillet where a moulded wall meets the floor) ([`Tote::inside`]).
//!
//! Why a 10 mm default margin: a structured-light or stereo sensor at 0.5 - 1 m reads a flat
//! surface with 1 - 3 mm of noise, the fitted planes are off by a few mm more over a tote's flexed
//! walls and rounded corners, and the pixels at the wall's edges mix the rim with the floor behind
//! it. 10 mm keeps those off the object mask; objects flatter than the margin that lie on the floor
//! are lost with it, as they are with `--remove-floor`.
//!
//! Where the empty bin's frame is known, the tote is fitted to that frame: no object hides the floor
//! or the walls there, and no box side is mistaken for a wall (see [`super::Workspace`]).

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::floor::{ransac_plane, FloorRemoval, Plane, SCORING_POINTS};
use super::intrinsics::Intrinsics;
use super::map::{DepthMap, Mask};
use crate::error::{Error, Result};

/// Inlier distance of the floor and wall fits (m): the sensor noise and the walls' flex, as above.
const FIT_THRESHOLD: f64 = 0.01;

/// At most this many walls (a rectangular tote).
const MAX_WALLS: usize = 4;

/// Wall candidates tried before giving up (rejected candidates are removed too).
const MAX_CANDIDATES: usize = 10;

/// The second and third points of a wall sample lie within this many grid cells of the first.
const SAMPLE_WINDOW: i32 = 6;

/// A wall needs at least this share of the frame's lifted points, and [`MIN_WALL_POINTS`].
const MIN_WALL_SHARE: f64 = 0.005;
const MIN_WALL_POINTS: usize = 30;

/// The floor needs at least this share of the lifted points.
const MIN_FLOOR_SHARE: f64 = 0.02;

/// The rim band: within this distance inside a wall (m) ...
pub const RIM_REACH: f64 = 0.03;
/// ... and this far below the wall's top (m), a point is the tote's rim, not an object. A tote's
/// top is a lip, ribs and handle pockets standing a few cm into it, which the empty-bin frame may
/// not show where the frame does (another tote of the kind, or the tote moved: on the ARC suction
/// frame the far wall's handle pocket reads 2 - 3 cm in front of the empty frame's wall), and an
/// object hugging a wall at its top is out of a gripper's reach anyway.
pub const RIM_DEPTH: f64 = 0.03;

/// The base band: within [`RIM_REACH`] of a wall and this high above the floor (m), a point is the
/// rounded corner where the wall meets the floor (moulded totes have fillets of a few cm, in neither
/// plane: on the ARC parallel-jaw view 0 without its empty frame they were a strip along each side
/// wall).
pub const BASE_HEIGHT: f64 = 0.03;

/// The widest rim (wall thickness plus lip) a wall seen from outside is moved inward by (m).
const MAX_RIM_WIDTH: f64 = 0.06;

/// Settings of the tote finder (`--bin auto`, `--bin-margin M`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ToteFinder {
    /// Distance inside the floor and the walls (m) a point must be to be an object (default 0.01:
    /// see the module docs).
    pub margin: f32,
    /// How far a wall may lean from perpendicular to the floor (degrees; default 30: totes' draft
    /// angles are a few degrees, flared bins up to about 20).
    pub max_wall_slope_deg: f32,
    /// Lowest wall (m above the floor; default 0.05: totes are taller, and a lower plane is more
    /// likely an object's face). An object at least this tall on a floor with no tote around it can
    /// pass for a wall: without a tote use `--remove-floor`.
    pub min_wall_height: f32,
    /// RANSAC hypotheses per plane (default 400).
    pub iterations: usize,
    /// Seed of the samplers: the same seed gives the same tote.
    pub seed: u64,
}

impl Default for ToteFinder {
    fn default() -> Self {
        ToteFinder { margin: 0.01, max_wall_slope_deg: 30.0, min_wall_height: 0.05, iterations: 400, seed: 0 }
    }
}

impl ToteFinder {
    /// Checks the settings; errors name `workspace.bin_margin` (the margin) or `workspace.bin`.
    pub fn validate(&self) -> Result<()> {
        if !(self.margin.is_finite() && (0.0..=0.2).contains(&self.margin)) {
            return Err(Error::param("workspace.bin_margin", format!("must be in [0, 0.2] m, got {}", self.margin)));
        }
        if !(self.max_wall_slope_deg.is_finite() && (0.0..=60.0).contains(&self.max_wall_slope_deg)) {
            return Err(Error::param(
                "workspace.bin",
                format!("auto: the wall slope must be in [0, 60] degrees, got {}", self.max_wall_slope_deg),
            ));
        }
        if !(self.min_wall_height.is_finite() && self.min_wall_height > 0.0) {
            return Err(Error::param(
                "workspace.bin",
                format!("auto: the lowest wall must be finite and > 0 m, got {}", self.min_wall_height),
            ));
        }
        if !(1..=100_000).contains(&self.iterations) {
            return Err(Error::param(
                "workspace.bin",
                format!("auto: iterations must be in 1..=100000, got {}", self.iterations),
            ));
        }
        Ok(())
    }
}

/// One wall: the plane of its inner boundary, oriented so that the tote's inside is positive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wall {
    /// Unit normal pointing into the tote.
    pub normal: [f64; 3],
    /// Offset: `normal . p + offset` is the distance of `p` inside the wall (m).
    pub offset: f64,
    /// Height of the wall's top (its rim) above the floor (m).
    pub height: f64,
    /// Lifted points on the wall.
    pub support: usize,
    /// Whether the camera sees the wall's outer face (the plane was then moved inward past the rim).
    pub seen_from_outside: bool,
}

impl Wall {
    /// Distance of `p` inside the wall (m; negative beyond it).
    #[inline]
    pub fn inside_distance(&self, p: [f64; 3]) -> f64 {
        self.normal[0] * p[0] + self.normal[1] * p[1] + self.normal[2] * p[2] + self.offset
    }
}

/// A found tote: its floor and the walls in view.
#[derive(Clone, Debug, PartialEq)]
pub struct Tote {
    /// The floor plane (oriented toward the camera: the inside is positive).
    pub floor: Plane,
    /// The walls found, largest first (1 to 4).
    pub walls: Vec<Wall>,
    /// The margin of [`Tote::inside`] (m).
    pub margin: f32,
}

impl Tote {
    /// Whether the camera-frame point `p` lies more than the margin above the floor and inside
    /// every wall, and not in a wall's rim band (within [`RIM_REACH`] of the wall and
    /// [`RIM_DEPTH`] of its top) or base band (as near the wall, below [`BASE_HEIGHT`]).
    pub fn contains(&self, p: [f64; 3]) -> bool {
        let m = self.margin as f64;
        let height = self.floor.signed_distance(p);
        height > m
            && self.walls.iter().all(|w| {
                let d = w.inside_distance(p);
                d > m && !(d < RIM_REACH && (height > w.height - RIM_DEPTH || height < BASE_HEIGHT))
            })
    }

    /// The pixels of `depth` (intrinsics `k`) whose points are inside the tote; no reading = false.
    pub fn inside(&self, depth: &DepthMap, k: &Intrinsics) -> Mask {
        let (w, h) = (depth.width(), depth.height());
        let mut out = Mask::filled(w, h, false);
        for v in 0..h {
            for (u, &z) in depth.row(v).iter().enumerate() {
                if !z.is_nan() {
                    out.set(u, v, self.contains(k.deproject(u as f64, v as f64, z as f64)));
                }
            }
        }
        out
    }
}

/// The bands (m) of the successive least-squares fits that move a wall found in the empty-bin frame to
/// where the frame shows it: wide enough for a tote placed a few cm elsewhere, narrowing so that the
/// last fit holds the wall's own points only.
const REFINE_BANDS: [f64; 3] = [0.04, 0.02, FIT_THRESHOLD];

impl Tote {
    /// This tote (found in the empty-bin frame) with each wall moved to where `depth` shows it: an
    /// empty-bin frame is often of another tote of the same kind, or of this one before it was
    /// moved, and a few cm off is enough to leave a wall's top as an object (on the ARC suction
    /// frame, 2 - 3 cm at the far wall). A wall is refitted by least squares to the points of
    /// `depth` above the floor within [`REFINE_BANDS`] of it, narrowing; it stays where it was
    /// when the frame shows too little of it (the pile in front) or the fit leans too far, and so
    /// does a wall seen from outside. The floor stays: the pile hides most of it.
    pub fn refined_to(&self, depth: &DepthMap, k: &Intrinsics, select: &Mask, params: &ToteFinder) -> Tote {
        let (points, _, _, _) = lift(depth, k, select);
        let nf = Vector3::from(self.floor.normal);
        let max_tilt = (params.max_wall_slope_deg as f64).to_radians().sin();
        let min_support = MIN_WALL_POINTS.max((MIN_WALL_SHARE * points.len() as f64).ceil() as usize);
        let above: Vec<[f64; 3]> = points
            .iter()
            .filter(|l| signed(&self.floor, &l.p) > FIT_THRESHOLD)
            .map(|l| [l.p.x, l.p.y, l.p.z])
            .collect();
        let mut out = self.clone();
        // A wall seen from outside was moved past its rim, away from the face a refit would find:
        // it stays.
        for wall in out.walls.iter_mut().filter(|w| !w.seen_from_outside) {
            let mut current = *wall;
            let mut ok = true;
            for band in REFINE_BANDS {
                let near = above.iter().filter(|&&p| current.inside_distance(p).abs() <= band);
                if near.clone().count() < min_support {
                    ok = false;
                    break;
                }
                let Some(plane) = Plane::fit(near.map(|p| p.map(|x| x as f32))) else {
                    ok = false;
                    break;
                };
                let n = Vector3::from(plane.normal);
                if n.dot(&nf).abs() > max_tilt {
                    ok = false;
                    break;
                }
                // Keep the inward orientation.
                let sign = if n.dot(&Vector3::from(current.normal)) >= 0.0 { 1.0 } else { -1.0 };
                current.normal = [n.x * sign, n.y * sign, n.z * sign];
                current.offset = plane.offset * sign;
            }
            if ok {
                *wall = current;
            }
        }
        out
    }
}

/// A lifted pixel: its grid cell and its point.
#[derive(Clone, Copy)]
struct Lifted {
    cell: (usize, usize),
    p: Vector3<f64>,
}

/// The selected pixels of `depth` lifted on a regular grid of about `4 x SCORING_POINTS` points, and
/// the grid (cell -> index into the points) for sampling neighbours.
fn lift(depth: &DepthMap, k: &Intrinsics, select: &Mask) -> (Vec<Lifted>, Vec<Option<usize>>, usize, usize) {
    let (w, h) = (depth.width(), depth.height());
    let candidates = depth.data().iter().zip(select.data()).filter(|(z, &s)| s && !z.is_nan()).count();
    let step = ((candidates as f64 / (4 * SCORING_POINTS) as f64).sqrt().floor() as usize).max(1);
    let (gw, gh) = (w.div_ceil(step), h.div_ceil(step));
    let mut grid = vec![None; gw * gh];
    let mut points = Vec::new();
    for (gv, v) in (0..h).step_by(step).enumerate() {
        for (gu, u) in (0..w).step_by(step).enumerate() {
            let z = depth.at(u, v);
            if select.at(u, v) && !z.is_nan() {
                let p = k.deproject(u as f64, v as f64, z as f64);
                grid[gv * gw + gu] = Some(points.len());
                points.push(Lifted { cell: (gu, gv), p: Vector3::new(p[0], p[1], p[2]) });
            }
        }
    }
    (points, grid, gw, gh)
}

fn signed(plane: &Plane, p: &Vector3<f64>) -> f64 {
    plane.signed_distance([p.x, p.y, p.z])
}

fn f32s(p: &Vector3<f64>) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

/// The `q`-quantile of `values` (sorted in place; `values` non-empty).
fn quantile(values: &mut [f64], q: f64) -> f64 {
    values.sort_by(f64::total_cmp);
    values[((values.len() - 1) as f64 * q).round() as usize]
}

/// Finds the tote in `depth` (intrinsics `k`) among the pixels of `select` (the ROI and mask, the
/// map's size). Errors, naming `workspace.bin`, when there is no floor or no wall: a user who asked
/// for the tote to be removed must not get grasps on its walls silently.
pub fn find_tote(depth: &DepthMap, k: &Intrinsics, select: &Mask, params: &ToteFinder) -> Result<Tote> {
    params.validate()?;
    let (w, h) = (depth.width(), depth.height());
    k.check_size(w, h)?;
    select.check_size(w, h, "tote selection mask")?;
    let (points, grid, gw, gh) = lift(depth, k, select);
    let fail = |why: String| Error::param("workspace.bin", format!("auto: {why}"));
    if points.len() < 3 * MIN_WALL_POINTS {
        return Err(fail(format!("{} pixels with a reading: too few to find a tote", points.len())));
    }

    // 2. The floor.
    let lifted: Vec<[f32; 3]> = points.iter().map(|l| f32s(&l.p)).collect();
    let floor_params =
        FloorRemoval { threshold: FIT_THRESHOLD as f32, iterations: params.iterations, seed: params.seed };
    let fit = ransac_plane(&lifted, &floor_params).ok_or_else(|| fail("no floor plane".into()))?;
    let floor = fit.plane;
    let floor_inliers: Vec<&Lifted> = points.iter().filter(|l| signed(&floor, &l.p).abs() <= FIT_THRESHOLD).collect();
    if (floor_inliers.len() as f64) < MIN_FLOOR_SHARE * points.len() as f64 {
        return Err(fail(format!(
            "no floor: the largest plane holds {:.1}% of the readings",
            100.0 * floor_inliers.len() as f64 / points.len() as f64
        )));
    }
    let nf = Vector3::from(floor.normal);

    // 3. The reference point: where the ray through the middle of the selection meets the floor.
    let reference = reference_point(select, k, &floor).ok_or_else(|| {
        fail(
            "the ray through the middle of the image (of the ROI) does not meet the floor in front of the camera: \
              aim the camera at the tote, or give an ROI around it"
                .into(),
        )
    })?;

    // 4. The walls.
    let height = |p: &Vector3<f64>| signed(&floor, p);
    let mut remaining: Vec<usize> = (0..points.len()).filter(|&i| height(&points[i].p) > FIT_THRESHOLD).collect();
    let mut taken = vec![false; points.len()];
    let max_tilt = (params.max_wall_slope_deg as f64).to_radians().sin();
    let min_support = MIN_WALL_POINTS.max((MIN_WALL_SHARE * points.len() as f64).ceil() as usize);
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed ^ 0x7074_6f74_6500);
    // Every tall plane with the reference on one side; the walls are chosen among them below.
    let mut candidates: Vec<Wall> = Vec::new();
    for _ in 0..MAX_CANDIDATES {
        if remaining.len() < min_support {
            break;
        }
        let Some(plane) = best_wall_plane(&points, &remaining, &taken, &grid, (gw, gh), nf, max_tilt, params, &mut rng)
        else {
            break;
        };
        let inliers: Vec<usize> =
            remaining.iter().copied().filter(|&i| signed(&plane, &points[i].p).abs() <= FIT_THRESHOLD).collect();
        for &i in &inliers {
            taken[i] = true;
        }
        remaining.retain(|&i| !taken[i]);
        if inliers.len() < min_support {
            break;
        }
        let mut heights: Vec<f64> = inliers.iter().map(|&i| height(&points[i].p)).collect();
        let top = quantile(&mut heights, 0.95);
        let tall_enough = top >= params.min_wall_height as f64;
        // Orient toward the reference: that side is the inside.
        let s_ref = signed(&plane, &reference);
        if !tall_enough || s_ref.abs() <= params.margin as f64 + FIT_THRESHOLD {
            continue;
        }
        let sign = s_ref.signum();
        let normal = Vector3::from(plane.normal) * sign;
        let offset = plane.offset * sign;
        // The camera (the origin) on the outside: it sees the wall's outer face.
        let seen_from_outside = offset < 0.0;
        candidates.push(Wall {
            normal: [normal.x, normal.y, normal.z],
            offset,
            height: top,
            support: inliers.len(),
            seen_from_outside,
        });
    }
    let mut walls = choose_walls(&candidates, nf);
    // 5. Walls seen from outside move inward past their rims (once all walls are known: the other
    // walls' rims, at the same height, must not count).
    for i in 0..walls.len() {
        if walls[i].seen_from_outside {
            let others: Vec<Wall> = walls.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, w)| *w).collect();
            walls[i].offset -= rim_width(&points, &walls[i], &others, &floor);
        }
    }
    if walls.is_empty() {
        return Err(fail(format!(
            "found the floor but no tote wall (a plane within {} degrees of perpendicular to the floor, at least {} m \
             tall, with the floor's middle on one side): is a tote in view? Without a tote, use --remove-floor",
            params.max_wall_slope_deg, params.min_wall_height
        )));
    }
    Ok(Tote { floor, walls, margin: params.margin })
}

/// The tote's walls among the tall `candidates` (found in order of support; `nf` the floor's
/// normal): all walls of one tote end at its rim, so the rim height is the candidates' height
/// weighted by their support (the tote's walls hold most of the points above its floor), and a
/// candidate is a wall when its top lies within [`RIM_DEPTH`] + the fit threshold above the rim and
/// at least half as high (an object's side face in the pile is lower; a plane beyond the tote that
/// reaches above its rim, another tote's side or a machine's, is no wall of it). On each side
/// (inside normals within 45 degrees) the first such candidate, the best supported, is the wall: a
/// second plane there (a rail behind the wall, the outer face of the rim) changes nothing.
fn choose_walls(candidates: &[Wall], nf: Vector3<f64>) -> Vec<Wall> {
    let Some(rim) = weighted_median_height(candidates) else { return Vec::new() };
    let horizontal = |n: [f64; 3]| {
        let n = Vector3::from(n);
        (n - nf * n.dot(&nf)).normalize()
    };
    let mut walls: Vec<Wall> = Vec::new();
    for c in candidates {
        if walls.len() == MAX_WALLS {
            break;
        }
        let at_rim = c.height <= rim + RIM_DEPTH + FIT_THRESHOLD && c.height >= 0.5 * rim;
        let dir = horizontal(c.normal);
        let side_taken = walls.iter().any(|w| horizontal(w.normal).dot(&dir) > std::f64::consts::FRAC_1_SQRT_2);
        if at_rim && !side_taken {
            walls.push(*c);
        }
    }
    walls
}

/// The height that half the candidates' support lies at or below; None without candidates.
fn weighted_median_height(candidates: &[Wall]) -> Option<f64> {
    let mut by_height: Vec<(f64, usize)> = candidates.iter().map(|c| (c.height, c.support)).collect();
    by_height.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: usize = by_height.iter().map(|c| c.1).sum();
    let mut below = 0;
    by_height.into_iter().find_map(|(h, support)| {
        below += support;
        (2 * below >= total).then_some(h)
    })
}

/// Where the ray through the middle of `select`'s bounding box meets `floor`, if in front of the
/// camera.
fn reference_point(select: &Mask, k: &Intrinsics, floor: &Plane) -> Option<Vector3<f64>> {
    let (u0, v0, u1, v1) = select.bbox()?;
    let (u, v) = ((u0 + u1) as f64 / 2.0, (v0 + v1) as f64 / 2.0);
    let ray = Vector3::new((u - k.cx) / k.fx, (v - k.cy) / k.fy, 1.0);
    // normal . (t ray) + offset = 0.
    let along = Vector3::from(floor.normal).dot(&ray);
    if along.abs() < 1e-9 {
        return None;
    }
    let t = -floor.offset / along;
    (t > 0.0 && t.is_finite()).then(|| ray * t)
}

/// The best wall plane among the `remaining` points by seeded RANSAC (local samples, slope
/// constraint), refined by least squares; `None` when no sample gives an acceptable plane.
#[allow(clippy::too_many_arguments)]
fn best_wall_plane(
    points: &[Lifted],
    remaining: &[usize],
    taken: &[bool],
    grid: &[Option<usize>],
    (gw, gh): (usize, usize),
    nf: Vector3<f64>,
    max_tilt: f64,
    params: &ToteFinder,
    rng: &mut ChaCha8Rng,
) -> Option<Plane> {
    let steep = |p: &Plane| Vector3::from(p.normal).dot(&nf).abs() <= max_tilt;
    // A neighbour of `i` in the grid that is still a candidate, if the random cell holds one.
    let neighbour = |i: usize, rng: &mut ChaCha8Rng| {
        let (cu, cv) = points[i].cell;
        let du = rng.random_range(-SAMPLE_WINDOW..=SAMPLE_WINDOW);
        let dv = rng.random_range(-SAMPLE_WINDOW..=SAMPLE_WINDOW);
        let (u, v) = (cu as isize + du as isize, cv as isize + dv as isize);
        if u < 0 || v < 0 || u >= gw as isize || v >= gh as isize || (du, dv) == (0, 0) {
            return None;
        }
        grid[v as usize * gw + u as usize].filter(|&j| !taken[j])
    };
    let score =
        |plane: &Plane| remaining.iter().filter(|&&i| signed(plane, &points[i].p).abs() <= FIT_THRESHOLD).count();
    let mut best: Option<(Plane, usize)> = None;
    for _ in 0..params.iterations {
        let a = remaining[rng.random_range(0..remaining.len())];
        let (Some(b), Some(c)) = (neighbour(a, rng), neighbour(a, rng)) else { continue };
        if b == c {
            continue;
        }
        let Some(plane) = Plane::through(f32s(&points[a].p), f32s(&points[b].p), f32s(&points[c].p)) else { continue };
        if !steep(&plane) {
            continue;
        }
        let s = score(&plane);
        if best.is_none_or(|(_, b)| s > b) {
            best = Some((plane, s));
        }
    }
    let (mut plane, _) = best?;
    for _ in 0..3 {
        let inliers = remaining
            .iter()
            .filter(|&&i| signed(&plane, &points[i].p).abs() <= FIT_THRESHOLD)
            .map(|&i| f32s(&points[i].p));
        match Plane::fit(inliers) {
            Some(p) if steep(&p) => plane = p,
            _ => break,
        }
    }
    Some(plane)
}

/// How far inside a wall seen from outside its rim reaches: the 95th percentile of the inside
/// distances of the points at the wall's top height (within the fit threshold) up to
/// [`MAX_RIM_WIDTH`] inside it and inside the `others` walls (whose own rims, at the same height,
/// run across this one's near the corners); 0 when there are none.
fn rim_width(points: &[Lifted], wall: &Wall, others: &[Wall], floor: &Plane) -> f64 {
    let mut d: Vec<f64> = points
        .iter()
        .filter(|l| (signed(floor, &l.p) - wall.height).abs() <= FIT_THRESHOLD)
        .map(|l| [l.p.x, l.p.y, l.p.z])
        .filter(|&p| others.iter().all(|o| o.inside_distance(p) > FIT_THRESHOLD))
        .map(|p| wall.inside_distance(p))
        .filter(|&s| s > 0.0 && s <= MAX_RIM_WIDTH)
        .collect();
    if d.is_empty() {
        0.0
    } else {
        quantile(&mut d, 0.95)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A candidate wall facing `normal` (inside), its top `height` above the floor, `support` points.
    fn candidate(normal: [f64; 3], height: f64, support: usize) -> Wall {
        Wall { normal, offset: 0.5, height, support, seen_from_outside: false }
    }

    #[test]
    fn the_rim_is_the_height_half_the_candidates_support_lies_at_or_below() {
        assert_eq!(weighted_median_height(&[]), None);
        let c = |h, s| candidate([1.0, 0.0, 0.0], h, s);
        assert_eq!(weighted_median_height(&[c(0.3, 10)]), Some(0.3));
        // Support 10 at 0.1, 30 at 0.2, 5 at 0.5: half of 45 is reached at 0.2.
        assert_eq!(weighted_median_height(&[c(0.5, 5), c(0.1, 10), c(0.2, 30)]), Some(0.2));
        // Exactly half below: the lower height.
        assert_eq!(weighted_median_height(&[c(0.2, 10), c(0.1, 10)]), Some(0.1));
    }

    #[test]
    fn walls_end_at_the_rim_one_a_side_best_supported_first() {
        // Floor normal +z; inside normals along x and y. The rim: 0.15 (most support).
        let nf = Vector3::new(0.0, 0.0, 1.0);
        let candidates = [
            candidate([-1.0, 0.0, 0.0], 0.30, 900), // beyond the +x wall, reaching 15 cm above the rim
            candidate([-1.0, 0.0, 0.0], 0.15, 800), // the +x wall
            candidate([1.0, 0.0, 0.0], 0.14, 700),  // the -x wall
            candidate([0.0, 1.0, 0.0], 0.05, 600),  // an object's side: lower than half the rim
            candidate([0.0, -1.0, 0.0], 0.18, 500), // the +y wall, its lip 3 cm above the rim
            candidate([-0.9, 0.1, 0.0], 0.15, 400), // a second plane on the +x side
        ];
        let walls = choose_walls(&candidates, nf);
        let chosen: Vec<(f64, usize)> = walls.iter().map(|w| (w.height, w.support)).collect();
        assert_eq!(chosen, [(0.15, 800), (0.14, 700), (0.18, 500)]);
    }

    /// A camera looking down +z at a floor z = 1 and a wall x = 0.2 standing 0.3 m up from it
    /// (z from 0.7 to 1), rendered in closed form: a ray of slope rx = x/z meets the wall at
    /// z = 0.2 / rx when that lies in [0.7, 1], else the floor (the floor beyond the wall, as a table
    /// around a tote, is in the same plane).
    fn floor_and_wall() -> (DepthMap, Intrinsics) {
        let k = Intrinsics::new(120, 120, 100.0, 100.0, 59.5, 59.5).unwrap();
        let mut data = Vec::with_capacity(120 * 120);
        for _v in 0..120 {
            for u in 0..120 {
                let rx = (u as f64 - 59.5) / 100.0;
                let z = if rx > 0.0 && (0.7..=1.0).contains(&(0.2 / rx)) { 0.2 / rx } else { 1.0 };
                data.push(z as f32);
            }
        }
        (DepthMap::new(120, 120, data).unwrap(), k)
    }

    #[test]
    fn a_vertical_wall_is_found_with_the_floor_inside() {
        let (depth, k) = floor_and_wall();
        let tote = find_tote(&depth, &k, &Mask::filled(120, 120, true), &ToteFinder::default()).unwrap();
        assert!((tote.floor.offset - 1.0).abs() < 1e-3, "{:?}", tote.floor);
        assert_eq!(tote.walls.len(), 1, "{:?}", tote.walls);
        let wall = tote.walls[0];
        // The inside is x < 0.2: normal (-1, 0, 0), offset 0.2.
        assert!((wall.normal[0] + 1.0).abs() < 1e-3 && (wall.offset - 0.2).abs() < 1e-3, "{wall:?}");
        assert!((wall.height - 0.3).abs() < 0.02, "{wall:?}");
        assert!(!wall.seen_from_outside);
        // Closed form: inside iff x < 0.2 - margin and z < 1 - margin.
        assert!(tote.contains([0.0, 0.0, 0.95]));
        assert!(!tote.contains([0.195, 0.0, 0.95]), "within the margin of the wall");
        assert!(!tote.contains([0.0, 0.0, 0.995]), "within the margin of the floor");
        assert!(!tote.contains([0.3, 0.0, 0.95]), "beyond the wall");
        // The rim band: 2 cm inside the wall and 2 cm below its top (z = 0.7) is the rim; 2 cm inside
        // it lower down is not.
        assert!(!tote.contains([0.18, 0.0, 0.72]), "in the rim band");
        assert!(tote.contains([0.18, 0.0, 0.8]), "below the rim band");
        assert!(tote.contains([0.16, 0.0, 0.72]), "beyond the rim band's reach");
        assert!(!tote.contains([0.18, 0.0, 0.98]), "in the base band");
        assert!(tote.contains([0.16, 0.0, 0.98]), "beyond the base band's reach");
    }

    #[test]
    fn a_flat_floor_has_no_wall_and_the_error_names_the_field() {
        let k = Intrinsics::new(80, 60, 80.0, 80.0, 39.5, 29.5).unwrap();
        let depth = DepthMap::filled(80, 60, 0.8).unwrap();
        let e = find_tote(&depth, &k, &Mask::filled(80, 60, true), &ToteFinder::default()).unwrap_err().to_string();
        assert!(e.contains("workspace.bin") && e.contains("no tote wall") && !e.contains('\n'), "{e}");
        let empty = DepthMap::filled(80, 60, 0.0).unwrap();
        let e = find_tote(&empty, &k, &Mask::filled(80, 60, true), &ToteFinder::default()).unwrap_err().to_string();
        assert!(e.contains("workspace.bin") && e.contains("too few"), "{e}");
    }

    #[test]
    fn absurd_settings_are_refused_by_name() {
        for margin in [f32::NAN, -0.01, 5.0, f32::INFINITY] {
            let e = ToteFinder { margin, ..Default::default() }.validate().unwrap_err().to_string();
            assert!(e.contains("workspace.bin_margin"), "{e}");
        }
        assert!(ToteFinder { max_wall_slope_deg: 80.0, ..Default::default() }.validate().is_err());
        assert!(ToteFinder { iterations: 0, ..Default::default() }.validate().is_err());
    }

    #[test]
    fn the_same_seed_gives_the_same_tote() {
        let (depth, k) = floor_and_wall();
        let sel = Mask::filled(120, 120, true);
        let a = find_tote(&depth, &k, &sel, &ToteFinder::default()).unwrap();
        let b = find_tote(&depth, &k, &sel, &ToteFinder::default()).unwrap();
        assert_eq!(a, b);
    }
}
