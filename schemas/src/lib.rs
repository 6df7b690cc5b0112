//! Affordance-memory schema v1: Rust types, Arrow schemas, validation and Parquet I/O.
//!
//! A memory table holds one [`MemoryEntry`] per (object crop, task, contact, direction);
//! its Arrow schema ([`memory_schema`]) carries [`MemoryMeta`] in the schema metadata.
//! A task table ([`TaskRow`]) holds text embeddings of task strings.

mod arrays;
pub mod atomic;
mod columns;
pub mod crash;
mod entry;
mod error;
pub mod fixtures;
mod geometry;
mod ids;
mod memory_batch;
pub mod memory_dir;
mod meta;
mod parquet_io;
mod schema;
mod source;
mod task;
mod validate;

pub use atomic::write_atomic;
pub use entry::{MemoryEntry, PNG_SIGNATURE};
pub use error::SchemaError;
pub use geometry::{CropBox, Intrinsics};
pub use ids::{entry_id, task_key};
pub use memory_batch::{batch_to_entries, entries_to_batch};
pub use memory_dir::{ManifestFile, MemoryDir, MemoryManifest, MemoryWriter};
pub use meta::{
    META_KEY_META, META_KEY_TEXT_MODEL, META_KEY_VERSION, MemoryMeta, ModelInfo, SCHEMA_VERSION, check_version,
};
pub use parquet_io::{read_memory_parquet, read_task_parquet, write_memory_parquet, write_task_parquet};
pub use schema::{col, memory_schema};
pub use source::Source;
pub use task::{TaskRow, batch_to_tasks, task_col, task_model_from_schema, task_schema, tasks_to_batch};
pub use validate::DIRECTION_NORM_TOLERANCE;
