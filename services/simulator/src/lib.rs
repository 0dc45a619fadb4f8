//! The simulator service: the building backends behind one [`Backend`] interface, the episode
//! loop around them, and the bus shell.
//!
//! - embedded (default): the pure-Rust RC model of the 5-zone office, `mb2c-building`
//!   (`shared/building`), which implements [`Backend`] here.
//! - `energyplus` (optional, run-time loaded): EnergyPlus 25.2 through its C API.

pub mod backend;
pub mod energyplus;
pub mod episode;
pub mod factory;
pub mod shell;
pub use backend::{Backend, Period, SimError};
