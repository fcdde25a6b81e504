//! Judging grasps against image labels only, for real frames that come without geometry.
//!
//! These checks are weaker than the geometric judges: an instance mask says which object a pixel
//! shows, not how high it is, so finger collisions, friction, seals and torques cannot be decided.
//! What can be decided is whether the grasp acts on exactly one object:
//! - [`judge_two_finger_mask`]: the gripped span (the centre and both contacts, `object_width` apart
//!   along the closing line, or the opening when the width is unknown) lies on one instance;
//! - [`judge_suction_mask`]: the cup's footprint (a disc of cup radius at the contact depth) lies on
//!   one instance;
//! - [`judge_suction_labels`]: the contact pixel's per-pixel suction label (SuctionNet / ARC style:
//!   0 bad, 128 good, 255 unknown).
//!
//! Instance conventions are those of [`crate::sim::Rendering`]: 0 = background / environment,
//! `u32::MAX` = no reading; any other value is an object.

use super::{FailureReason, Verdict};
use crate::depth::Intrinsics;
use crate::error::{Error, Result};
use crate::grasp::{SuctionGrasp, TwoFingerGrasp};
use crate::sim::render::NOTHING;
use crate::sim::scene::ENVIRONMENT;

fn check_len(what: &str, len: usize, w: usize, h: usize) -> Result<()> {
    if len != w * h {
        return Err(Error::SizeMismatch {
            what: what.to_string(),
            expected: format!("{w}x{h}"),
            got: format!("{len} values"),
        });
    }
    Ok(())
}

/// The instance at (u, v) rounded to the nearest pixel, `None` outside the image.
fn instance_at(instances: &[u32], w: usize, h: usize, u: f64, v: f64) -> Option<u32> {
    let (ui, vi) = (u.round(), v.round());
    if !(ui >= 0.0 && vi >= 0.0 && (ui as usize) < w && (vi as usize) < h) {
        return None;
    }
    Some(instances[vi as usize * w + ui as usize])
}

fn is_object(id: u32) -> bool {
    id != ENVIRONMENT && id != NOTHING
}

/// Judges a two-finger grasp against an instance mask (`w x h`, row-major): success when every pixel
/// sampled along the gripped span lies on the centre's object. The span ends one pixel inside the
/// contacts (mask boundaries are uncertain by a pixel).
///
/// Reasons: the centre off every object: `Missed`; a second object anywhere inside the span:
/// `TwoObjects`; else the background inside the span: `GraspedFloor` (a mask cannot tell a concave
/// object from a gap).
pub fn judge_two_finger_mask(
    g: &TwoFingerGrasp,
    instances: &[u32],
    w: usize,
    h: usize,
    k: &Intrinsics,
) -> Result<Verdict> {
    check_len("instance mask", instances.len(), w, h)?;
    let z = g.position[2];
    if !(g.u.is_finite() && g.v.is_finite() && z.is_finite() && z > 0.0) {
        return Ok(Verdict::failure(FailureReason::Missed, None));
    }
    let centre = match instance_at(instances, w, h, g.u, g.v) {
        Some(id) if is_object(id) => id,
        _ => return Ok(Verdict::failure(FailureReason::Missed, None)),
    };
    let width = if g.object_width > 0.0 { g.object_width } else { g.opening_width };
    let half_px = (k.metres_to_pixels(width / 2.0, z) - 1.0).max(0.0);
    let (s, c) = g.angle.sin_cos();
    let steps = (2.0 * half_px).ceil().max(1.0) as usize;
    let (mut other_object, mut background) = (false, false);
    for i in 0..=steps {
        let t = -half_px + 2.0 * half_px * i as f64 / steps as f64;
        match instance_at(instances, w, h, g.u + c * t, g.v + s * t) {
            Some(id) if id == centre => {}
            Some(id) if is_object(id) => other_object = true,
            _ => background = true,
        }
    }
    Ok(if other_object {
        Verdict::failure(FailureReason::TwoObjects, Some(centre))
    } else if background {
        Verdict::failure(FailureReason::GraspedFloor, Some(centre))
    } else {
        Verdict::success(centre)
    })
}

/// Judges a suction grasp against an instance mask: success when the cup's footprint (a disc of
/// `cup_radius` metres at the contact's depth) lies on the contact's object. Reasons: the contact on
/// the background: `PickedFloor`; on no reading: `Missed`; part of the disc off that object or off
/// the image: `RimOffObject`.
pub fn judge_suction_mask(
    g: &SuctionGrasp,
    instances: &[u32],
    w: usize,
    h: usize,
    k: &Intrinsics,
    cup_radius: f64,
) -> Result<Verdict> {
    check_len("instance mask", instances.len(), w, h)?;
    if !(cup_radius.is_finite() && cup_radius > 0.0) {
        return Err(Error::param("cup_radius", format!("must be finite and > 0, got {cup_radius}")));
    }
    let z = g.position[2];
    if !(g.u.is_finite() && g.v.is_finite() && z.is_finite() && z > 0.0) {
        return Ok(Verdict::failure(FailureReason::Missed, None));
    }
    let centre = match instance_at(instances, w, h, g.u, g.v) {
        Some(ENVIRONMENT) => return Ok(Verdict::failure(FailureReason::PickedFloor, None)),
        Some(id) if is_object(id) => id,
        _ => return Ok(Verdict::failure(FailureReason::Missed, None)),
    };
    let r = k.metres_to_pixels(cup_radius, z);
    let reach = r.ceil() as i64;
    for dv in -reach..=reach {
        for du in -reach..=reach {
            let (fu, fv) = (du as f64, dv as f64);
            if fu * fu + fv * fv > r * r {
                continue;
            }
            if instance_at(instances, w, h, g.u + fu, g.v + fv) != Some(centre) {
                return Ok(Verdict::failure(FailureReason::RimOffObject, Some(centre)));
            }
        }
    }
    Ok(Verdict::success(centre))
}

/// Judges a suction grasp by the label of its contact pixel (`labels` `w x h`, row-major): 0 = bad
/// (`LabelledBad`), 128 = good, 255 = unknown (`Ok(None)`: the try is not counted). Values between
/// are read as the nearest of the three, so labels resampled with interpolation still work. A contact
/// outside the image is `Missed`. Labels carry no instance, so a success has `object: None`.
pub fn judge_suction_labels(g: &SuctionGrasp, labels: &[u8], w: usize, h: usize) -> Result<Option<Verdict>> {
    check_len("suction labels", labels.len(), w, h)?;
    let (ui, vi) = (g.u.round(), g.v.round());
    if !(ui >= 0.0 && vi >= 0.0 && (ui as usize) < w && (vi as usize) < h) {
        return Ok(Some(Verdict::failure(FailureReason::Missed, None)));
    }
    Ok(match labels[vi as usize * w + ui as usize] {
        0..=63 => Some(Verdict::failure(FailureReason::LabelledBad, None)),
        64..=191 => Some(Verdict { success: true, reason: None, object: None }),
        _ => None,
    })
}
