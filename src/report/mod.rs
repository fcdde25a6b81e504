//! Everything a run writes for people to read: detection outputs (JSON, CSV), overlays, and
//! (with the tuner) CSV reports and plots.

mod colormap;
// Public for the CLI (src/cli/) and the examples, which write and read these files.
pub mod output;
pub mod overlay;
// The tuning report's plots (`crate::tuning`).
pub(crate) mod plots;
