//! grasptune: model-less grasp point estimation for robotic bin picking from one depth map, for a
//! two-fingered hand and a suction hand (the methods of `paper.md`), with simulated grasp outcomes
//! and automatic parameter tuning per object type.
//!
//! Conventions (the contract, `docs/contract.md`): depth in metres along the camera z axis, `NaN` =
//! no reading; camera frame x right, y down, z forward; pixel (u, v) = (column, row) with the origin at
//! the centre of the top-left pixel; every user-set length in metres; angles in configs in degrees, in
//! outputs in radians.
//!
//! Where to start: read a frame with [`depth::read_depth`] and [`depth::read_intrinsics`], say which
//! pixels are objects with a [`depth::Workspace`], then call [`two_finger::detect`] or
//! [`suction::detect`] (parameters: [`two_finger::TwoFingerParams`], [`suction::SuctionParams`], or a
//! [`config::Config`] file). Simulated scenes and the grasp judge are in [`sim`], their scoring in
//! [`objective`], tuning runs in [`tuning`]. The user documentation is in `README.md` and `docs/`.

#![warn(missing_docs)]

pub mod config;
pub mod dataset;
pub mod depth;
pub mod error;
pub mod fsutil;
pub mod grasp;
pub mod gravity;
pub mod hand;
pub mod objective;
pub mod params;
pub mod pose;
pub mod report;
pub mod separation;
pub mod sim;
mod stopwatch;
pub mod suction;
pub mod tuning;
pub mod two_finger;

pub use error::{Error, Result};
