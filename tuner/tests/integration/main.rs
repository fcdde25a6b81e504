//! The tuner's integration tests, one module per area, built as one test binary (one link instead
//! of six).

mod importance;
mod journal;
mod racing;
mod samplers;
mod space;
mod study;
