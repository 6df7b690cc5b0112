//! The in-memory index: unit vectors (owned or memory-mapped), entry ids, per-task row lists, the HNSW
//! graph, task-text embeddings; and the planned search over them.

use serde::{Deserialize, Serialize};

use crate::exact::{Scored, TopK, dot, normalize, scan_rows};
use crate::graph::{self, Graph, GraphParams};
use crate::links::{Links, TableQuery};
use crate::par;
use crate::planner::{ForcePlan, Plan, PlannerConfig, SearchStats, choose};
use crate::quant::{QuantMatrix, QuantQuery, prefetch_bytes};
use crate::quant4::{Quant4Matrix, Quant4Query};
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
    /// Position of each row in its task's row list (its node in the task's graph; made with the links).
    pub(crate) row_pos: Vec<u32>,
    /// Task of each entry of the global graph's entry table, in table order (made with the links).
    pub(crate) table_tasks: Vec<u32>,
    /// The global graph over every row (for dense filters).
    pub(crate) graph: Graph,
    /// Each task's own graph, for tasks of more than `params.task_graph_min_rows` rows (sparse filters).
    pub(crate) task_graphs: Vec<Option<Graph>>,
    /// Flat copies of the graphs' links, which searches walk (see [`crate::links`]).
    pub(crate) links: Links,
    pub(crate) task_links: Vec<Option<Links>>,
    /// int8 codes of `vectors` for graph walks (`PlannerConfig::int8_walk`), made with the links.
    pub(crate) quant: QuantMatrix,
    /// 4-bit codes of `vectors` for graph walks (`PlannerConfig::walk_bits` 4), made with the links.
    pub(crate) quant4: Quant4Matrix,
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
            row_pos: Vec::new(),
            table_tasks: Vec::new(),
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

    /// Re-copies the links of every graph (after a build, an insert or a load).
    pub(crate) fn refresh_links(&mut self) {
        self.quant = QuantMatrix::of(self.vectors.as_slice(), self.dim);
        self.quant4 = Quant4Matrix::of(self.vectors.as_slice(), self.dim);
        self.row_pos = vec![0; self.row_task.len()];
        for rows in &self.task_rows {
            rows.iter().enumerate().for_each(|(i, &r)| self.row_pos[r as usize] = i as u32);
        }
        let with_table = |g: &Graph| {
            let mut links = Links::of(g);
            links.attach_table(&self.quant, &self.quant4);
            links.attach_codes4(&self.quant4);
            links
        };
        let task_links = self.task_graphs.iter().map(|g| g.as_ref().map(with_table)).collect();
        self.links = with_table(&self.graph);
        self.task_links = task_links;
        self.table_tasks =
            self.links.table_nodes().iter().map(|&n| self.row_task[self.links.row_of(n) as usize]).collect();
    }

    /// The `ef` best rows of one graph walk, best first: ranked by the int8 codes (approximate similarities;
    /// see [`Index::rescore`]) when the planner says so, else scored exactly in f32 throughout.
    /// `seeds`: nodes of `links` near `q` that start the walk on layer 0 (see [`Links::search_by`]; from
    /// [`Index::seed_nodes`]); without them an int8 walk starts from the entry table where it has one.
    /// Returns the rows and how many rows the walk scored.
    fn walk(&self, links: &Links, q: &Query, seeds: &[u32], ef: usize, upper_ef: usize) -> (Vec<Scored>, u32) {
        let on = self.planner.prefetch;
        if !self.planner.int8_walk {
            let prefetch_f32 = |r: u32| {
                if on {
                    prefetch_bytes(bytemuck::cast_slice(self.vector(r)))
                }
            };
            return links.search_by(|r| dot(self.vector(r), q), prefetch_f32, seeds, ef, upper_ef);
        }
        let qq = &q.codes;
        let prefetch_i8 = |r: u32| {
            if on {
                self.quant.prefetch(r)
            }
        };
        let table_seeds;
        let tabled =
            if std::ptr::eq(links, &self.links) { self.planner.entry_table } else { self.planner.task_entry_table };
        let seeds = if seeds.is_empty() && tabled {
            table_seeds = links.entry_nodes(self.table_query(q), self.planner.table_rows(links.len()), upper_ef);
            &table_seeds[..]
        } else {
            seeds
        };
        if self.planner.walk_bits == 4 {
            let q4 = &q.codes4;
            // A graph over a subset of the rows reads its own node-ordered copy (no node → row lookup).
            if let Some(c4) = links.codes4() {
                let prefetch_node = |n: u32| {
                    if on {
                        c4.prefetch(n)
                    }
                };
                return links.search_nodes(|n| c4.sim(n, q4), prefetch_node, seeds, ef, upper_ef);
            }
            let prefetch_4 = |r: u32| {
                if on {
                    self.quant4.prefetch(r)
                }
            };
            return links.search_by(|r| self.quant4.sim(r, q4), prefetch_4, seeds, ef, upper_ef);
        }
        links.search_by(|r| self.quant.sim(r, qq), prefetch_i8, seeds, ef, upper_ef)
    }

    /// Rows of a walk's results re-scored exactly in f32: int8 walks rank by approximate similarities, so
    /// the first `keep` of `found` (best first by those) are re-scored, re-sorted and kept; the rest are
    /// dropped, so every row returned carries its exact similarity (4-bit walks' rows are all re-scored in
    /// int8 first). f32 walks are exact already.
    fn rescore(&self, q: &Query, found: &mut Vec<Scored>, keep: usize) {
        if !self.planner.int8_walk {
            found.truncate(keep);
            return;
        }
        let on = self.planner.prefetch;
        if self.planner.walk_bits == 4 {
            // 4-bit similarities err by more than the gaps among a walk's best rows: every row the walk
            // returns is re-scored in int8 (six lines a row, all known up front) before the best `keep`.
            for r in found.iter().take(if on { PREFETCH_SCAN } else { 0 }) {
                self.quant.prefetch(r.row);
            }
            for i in 0..found.len() {
                if on && let Some(ahead) = found.get(i + PREFETCH_SCAN) {
                    self.quant.prefetch(ahead.row);
                }
                found[i].sim = self.quant.sim(found[i].row, &q.codes);
            }
            found.sort_unstable_by(|a, b| b.cmp(a));
        }
        found.truncate(keep);
        let prefetch_f32 = |r: u32| {
            if on {
                prefetch_bytes(bytemuck::cast_slice(self.vector(r)))
            }
        };
        // One f32 row per result (24 cache lines at 384-d): keep the next two loading meanwhile.
        found.iter().take(2).for_each(|s| prefetch_f32(s.row));
        for i in 0..found.len() {
            if let Some(ahead) = found.get(i + 2) {
                prefetch_f32(ahead.row);
            }
            found[i].sim = dot(self.vector(found[i].row), q);
        }
        found.sort_unstable_by(|a, b| b.cmp(a));
    }

    /// The codes entry tables are scanned with: those the walks rank by.
    fn table_query<'q>(&self, q: &'q Query) -> TableQuery<'q> {
        if self.planner.walk_bits == 4 { TableQuery::Bits4(&q.codes4) } else { TableQuery::Int8(&q.codes) }
    }

    /// A unit query with its int8 (and, for 4-bit walks, 4-bit) codes, made once per search for every walk
    /// and scan.
    fn query_of<'a>(&self, unit: &'a [f32]) -> Query<'a> {
        let codes4 = if self.planner.walk_bits == 4 { self.quant4.query(unit) } else { Quant4Query::none() };
        Query { unit, codes: self.quant.query(unit), codes4 }
    }

    /// The top k of the rows of `lists` by an int8 scan (rows prefetched a few ahead), its best
    /// `rescore_rows(k)` re-scored in f32: a quarter of an exact scan's bytes, for the refine step (an
    /// exact scan of a 3 000-row task took longer than the global walk it refines: docs/BENCHMARKS.md).
    fn scan_int8(&self, q: &Query, lists: &[&[u32]], k: usize) -> Vec<Scored> {
        let qq = &q.codes;
        let total: usize = lists.iter().map(|l| l.len()).sum();
        let mut top = TopK::new(self.rescore_rows(k).min(total));
        for rows in lists {
            rows.iter().take(PREFETCH_SCAN).for_each(|&r| self.quant.prefetch(r));
            for (i, &r) in rows.iter().enumerate() {
                if let Some(&ahead) = rows.get(i + PREFETCH_SCAN) {
                    self.quant.prefetch(ahead);
                }
                top.push(Scored { row: r, sim: self.quant.sim(r, qq) });
            }
        }
        let mut found = top.into_sorted();
        self.rescore(q, &mut found, usize::MAX);
        found.truncate(k);
        found
    }

    /// Rows an int8 walk re-scores for a top k (`PlannerConfig::rescore`).
    fn rescore_rows(&self, k: usize) -> usize {
        match self.planner.rescore {
            0 => usize::MAX,
            r => r.max(k),
        }
    }

    /// The nodes of task `t`'s graph `links` among `rows` (rows of other tasks dropped): a row's node is its
    /// position in the task's row list when the graph holds every row of the task (`row_pos`, one read),
    /// else a binary search over the graph's rows.
    fn seed_nodes(&self, links: &Links, t: u32, rows: &[u32]) -> Vec<u32> {
        if links.len() == self.task_rows[t as usize].len() {
            rows.iter().filter(|&&r| self.row_task[r as usize] == t).map(|&r| self.row_pos[r as usize]).collect()
        } else {
            rows.iter().filter_map(|&r| links.node_of(r)).collect()
        }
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
        let q = &self.query_of(q);
        let vectors = self.vectors.as_slice();
        let lists = || task_ids.iter().map(|&t| self.task_rows[t as usize].as_slice());
        let allowed_rows: usize = lists().map(<[u32]>::len).sum();
        let want = k.min(allowed_rows);
        let plan = choose(&self.planner, allowed_rows, self.len(), force);
        let mut stats =
            SearchStats { plan, allowed_rows, ef: 0, graph_tries: 0, rows_scored: 0, exact_fallback: false };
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
                (self.search_task_graphs(q, task_ids, &[], k, false, &mut stats), stats)
            }
            Plan::TaskGraphs => (self.search_task_graphs(q, task_ids, &[], k, false, &mut stats), stats),
        }
    }

    /// The global graph, post-filtered: its beam is widened by 1/fraction so it holds about `ef` allowed
    /// rows. (hnsw_rs's own filtered walk has no early stop: it visits most of the graph.) `None` when it
    /// came up short at `ef_max`.
    fn search_global(
        &self,
        q: &Query,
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
        // The entry table is scanned once for every try.
        let table_seeds = if self.planner.int8_walk && self.planner.entry_table {
            self.links.entry_nodes(
                self.table_query(q),
                self.planner.table_rows(self.links.len()),
                self.planner.upper_ef,
            )
        } else {
            Vec::new()
        };
        let table_rows: Vec<u32> = table_seeds.iter().map(|&n| self.links.row_of(n)).collect();
        // Refine ahead: the tasks of the table's best rows are (nearly always) those of the global walk's top
        // k, so their walks run beside the global walk on the other core instead of after it.
        let mut ahead: Vec<u32> = Vec::new();
        if self.planner.refine_ahead && self.planner.parallel_walks {
            for &r in &table_rows {
                let t = self.row_task[r as usize];
                if ahead.len() < self.planner.refine_tasks && mask[t as usize] && !ahead.contains(&t) {
                    ahead.push(t);
                }
            }
            ahead.sort_unstable();
        }
        let mut refined: Option<Vec<Scored>> = None;
        loop {
            stats.graph_tries += 1;
            let wide = ((ef as f64 / fraction).ceil() as usize).clamp(ef, self.planner.ef_max.max(ef));
            stats.ef = stats.ef.max(wide);
            let global = || self.walk(&self.links, q, &table_seeds, wide, self.planner.upper_ef);
            let (mut found, scored) = if !ahead.is_empty() && refined.is_none() {
                // Through `par` rather than `rayon::join`, which from the caller's thread would hand both
                // walks to the pool and wait for its workers to wake (see par.rs).
                let base = SearchStats { rows_scored: 0, graph_tries: 0, ef: 0, ..*stats };
                let mut pieces = par::run_all(2, self.planner.inline_walks, |i| match i {
                    0 => Ahead::Global(global()),
                    _ => {
                        let mut side = base;
                        let found = self.search_task_graphs(q, &ahead, &table_rows, k, true, &mut side);
                        Ahead::Refined(found, side)
                    }
                });
                let (Some(Ahead::Refined(side_found, side)), Some(Ahead::Global(walked))) =
                    (pieces.pop(), pieces.pop())
                else {
                    unreachable!("run_all returns its pieces in order")
                };
                stats.graph_tries += side.graph_tries;
                stats.rows_scored += side.rows_scored;
                stats.exact_fallback |= side.exact_fallback;
                refined = Some(side_found);
                walked
            } else {
                global()
            };
            stats.rows_scored += u64::from(scored);
            found.retain(|s| mask[self.row_task[s.row as usize] as usize]);
            if found.len() >= want {
                let (done, refined) = match refined {
                    Some(r) => (ahead, r),
                    None => (Vec::new(), Vec::new()),
                };
                // The whole allowed beam seeds the refine walks; only its best rows are re-scored.
                let seeds: Vec<u32> =
                    if self.planner.refine_seeded { found.iter().map(|s| s.row).collect() } else { Vec::new() };
                self.rescore(q, &mut found, self.rescore_rows(k));
                return Some(self.refine(q, found, &seeds, k, &done, refined, stats));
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
    /// `found`: the global graph's best allowed rows, best first (exact similarities); `seeds` start the
    /// task walks (the whole allowed beam with `refine_seeded`, else none).
    /// Tasks in `done` were walked ahead (their results `refined`); only the others are walked here.
    #[allow(clippy::too_many_arguments)] // one call site; the pieces are the global walk's state
    fn refine(
        &self,
        q: &Query,
        mut found: Vec<Scored>,
        seeds: &[u32],
        k: usize,
        done: &[u32],
        refined: Vec<Scored>,
        stats: &mut SearchStats,
    ) -> Vec<Scored> {
        found.truncate(k);
        let mut tasks: Vec<u32> = Vec::new();
        for s in &found {
            let t = self.row_task[s.row as usize];
            if tasks.len() < self.planner.refine_tasks && !tasks.contains(&t) {
                tasks.push(t);
            }
        }
        tasks.retain(|t| !done.contains(t));
        tasks.sort_unstable();
        let mut merged = found;
        merged.extend(refined);
        if !tasks.is_empty() {
            merged.extend(self.search_task_graphs(q, &tasks, seeds, k, true, stats));
        }
        // A row found by both carries the same exact similarity, so duplicates end up side by side.
        merged.sort_unstable_by(|a, b| b.cmp(a));
        merged.dedup_by_key(|s| s.row);
        merged.truncate(k);
        merged
    }

    /// Each allowed task's own graph (unfiltered walks), exact scans of the allowed tasks without one (or
    /// small enough to scan, or whose graph came up short at `ef_max`), merged. With `parallel_walks` the
    /// walks and the scan run on rayon's pool (each is independent; the merge is the same).
    /// `seeds` (sorted or not) start each walk on layer 0 where they are nodes of its graph.
    /// `refining` (the refine step, which improves an approximate answer): every task with a graph walks it,
    /// and with `refine_int8_scan` the others are scanned by int8 codes (see [`Index::scan_int8`]); outside
    /// the refine step `task_int8_scan` says the same.
    fn search_task_graphs(
        &self,
        q: &Query,
        task_ids: &[u32],
        seeds: &[u32],
        k: usize,
        refining: bool,
        stats: &mut SearchStats,
    ) -> Vec<Scored> {
        let mut small: Vec<&[u32]> = Vec::new();
        let mut graphs: Vec<(u32, &Links)> = Vec::new();
        for &t in task_ids {
            let rows = self.task_rows[t as usize].as_slice();
            let graphed = refining || rows.len() > self.planner.task_exact_max_rows;
            match self.task_links.get(t as usize).and_then(Option::as_ref).filter(|_| graphed) {
                Some(links) => graphs.push((t, links)),
                None => small.push(rows),
            }
        }
        let int8_scan = self.planner.int8_walk
            && if refining { self.planner.refine_int8_scan } else { self.planner.task_int8_scan };
        let scan = || {
            if int8_scan {
                self.scan_int8(q, &small, k)
            } else {
                scan_rows(self.vectors.as_slice(), self.dim, small.iter().copied(), q, k)
            }
        };
        let parallel = self.planner.parallel_walks;
        // Two phases when several graphs are walked: a narrow probe of each, then a full walk (from the
        // probe's rows) only of the graphs that placed a row in the merged top k. Most allowed tasks hold
        // none of the query's neighbours; a probe of one costs a fraction of a full walk. (Not in the
        // refine step, whose tasks are already known to place rows.)
        let probing = self.planner.probe_ef > 0 && graphs.len() > 1 && seeds.is_empty();
        let first_ef = match (probing, seeds.is_empty()) {
            (true, _) => self.planner.probe_ef,
            (false, false) => self.planner.refine_ef,
            (false, true) => self.planner.task_ef,
        };
        let probe_seeds = if probing && self.planner.probe_from_table && self.planner.int8_walk {
            self.probe_seeds(q, &graphs)
        } else {
            Vec::new()
        };
        // Pieces: one walk per graph, then the scan (when there are small tasks). Worth a thread hop only
        // with two or more.
        let pieces = graphs.len() + usize::from(!small.is_empty());
        let piece = |i: usize| match graphs.get(i) {
            Some(&(t, links)) => {
                let seeds = probe_seeds.get(i).map_or(seeds, Vec::as_slice);
                Piece::Walk(self.walk_task(t, links, q, seeds, first_ef, k))
            }
            None => Piece::Scan(scan()),
        };
        let mut walks: Vec<TaskWalk> = Vec::with_capacity(graphs.len());
        let mut merged: Vec<Scored> = Vec::new();
        let done: Vec<Piece> = if parallel {
            par::run_all(pieces, self.planner.inline_walks, piece)
        } else {
            (0..pieces).map(piece).collect()
        };
        for p in done {
            match p {
                Piece::Walk(w) => walks.push(w),
                Piece::Scan(found) => merged.extend(found),
            }
        }
        let mut note = |w: &TaskWalk, merged: &mut Vec<Scored>| {
            stats.graph_tries += w.tries;
            stats.rows_scored += w.scored;
            stats.ef = stats.ef.max(w.ef);
            stats.exact_fallback |= w.fell_back;
            merged.extend_from_slice(&w.found);
        };
        walks.iter().for_each(|w| note(w, &mut merged));
        if probing {
            merged.sort_unstable_by(|a, b| b.cmp(a));
            merged.truncate(k);
            let placed: Vec<usize> = (0..graphs.len())
                .filter(|&i| !walks[i].fell_back && merged.iter().any(|s| self.row_task[s.row as usize] == graphs[i].0))
                .collect();
            let full = |j: usize| {
                let (t, links) = graphs[placed[j]];
                let from: Vec<u32> = walks[placed[j]].found.iter().map(|s| s.row).collect();
                self.walk_task(t, links, q, &from, self.planner.task_ef, k)
            };
            let again: Vec<TaskWalk> = if parallel {
                par::run_all(placed.len(), self.planner.inline_walks, full)
            } else {
                (0..placed.len()).map(full).collect()
            };
            again.iter().for_each(|w| note(w, &mut merged));
        }
        let mut top = TopK::new(k);
        // A row found by several walks carries the same exact similarity: keep it once.
        merged.sort_unstable_by(|a, b| b.cmp(a));
        merged.dedup_by_key(|s| s.row);
        merged.into_iter().for_each(|s| top.push(s));
        top.into_sorted()
    }

    /// Seeds of the probes of `graphs`: the global entry table is scanned once and each graph gets the rows
    /// of its task among it, best first (at most `task_upper_ef`), so its probe starts on layer 0 near the
    /// query instead of descending its own upper layers (a graph with no row in the table descends).
    fn probe_seeds(&self, q: &Query, graphs: &[(u32, &Links)]) -> Vec<Vec<u32>> {
        let rows = self.planner.table_rows(self.links.len());
        let scored = self.links.table_scores(self.table_query(q), rows);
        let mut slot = vec![usize::MAX; self.tasks.len()];
        graphs.iter().enumerate().for_each(|(i, &(t, _))| slot[t as usize] = i);
        let mut buckets: Vec<Vec<(f32, u32)>> = vec![Vec::new(); graphs.len()];
        let nodes = self.links.table_nodes();
        for &(sim, i) in &scored {
            if let Some(b) = buckets.get_mut(slot[self.table_tasks[i as usize] as usize]) {
                b.push((sim, self.links.row_of(nodes[i as usize])));
            }
        }
        let keep = self.planner.task_upper_ef.max(1);
        buckets
            .into_iter()
            .map(|mut b| {
                b.sort_unstable_by(|x, y| y.0.total_cmp(&x.0));
                b.into_iter().take(keep).map(|(_, r)| r).collect()
            })
            .collect()
    }

    /// Task `t`'s graph walked from `ef` (at least k), doubled until it returns min(k, rows) rows; an exact scan of the
    /// task when it still comes up short at `ef_max`. `seeds`: rows (of any task) that may seed the walk.
    fn walk_task(&self, t: u32, links: &Links, q: &Query, seeds: &[u32], ef: usize, k: usize) -> TaskWalk {
        let rows = self.task_rows[t as usize].as_slice();
        let want = k.min(rows.len());
        let mut ef = ef.max(k);
        let (mut tries, mut scored) = (0, 0u64);
        let seeds = self.seed_nodes(links, t, seeds);
        loop {
            tries += 1;
            let (mut found, n) = self.walk(links, q, &seeds, ef, self.planner.task_upper_ef);
            scored += u64::from(n);
            self.rescore(q, &mut found, self.rescore_rows(k));
            found.truncate(k);
            if found.len() >= want {
                return TaskWalk { found, tries, ef, scored, fell_back: false };
            }
            if ef >= self.planner.ef_max {
                tracing::debug!(task = t, ef, found = found.len(), want, "task graph came up short: exact scan");
                let found = scan_rows(self.vectors.as_slice(), self.dim, [rows], q, k);
                return TaskWalk { found, tries, ef, scored, fell_back: true };
            }
            ef = (ef * 2).min(self.planner.ef_max);
        }
    }
}

/// A unit query (its f32 values, for exact scoring) and its int8 codes (for walks and int8 scans).
struct Query<'a> {
    unit: &'a [f32],
    codes: QuantQuery,
    /// 4-bit-row codes (`walk_bits` 4 only).
    codes4: Quant4Query,
}

impl std::ops::Deref for Query<'_> {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        self.unit
    }
}

