//! The embedded building model (pure Rust).
