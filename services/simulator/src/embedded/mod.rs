//! The embedded building model (pure Rust).

pub mod constructions;
pub mod epjson;
pub mod geometry;
pub mod calendar;
pub mod schedules;
pub mod building;
