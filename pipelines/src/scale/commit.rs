//! `raap-pipeline commit --plan P`: every shard's receipt checked, the shards merged into the memory, and all
//! their data files committed as one Lance version.
//!
//! Steps, and what a crash at each leaves:
//! 1. the memory: the shards' rows (those it lacks, by `entry_id`) as new parts, their tasks and source
//!    episodes, and the plan's units and id as the watermark, in one manifest rename;
//! 2. the index, grown from the memory;
//! 3. the dataset: the shards' files as one version carrying the plan id, when the dataset is still at the
//!    plan's base version and the files add exactly the rows it lacks; otherwise (someone published in
//!    between) the rows the dataset lacks are published from the memory, as `run` does.
//!
//! A commit run again finds the watermark (step 1 done) and the plan id in the dataset's versions (step 3
//! done), and does only what is missing.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;

use raap_ingest::output::{RejectRecord, append_rejects, read_rejects};
use raap_schemas::{MemoryDir, MemoryWriter, TaskRow};
use serde::Serialize;

use super::shard::{SHARD_MEMORY, location, planned_pipeline, read_receipt};
use super::{Plan, Receipt, ScaleError, shard_dir};
use crate::dataset::{self, PublishOptions};
use crate::run::job::{dataset_state, grow_index, open_memory};
use crate::run::{Outcome, PipelineLock, RunError};
use crate::{PipelineError, crash, props};

#[derive(Debug, Clone, Serialize)]
pub struct CommitSummary {
    /// The plan id: the run id recorded in the memory and the dataset.
    pub run_id: String,
    pub outcome: Outcome,
    pub shards: usize,
    pub new_episodes: usize,
    /// Memory entries this commit added.
    pub entries: usize,
    pub rejects: BTreeMap<String, usize>,
    pub rejects_file: String,
    pub memory_rows: usize,
    pub dataset_version: Option<u64>,
    /// Whether the dataset version is the shards' own files (`false`: published from the memory instead).
    pub shard_files_committed: bool,
    pub seconds: f64,
}

impl CommitSummary {
    pub fn rejected(&self) -> usize {
        self.rejects.values().sum()
    }
}

fn receipts(plan_path: &Path, plan: &Plan) -> Result<Vec<Receipt>, ScaleError> {
    let mut found = Vec::new();
    let mut missing = Vec::new();
    for s in &plan.shards {
        match read_receipt(plan, &shard_dir(plan_path, s.index)) {
            Ok(r) => found.push(r),
            Err(e) => missing.push(format!("shard {} ({e})", s.index)),
        }
    }
    if !missing.is_empty() {
        return Err(ScaleError::Incomplete { plan: plan_path.to_path_buf(), total: plan.shards.len(), missing });
    }
    Ok(found)
}

/// Merges the shards' memories into `memory`; returns the rows added.
fn merge_memory(
    plan_path: &Path,
    plan: &Plan,
    memory: &Path,
    part_rows: usize,
    units: Vec<String>,
) -> Result<usize, ScaleError> {
    let before = open_memory(memory)?;
    let mut known: HashSet<String> = match &before {
        Some(m) => m.entries().map_err(PipelineError::memory(memory))?.into_iter().map(|e| e.entry_id).collect(),
        None => HashSet::new(),
    };
    let mut tasks: Vec<TaskRow> = match before.as_ref().map(MemoryDir::tasks).transpose() {
        Ok(t) => t.flatten().map(|(_, rows)| rows).unwrap_or_default(),
        Err(e) => return Err(PipelineError::memory(memory)(e).into()),
    };
    let mut task_keys: HashSet<String> = tasks.iter().map(|t| t.task_key.clone()).collect();
    let mut writer: Option<MemoryWriter> = None;
    let mut text_model = None;
    let mut added = 0;
    let mut rejects: Vec<RejectRecord> = Vec::new();
    for s in &plan.shards {
        let root = shard_dir(plan_path, s.index).join(SHARD_MEMORY);
        let shard = MemoryDir::open(&root).map_err(PipelineError::memory(&root))?;
        let w = match &mut writer {
            Some(w) => w,
            None => writer
                .insert(MemoryWriter::open(memory, &shard.manifest().meta()).map_err(PipelineError::memory(memory))?),
        };
        let new: Vec<_> = shard
            .entries()
            .map_err(PipelineError::memory(&root))?
            .into_iter()
            .filter(|e| known.insert(e.entry_id.clone()))
            .collect();
        for part in new.chunks(part_rows.max(1)) {
            w.add_part(part).map_err(PipelineError::memory(memory))?;
        }
        added += new.len();
        w.add_source_episodes(shard.manifest().source_episodes.iter().cloned());
        if let Some((model, rows)) = shard.tasks().map_err(PipelineError::memory(&root))? {
            tasks.extend(rows.into_iter().filter(|t| task_keys.insert(t.task_key.clone())));
            text_model = Some(model);
        }
        rejects.extend(read_rejects(&root).map_err(|e| ScaleError::plan(&root, e.to_string()))?);
    }
    let mut w = match writer {
        Some(w) => w,
        // A plan with no shards: the watermark alone (the memory exists, or nothing was ever planned).
        None => match &before {
            Some(m) => MemoryWriter::open(memory, &m.manifest().meta()).map_err(PipelineError::memory(memory))?,
            None => return Ok(0),
        },
    };
    if let Some(model) = &text_model {
        w.set_tasks(&tasks, model).map_err(PipelineError::memory(memory))?;
    }
    w.record_run(&plan.plan_id, units);
    w.commit().map_err(PipelineError::memory(memory))?;
    append_rejects(memory, &rejects).map_err(|e| ScaleError::plan(memory, e.to_string()))?;
    Ok(added)
}

