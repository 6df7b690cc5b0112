//! DROID's LeRobot v3 port: `meta/info.json`, `meta/tasks.parquet`, `meta/episodes/chunk-XXX/file-XXX.parquet`,
//! `data/chunk-XXX/file-XXX.parquet` (frames of many episodes per file) and
//! `videos/<camera>/chunk-XXX/file-XXX.mp4` (many episodes per file, found by their from/to timestamps;
//! AV1 as LeRobot's encoder writes, or H.264). Contact and path follow the RLDS reader's rules
//! ([`crate::droid::extract`]) with the port's per-frame `camera_extrinsics.*`, so an episode read from
//! either format gives the same candidate.

mod episodes;
pub mod fixture;
pub mod info;
pub mod keys;
mod reader;
mod table;

use std::path::Path;

pub use episodes::{EpisodeRow, VideoSpan};
pub use info::{Feature, Info};
pub use reader::{LerobotCandidates, LerobotDataset, ReadTimings, camera_keys, episode_id};

use crate::FormatError;
use crate::droid::DroidOptions;

/// One [`crate::Candidate`] (or the reason it failed) per episode of the dataset at `root`, in index order.
pub fn read_candidates(root: &Path, opts: &DroidOptions) -> Result<LerobotCandidates, FormatError> {
    Ok(LerobotDataset::open(root)?.into_candidates(None, opts))
}
