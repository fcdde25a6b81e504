//! Synthetic bins: scenes of rigid bodies, ray-cast rendering, (later) object models, physics piles,
//! the sensor model and the grasp judge.

pub mod render;
pub mod scene;

pub use render::{render, Rendering};
pub use scene::{Body, Camera, Scene};
pub mod episode;
pub mod judge;
