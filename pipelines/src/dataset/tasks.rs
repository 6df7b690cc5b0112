//! The task table as its own dataset beside the memory's (`raap.tasks.lance`): one row per task string with its
//! MiniLM embedding, appended by `task_key` like the entries are by `entry_id`.

use std::collections::HashMap;
use std::path::Path;

use raap_schemas::{MemoryDir, task_col, tasks_to_batch};

use super::publish::commit_rows;
use super::{existing_entry_ids, open_if_exists};
use crate::error::{PipelineError, Result};
use crate::location::DatasetLocation;
use crate::props;

/// Appends the memory's task rows the tasks dataset lacks; returns how many.
pub async fn publish_tasks(
    dir: &MemoryDir,
    memory: &Path,
    loc: &DatasetLocation,
    properties: &HashMap<String, String>,
) -> Result<usize> {
    let Some((model, rows)) = dir.tasks().map_err(PipelineError::memory(memory))? else {
        return Ok(0);
    };
    let existing = open_if_exists(loc).await?;
    let have = match &existing {
        Some(ds) => existing_entry_ids(ds, task_col::TASK_KEY).await?,
        None => Default::default(),
    };
    let new: Vec<_> = rows.into_iter().filter(|r| !have.contains(&r.task_key)).collect();
    if new.is_empty() {
        return Ok(0);
    }
    let batch = tasks_to_batch(&new, &model).map_err(PipelineError::memory(memory))?;
    let mut properties = properties.clone();
    properties.insert(props::KIND.to_string(), "tasks".to_string());
    properties.insert(props::ROWS_ADDED.to_string(), new.len().to_string());
    commit_rows(loc, existing, vec![batch], properties, "tasks").await?;
    Ok(new.len())
}
