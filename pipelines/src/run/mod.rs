//! Scheduled, incremental, resumable ingest (`raap-pipeline run PIPELINE.toml`): the pipeline file, the lock,
//! discovery of the units a memory lacks, and the run that ingests, indexes and publishes them.

pub mod config;
pub mod discover;
pub mod job;
pub mod lock;

pub use config::{PipelineFile, SourceKind, SourceSpec};
pub use discover::{NewUnits, SourceRun, new_units};
pub use job::{Outcome, RunError, RunOptions, RunSummary, run};
pub use lock::{Holder, LockError, PipelineLock};
