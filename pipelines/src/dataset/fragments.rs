//! The shards' half of a scale-out publish: each shard writes its rows as data files that no version names
//! (invisible to readers), and one commit later makes every shard's files the next version
//! ([`super::commit_fragments`]). Shards append against an existing dataset, so the first plan creates it empty.

use std::collections::HashMap;
use std::sync::Arc;

use lance::Dataset;
use lance::dataset::transaction::Operation;
use lance::dataset::{InsertBuilder, WriteDestination, WriteMode};
use lance_table::format::Fragment;
use raap_schemas::{MemoryEntry, MemoryMeta, entries_to_batch};

use super::open_if_exists;
use super::publish::{commit_rows, write_params};
use crate::error::{PipelineError, Result};
use crate::location::DatasetLocation;

/// Writes `entries` as uncommitted data files of the dataset at `loc`; returns their fragments (ids are given
/// at commit). Nothing changes for readers.
pub async fn write_fragments(
    loc: &DatasetLocation,
    entries: &[MemoryEntry],
    meta: &MemoryMeta,
) -> Result<Vec<Fragment>> {
    if entries.is_empty() {
        return Ok(Vec::new());
    }
    let ds = super::open(loc, None).await?;
    let batch = entries_to_batch(entries, meta)
        .map_err(|e| PipelineError::Arrow { uri: loc.uri.clone(), what: format!("shard rows: {e}") })?;
    let txn = InsertBuilder::new(WriteDestination::Dataset(Arc::new(ds)))
        .with_params(&write_params(loc, WriteMode::Append))
        .execute_uncommitted(vec![batch])
        .await
        .map_err(PipelineError::lance(&loc.uri))?;
    match txn.operation {
        Operation::Append { fragments } => Ok(fragments),
        other => Err(PipelineError::Arrow {
            uri: loc.uri.clone(),
            what: format!("a shard's write gave {other}, expected Append"),
        }),
    }
}

/// The dataset at `loc`, created with the memory's columns and no rows when it does not exist yet.
pub async fn create_if_absent(
    loc: &DatasetLocation,
    meta: &MemoryMeta,
    properties: HashMap<String, String>,
) -> Result<Dataset> {
    if let Some(ds) = open_if_exists(loc).await? {
        return Ok(ds);
    }
    let empty = entries_to_batch(&[], meta)
        .map_err(|e| PipelineError::Arrow { uri: loc.uri.clone(), what: format!("empty batch: {e}") })?;
    commit_rows(loc, None, vec![empty], properties, "create").await
}
