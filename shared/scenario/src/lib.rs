//! Scenario files (TOML): building, weather, period, controller, seed, hyper-parameters
