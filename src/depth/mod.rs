//! Depth input: the [`DepthMap`] type, camera [`Intrinsics`], file readers and writers, and the
//! [`Workspace`] (ROI, mask, depth range, background subtraction, floor removal) that says which
//! pixels are objects.
//!
//! One job per file: `read` (format detection and dispatch), `png16`, `tiff_f32`, `npy`, `pfm` (the
//! decoders), `mask_io`, `write`, `intrinsics_io`, `background`, `floor`, `tote` (the bin found in the frame), `workspace`.

mod background;
// Connected components, shared with the estimators' stages.
pub(crate) mod components;
mod floor;
mod intrinsics;
mod intrinsics_io;
mod map;
mod mask_io;
mod npy;
mod pfm;
mod png16;
mod read;
mod tiff_f32;
mod tote;
mod workspace;
mod write;

pub use floor::{fit_floor, ransac_plane, FloorRemoval, Plane, PlaneFit, SCORING_POINTS};
pub use intrinsics::Intrinsics;
pub use intrinsics_io::{intrinsics_from_flags, parse_intrinsics, read_intrinsics};
pub use map::{DepthMap, Mask};
pub use mask_io::read_mask;
pub use png16::{read_png_header, PngHeader};
pub use read::{read_depth, sniff_format, DepthFormat, ReadOptions, MIN_SIDE};
pub use tote::{find_tote, Tote, ToteFinder, Wall, BASE_HEIGHT, RIM_DEPTH, RIM_REACH};
pub use workspace::{parse_roi, Workspace};
pub use write::{quantise_u16, write_depth_npy, write_depth_pfm, write_depth_png16};
