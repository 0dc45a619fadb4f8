//! ISO 7730 PMV/PPD and psychrometrics
