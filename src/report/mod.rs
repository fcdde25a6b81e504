//! Everything a run writes for people to read: detection outputs (JSON, CSV), overlays, and
//! (with the tuner) CSV reports and plots.

pub mod colormap;
pub mod output;
pub mod overlay;
pub mod plots;
