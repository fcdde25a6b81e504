//! Depth input: the [`DepthMap`] type, camera [`Intrinsics`], file readers and the workspace
//! (ROI, mask, depth range, background subtraction, floor removal) that says which pixels are objects.

mod intrinsics;
mod map;

pub use intrinsics::Intrinsics;
pub use map::{DepthMap, Mask};
