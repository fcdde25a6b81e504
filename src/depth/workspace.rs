//! The workspace: which pixels of a depth map are objects, i.e. where grasp candidates may lie.
//!
//! A workspace only *selects*; it never deletes depth. The estimators still see the whole map,
//! because the floor and the bin walls are real geometry that fingers and suction tools collide
//! with. A pixel is an object pixel iff all of these hold:
//! - it has a reading;
//! - it lies inside the ROI (`roi`, `[u0, v0, u1, v1]`, end exclusive) and is set in the `mask`;
//! - its depth is inside `[min_depth, max_depth]`;
//! - it is foreground against the background frame (see [`super::background`] for the rule at
//!   background holes);
//! - it is more than `floor.threshold` in front of the floor plane (see [`super::floor`]);
//! - it lies inside the tote found in the frame, or in the background frame when one is given
//!   (`--bin auto`, see [`super::tote`]).
//!
//! The floor plane is fitted to the readings inside ROI and mask only, *before* background
//! subtraction and the depth range: those criteria may well have removed the floor already, and a
//! plane fitted to the remaining object pixels would be an object's face. The tote is found in the
//! ROI and mask's readings of the background frame when there is one (the empty bin: no object hides
//! its walls) and its walls refitted to the frame (the tote may have moved since), else in the frame.
//!
//! Errors name the fields `workspace.roi`, `workspace.mask`, ..., `floor.threshold`; the CLI and
//! Python name them as their users typed them (`--roi`, `roi=`).

use super::background::foreground;
use super::floor::{fit_floor, in_front_of_plane, FloorRemoval, PlaneFit};
use super::intrinsics::Intrinsics;
use super::map::{DepthMap, Mask};
use super::tote::{find_tote, Tote, ToteFinder};
use crate::error::{Error, Result};

/// Which pixels are objects; every criterion is optional (none = every pixel with a reading).
#[derive(Clone, Debug, PartialEq)]
pub struct Workspace {
    /// Region of interest `[u0, v0, u1, v1]`, end exclusive.
    pub roi: Option<[usize; 4]>,
    /// Selected pixels (non-zero in the mask PNG).
    pub mask: Option<Mask>,
    /// Nearest accepted depth (metres).
    pub min_depth: Option<f32>,
    /// Farthest accepted depth (metres).
    pub max_depth: Option<f32>,
    /// Depth frame of the empty bin, same size as the input.
    pub background: Option<DepthMap>,
    /// How much nearer than the background a pixel must be to be foreground (metres).
    pub background_threshold: f32,
    /// Pixels where the background has no reading near them count as objects (the older rule; the
    /// default is background: see `background.rs`).
    pub background_holes_are_objects: bool,
    /// Remove the dominant plane (the bin floor) and everything behind it.
    pub floor: Option<FloorRemoval>,
    /// Find the tote (floor, walls, rim) and keep only what lies inside it (`--bin auto`).
    pub tote: Option<ToteFinder>,
    /// The tote already found in `background` for frames of these intrinsics (set by
    /// [`Workspace::with_background_tote`]; None = found again for each frame). It must be
    /// cleared, or set again, when `background`, `roi`, `mask` or `tote` change.
    pub background_tote: Option<(Intrinsics, Tote)>,
}

impl Default for Workspace {
    /// No restriction; the background threshold is 0.02 m (the ARC data's convention), used only
    /// when a background is set.
    fn default() -> Self {
        Workspace {
            roi: None,
            mask: None,
            min_depth: None,
            max_depth: None,
            background: None,
            background_threshold: 0.02,
            background_holes_are_objects: false,
            floor: None,
            tote: None,
            background_tote: None,
        }
    }
}

/// Parses a ROI written `U0,V0,U1,V1` (four non-negative integers; end exclusive).
pub fn parse_roi(text: &str) -> Result<[usize; 4]> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let bad =
        || Error::param("workspace.roi", format!("expected U0,V0,U1,V1 (four non-negative integers), got {text:?}"));
    if parts.len() != 4 {
        return Err(bad());
    }
    let mut roi = [0usize; 4];
    for (r, p) in roi.iter_mut().zip(&parts) {
        *r = p.parse().map_err(|_| bad())?;
    }
    Ok(roi)
}

