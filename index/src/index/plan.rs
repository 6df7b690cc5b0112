//! The search entry points and the choice among the three plans (exact scan, global graph, task graphs).

use crate::exact::{Scored, normalize, scan_rows};
use crate::planner::{ForcePlan, Plan, SearchStats, choose};
use crate::tasks::TaskFilter;
use crate::{Hit, Index, IndexError, Result};

impl Index {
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
}
