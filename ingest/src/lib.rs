//! Ingest: dataset episodes (DROID RLDS/raw, HOI4D, RAM's memory pickles, read by `raap-formats` as
//! [`raap_formats::Candidate`]s) into an affordance memory folder (zstd Parquet, manifest last).
//!
//! Per candidate: the direction from the post-contact trajectory ([`raap_geometry::direction`]), the
//! segmented crop around the contact ([`raap_geometry::crop`]), the crop's embedding and the task's text embedding ([`embed`]), a validated
//! [`raap_schemas::MemoryEntry`] ([`pipeline`]) written through [`output::MemoryOut`]. Bad candidates go to
//! `rejects.jsonl` with their reason; the batch goes on.

pub mod bench;
pub mod embed;
pub mod models;
pub mod output;
pub mod pipeline;
pub mod summary;
pub mod synth;

pub use models::{SegmenterChoice, load_models};
pub use pipeline::{IngestError, IngestOptions, Models, ingest};
pub use summary::{StageTimes, Summary};
