//! Task-filtered top-K retrieval over a memory's image embeddings (RAAP's retrieval step).
//!
//! - [`build_index`] indexes a memory folder: L2-normalised embeddings in a contiguous f32 matrix (for exact
//!   scans) and an HNSW graph (hnsw_rs, dot product), per-task row lists, task-text embeddings; written
//!   beside the memory (`<memory>/index/`, see [`store`]). New memory parts join without a full rebuild.
//! - [`Index::open`] memory-maps it back and refuses a damaged or stale index, naming
//!   `raap-index build --memory DIR`.
//! - [`Index::allowed_tasks`] / [`Index::allowed_tasks_with`]: the task filter (threshold + merge groups).
//! - [`Index::search`]: the planner — exact scan for small allowed sets, filtered HNSW otherwise, never fewer
//!   than `min(k, allowed rows)` hits.
//!
//! The synthetic benchmark behind `raap-index bench` (data generator included) lives in the binary
//! (`src/bin/raap-index/bench/`), not here.

mod build;
mod error;
pub mod exact;
pub mod graph;
pub mod huge;
mod index;
pub mod links;
mod par;
pub mod planner;
pub mod quant;
pub mod quant4;
pub mod store;
mod tasks;

pub use build::{BuildMode, BuildOptions, BuildReport, build_index};
pub use error::{IndexError, Result};
pub use graph::GraphParams;
pub use index::{Hit, Index, NewRows, TaskInfo};
pub use planner::{Plan, PlannerConfig, RefineStart, SearchStats, Threads, WalkCodes};
pub use store::{Header, index_dir, read_header};
pub use tasks::{
    DEFAULT_GROUPS_TOML, DEFAULT_THRESHOLD, MatchReason, MergeGroup, MergeGroups, TaskFilter, TaskFilterConfig,
    TaskMatch,
};
