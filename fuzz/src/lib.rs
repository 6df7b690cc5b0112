//! Fuzzing raap's readers on stable Rust (`cargo fuzz` needs nightly): a bounded driver that mutates real-layout
//! seed corpora ([`seeds`]), under a counting allocator with a cap ([`alloc`]) and a hang watchdog
//! ([`driver`]). `make test` runs every target for a bounded number of inputs (`fuzz/tests/fuzz.rs`); longer
//! runs: `raap-fuzz run --all --seconds 600` (docs/RELIABILITY.md).

pub mod alloc;
pub mod driver;
pub mod mutate;
pub mod seeds;
pub mod targets;

/// Every binary and test that links this crate counts its heap: the cap needs it.
#[global_allocator]
static GLOBAL: alloc::Counting = alloc::Counting;

pub use driver::{Budget, DriveOptions, Report, drive};
pub use targets::{Target, all, find};
