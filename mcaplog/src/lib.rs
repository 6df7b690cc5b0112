//! MCAP episode logs that a robotics person opens in Foxglove: one file per episode, Foxglove's well-known
//! schemas for the camera image, frame transforms, the contact and grasp poses and the scene (envelope box,
//! planned path), raap's joint states, and JSON channels for commands, envelope checks and events.
//! The executor daemon writes them as it runs; `raap-exec` trials write the same.
//!
//! - [`log`]: the writer (zstd chunks, flushed as the episode goes);
//! - [`foxglove`]: the schemas and message builders;
//! - [`check`]: validation with the reference Python reader (PyPI `mcap`), as `mcap doctor` would.

pub mod check;
pub mod foxglove;
pub mod log;

pub use log::{EpisodeLog, LogError, LogStats, Topic, now_ns};
