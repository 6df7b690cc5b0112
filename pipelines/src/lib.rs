//! Pipelines: the affordance memory as a Lance dataset that analysts open from Python.
//!
//! This is the only crate that links `lance` (and with it datafusion and the object stores), so the rest of
//! the workspace builds and tests without it.
//! - [`dataset`]: publish a memory (append what the dataset lacks, by `entry_id`; one version per publish with
//!   the run in its transaction properties), the task table beside it, scalar and vector indices, versions.
//! - [`run`]: scheduled, incremental, resumable ingest runs from a pipeline file (`raap-pipeline run`).
//! - [`scale`]: the same run split for a cluster: `plan` → `write-shard` × N (Ray, SLURM, Kubernetes) → `commit`.
//! - [`location`]: local paths and object-store URIs (`s3://…`) with their storage options.

pub use raap_schemas::crash;
pub mod dataset;
mod error;
pub mod location;
pub mod props;
pub mod rt;
pub mod run;
pub mod scale;

pub use error::{PipelineError, Result};
pub use location::DatasetLocation;
