//! Thermal comfort and moist air.
//!
//! - [`pmv_ppd`]: Fanger's PMV and PPD exactly as the ISO 7730:2005 Annex D program computes them.
//! - [`dynamic_clothing_ashrae55`]: the ASHRAE 55 clothing model EnergyPlus uses for
//!   `DynamicClothingModelASHRAE55` People objects.
//! - [`psychrometrics`]: saturation pressure (Hyland–Wexler, as EnergyPlus), humidity ratio,
//!   relative humidity, dew point, enthalpy, density.

mod clothing;
mod pmv;
pub mod psychrometrics;

pub use clothing::dynamic_clothing_ashrae55;
pub use pmv::{ComfortError, PmvInputs, PmvResult, pmv_ppd, ppd_from_pmv};
