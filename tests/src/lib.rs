//! End-to-end tests live in `tests/tests/*.rs`; they start the real service binaries.
