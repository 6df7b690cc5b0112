//! The in-memory index: unit vectors (owned or memory-mapped), entry ids, per-task row lists, the HNSW
//! graphs, task-text embeddings; and the planned search over them. `impl Index` is split by concern:
//! - [`grow`]: building in memory, appending rows, the copies searches read (links, codes);
//! - [`plan`]: the search entry points and the choice of plan;
//! - [`global`]: the global-graph plan and its refine step;
//! - [`task_graphs`]: the task-graphs plan and its probes;
//! - [`walk`]: one graph walk, and a task graph's walk widened until it returns k rows;
//! - [`score`]: the query's codes, re-scoring, int8 scans.
//!
//! Persistence is in [`crate::store`], the task filter in [`crate::tasks`].

mod global;
mod grow;
mod plan;
mod score;
mod task_graphs;
mod walk;

use serde::{Deserialize, Serialize};

use crate::graph::{Graph, GraphParams};
use crate::links::Links;
use crate::planner::PlannerConfig;
use crate::quant::QuantMatrix;
use crate::quant4::Quant4Matrix;

/// One task of the index: its key (`raap_schemas::task_key`), a label as first seen, its row count.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct TaskInfo {
    pub key: String,
    pub label: String,
    pub rows: usize,
}

/// One search result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hit {
    pub entry_id: String,
    /// Cosine similarity of the query and the entry's image embedding.
    pub similarity: f32,
    /// Row of the entry in the index (memory manifest order).
    pub row: u32,
    /// Task key of the entry.
    pub task: String,
}

/// Rows to add: entry ids, raw task texts and embeddings (row-major, normalised here).
#[derive(Debug, Clone, Default)]
pub struct NewRows {
    pub ids: Vec<String>,
    pub tasks: Vec<String>,
    pub vectors: Vec<f32>,
}

/// The f32 matrix for exact scans: owned after a build, memory-mapped after an open.
pub(crate) enum Matrix {
    Owned(Vec<f32>),
    Mapped(memmap2::Mmap),
}

impl Matrix {
    pub(crate) fn as_slice(&self) -> &[f32] {
        match self {
            Matrix::Owned(v) => v,
            Matrix::Mapped(m) => bytemuck::cast_slice(&m[..]),
        }
    }
}

/// A task-filtered top-k index over one memory's image embeddings.
pub struct Index {
    pub(crate) model_id: String,
    pub(crate) dim: usize,
    /// Text model of `task_text`; `None` when tasks have no embeddings (synthetic benchmarks).
    pub(crate) text_model_id: Option<String>,
    pub(crate) text_dim: usize,
    pub(crate) tasks: Vec<TaskInfo>,
    /// `tasks.len() × text_dim` unit task-text embeddings.
    pub(crate) task_text: Vec<f32>,
    pub(crate) vectors: Matrix,
    pub(crate) ids: Vec<String>,
    pub(crate) row_task: Vec<u32>,
    pub(crate) task_rows: Vec<Vec<u32>>,
    /// Position of each row in its task's row list (its node in the task's graph; made with the links).
    pub(crate) row_pos: Vec<u32>,
    /// The global graph over every row (for dense filters).
    pub(crate) graph: Graph,
    /// Each task's own graph, for tasks of more than `params.task_graph_min_rows` rows (sparse filters).
    pub(crate) task_graphs: Vec<Option<Graph>>,
    /// Flat copies of the graphs' links, which searches walk (see [`crate::links`]).
    pub(crate) links: Links,
    pub(crate) task_links: Vec<Option<Links>>,
    /// int8 codes of `vectors` for int8 walks, re-scoring, entry tables and scans, made with the links.
    pub(crate) quant: QuantMatrix,
    /// 4-bit codes of `vectors` for 4-bit walks (`WalkCodes::Int4`), made with the links.
    pub(crate) quant4: Quant4Matrix,
    pub(crate) params: GraphParams,
    /// Planner settings used by [`Index::search`]; change freely.
    pub planner: PlannerConfig,
}

impl Index {
    /// Tasks with their own graph.
    pub fn task_graph_count(&self) -> usize {
        self.task_graphs.iter().flatten().count()
    }

    pub fn model_id(&self) -> &str {
        &self.model_id
    }

    pub fn dim(&self) -> usize {
        self.dim
    }

    pub fn len(&self) -> usize {
        self.ids.len()
    }

    pub fn is_empty(&self) -> bool {
        self.ids.is_empty()
    }

    pub fn tasks(&self) -> &[TaskInfo] {
        &self.tasks
    }

    pub fn text_model_id(&self) -> Option<&str> {
        self.text_model_id.as_deref()
    }

    pub fn graph_params(&self) -> GraphParams {
        self.params
    }

    /// Row of an entry id.
    pub fn row_of(&self, entry_id: &str) -> Option<u32> {
        self.ids.iter().position(|id| id == entry_id).map(|r| r as u32)
    }

    /// Rows of task `t` (ascending).
    pub fn task_rows_of(&self, t: u32) -> &[u32] {
        &self.task_rows[t as usize]
    }

    /// Task index (into [`Index::tasks`]) of a row.
    pub fn row_task_of(&self, row: u32) -> u32 {
        self.row_task[row as usize]
    }

    /// The stored unit embedding of a row.
    pub fn vector(&self, row: u32) -> &[f32] {
        let s = row as usize * self.dim;
        &self.vectors.as_slice()[s..s + self.dim]
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// 3 000 rows of 3 tasks in an interleaved order, task graphs from 100 rows.
    pub(crate) fn small_index() -> Index {
        let (n, dim) = (3_000, 32);
        let mut rng = StdRng::seed_from_u64(7);
        let vectors: Vec<f32> = (0..n * dim).map(|_| rng.random_range(-0.5f32..0.5)).collect();
        let rows = NewRows {
            ids: (0..n).map(|i| format!("e{i}")).collect(),
            tasks: (0..n).map(|i| format!("task {}", (i * 7) % 3)).collect(),
            vectors,
        };
        let params = GraphParams { task_graph_min_rows: 100, ..Default::default() };
        Index::from_rows("m", dim, rows, params).unwrap()
    }
}
