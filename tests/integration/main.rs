//! The integration tests, one module per area, built as one test binary: each separate binary
//! linked the whole library and the physics engine again, which was a large share of a clean test
//! run's build time.

mod camera_pose;
mod cell;
mod cli;
mod dataset;
mod depth_input;
mod detect_batch;
mod docs;
mod fuzz_slice;
mod golden;
mod judge;
mod objective;
mod part;
mod shared_study;
mod sim_piles;
mod suction_scenes;
mod tote;
mod tune;
mod two_finger_scenes;
