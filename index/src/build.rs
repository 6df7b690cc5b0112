//! Building the index of a memory folder: full, or incremental when the memory only gained parts.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use raap_models::TextEncoder;
use raap_schemas::{MemoryDir, MemoryEntry, task_key};
use serde::Serialize;

use crate::graph::GraphParams;
use crate::index::NewRows;
use crate::store::{check_against, index_dir, read_header};
use crate::{Index, Result};

/// How a build went about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BuildMode {
    /// Everything indexed from scratch.
    Full,
    /// Only the memory's new parts inserted into the existing graph.
    Incremental,
    /// The index already matched the memory.
    UpToDate,
}

#[derive(Debug, Clone, Copy, Default)]
pub struct BuildOptions {
    pub graph: GraphParams,
    /// Rebuild from scratch even when the existing index could be extended.
    pub full: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct BuildReport {
    pub memory: PathBuf,
    pub index_dir: PathBuf,
    pub mode: BuildMode,
    pub rows: usize,
    pub added_rows: usize,
    pub tasks: usize,
    /// Where task-text embeddings came from: the memory's task table, the encoder, or both.
    pub task_text: String,
    pub seconds: f64,
}

fn rows_of(entries: Vec<MemoryEntry>) -> NewRows {
    let mut rows = NewRows::default();
    for e in entries {
        rows.ids.push(e.entry_id);
        rows.tasks.push(e.task);
        rows.vectors.extend(e.embedding);
    }
    rows
}

/// Builds (or extends) the index beside `memory_root`. Task texts are embedded with `encoder`, unless the
/// memory's task table holds embeddings of the same text model.
pub fn build_index(memory_root: &Path, encoder: &dyn TextEncoder, opts: &BuildOptions) -> Result<BuildReport> {
    let t0 = Instant::now();
    let memory = MemoryDir::open(memory_root)?;
    let m = memory.manifest();
    let text_id = encoder.info().id;
    let mut mode = BuildMode::Full;
    let mut index = None;
    let mut added = m.rows;
    if !opts.full
        && let Ok(h) = read_header(memory_root)
        && check_against(&h, &memory, false).is_ok()
        && h.text_model_id.as_deref() == Some(text_id.as_str())
        && h.graph == opts.graph
        && m.files.len() >= h.parts.len()
        && m.files[..h.parts.len()] == h.parts[..]
    {
        match Index::load(&memory, &h) {
            Ok(old) if h.memory_manifest_sha256 == memory.manifest_sha256() => {
                return Ok(BuildReport {
                    memory: memory_root.to_path_buf(),
                    index_dir: index_dir(memory_root),
                    mode: BuildMode::UpToDate,
                    rows: old.len(),
                    added_rows: 0,
                    tasks: old.tasks().len(),
                    task_text: "unchanged".into(),
                    seconds: t0.elapsed().as_secs_f64(),
                });
            }
            Ok(mut old) => {
                let mut entries = Vec::new();
                for f in &m.files[h.parts.len()..] {
                    entries.extend(memory.read_part(f)?);
                }
                added = entries.len();
                old.append(rows_of(entries))?;
                mode = BuildMode::Incremental;
                index = Some(old);
            }
            Err(e) => tracing::warn!(error = %e, "existing index unusable: full rebuild"),
        }
    }
    let mut index = match index {
        Some(i) => i,
        None => Index::from_rows(&m.embedding_model.id, m.embedding_model.dim, rows_of(memory.entries()?), opts.graph)?,
    };
    let (embeddings, source) = task_texts(&index, &memory, encoder)?;
    index.set_task_text(&text_id, embeddings)?;
    index.save(&memory)?;
    Ok(BuildReport {
        memory: memory_root.to_path_buf(),
        index_dir: index_dir(memory_root),
        mode,
        rows: index.len(),
        added_rows: added,
        tasks: index.tasks().len(),
        task_text: source,
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// One embedding per index task: from the memory's task table when it is of `encoder`'s model,
/// else `encoder` on the task key (queries embed their key too, so "Open the drawer." meets "open drawer").
fn task_texts(index: &Index, memory: &MemoryDir, encoder: &dyn TextEncoder) -> Result<(Vec<Vec<f32>>, String)> {
    let id = encoder.info().id;
    let mut table: HashMap<String, Vec<f32>> = HashMap::new();
    if let Some((model, rows)) = memory.tasks()? {
        if model.id == id {
            table.extend(rows.into_iter().map(|r| (task_key(&r.task), r.text_embedding)));
        } else {
            tracing::info!(table = %model.id, encoder = %id, "task table of another text model: embedding task keys");
        }
    }
    let missing: Vec<&str> = index.tasks().iter().map(|t| t.key.as_str()).filter(|k| !table.contains_key(*k)).collect();
    let from_table = index.tasks().len() - missing.len();
    for (k, e) in missing.iter().zip(encoder.encode(&missing)?) {
        table.insert(k.to_string(), e);
    }
    let source = format!("{from_table} from the task table, {} embedded with {id}", missing.len());
    Ok((index.tasks().iter().map(|t| table.remove(&t.key).expect("every task embedded")).collect(), source))
}
