//! `publish`: append the memory's entries the dataset does not hold yet, as one Lance version.
//!
//! Two phases, so that a crash can never publish half a memory: the data files are written first (invisible:
//! no manifest names them), then one commit makes them the next version. A publish killed in between leaves the
//! previous version as the latest; the next publish finds the same rows missing and writes them again (the
//! orphaned files are removed by `raap-pipeline cleanup`).

use std::collections::HashMap;
use std::path::Path;
use std::sync::Arc;

use arrow::array::RecordBatch;
use arrow::datatypes::Schema;
use lance::Dataset;
use lance::dataset::transaction::{Operation, Transaction};
use lance::dataset::{CommitBuilder, InsertBuilder, WriteDestination, WriteMode, WriteParams};
use lance_table::format::Fragment;
use raap_schemas::{MemoryDir, MemoryEntry, entries_to_batch};
use serde::Serialize;

use super::indices::{IndexPolicy, IndexReport, ensure_indices};
use super::{FILE_FORMAT, check_compatible, existing_entry_ids, open_if_exists, tasks};
use crate::error::{PipelineError, Result};
use crate::location::DatasetLocation;
use crate::{crash, props};

#[derive(Debug, Clone, Default)]
pub struct PublishOptions {
    /// Recorded in the version's transaction properties; a fresh one when `None`.
    pub run_id: Option<String>,
    /// Tags the new version (analysts check it out by name).
    pub tag: Option<String>,
    pub index: IndexPolicy,
    /// Skip index work (a caller that publishes many times in a row and indexes once at the end).
    pub no_index: bool,
    /// Extra transaction properties (the pipelines' watermark and source episodes).
    pub properties: HashMap<String, String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PublishReport {
    pub dataset: String,
    pub tasks_dataset: String,
    pub run_id: String,
    pub memory_manifest_sha256: String,
    pub memory_rows: usize,
    /// Rows the dataset already held (skipped by `entry_id`).
    pub already_published: usize,
    pub rows_added: usize,
    pub tasks_added: usize,
    /// The version this publish committed; `None` when there was nothing new.
    pub version: Option<u64>,
    /// The dataset's latest version after the publish (index commits included).
    pub latest_version: u64,
    pub index: IndexReport,
    pub seconds: f64,
}

/// Publishes `memory` into the dataset at `loc` (created on first use). Synchronous wrapper of [`publish_async`].
pub fn publish(memory: &Path, loc: &DatasetLocation, opts: &PublishOptions) -> Result<PublishReport> {
    crate::rt::block_on(publish_async(memory, loc, opts))
}

pub async fn publish_async(memory: &Path, loc: &DatasetLocation, opts: &PublishOptions) -> Result<PublishReport> {
    let t0 = std::time::Instant::now();
    let dir = MemoryDir::open(memory).map_err(PipelineError::memory(memory))?;
    let meta = dir.manifest().meta();
    let run_id = opts.run_id.clone().unwrap_or_else(props::new_run_id);
    let existing = open_if_exists(loc).await?;
    let have = match &existing {
        Some(ds) => {
            check_compatible(ds, memory, &meta)?;
            existing_entry_ids(ds, raap_schemas::col::ENTRY_ID).await?
        }
        None => Default::default(),
    };

    let bar = raap_cli::bar(dir.manifest().files.len() as u64, "reading memory parts");
    let mut batches: Vec<RecordBatch> = Vec::new();
    let mut added = 0usize;
    for f in &dir.manifest().files {
        let new: Vec<MemoryEntry> = dir
            .read_part(f)
            .map_err(PipelineError::memory(memory))?
            .into_iter()
            .filter(|e| !have.contains(&e.entry_id))
            .collect();
        bar.inc(1);
        if new.is_empty() {
            continue;
        }
        added += new.len();
        batches.push(entries_to_batch(&new, &meta).map_err(PipelineError::memory(memory))?);
    }
    bar.finish_and_clear();

    let properties = version_properties(&dir, memory, &run_id, added, opts);
    let ds = match (existing, batches.is_empty()) {
        (existing, true) => existing,
        (existing, false) => {
            let batches = with_manifest_metadata(batches, dir.manifest_sha256());
            Some(commit_rows(loc, existing, batches, properties.clone(), "publish").await?)
        }
    };
    finish(&dir, memory, loc, ds, opts, &properties, run_id, added, t0).await
}

/// Commits data files that scale-out shards wrote ([`super::write_fragments`]) as one version of the dataset
/// (which must exist), carrying `added` as its row count; then tasks and indices as [`publish`] does.
pub async fn commit_fragments(
    memory: &Path,
    loc: &DatasetLocation,
    fragments: Vec<Fragment>,
    opts: &PublishOptions,
) -> Result<PublishReport> {
    let t0 = std::time::Instant::now();
    let dir = MemoryDir::open(memory).map_err(PipelineError::memory(memory))?;
    let run_id = opts.run_id.clone().unwrap_or_else(props::new_run_id);
    let ds = super::open(loc, None).await?;
    check_compatible(&ds, memory, &dir.manifest().meta())?;
    let added: usize = fragments.iter().map(|f| f.physical_rows.unwrap_or(0)).sum();
    let properties = version_properties(&dir, memory, &run_id, added, opts);
    let ds = if fragments.is_empty() {
        ds
    } else {
        let mut txn = Transaction::new(ds.version().version, Operation::Append { fragments }, None);
        txn.transaction_properties = Some(Arc::new(properties.clone()));
        crash::point("commit.before_lance");
        let ds = commit_transaction(loc, WriteDestination::Dataset(Arc::new(ds)), txn).await?;
        crash::point("commit.after_lance");
        ds
    };
    finish(&dir, memory, loc, Some(ds), opts, &properties, run_id, added, t0).await
}

fn version_properties(
    dir: &MemoryDir,
    memory: &Path,
    run_id: &str,
    added: usize,
    opts: &PublishOptions,
) -> HashMap<String, String> {
    let mut properties = opts.properties.clone();
    properties.extend([
        (props::RUN_ID.to_string(), run_id.to_string()),
        (props::KIND.to_string(), "publish".to_string()),
        (props::MEMORY_MANIFEST.to_string(), dir.manifest_sha256().to_string()),
        (props::ROWS_ADDED.to_string(), added.to_string()),
        (props::MEMORY_PATH.to_string(), memory.display().to_string()),
    ]);
    if let Some(tag) = &opts.tag {
        properties.insert(props::TAG.to_string(), tag.clone());
    }
    properties
}

/// After the rows' version: the tag, the task rows, the indices, and the report.
#[allow(clippy::too_many_arguments)]
async fn finish(
    dir: &MemoryDir,
    memory: &Path,
    loc: &DatasetLocation,
    mut ds: Option<Dataset>,
    opts: &PublishOptions,
    properties: &HashMap<String, String>,
    run_id: String,
    added: usize,
    t0: std::time::Instant,
) -> Result<PublishReport> {
    let meta = dir.manifest().meta();
    let version = (added > 0).then(|| ds.as_ref().map(|d| d.version().version)).flatten();
    if let (Some(tag), Some(v), Some(d)) = (&opts.tag, version, &ds) {
        d.tags().create(tag, v).await.map_err(PipelineError::lance(&loc.uri))?;
    }
    let tasks_added = tasks::publish_tasks(dir, memory, &loc.tasks(), properties).await?;
    let index = match (&mut ds, opts.no_index) {
        (Some(d), false) => ensure_indices(d, &opts.index, meta.embedding_model.dim, &run_id, added > 0).await?,
        _ => IndexReport::default(),
    };
    let latest_version = match &ds {
        Some(d) => d.latest_version_id().await.map_err(PipelineError::lance(&loc.uri))?,
        None => 0,
    };
    Ok(PublishReport {
        dataset: loc.uri.clone(),
        tasks_dataset: loc.tasks().uri,
        run_id,
        memory_manifest_sha256: dir.manifest_sha256().to_string(),
        memory_rows: dir.manifest().rows,
        already_published: dir.manifest().rows - added,
        rows_added: added,
        tasks_added,
        version,
        latest_version,
        index,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// The batches' schema also records which memory manifest the rows came from.
fn with_manifest_metadata(batches: Vec<RecordBatch>, manifest_sha256: &str) -> Vec<RecordBatch> {
    let schema = batches[0].schema();
    let mut metadata = schema.metadata().clone();
    metadata.insert(props::MEMORY_MANIFEST.to_string(), manifest_sha256.to_string());
    let schema = Arc::new(Schema::new_with_metadata(schema.fields().clone(), metadata));
    batches.into_iter().map(|b| b.with_schema(schema.clone()).expect("same fields")).collect()
}

/// Writes the data files, then commits them as one version carrying `properties`.
pub(crate) async fn commit_rows(
    loc: &DatasetLocation,
    existing: Option<Dataset>,
    batches: Vec<RecordBatch>,
    properties: HashMap<String, String>,
    step: &str,
) -> Result<Dataset> {
    let mode = if existing.is_some() { WriteMode::Append } else { WriteMode::Create };
    let params = write_params(loc, mode);
    let dest = match existing {
        Some(ds) => WriteDestination::Dataset(Arc::new(ds)),
        None => WriteDestination::Uri(&loc.uri),
    };
    let mut txn = InsertBuilder::new(dest.clone())
        .with_params(&params)
        .execute_uncommitted(batches)
        .await
        .map_err(PipelineError::lance(&loc.uri))?;
    crash::point(&format!("{step}.before_commit"));
    txn.transaction_properties = Some(Arc::new(properties));
    let ds = commit_transaction(loc, dest, txn).await?;
    crash::point(&format!("{step}.after_commit"));
    Ok(ds)
}

pub(crate) fn write_params(loc: &DatasetLocation, mode: WriteMode) -> WriteParams {
    WriteParams {
        mode,
        data_storage_version: Some(FILE_FORMAT),
        store_params: loc.store_params(),
        // Old versions go only when someone runs `raap-pipeline cleanup`.
        skip_auto_cleanup: true,
        ..Default::default()
    }
}

async fn commit_transaction(loc: &DatasetLocation, dest: WriteDestination<'_>, txn: Transaction) -> Result<Dataset> {
    // Old versions go only when someone runs `raap-pipeline cleanup`.
    let mut commit = CommitBuilder::new(dest).with_skip_auto_cleanup(true);
    if let Some(p) = loc.store_params() {
        commit = commit.with_store_params(p);
    }
    commit.execute(txn).await.map_err(PipelineError::lance(&loc.uri))
}