impl Workspace {
    /// Checks every criterion against a `w x h` depth image: ROI non-empty and inside the image,
    /// mask and background of the image's size, depth range and thresholds finite and ordered.
    pub fn validate(&self, w: usize, h: usize) -> Result<()> {
        if let Some([u0, v0, u1, v1]) = self.roi {
            if u0 >= u1 || v0 >= v1 {
                return Err(Error::param(
                    "workspace.roi",
                    format!("{u0},{v0},{u1},{v1} is empty (need U0 < U1 and V0 < V1)"),
                ));
            }
            if u1 > w || v1 > h {
                return Err(Error::param(
                    "workspace.roi",
                    format!("{u0},{v0},{u1},{v1} reaches outside the {w}x{h} image"),
                ));
            }
        }
        if let Some(m) = &self.mask {
            m.check_size(w, h, "workspace.mask vs depth image")?;
        }
        if let Some(b) = &self.background {
            if (b.width(), b.height()) != (w, h) {
                return Err(Error::SizeMismatch {
                    what: "workspace.background vs depth image".into(),
                    expected: format!("{w}x{h}"),
                    got: format!("{}x{}", b.width(), b.height()),
                });
            }
            if !(self.background_threshold.is_finite() && self.background_threshold >= 0.0) {
                return Err(Error::param(
                    "workspace.background_threshold",
                    format!("must be finite and >= 0 m, got {}", self.background_threshold),
                ));
            }
        }
        for (name, d) in [("workspace.min_depth", self.min_depth), ("workspace.max_depth", self.max_depth)] {
            if let Some(d) = d {
                if !(d.is_finite() && d >= 0.0) {
                    return Err(Error::param(name, format!("must be finite and >= 0 m, got {d}")));
                }
            }
        }
        if let (Some(lo), Some(hi)) = (self.min_depth, self.max_depth) {
            if lo > hi {
                return Err(Error::Misordered {
                    low: "workspace.min_depth".into(),
                    low_value: format!("{lo} m"),
                    high: "workspace.max_depth".into(),
                    high_value: format!("{hi} m"),
                });
            }
        }
        if let Some(f) = &self.floor {
            f.validate()?;
        }
        if let Some(t) = &self.tote {
            t.validate()?;
        }
        Ok(())
    }

    /// Pixels with a reading inside the ROI and the mask: the spatial part of the workspace, where
    /// the floor is looked for.
    pub fn spatial_selection(&self, depth: &DepthMap) -> Mask {
        let (w, h) = (depth.width(), depth.height());
        let [u0, v0, u1, v1] = self.roi.unwrap_or([0, 0, w, h]);
        let mut out = Mask::filled(w, h, false);
        for v in v0..v1 {
            for (u, &z) in depth.row(v).iter().enumerate().take(u1).skip(u0) {
                let in_mask = self.mask.as_ref().is_none_or(|m| m.at(u, v));
                out.set(u, v, in_mask && !z.is_nan());
            }
        }
        out
    }

