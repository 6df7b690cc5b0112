//! One scheduled run: new units → memory → index → dataset, under the pipeline's lock.
//!
//! Commit order, and what a crash at each point leaves:
//! 1. ingest the new units into the memory (parts commit as they fill: a crash loses at most the part being
//!    written, whose file no manifest names);
//! 2. the watermark: the finished units and the run id, in the memory manifest (one atomic rename);
//! 3. the index, grown from the memory;
//! 4. the dataset: one Lance version with the run id in its transaction properties.
//!
//! A run after a crash at any point finds the units the manifest does not record, reads them again (their
//! entries are already there, by `entry_id`, and are skipped) and publishes what the dataset lacks, so it
//! converges to what one clean run writes. SIGTERM stops at the next episode boundary, before step 2.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use raap_ingest::{IngestOptions, Models, load_models};
use raap_schemas::memory_dir::MANIFEST_FILE;
use raap_schemas::{MemoryDir, MemoryWriter};
use serde::Serialize;

use super::config::{PipelineFile, SourceSpec};
use super::discover::{SourceRun, candidates, new_units, unit_key};
use super::lock::{LockError, PipelineLock};
use crate::dataset::{self, PublishOptions};
use crate::error::{PipelineError, Result};
use crate::{DatasetLocation, crash, props};

#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Default: one from the clock and the pid.
    pub run_id: Option<String>,
    /// Set by SIGTERM/SIGINT: the run stops at the next episode boundary and commits no watermark.
    pub stop: Arc<AtomicBool>,
    pub batch: usize,
    pub part_rows: usize,
}

impl Default for RunOptions {
    fn default() -> Self {
        Self { run_id: None, stop: Arc::new(AtomicBool::new(false)), batch: 16, part_rows: 512 }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// New units ingested (or a crashed run's leftovers finished) and published.
    Committed,
    /// No new unit, and the dataset already holds the memory.
    NothingNew,
    /// `--run-id` names a run that already committed.
    AlreadyCommitted,
    /// Stopped by a signal before its watermark: nothing of this run is recorded as done.
    Stopped,
}

/// The run's summary: the last line of stdout, as JSON.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    pub run_id: String,
    pub outcome: Outcome,
    /// Units (episodes, sequences, pickles, shards) new to this run.
    pub new_episodes: usize,
    /// Memory entries this run wrote.
    pub entries: usize,
    /// Rejected candidates by reason, plus `source` for a source that could not be listed.
    pub rejects: BTreeMap<String, usize>,
    pub rejects_file: String,
    pub memory_rows: usize,
    /// The dataset's latest version after the run (`None`: no dataset yet).
    pub dataset_version: Option<u64>,
    pub sources: Vec<SourceRun>,
    pub seconds: f64,
}

impl RunSummary {
    pub fn rejected(&self) -> usize {
        self.rejects.values().sum()
    }
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Locked(#[from] LockError),
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("{0}")]
    Other(String),
}

pub(crate) fn other(what: &str) -> impl FnOnce(String) -> RunError + '_ {
    move |e| RunError::Other(format!("{what}: {e}"))
}

/// The dataset as a run sees it, from one open: its latest version, whether it holds every row and task of
/// the memory (it grows only from this memory, by id, so equal counts mean equal contents; no data file is
/// read), and whether `run_id` committed one of its versions.
pub(crate) struct DatasetState {
    pub version: Option<u64>,
    /// Rows of the latest version (0 without a dataset).
    pub rows: usize,
    pub current: bool,
    pub has_run: bool,
}

