//! Embeddings: crop images through the image encoder in batches, and the task table (each distinct task text
//! with its text embedding).

use std::collections::BTreeMap;

use image::RgbImage;
use raap_models::{ImageEncoder, ModelError, TextEncoder};
use raap_schemas::{TaskRow, task_key};

/// The global (retrieval) embedding of each crop, in order; the encoder batches `batch` images per run.
pub fn embed_crops(encoder: &dyn ImageEncoder, crops: &[&RgbImage], batch: usize) -> Result<Vec<Vec<f32>>, ModelError> {
    let mut out = Vec::with_capacity(crops.len());
    for chunk in crops.chunks(batch.max(1)) {
        out.extend(encoder.encode(chunk)?.into_iter().map(|f| f.global));
    }
    Ok(out)
}

/// Task texts and their embeddings, keyed by the exact text (so "Open the drawer" and "open drawer" are two
/// rows sharing one `task_key`: the index groups by key, the text keeps what the dataset said).
#[derive(Debug, Clone, Default)]
pub struct TaskTable {
    rows: BTreeMap<String, TaskRow>,
    /// Bumped by every change, so a writer can tell whether the table needs writing.
    generation: u64,
}

impl TaskTable {
    /// Starts from a memory's existing rows. Rows of another text model are left out and their texts returned,
    /// for the caller to embed again with the current model.
    pub fn from_rows(rows: Vec<TaskRow>, text_model: &str) -> (Self, Vec<String>) {
        let (keep, stale): (Vec<_>, Vec<_>) = rows.into_iter().partition(|r| r.text_model == text_model);
        let rows = keep.into_iter().map(|r| (r.task.clone(), r)).collect();
        (Self { rows, generation: 0 }, stale.into_iter().map(|r| r.task).collect())
    }

    pub fn contains(&self, task: &str) -> bool {
        self.rows.contains_key(task)
    }

    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn generation(&self) -> u64 {
        self.generation
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// Embeds the texts not yet in the table, in one batch; returns how many were new.
    pub fn add(&mut self, encoder: &dyn TextEncoder, tasks: &[&str]) -> Result<usize, ModelError> {
        let mut new: Vec<&str> = tasks.iter().copied().filter(|t| !self.rows.contains_key(*t)).collect();
        new.sort_unstable();
        new.dedup();
        if new.is_empty() {
            return Ok(0);
        }
        let model = encoder.info().id;
        for (task, emb) in new.iter().zip(encoder.encode(&new)?) {
            let row = TaskRow {
                task: task.to_string(),
                task_key: task_key(task),
                text_embedding: emb,
                text_model: model.clone(),
            };
            self.rows.insert(task.to_string(), row);
        }
        self.generation += 1;
        Ok(new.len())
    }

    /// Rows sorted by task text (a stable file for the same tasks).
    pub fn rows(&self) -> Vec<TaskRow> {
        self.rows.values().cloned().collect()
    }
}
