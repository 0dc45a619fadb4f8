//! EPW weather files and solar geometry