/// Commits the plan at `plan_path` (see the module's steps). `Err(ScaleError::Incomplete)` names the shards
/// without a receipt, and nothing is committed.
pub fn commit(plan_path: &Path, part_rows: usize) -> Result<CommitSummary, ScaleError> {
    let t0 = std::time::Instant::now();
    let plan = Plan::load(plan_path)?;
    let file = planned_pipeline(plan_path, &plan)?;
    let _lock = PipelineLock::try_acquire(&file.memory, &plan.plan_id).map_err(RunError::from)?;
    let receipts = receipts(plan_path, &plan)?;
    let mut summary = CommitSummary {
        run_id: plan.plan_id.clone(),
        outcome: Outcome::NothingNew,
        shards: plan.shards.len(),
        new_episodes: plan.units(),
        entries: 0,
        rejects: BTreeMap::new(),
        rejects_file: file.memory.join(raap_ingest::output::REJECTS_FILE).display().to_string(),
        memory_rows: 0,
        dataset_version: None,
        shard_files_committed: false,
        seconds: 0.0,
    };
    for r in &receipts {
        for (k, n) in &r.rejects {
            *summary.rejects.entry(k.clone()).or_default() += n;
        }
    }
    let before = open_memory(&file.memory)?;
    let merged_before = before.as_ref().is_some_and(|m| m.manifest().last_run_id.as_deref() == Some(&plan.plan_id));
    let loc = location(&file);
    if !merged_before && !plan.shards.is_empty() {
        let units = receipts.iter().flat_map(|r| r.units.iter().cloned()).collect();
        summary.entries = merge_memory(plan_path, &plan, &file.memory, part_rows, units)?;
        crash::point("commit.after_memory");
        summary.outcome = Outcome::Committed;
    }
    let Some(memory) = open_memory(&file.memory)? else {
        summary.seconds = t0.elapsed().as_secs_f64();
        return Ok(summary);
    };
    summary.memory_rows = memory.manifest().rows;
    grow_index(&file, &memory, None)?;

    let state = crate::rt::block_on(dataset_state(&loc, Some(&memory), Some(&plan.plan_id)))?;
    summary.dataset_version = state.version;
    if state.has_run && state.current {
        if merged_before {
            summary.outcome = Outcome::AlreadyCommitted;
        }
    } else {
        let mut properties = std::collections::HashMap::new();
        properties.insert(props::UNITS_ADDED.to_string(), plan.units().to_string());
        let units: Vec<String> = receipts.iter().flat_map(|r| r.units.iter().cloned()).collect();
        properties.insert(props::UNITS_SHA256.to_string(), props::units_digest(&units));
        let opts = PublishOptions { run_id: Some(plan.plan_id.clone()), properties, ..Default::default() };
        let fragment_rows: usize = receipts.iter().map(|r| r.entries).sum();
        // The shards' files are exactly what the dataset lacks only if nothing was published since the plan.
        let as_planned = !state.has_run
            && plan.base_dataset_current
            && state.version == Some(plan.base_dataset_version)
            && receipts.iter().all(|r| r.filtered_against == plan.base_memory_manifest_sha256)
            && state.rows + fragment_rows == memory.manifest().rows;
        let report = if as_planned {
            summary.shard_files_committed = true;
            let fragments = receipts.into_iter().flat_map(|r| r.fragments).collect();
            crate::rt::block_on(dataset::commit_fragments(&file.memory, &loc, fragments, &opts))?
        } else {
            // Rows published by someone else since the plan, or this commit's rows in and their tasks not:
            // what the dataset lacks, from the memory.
            if !state.has_run && !state.current {
                tracing::warn!(plan = %plan_path.display(), "the dataset changed since the plan: publishing from the memory");
            }
            dataset::publish(&file.memory, &loc, &opts)?
        };
        if report.rows_added + report.tasks_added > 0 {
            summary.outcome = Outcome::Committed;
        }
        summary.dataset_version = Some(report.latest_version);
    }
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}
