//! EnergyPlus 25.2 in-process through its C API, loaded at run time.