    /// The floor plane this workspace would remove, if floor removal is on and a plane is found.
    pub fn floor_plane(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Option<PlaneFit>> {
        self.validate(depth.width(), depth.height())?;
        match &self.floor {
            Some(f) => fit_floor(depth, k, &self.spatial_selection(depth), f),
            None => Ok(None),
        }
    }

    /// This workspace with the tote of its background frame found once, for frames of intrinsics
    /// `k`: a batch of frames or a dataset's scenes share one camera and one empty bin, so each
    /// frame then only has the walls refitted to it. Unchanged without `tote` or `background`.
    pub fn with_background_tote(mut self, k: &Intrinsics) -> Result<Workspace> {
        self.background_tote = None;
        if let (Some(t), Some(bg)) = (&self.tote, &self.background) {
            self.validate(bg.width(), bg.height())?;
            k.check_size(bg.width(), bg.height())?;
            let tote = self.empty_bin_tote(bg, k, t)?;
            self.background_tote = Some((*k, tote));
        }
        Ok(self)
    }

    /// The tote this workspace keeps objects inside, if `tote` is set: found in the background
    /// frame when there is one (or taken from [`Workspace::with_background_tote`]) and its walls
    /// then moved to where `depth` shows them ([`Tote::refined_to`]), else found in `depth`.
    pub fn tote(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Option<Tote>> {
        self.validate(depth.width(), depth.height())?;
        k.check_size(depth.width(), depth.height())?;
        self.checked_tote(depth, k)
    }

    /// [`Workspace::tote`] for a `depth` and `k` already checked against this workspace.
    fn checked_tote(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Option<Tote>> {
        let Some(t) = &self.tote else { return Ok(None) };
        let Some(bg) = &self.background else {
            return find_tote(depth, k, &self.spatial_selection(depth), t).map(Some);
        };
        let found;
        let empty_bin = match &self.background_tote {
            Some((for_k, tote)) if for_k == k => tote,
            _ => {
                found = self.empty_bin_tote(bg, k, t)?;
                &found
            }
        };
        Ok(Some(empty_bin.refined_to(depth, k, &self.spatial_selection(depth), t)))
    }

    /// The tote found in the background frame `bg` (the empty bin), within the ROI and mask.
    fn empty_bin_tote(&self, bg: &DepthMap, k: &Intrinsics, finder: &ToteFinder) -> Result<Tote> {
        find_tote(bg, k, &self.spatial_selection(bg), finder)
    }

    /// The object mask of `depth` (see the module docs for the criteria). `k` must be the
    /// intrinsics of `depth` (it is used to lift pixels to 3D for the floor plane).
    pub fn object_mask(&self, depth: &DepthMap, k: &Intrinsics) -> Result<Mask> {
        let (w, h) = (depth.width(), depth.height());
        self.validate(w, h)?;
        k.check_size(w, h)?;
        let mut mask = self.spatial_selection(depth);
        if let Some(f) = &self.floor {
            if let Some(fit) = fit_floor(depth, k, &mask, f)? {
                mask = mask.and(&in_front_of_plane(depth, k, &fit.plane, f.threshold))?;
            }
        }
        if self.min_depth.is_some() || self.max_depth.is_some() {
            let lo = self.min_depth.unwrap_or(0.0);
            let hi = self.max_depth.unwrap_or(f32::INFINITY);
            for (m, &z) in mask.data_mut().iter_mut().zip(depth.data()) {
                *m = *m && z >= lo && z <= hi;
            }
        }
        if let Some(tote) = self.checked_tote(depth, k)? {
            mask = mask.and(&tote.inside(depth, k))?;
        }
        if let Some(bg) = &self.background {
            mask = mask.and(&foreground(depth, bg, self.background_threshold, self.background_holes_are_objects))?;
        }
        Ok(mask)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roi_parsing_and_validation_name_the_field() {
        assert_eq!(parse_roi("1, 2,30,40").unwrap(), [1, 2, 30, 40]);
        assert!(parse_roi("1,2,3").unwrap_err().to_string().contains("workspace.roi"));
        assert!(parse_roi("1,2,3,x").unwrap_err().to_string().contains("workspace.roi"));
        let ws = Workspace { roi: Some([0, 0, 50, 10]), ..Default::default() };
        assert!(ws.validate(40, 40).unwrap_err().to_string().contains("workspace.roi"));
        let ws = Workspace { roi: Some([5, 5, 5, 10]), ..Default::default() };
        assert!(ws.validate(40, 40).unwrap_err().to_string().contains("workspace.roi"));
    }

    #[test]
    fn inverted_depth_range_is_refused() {
        let ws = Workspace { min_depth: Some(1.0), max_depth: Some(0.5), ..Default::default() };
        assert!(ws.validate(10, 10).unwrap_err().to_string().contains("workspace.min_depth"));
    }
}
