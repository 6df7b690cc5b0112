//! Growth: an index built in memory, rows appended to it (joining the existing graphs), and the copies
//! that searches read (links, codes, row positions), remade after every change.

use super::{Matrix, NewRows, TaskInfo};
use crate::exact::normalize;
use crate::graph::{self, Graph, GraphParams};
use crate::links::Links;
use crate::planner::PlannerConfig;
use crate::quant::QuantMatrix;
use crate::quant4::Quant4Matrix;
use crate::{Index, IndexError, Result};

impl Index {
    /// Builds an index in memory (no files) over `rows` of image model `model_id` (dimension `dim`).
    pub fn from_rows(model_id: &str, dim: usize, rows: NewRows, params: GraphParams) -> Result<Self> {
        let mut index = Index {
            model_id: model_id.to_string(),
            dim,
            text_model_id: None,
            text_dim: 0,
            tasks: Vec::new(),
            task_text: Vec::new(),
            vectors: Matrix::Owned(Vec::new()),
            ids: Vec::new(),
            row_task: Vec::new(),
            task_rows: Vec::new(),
            row_pos: Vec::new(),
            graph: graph::build(&[], dim, &[], params),
            task_graphs: Vec::new(),
            links: Links::empty(),
            task_links: Vec::new(),
            quant: QuantMatrix::of(&[], dim),
            quant4: Quant4Matrix::of(&[], dim),
            params,
            planner: PlannerConfig::default(),
        };
        let n = index.push_rows(rows)?;
        let all: Vec<u32> = (0..n as u32).collect();
        index.graph = graph::build(index.vectors.as_slice(), dim, &all, params);
        index.grow_task_graphs(0);
        index.refresh_links();
        Ok(index)
    }

    /// Adds rows: they join the matrix, the task lists and the existing graphs (no rebuild).
    /// Returns the indices of tasks that are new (their text embeddings are still to be set).
    pub fn append(&mut self, rows: NewRows) -> Result<Vec<usize>> {
        let (start, old_tasks) = (self.ids.len(), self.tasks.len());
        let n = self.push_rows(rows)?;
        let added: Vec<u32> = (start as u32..(start + n) as u32).collect();
        graph::insert(&mut self.graph, self.vectors.as_slice(), self.dim, &added);
        self.grow_task_graphs(start);
        self.refresh_links();
        Ok((old_tasks..self.tasks.len()).collect())
    }

    /// Validates and stores rows (matrix, ids, task lists); returns how many were added.
    fn push_rows(&mut self, rows: NewRows) -> Result<usize> {
        let NewRows { ids, tasks, mut vectors } = rows;
        let n = ids.len();
        if tasks.len() != n || vectors.len() != n * self.dim {
            return Err(IndexError::invalid(
                "index rows",
                format!("{n} ids, {} tasks, {} values (dimension {})", tasks.len(), vectors.len(), self.dim),
            ));
        }
        if self.ids.len() + n > u32::MAX as usize {
            return Err(IndexError::invalid("index rows", "more than 2^32 rows"));
        }
        if let Some(bad) = ids.iter().find(|id| id.is_empty() || id.contains('\n')) {
            return Err(IndexError::invalid("entry id", format!("{bad:?}: empty or has a line break")));
        }
        for (i, v) in vectors.chunks_exact_mut(self.dim).enumerate() {
            normalize(v, &format!("embedding of entry {}", ids[i]))?;
        }
        let mut owned = match std::mem::replace(&mut self.vectors, Matrix::Owned(Vec::new())) {
            Matrix::Owned(v) => v,
            Matrix::Mapped(m) => bytemuck::cast_slice::<u8, f32>(&m[..]).to_vec(),
        };
        owned.extend_from_slice(&vectors);
        self.vectors = Matrix::Owned(owned);
        for (id, task) in ids.into_iter().zip(tasks) {
            let key = raap_schemas::task_key(&task);
            let t = match self.tasks.iter().position(|t| t.key == key) {
                Some(t) => t,
                None => {
                    self.tasks.push(TaskInfo { key, label: task, rows: 0 });
                    self.task_rows.push(Vec::new());
                    self.task_text.extend(std::iter::repeat_n(0.0, self.text_dim));
                    self.tasks.len() - 1
                }
            };
            let row = self.ids.len() as u32;
            self.tasks[t].rows += 1;
            self.task_rows[t].push(row);
            self.row_task.push(t as u32);
            self.ids.push(id);
        }
        Ok(n)
    }

    /// Inserts rows from `start` on into their tasks' graphs, building the graph of a task that has just
    /// grown past `task_graph_min_rows` from all its rows.
    fn grow_task_graphs(&mut self, start: usize) {
        self.task_graphs.resize_with(self.tasks.len(), || None);
        let vectors = self.vectors.as_slice();
        for (t, rows) in self.task_rows.iter().enumerate() {
            match &mut self.task_graphs[t] {
                Some(g) => {
                    // Row lists are ascending, so the new rows are a tail.
                    let new = &rows[rows.partition_point(|&r| (r as usize) < start)..];
                    if !new.is_empty() {
                        graph::insert(g, vectors, self.dim, new);
                    }
                }
                slot @ None if rows.len() > self.params.task_graph_min_rows => {
                    *slot = Some(graph::build(vectors, self.dim, rows, self.params));
                }
                None => {}
            }
        }
    }

    /// Re-copies the links of every graph (after a build, an insert or a load).
    pub(crate) fn refresh_links(&mut self) {
        self.quant = QuantMatrix::of(self.vectors.as_slice(), self.dim);
        self.quant4 = Quant4Matrix::of(self.vectors.as_slice(), self.dim);
        self.row_pos = vec![0; self.row_task.len()];
        for rows in &self.task_rows {
            rows.iter().enumerate().for_each(|(i, &r)| self.row_pos[r as usize] = i as u32);
        }
        let with_codes = |g: &Graph| {
            let mut links = Links::of(g);
            links.attach_codes4(&self.quant4);
            links
        };
        // Only global walks start from an entry table; task graphs descend (docs/index.md, "Entry table").
        let task_links = self.task_graphs.iter().map(|g| g.as_ref().map(with_codes)).collect();
        let mut links = with_codes(&self.graph);
        links.attach_table(&self.quant, &self.quant4);
        self.links = links;
        self.task_links = task_links;
    }
}
