//! Detection with a known camera pose: the search runs in a gravity-aligned frame, and every grasp
//! is reported in the original camera frame and in the world.
//!
//! Both estimators assume the paper's camera, looking straight down: "nearer" is along the optical
//! axis and the two-finger hand approaches along it. A real cell's camera is often tilted (the ARC
//! 2017 parallel-jaw views are about 30 degrees off vertical). Given the camera-to-world pose
//! (world z up, [`crate::pose`]), [`detect_two_finger`] and [`detect_suction`]:
//! 1. lift every reading to the world and **reproject it into a virtual pinhole camera looking
//!    straight down world -z** ([`view::AlignedView`]), the nearest point winning each pixel (a
//!    z-buffer). The virtual camera sits above the centre of the object points (every reading's
//!    when no pixel is an object), at the real camera's distance from that centre, with square
//!    pixels of the real `fx`: at the objects it has about the original's metres per pixel, so the
//!    estimators' pixel-derived sizes stay what they were tuned at, and the objects lie near its
//!    axis, where a pinhole does not stretch them. Its x axis is the real camera's x laid flat, so
//!    the view keeps the original's left and right. A pinhole, not the orthographic heightmap of the
//!    ARC baselines: the estimators take pinhole intrinsics, and their pixel sizes from depth hold
//!    for this view unchanged; a heightmap would need a second camera model in both of them.
//!    The image is sized to the projected points, at most twice the original's width and height
//!    around the centre (points farther off are dropped);
//! 2. carry the **workspace** along: a virtual pixel is an object iff the original pixel whose
//!    point it shows was one (the ROI, mask, background and floor removal are computed on the
//!    original frame, where they were defined);
//! 3. fill **only the splat's own sampling gaps**: a run of at most two pixels the resampling
//!    left empty along a row or a column, between two readings whose points come from original
//!    pixels at most three apart, takes the nearer of them. A real gap (an occlusion shadow behind an object, a dropout
//!    region, the space between two objects) is never filled: its neighbours come from original
//!    pixels farther apart ([`view::fill_sampling_gaps`]);
//! 4. run the **unchanged estimators** on that view: "nearer" is now "higher", and the two-finger
//!    approach is along gravity;
//! 5. **map every grasp back** ([`mapping`]): `u, v` in the original image, `position` in the
//!    original camera frame, `position_world`; two-finger `approach`, `closing` (camera frame, the
//!    directions the judge executes) with `approach_world` and `closing_world`, `angle` the closing
//!    direction's image direction at the grasp and `z_top` the original camera's z of the gripped
//!    portion's top; suction `approach` and `approach_world`, `approach_angle` to the original
//!    optical axis. Ranks and scores are the estimator's on the view (`depth_below_top` and the
//!    debug fields of the detections are measured along gravity, in the view).
//!
//! Without a pose these functions are the estimators themselves, to the bit.

// Public for tests/integration/camera_pose.rs, which checks the mapping and the view's gap filling.
pub mod mapping;
pub mod view;

pub use view::AlignedView;

use crate::depth::{DepthMap, Intrinsics, Mask};
use crate::error::Result;
use crate::params::Tunable;
use crate::pose::PoseDesc;
use crate::suction::{self, SuctionDetection, SuctionParams};
use crate::two_finger::{self, TwoFingerDetection, TwoFingerParams};

/// The two-finger estimator, in the gravity-aligned frame of `pose` (camera to world) when one is
/// given (see the module docs), else [`two_finger::detect`] unchanged.
pub fn detect_two_finger(
    depth: &DepthMap,
    k: &Intrinsics,
    objects: Option<&Mask>,
    params: &TwoFingerParams,
    pose: Option<&PoseDesc>,
) -> Result<TwoFingerDetection> {
    let Some(pose) = pose else {
        return two_finger::detect(depth, k, objects, params);
    };
    params.validate()?;
    let view = AlignedView::build(depth, k, objects, pose)?;
    let mut det = two_finger::detect(&view.depth, &view.intrinsics, Some(&view.objects), params)?;
    let mut grasps = Vec::with_capacity(det.grasps.len());
    let mut support = Vec::with_capacity(det.grasps.len());
    for (g, &s) in det.grasps.iter().zip(&det.support) {
        if let Some(mut back) = mapping::two_finger_back(&view, k, g) {
            back.rank = grasps.len() + 1;
            grasps.push(back);
            support.push(s);
        }
    }
    det.grasps = grasps;
    det.support = support;
    Ok(det)
}

/// The suction estimator, in the gravity-aligned frame of `pose` (camera to world) when one is
/// given (see the module docs), else [`suction::detect`] unchanged. With a pose, `regions` is
/// carried back to the original pixels (`width`, `height` the original's); the other debug fields
/// stay the view's.
pub fn detect_suction(
    depth: &DepthMap,
    k: &Intrinsics,
    objects: Option<&Mask>,
    params: &SuctionParams,
    pose: Option<&PoseDesc>,
) -> Result<SuctionDetection> {
    let Some(pose) = pose else {
        return suction::detect(depth, k, objects, params);
    };
    params.validate()?;
    let view = AlignedView::build(depth, k, objects, pose)?;
    let mut det = suction::detect(&view.depth, &view.intrinsics, Some(&view.objects), params)?;
    let mut grasps = Vec::with_capacity(det.grasps.len());
    for g in &det.grasps {
        if let Some(mut back) = mapping::suction_back(&view, k, g) {
            back.rank = grasps.len() + 1;
            grasps.push(back);
        }
    }
    det.grasps = grasps;
    det.regions = mapping::regions_back(&view, &det.regions, depth.width(), depth.height());
    det.width = depth.width();
    det.height = depth.height();
    Ok(det)
}