pub(crate) async fn dataset_state(
    loc: &DatasetLocation,
    memory: Option<&MemoryDir>,
    run_id: Option<&str>,
) -> Result<DatasetState> {
    let rows = memory.map_or(0, |m| m.manifest().rows);
    let Some(ds) = dataset::open_if_exists(loc).await? else {
        return Ok(DatasetState { version: None, rows: 0, current: memory.is_some() && rows == 0, has_run: false });
    };
    let ds_rows = ds.count_rows(None).await.map_err(PipelineError::lance(&loc.uri))?;
    let mut current = memory.is_some() && ds_rows == rows;
    if current {
        let want_tasks = memory.and_then(|m| m.manifest().tasks.as_ref()).map_or(0, |t| t.rows);
        let tasks = match dataset::open_if_exists(&loc.tasks()).await? {
            Some(t) => t.count_rows(None).await.map_err(PipelineError::lance(&loc.uri))?,
            None => 0,
        };
        current = tasks == want_tasks;
    }
    let has_run = match run_id {
        Some(id) => dataset::versions(&ds).await?.iter().any(|v| v.run_id() == Some(id)),
        None => false,
    };
    Ok(DatasetState { version: Some(ds.version().version), rows: ds_rows, current, has_run })
}

pub(crate) fn open_memory(path: &Path) -> Result<Option<MemoryDir>> {
    if !path.join(MANIFEST_FILE).exists() {
        return Ok(None);
    }
    MemoryDir::open(path).map(Some).map_err(PipelineError::memory(path))
}

/// Ingests the units `ids` of one source into `memory`, stopping at an episode boundary when `opts.stop` is set.
pub(crate) fn ingest_source(
    spec: &SourceSpec,
    ids: HashSet<String>,
    models: &Models,
    memory: &Path,
    opts: &RunOptions,
) -> Result<raap_ingest::Summary, RunError> {
    let total = ids.len() as u64;
    let cands = candidates(spec, ids).map_err(|e| other("reading the source")(e.to_string()))?;
    let stop = opts.stop.clone();
    // The flag is read before each episode is decoded: a stop lands on an episode boundary.
    let cands = cands.take_while(move |_| !stop.load(Ordering::SeqCst));
    let iopts = IngestOptions {
        batch: opts.batch,
        part_rows: opts.part_rows,
        source_label: spec.kind.as_str().into(),
        input_label: spec.path.display().to_string(),
        ..IngestOptions::default()
    };
    raap_ingest::ingest(cands, Some(total), models, memory, &iopts).map_err(|e| other("ingest")(e.to_string()))
}

/// Builds the index again when it does not describe `memory` (also after a run that crashed between its
/// watermark and here). Reuses the loaded models' text encoder when there is one.
pub(crate) fn grow_index(file: &PipelineFile, memory: &MemoryDir, models: Option<&Models>) -> Result<(), RunError> {
    let current =
        raap_index::read_header(&file.memory).is_ok_and(|h| h.memory_manifest_sha256 == memory.manifest_sha256());
    if current {
        return Ok(());
    }
    let loaded;
    let text: &dyn raap_models::TextEncoder = match models {
        Some(m) => m.text.as_ref(),
        None => {
            let cfg = raap_models::ModelsConfig::load(file.models.as_deref())
                .map_err(|e| other("loading the models")(e.to_string()))?;
            loaded = raap_models::BertTextEncoder::new(cfg.text)
                .map_err(|e| other("loading the text model")(e.to_string()))?;
            &loaded
        }
    };
    raap_index::build_index(&file.memory, text, &raap_index::BuildOptions::default())
        .map_err(|e| other("growing the index")(e.to_string()))?;
    Ok(())
}

