//! The simulator service's core: the building backends behind one [`Backend`] interface.
//!
//! - `embedded` (default): a pure-Rust multi-zone resistance–capacitance model of the 5-zone office,
//!   derived from its epJSON, driven by EPW weather.
//! - `energyplus` (optional, run-time loaded): EnergyPlus 25.2 through its C API.

pub mod backend;
pub mod embedded;
pub mod energyplus;
pub mod episode;
pub mod factory;
pub mod reference;
pub mod shell;
pub use backend::{Backend, Period, SimError};
