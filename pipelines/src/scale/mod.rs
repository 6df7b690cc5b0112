//! The same job as `raap-pipeline run`, split for a cluster (Ray, a SLURM job array, a Kubernetes Indexed Job):
//!
//! 1. [`plan()`]: the units new since the last commit → N shards, in `DIR/plan.json`;
//! 2. [`write_shard`] (one per shard, anywhere that sees the files): ingests its units into the shard's own
//!    memory folder, writes its rows as uncommitted Lance data files, then its receipt (last, atomically);
//!    a rerun of a shard that has a receipt does nothing, one without starts the shard again;
//! 3. [`commit`] (once): checks every receipt, merges the shards into the memory (one manifest rename, with
//!    the plan's units as the watermark), and commits all shards' files as one Lance version.
//!
//! Shards never touch the memory or make a dataset version, so a shard killed at any moment leaves nothing a
//! reader sees; `commit` is safe to run again after a crash at any step.

mod commit;
mod plan;
mod shard;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

pub use commit::{CommitSummary, commit};
pub use plan::{PlanOptions, PlanSummary, plan};
pub use shard::{ShardSummary, write_shard};

pub const PLAN_FILE: &str = "plan.json";
pub const RECEIPT_FILE: &str = "receipt.json";

/// `DIR/plan.json`: what the shards ingest and what the memory and dataset were when it was made.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    pub plan_id: String,
    /// The pipeline file, absolute, and its SHA-256 (a changed file is refused by the shards and the commit).
    pub pipeline: PathBuf,
    pub pipeline_sha256: String,
    /// RFC 3339, UTC.
    pub created: String,
    /// The memory manifest's SHA-256 when planned (`None`: no memory yet).
    pub base_memory_manifest_sha256: Option<String>,
    /// The dataset's version when planned (the plan creates the dataset, empty, if it has none).
    pub base_dataset_version: u64,
    /// Whether that version held every row of the memory: only then can the commit use the shards' files
    /// as they are; otherwise it publishes from the merged memory.
    pub base_dataset_current: bool,
    pub shards: Vec<ShardPlan>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShardPlan {
    pub index: usize,
    pub units: Vec<PlannedUnit>,
}

/// One input unit: the pipeline file's source (its index in `[[sources]]`) and the unit's id there.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct PlannedUnit {
    pub source: usize,
    pub id: String,
}

/// `DIR/shard-NNNN/receipt.json`, written last by a shard that finished.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Receipt {
    pub plan_id: String,
    pub shard: usize,
    /// `kind:id` of every unit the shard finished (rejected ones included).
    pub units: Vec<String>,
    /// Rows in the shard's memory that the base memory lacks: the rows of its data files.
    pub entries: usize,
    pub rejects: std::collections::BTreeMap<String, usize>,
    /// The memory manifest the rows were checked against (the plan's base).
    pub filtered_against: Option<String>,
    /// The uncommitted Lance fragments holding `entries` rows (serialised as Lance's own JSON).
    pub fragments: Vec<lance_table::format::Fragment>,
    pub host: String,
    pub pid: u32,
    pub seconds: f64,
}

impl Plan {
    pub fn load(path: &Path) -> Result<Self, ScaleError> {
        let text = std::fs::read_to_string(path).map_err(|e| ScaleError::plan(path, e.to_string()))?;
        serde_json::from_str(&text).map_err(|e| ScaleError::plan(path, format!("not a plan file: {e}")))
    }

    pub fn units(&self) -> usize {
        self.shards.iter().map(|s| s.units.len()).sum()
    }
}

/// The folder of shard `i` beside the plan file.
pub fn shard_dir(plan: &Path, i: usize) -> PathBuf {
    plan.parent().unwrap_or(Path::new(".")).join(format!("shard-{i:04}"))
}

#[derive(Debug, thiserror::Error)]
pub enum ScaleError {
    #[error("plan {}: {reason}", path.display())]
    Plan { path: PathBuf, reason: String },
    /// Shards without a usable receipt: nothing was committed.
    #[error("plan {}: not committed: {} of {total} shards have no receipt: {}", plan.display(), missing.len(), missing.join("; "))]
    Incomplete { plan: PathBuf, total: usize, missing: Vec<String> },
    #[error(transparent)]
    Run(#[from] crate::run::RunError),
    #[error(transparent)]
    Pipeline(#[from] crate::PipelineError),
}

impl ScaleError {
    pub(crate) fn plan(path: &Path, reason: impl Into<String>) -> Self {
        Self::Plan { path: path.to_path_buf(), reason: reason.into() }
    }
}

pub(crate) fn sha256_file(path: &Path) -> Result<String, ScaleError> {
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(path).map_err(|e| ScaleError::plan(path, e.to_string()))?;
    Ok(format!("{:x}", Sha256::digest(&bytes)))
}

pub(crate) fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname").map(|h| h.trim().to_string()).unwrap_or_default()
}
