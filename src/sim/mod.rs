//! Synthetic bins: the paper's object types, scenes of rigid bodies, ray-cast rendering, physics piles,
//! the sensor model, the grasp judge and bin-clearing episodes.

pub mod episode;
pub mod judge;
pub mod kind;
pub mod render;
pub mod scene;

pub use kind::{Hand, ObjectKind};
pub use render::{render, Rendering};
pub use scene::{Body, Camera, ObjectProps, Scene};
