//! The in-memory index: unit vectors (owned or memory-mapped), entry ids, per-task row lists, the HNSW
//! graph, task-text embeddings; and the planned search over them.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::exact::{Scored, TopK, dot, normalize, scan_rows};
use crate::graph::{self, Graph, GraphParams};
use crate::links::Links;
use crate::planner::{ForcePlan, Plan, PlannerConfig, SearchStats, choose};
use crate::quant::QuantMatrix;
use crate::tasks::TaskFilter;
use crate::{IndexError, Result};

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
    /// The global graph over every row (for dense filters).
    pub(crate) graph: Graph,
    /// Each task's own graph, for tasks of more than `params.task_graph_min_rows` rows (sparse filters).
    pub(crate) task_graphs: Vec<Option<Graph>>,
    /// Flat copies of the graphs' links, which searches walk (see [`crate::links`]).
    pub(crate) links: Links,
    pub(crate) task_links: Vec<Option<Links>>,
    /// int8 codes of `vectors` for graph walks (`PlannerConfig::int8_walk`), made with the links.
    pub(crate) quant: QuantMatrix,
    pub(crate) params: GraphParams,
    /// Planner settings used by [`Index::search`]; change freely.
    pub planner: PlannerConfig,
}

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
            graph: graph::build(&[], dim, &[], params),
            task_graphs: Vec::new(),
            links: Links::empty(),
            task_links: Vec::new(),
            quant: QuantMatrix::of(&[], dim),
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

    /// Re-copies the links of every graph (after a build, an insert or a load).
    pub(crate) fn refresh_links(&mut self) {
        self.links = Links::of(&self.graph);
        self.task_links = self.task_graphs.iter().map(|g| g.as_ref().map(Links::of)).collect();
        self.quant = QuantMatrix::of(self.vectors.as_slice(), self.dim);
    }

    /// The `ef` best rows of one graph walk, best first, with exact similarities: ranked by the int8 codes
    /// and re-scored in f32 when the planner says so, else scored in f32 throughout.
    fn walk(&self, links: &Links, q: &[f32], ef: usize, upper_ef: usize) -> Vec<Scored> {
        if !self.planner.int8_walk {
            return links.search_by(|r| dot(self.vector(r), q), ef, upper_ef);
        }
        let qq = self.quant.query(q);
        let mut found = links.search_by(|r| self.quant.sim(r, &qq), ef, upper_ef);
        for s in &mut found {
            s.sim = dot(self.vector(s.row), q);
        }
        found.sort_unstable_by(|a, b| b.cmp(a));
        found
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

    /// Tasks with their own graph.
    pub fn task_graph_count(&self) -> usize {
        self.task_graphs.iter().flatten().count()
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

    /// Top-k entries of the allowed tasks by cosine similarity to `query`, best first.
    /// Returns min(k, allowed rows) hits.
    pub fn search(&self, query: &[f32], filter: &TaskFilter, k: usize) -> Result<Vec<Hit>> {
        Ok(self.search_planned(query, filter, k, None)?.0)
    }

    /// [`Index::search`] with the plan forced or chosen (`None`), and what the search did.
    pub fn search_planned(
        &self,
        query: &[f32],
        filter: &TaskFilter,
        k: usize,
        force: ForcePlan,
    ) -> Result<(Vec<Hit>, SearchStats)> {
        let q = self.unit_query(query)?;
        let (scored, stats) = self.search_rows(&q, filter.task_ids(), k, force);
        let hits = scored
            .into_iter()
            .map(|s| Hit {
                entry_id: self.ids[s.row as usize].clone(),
                similarity: s.sim,
                row: s.row,
                task: self.tasks[self.row_task[s.row as usize] as usize].key.clone(),
            })
            .collect();
        Ok((hits, stats))
    }

    /// A normalised copy of a query embedding, its dimension checked.
    pub fn unit_query(&self, query: &[f32]) -> Result<Vec<f32>> {
        if query.len() != self.dim {
            return Err(IndexError::Dimension {
                what: format!("query embedding (index model {:?})", self.model_id),
                found: query.len(),
                expected: self.dim,
            });
        }
        let mut q = query.to_vec();
        normalize(&mut q, "query embedding")?;
        Ok(q)
    }

    /// The planned search on a unit query over rows of `task_ids` (sorted, unique task indices).
    pub fn search_rows(&self, q: &[f32], task_ids: &[u32], k: usize, force: ForcePlan) -> (Vec<Scored>, SearchStats) {
        let vectors = self.vectors.as_slice();
        let lists = || task_ids.iter().map(|&t| self.task_rows[t as usize].as_slice());
        let allowed_rows: usize = lists().map(<[u32]>::len).sum();
        let want = k.min(allowed_rows);
        let plan = choose(&self.planner, allowed_rows, self.len(), force);
        let mut stats = SearchStats { plan, allowed_rows, ef: 0, graph_tries: 0, exact_fallback: false };
        if want == 0 {
            return (Vec::new(), stats);
        }
        match plan {
            Plan::Exact => (scan_rows(vectors, self.dim, lists(), q, k), stats),
            Plan::Graph => {
                if let Some(found) = self.search_global(q, task_ids, allowed_rows, k, &mut stats) {
                    return (found, stats);
                }
                stats.exact_fallback = true;
                tracing::debug!(want, "global graph returned too few allowed rows: task graphs");
                (self.search_task_graphs(q, task_ids, k, &mut stats), stats)
            }
            Plan::TaskGraphs => (self.search_task_graphs(q, task_ids, k, &mut stats), stats),
        }
    }

    /// The global graph, post-filtered: its beam is widened by 1/fraction so it holds about `ef` allowed
    /// rows. (hnsw_rs's own filtered walk has no early stop: it visits most of the graph.) `None` when it
    /// came up short at `ef_max`.
    fn search_global(
        &self,
        q: &[f32],
        task_ids: &[u32],
        allowed_rows: usize,
        k: usize,
        stats: &mut SearchStats,
    ) -> Option<Vec<Scored>> {
        let want = k.min(allowed_rows);
        let fraction = allowed_rows as f64 / self.len() as f64;
        let mut mask = vec![false; self.tasks.len()];
        for &t in task_ids {
            mask[t as usize] = true;
        }
        let mut ef = self.planner.ef.max(k);
        loop {
            stats.graph_tries += 1;
            let wide = ((ef as f64 / fraction).ceil() as usize).clamp(ef, self.planner.ef_max.max(ef));
            stats.ef = wide;
            let mut found = self.walk(&self.links, q, wide, self.planner.upper_ef);
            found.retain(|s| mask[self.row_task[s.row as usize] as usize]);
            found.truncate(k);
            if found.len() >= want {
                return Some(self.refine(q, found, k, stats));
            }
            if wide >= self.planner.ef_max {
                return None;
            }
            ef *= 2;
        }
    }

    /// The global graph's top k merged with the top k of the own graphs (or scans) of the first
    /// `refine_tasks` tasks among them: at 1M rows the global graph misses parts of a cluster that the
    /// smaller task graphs reach (docs/BENCHMARKS.md, Index).
    fn refine(&self, q: &[f32], found: Vec<Scored>, k: usize, stats: &mut SearchStats) -> Vec<Scored> {
        let mut tasks: Vec<u32> = Vec::new();
        for s in &found {
            let t = self.row_task[s.row as usize];
            if tasks.len() < self.planner.refine_tasks && !tasks.contains(&t) {
                tasks.push(t);
            }
        }
        if tasks.is_empty() {
            return found;
        }
        tasks.sort_unstable();
        let mut merged = found;
        merged.extend(self.search_task_graphs(q, &tasks, k, stats));
        // A row found by both carries the same exact similarity, so duplicates end up side by side.
        merged.sort_unstable_by(|a, b| b.cmp(a));
        merged.dedup_by_key(|s| s.row);
        merged.truncate(k);
        merged
    }

    /// Each allowed task's own graph (unfiltered walks), exact scans of the allowed tasks without one (or
    /// small enough to scan, or whose graph came up short at `ef_max`), merged. With `parallel_walks` the
    /// walks and the scan run on rayon's pool (each is independent; the merge is the same).
    fn search_task_graphs(&self, q: &[f32], task_ids: &[u32], k: usize, stats: &mut SearchStats) -> Vec<Scored> {
        let mut small: Vec<&[u32]> = Vec::new();
        let mut graphs: Vec<(u32, &Links)> = Vec::new();
        for &t in task_ids {
            let rows = self.task_rows[t as usize].as_slice();
            let graphed = rows.len() > self.planner.task_exact_max_rows;
            match self.task_links.get(t as usize).and_then(Option::as_ref).filter(|_| graphed) {
                Some(links) => graphs.push((t, links)),
                None => small.push(rows),
            }
        }
        let scan = || scan_rows(self.vectors.as_slice(), self.dim, small.iter().copied(), q, k);
        let walk = |&(t, links): &(u32, &Links)| self.walk_task(t, links, q, k);
        // Worth a thread hop only with two or more pieces of work (walks, or a walk and the scan).
        let pieces = graphs.len() + usize::from(!small.is_empty());
        let (walks, scanned): (Vec<TaskWalk>, Vec<Scored>) = if self.planner.parallel_walks && pieces > 1 {
            rayon::join(|| graphs.par_iter().map(walk).collect(), scan)
        } else {
            (graphs.iter().map(walk).collect(), scan())
        };
        let mut top = TopK::new(k);
        scanned.into_iter().for_each(|s| top.push(s));
        for w in walks {
            stats.graph_tries += w.tries;
            stats.ef = stats.ef.max(w.ef);
            stats.exact_fallback |= w.fell_back;
            w.found.into_iter().for_each(|s| top.push(s));
        }
        top.into_sorted()
    }

    /// Task `t`'s graph walked with `ef` doubled until it returns min(k, rows) rows; an exact scan of the
    /// task when it still comes up short at `ef_max`.
    fn walk_task(&self, t: u32, links: &Links, q: &[f32], k: usize) -> TaskWalk {
        let rows = self.task_rows[t as usize].as_slice();
        let want = k.min(rows.len());
        let mut ef = self.planner.task_ef.max(k);
        let mut tries = 0;
        loop {
            tries += 1;
            let mut found = self.walk(links, q, ef, self.planner.task_upper_ef);
            found.truncate(k);
            if found.len() >= want {
                return TaskWalk { found, tries, ef, fell_back: false };
            }
            if ef >= self.planner.ef_max {
                tracing::debug!(task = t, ef, found = found.len(), want, "task graph came up short: exact scan");
                let found = scan_rows(self.vectors.as_slice(), self.dim, [rows], q, k);
                return TaskWalk { found, tries, ef, fell_back: true };
            }
            ef = (ef * 2).min(self.planner.ef_max);
        }
    }
}

/// What one task graph's walk returned.
struct TaskWalk {
    found: Vec<Scored>,
    tries: u32,
    ef: usize,
    fell_back: bool,
}
