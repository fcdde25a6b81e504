//! Synthetic bins: the paper's object types, scenes of rigid bodies, ray-cast rendering, physics piles,
//! the sensor model, the grasp judge and bin-clearing episodes.

// `bin`, `sensor` and `shape_desc` are also what `crate::dataset` records of a scene; the modules
// that are `pub` are used as modules by the tests, benches and examples.
pub(crate) mod bin;
mod cell;
pub mod episode;
pub mod judge;
mod kind;
pub mod mesh;
pub mod objects;
mod part;
#[cfg(feature = "sim")]
mod physics;
pub mod pile;
mod raycast;
pub mod render;
pub mod scene;
pub(crate) mod sensor;
pub(crate) mod shape_desc;
pub mod sweep;

pub use bin::{BinSpec, SettleSpec};
pub use cell::Cell;
pub use kind::{Hand, ObjectKind};
pub use objects::{make_object, ObjectModel};
pub use part::Part;
#[cfg(feature = "sim")]
pub use physics::SettleReport;
pub use pile::{Pile, SimFrame};
pub use render::{render, Rendering};
pub use scene::{Body, Camera, ObjectProps, Scene};
pub use sensor::SensorModel;
pub use shape_desc::{PoseDesc, ShapeDesc};
