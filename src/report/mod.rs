//! Everything a run writes for people to read: detection outputs (JSON, CSV), overlays, and
//! (with the tuner) CSV reports and plots.

mod colormap;
pub mod output;
pub mod overlay;
// The tuning report's plots (`crate::tuning`).
pub(crate) mod plots;
