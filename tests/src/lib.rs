//! End-to-end tests of the raap binaries live in `tests/`; this crate has no library code.