/// Runs the pipeline once. `Err(RunError::Locked)` when another run holds the lock.
pub fn run(file: &PipelineFile, opts: &RunOptions) -> Result<RunSummary, RunError> {
    let t0 = Instant::now();
    let run_id = opts.run_id.clone().unwrap_or_else(props::new_run_id);
    let _lock = PipelineLock::try_acquire(&file.memory, &run_id)?;
    let mut loc = DatasetLocation::new(&file.dataset);
    if let Some(e) = &file.endpoint {
        loc = loc.with_endpoint(e);
    }
    let mut summary = RunSummary {
        run_id: run_id.clone(),
        outcome: Outcome::NothingNew,
        new_episodes: 0,
        entries: 0,
        rejects: BTreeMap::new(),
        rejects_file: file.memory.join(raap_ingest::output::REJECTS_FILE).display().to_string(),
        memory_rows: 0,
        dataset_version: None,
        sources: Vec::new(),
        seconds: 0.0,
    };
    let before = open_memory(&file.memory)?;
    let done: HashSet<String> =
        before.as_ref().map(|m| m.manifest().ingested_inputs.iter().cloned().collect()).unwrap_or_default();

    if let Some(id) = opts.run_id.as_deref() {
        let recorded = before.as_ref().is_some_and(|m| m.manifest().last_run_id.as_deref() == Some(id));
        let state = crate::rt::block_on(dataset_state(&loc, before.as_ref(), Some(id)))?;
        if (recorded && state.current) || state.has_run {
            summary.outcome = Outcome::AlreadyCommitted;
            summary.memory_rows = before.as_ref().map_or(0, |m| m.manifest().rows);
            summary.dataset_version = state.version;
            summary.seconds = t0.elapsed().as_secs_f64();
            return Ok(summary);
        }
    }

    // Discovery: names only, no episode read.
    let found = new_units(file, &done);
    summary.sources = found.sources;
    if found.unlisted > 0 {
        summary.rejects.insert("source".into(), found.unlisted);
    }
    let plan = found.new;
    summary.new_episodes = plan.iter().map(|(_, n)| n.len()).sum();

    // Loaded only when there is something to ingest; the index reuses its text encoder.
    let mut models = None;
    let mut finished = Vec::new();
    if !plan.is_empty() {
        let models = &*models.insert(
            load_models(file.models.as_deref(), file.segmenter)
                .map_err(|e| other("loading the models")(e.to_string()))?,
        );
        for (i, new) in plan {
            let spec = &file.sources[i];
            let keys: Vec<String> = new.iter().map(|u| unit_key(spec.kind, u)).collect();
            let s = ingest_source(spec, new.into_iter().collect(), models, &file.memory, opts)?;
            crash::point("run.after_ingest");
            summary.entries += s.entries_written;
            for (k, n) in &s.rejected_by_reason {
                *summary.rejects.entry(k.clone()).or_default() += n;
            }
            summary.sources[i].entries += s.entries_written;
            if opts.stop.load(Ordering::SeqCst) {
                summary.outcome = Outcome::Stopped;
                summary.memory_rows = s.memory_rows;
                summary.seconds = t0.elapsed().as_secs_f64();
                return Ok(summary);
            }
            finished.extend(keys);
        }
        // The watermark: the finished units and this run, in the memory's own manifest.
        let meta = MemoryDir::open(&file.memory).map_err(PipelineError::memory(&file.memory))?.manifest().meta();
        let mut w = MemoryWriter::open(&file.memory, &meta).map_err(PipelineError::memory(&file.memory))?;
        w.record_run(&run_id, finished.iter().cloned());
        w.commit().map_err(PipelineError::memory(&file.memory))?;
        crash::point("run.after_watermark");
        summary.outcome = Outcome::Committed;
    }

    let Some(memory) = open_memory(&file.memory)? else {
        // Nothing ingested ever (every source failed or was empty): no memory, no dataset.
        summary.seconds = t0.elapsed().as_secs_f64();
        return Ok(summary);
    };
    summary.memory_rows = memory.manifest().rows;
    grow_index(file, &memory, models.as_ref())?;
    let state = crate::rt::block_on(dataset_state(&loc, Some(&memory), None))?;
    summary.dataset_version = state.version;
    if !state.current {
        let mut properties = std::collections::HashMap::new();
        properties.insert(props::UNITS_ADDED.to_string(), summary.new_episodes.to_string());
        if !finished.is_empty() {
            properties.insert(props::UNITS_SHA256.to_string(), props::units_digest(&finished));
        }
        let p = dataset::publish(
            &file.memory,
            &loc,
            &PublishOptions { run_id: Some(run_id.clone()), properties, ..Default::default() },
        )?;
        if summary.outcome == Outcome::NothingNew && p.rows_added + p.tasks_added > 0 {
            // A crashed run's entries, published now.
            summary.outcome = Outcome::Committed;
        }
        summary.dataset_version = Some(p.latest_version);
    }
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}
