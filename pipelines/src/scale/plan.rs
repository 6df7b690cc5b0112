//! `raap-pipeline plan`: the units new since the last commit, split into shards.

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

use raap_schemas::write_atomic;
use serde::Serialize;

use super::{PLAN_FILE, Plan, PlannedUnit, ScaleError, ShardPlan, sha256_file};
use crate::run::job::{dataset_state, open_memory, other};
use crate::run::{PipelineFile, PipelineLock, SourceRun, new_units};
use crate::{DatasetLocation, dataset, props};

#[derive(Debug, Clone)]
pub struct PlanOptions {
    /// At most this many shards (fewer when there are fewer new units).
    pub shards: usize,
    /// Default: one from the clock and the pid.
    pub plan_id: Option<String>,
}

#[derive(Debug, Clone, Serialize)]
pub struct PlanSummary {
    pub plan_id: String,
    pub plan: PathBuf,
    pub new_episodes: usize,
    /// Units per shard.
    pub shards: Vec<usize>,
    pub sources: Vec<SourceRun>,
    pub base_dataset_version: u64,
    pub seconds: f64,
}

/// Writes `out/plan.json` for the units of `file` the memory does not record. Takes the pipeline's lock while
/// it looks, so it never plans on a memory that a run is changing.
pub fn plan(file: &PipelineFile, out: &Path, opts: &PlanOptions) -> Result<PlanSummary, ScaleError> {
    let t0 = std::time::Instant::now();
    let plan_id = opts.plan_id.clone().unwrap_or_else(|| props::new_run_id().replacen("run-", "plan-", 1));
    let plan_path = out.join(PLAN_FILE);
    if plan_path.exists() {
        return Err(ScaleError::plan(&plan_path, "exists already: plan into a new folder"));
    }
    let _lock = PipelineLock::try_acquire(&file.memory, &plan_id).map_err(crate::run::RunError::from)?;
    let memory = open_memory(&file.memory)?;
    let done: HashSet<String> =
        memory.as_ref().map(|m| m.manifest().ingested_inputs.iter().cloned().collect()).unwrap_or_default();
    let found = new_units(file, &done);
    let mut units: Vec<PlannedUnit> = found
        .new
        .into_iter()
        .flat_map(|(source, ids)| ids.into_iter().map(move |id| PlannedUnit { source, id }))
        .collect();
    let n = opts.shards.max(1).min(units.len().max(1));
    // Round robin in reading order: neighbouring episodes (often alike in size) spread over the shards.
    let mut shards: Vec<ShardPlan> = (0..n).map(|index| ShardPlan { index, units: Vec::new() }).collect();
    for (i, u) in units.drain(..).enumerate() {
        shards[i % n].units.push(u);
    }
    shards.retain(|s| !s.units.is_empty());

    let mut loc = DatasetLocation::new(&file.dataset);
    if let Some(e) = &file.endpoint {
        loc = loc.with_endpoint(e);
    }
    let state = crate::rt::block_on(dataset_state(&loc, memory.as_ref(), None))?;
    let mut base_dataset_version = state.version.unwrap_or(0);
    if state.version.is_none() && !shards.is_empty() {
        // Shards append against the dataset's schema: make it (no rows) with the memory's models.
        let meta = match &memory {
            Some(m) => m.manifest().meta(),
            None => {
                let models = raap_ingest::load_models(file.models.as_deref(), file.segmenter)
                    .map_err(|e| other("loading the models")(e.to_string()))?;
                raap_schemas::MemoryMeta::new(models.image.info(), Some(models.text.info()))
            }
        };
        let properties = HashMap::from([
            // Not the run id: the plan's run has committed nothing until its commit.
            (props::CREATED_BY_PLAN.to_string(), plan_id.clone()),
            (props::KIND.to_string(), "create".to_string()),
        ]);
        let ds = crate::rt::block_on(dataset::create_if_absent(&loc, &meta, properties))?;
        base_dataset_version = ds.version().version;
    }
    let plan = Plan {
        plan_id: plan_id.clone(),
        pipeline: std::path::absolute(&file.path).map_err(|e| ScaleError::plan(&file.path, e.to_string()))?,
        pipeline_sha256: sha256_file(&file.path)?,
        created: chrono::Utc::now().to_rfc3339(),
        base_memory_manifest_sha256: memory.as_ref().map(|m| m.manifest_sha256().to_string()),
        base_dataset_version,
        base_dataset_current: state.current || (memory.is_none() && state.version.is_none()),
        shards,
    };
    std::fs::create_dir_all(out).map_err(|e| ScaleError::plan(&plan_path, e.to_string()))?;
    let json = serde_json::to_vec_pretty(&plan).expect("plan serialises");
    write_atomic(&plan_path, |f| std::io::Write::write_all(f, &json))
        .map_err(|e: std::io::Error| ScaleError::plan(&plan_path, e.to_string()))?;
    Ok(PlanSummary {
        plan_id,
        plan: plan_path,
        new_episodes: plan.units(),
        shards: plan.shards.iter().map(|s| s.units.len()).collect(),
        sources: found.sources,
        base_dataset_version,
        seconds: t0.elapsed().as_secs_f64(),
    })
}