/// Rows an int8 scan prefetches ahead of the one it scores (as a walk does its neighbours).
const PREFETCH_SCAN: usize = 4;

/// One piece of the task-graphs plan's work.
enum Piece {
    Walk(TaskWalk),
    Scan(Vec<Scored>),
}

/// The two pieces of a global search with refine-ahead: the global walk (rows, rows scored) and the
/// refine walks of the guessed tasks with their stats.
enum Ahead {
    Global((Vec<Scored>, u32)),
    Refined(Vec<Scored>, SearchStats),
}

/// What one task graph's walk returned.
struct TaskWalk {
    found: Vec<Scored>,
    tries: u32,
    ef: usize,
    scored: u64,
    fell_back: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::exact::scan_rows;
    use rand::rngs::StdRng;
    use rand::{Rng, SeedableRng};

    /// 3 000 rows of 3 tasks in an interleaved order, task graphs from 100 rows.
    fn small_index() -> Index {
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

    #[test]
    fn seed_nodes_map_rows_to_their_task_graph_nodes_and_drop_other_tasks() {
        let index = small_index();
        let all: Vec<u32> = (0..index.len() as u32).collect();
        for t in 0..3u32 {
            let links = index.task_links[t as usize].as_ref().expect("a graph per task");
            let nodes = index.seed_nodes(links, t, &all);
            assert_eq!(nodes.len(), index.task_rows_of(t).len(), "task {t}: its rows only");
            let back: Vec<u32> = nodes.iter().map(|&n| links.row_of(n)).collect();
            assert_eq!(back, index.task_rows_of(t), "task {t}: node i is the task's i-th row");
            assert!(nodes.iter().all(|&n| links.node_of(links.row_of(n)) == Some(n)));
        }
    }

    #[test]
    fn probes_are_seeded_with_their_tasks_best_table_rows() {
        let index = small_index();
        let graphs: Vec<(u32, &Links)> =
            (0..3u32).map(|t| (t, index.task_links[t as usize].as_ref().expect("a graph"))).collect();
        let q = index.vector(42).to_vec();
        // Tables are scanned by the walks' (4-bit) codes.
        let qq = index.quant4.query(&q);
        let seeds = index.probe_seeds(&index.query_of(&q), &graphs[1..]);
        assert_eq!(seeds.len(), 2, "one list per graph asked for");
        let scanned = &index.links.table_nodes()[..index.planner.table_rows(index.len())];
        for (s, t) in seeds.iter().zip(1u32..) {
            assert!(!s.is_empty() && s.len() <= index.planner.task_upper_ef, "task {t}: {} seeds", s.len());
            assert!(s.iter().all(|&r| index.row_task_of(r) == t), "task {t}: its own rows only");
            let sims: Vec<f32> = s.iter().map(|&r| index.quant4.sim(r, &qq)).collect();
            assert!(sims.windows(2).all(|w| w[0] >= w[1]), "best first");
            let mut theirs: Vec<f32> = scanned
                .iter()
                .map(|&n| index.links.row_of(n))
                .filter(|&r| index.row_task_of(r) == t)
                .map(|r| index.quant4.sim(r, &qq))
                .collect();
            theirs.sort_by(|a, b| b.total_cmp(a));
            assert_eq!(sims, theirs[..s.len()], "task {t}: the best of its scanned table rows");
        }
    }

    #[test]
    fn int8_scans_return_the_exact_top_k_with_exact_similarities() {
        let index = small_index();
        let lists: Vec<&[u32]> = (0..2).map(|t| index.task_rows_of(t)).collect();
        for probe in [3u32, 500, 2_999] {
            let q = index.vector(probe).to_vec();
            let got = index.scan_int8(&index.query_of(&q), &lists, 5);
            let want = scan_rows(index.vectors.as_slice(), index.dim, lists.iter().copied(), &q, 5);
            assert_eq!(got, want, "query row {probe}");
        }
    }
}
