//! `raap-pipeline write-shard --plan P --shard I`: one shard's units → its own memory folder and uncommitted
//! Lance data files, then its receipt.

use std::collections::{BTreeMap, HashSet};
use std::path::Path;
use std::sync::atomic::Ordering;

use raap_schemas::{MemoryDir, write_atomic};
use serde::Serialize;

use super::{Plan, RECEIPT_FILE, Receipt, ScaleError, host, sha256_file, shard_dir};
use crate::run::discover::unit_key;
use crate::run::job::{ingest_source, open_memory, other};
use crate::run::{PipelineFile, RunOptions};
use crate::{DatasetLocation, PipelineError, crash, dataset};

/// The shard folder's memory: the shard's entries, tasks and rejects, merged by `commit`.
pub const SHARD_MEMORY: &str = "memory";

#[derive(Debug, Clone, Serialize)]
pub struct ShardSummary {
    pub plan_id: String,
    pub shard: usize,
    pub units: usize,
    pub entries: usize,
    pub rejects: BTreeMap<String, usize>,
    pub fragments: usize,
    /// The shard had a receipt already: nothing was done.
    pub reused: bool,
    /// SIGTERM/SIGINT stopped it at an episode boundary: no receipt.
    pub stopped: bool,
    pub seconds: f64,
}

pub(crate) fn read_receipt(plan: &Plan, dir: &Path) -> Result<Receipt, String> {
    let path = dir.join(RECEIPT_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    let r: Receipt = serde_json::from_str(&text).map_err(|e| format!("{}: unreadable receipt: {e}", path.display()))?;
    if r.plan_id != plan.plan_id {
        return Err(format!("{}: receipt of plan {}, not {}", path.display(), r.plan_id, plan.plan_id));
    }
    Ok(r)
}

/// The pipeline file the plan was made from, unchanged since.
pub(crate) fn planned_pipeline(plan_path: &Path, plan: &Plan) -> Result<PipelineFile, ScaleError> {
    if sha256_file(&plan.pipeline)? != plan.pipeline_sha256 {
        return Err(ScaleError::plan(
            plan_path,
            format!("the pipeline file {} changed since the plan was made: plan again", plan.pipeline.display()),
        ));
    }
    Ok(PipelineFile::load(&plan.pipeline)?)
}

pub(crate) fn location(file: &PipelineFile) -> DatasetLocation {
    let loc = DatasetLocation::new(&file.dataset);
    match &file.endpoint {
        Some(e) => loc.with_endpoint(e),
        None => loc,
    }
}

/// Runs shard `index` of the plan at `plan_path`. Safe to rerun: with a receipt it does nothing; without one
/// it starts the shard again from an empty folder.
pub fn write_shard(plan_path: &Path, index: usize, opts: &RunOptions) -> Result<ShardSummary, ScaleError> {
    let t0 = std::time::Instant::now();
    let plan = Plan::load(plan_path)?;
    let Some(shard) = plan.shards.iter().find(|s| s.index == index) else {
        return Err(ScaleError::plan(
            plan_path,
            format!("no shard {index}: the plan has shards 0..{}", plan.shards.len()),
        ));
    };
    let dir = shard_dir(plan_path, index);
    let mut summary = ShardSummary {
        plan_id: plan.plan_id.clone(),
        shard: index,
        units: shard.units.len(),
        entries: 0,
        rejects: BTreeMap::new(),
        fragments: 0,
        reused: false,
        stopped: false,
        seconds: 0.0,
    };
    if let Ok(r) = read_receipt(&plan, &dir) {
        summary.entries = r.entries;
        summary.rejects = r.rejects;
        summary.fragments = r.fragments.len();
        summary.reused = true;
        summary.seconds = t0.elapsed().as_secs_f64();
        return Ok(summary);
    }
    let file = planned_pipeline(plan_path, &plan)?;
    // A previous attempt's files: its Lance data files stay behind unnamed (`raap-pipeline cleanup` removes them).
    if dir.exists() {
        std::fs::remove_dir_all(&dir).map_err(|e| ScaleError::plan(&dir, e.to_string()))?;
    }
    let work = dir.join(SHARD_MEMORY);
    let models = raap_ingest::load_models(file.models.as_deref(), file.segmenter)
        .map_err(|e| other("loading the models")(e.to_string()))?;
    let mut keys = Vec::new();
    for (source, spec) in file.sources.iter().enumerate() {
        let ids: HashSet<String> = shard.units.iter().filter(|u| u.source == source).map(|u| u.id.clone()).collect();
        if ids.is_empty() {
            continue;
        }
        keys.extend(ids.iter().map(|id| unit_key(spec.kind, id)));
        let s = ingest_source(spec, ids, &models, &work, opts)?;
        for (k, n) in &s.rejected_by_reason {
            *summary.rejects.entry(k.clone()).or_default() += n;
        }
        if opts.stop.load(Ordering::SeqCst) {
            summary.stopped = true;
            summary.seconds = t0.elapsed().as_secs_f64();
            return Ok(summary);
        }
    }
    crash::point("shard.after_ingest");

    // Rows the memory already holds (a crashed run's, read again) are not written twice.
    let base = open_memory(&file.memory)?;
    let base_sha = base.as_ref().map(|m| m.manifest_sha256().to_string());
    if base_sha != plan.base_memory_manifest_sha256 {
        return Err(ScaleError::plan(
            plan_path,
            "the memory changed since the plan was made (another run committed): plan again",
        ));
    }
    let known: HashSet<String> = match &base {
        Some(m) => m.entries().map_err(PipelineError::memory(&file.memory))?.into_iter().map(|e| e.entry_id).collect(),
        None => HashSet::new(),
    };
    let shard_memory = MemoryDir::open(&work).map_err(PipelineError::memory(&work))?;
    let rows: Vec<_> = shard_memory
        .entries()
        .map_err(PipelineError::memory(&work))?
        .into_iter()
        .filter(|e| !known.contains(&e.entry_id))
        .collect();
    let loc = location(&file);
    let fragments = crate::rt::block_on(dataset::write_fragments(&loc, &rows, &shard_memory.manifest().meta()))?;
    crash::point("shard.after_fragments");
    keys.sort();
    let receipt = Receipt {
        plan_id: plan.plan_id.clone(),
        shard: index,
        units: keys,
        entries: rows.len(),
        rejects: summary.rejects.clone(),
        filtered_against: base_sha,
        fragments,
        host: host(),
        pid: std::process::id(),
        seconds: t0.elapsed().as_secs_f64(),
    };
    let path = dir.join(RECEIPT_FILE);
    let json = serde_json::to_vec_pretty(&receipt).expect("receipt serialises");
    write_atomic(&path, |f| std::io::Write::write_all(f, &json))
        .map_err(|e: std::io::Error| ScaleError::plan(&path, e.to_string()))?;
    summary.entries = receipt.entries;
    summary.fragments = receipt.fragments.len();
    summary.seconds = t0.elapsed().as_secs_f64();
    Ok(summary)
}
