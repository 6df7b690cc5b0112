//! The real on-disk formats raap reads (ingest) and writes (the simulation benchmark, test fixtures), with
//! one definition of each format's keys and layout. Every reader turns an episode into [`Candidate`]s:
//! the frame at contact, the post-contact 2D trajectory and what else the format knows.

mod candidate;
pub mod droid;
mod error;
pub mod example;
pub mod hoi4d;
pub mod lerobot;
pub mod npy;
pub mod pickle;
pub mod ram_pkl;
pub mod test_support;
pub mod tfrecord;
pub mod video;

pub use candidate::DepthMm;
pub use candidate::{Candidate, EpisodeError};
pub use error::FormatError;
