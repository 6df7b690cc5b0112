//! Graph walks: one walk of a graph by the planner's codes, and a task graph's walk widened until it
//! returns k rows (an exact scan of the task when it never does).

use super::score::Query;
use crate::Index;
use crate::exact::{Scored, dot, scan_rows};
use crate::links::Links;
use crate::planner::WalkCodes;
use crate::quant::prefetch_bytes;

impl Index {
    /// The `ef` best rows of one graph walk, best first: ranked by the planner's `walk_codes` (approximate
    /// similarities for quantised codes; see [`Index::rescore`]), neighbours' records prefetched ahead.
    /// `seeds`: nodes of `links` near `q` that start the walk on layer 0 (see [`Links::search_by`]; from
    /// [`Index::seed_nodes`] or the entry table); without them the walk descends the upper layers.
    /// Returns the rows and how many rows the walk scored.
    pub(super) fn walk(
        &self,
        links: &Links,
        q: &Query,
        seeds: &[u32],
        ef: usize,
        upper_ef: usize,
    ) -> (Vec<Scored>, u32) {
        match self.planner.walk_codes {
            WalkCodes::F32 => {
                let prefetch = |r: u32| prefetch_bytes(bytemuck::cast_slice(self.vector(r)));
                links.search_by(|r| dot(self.vector(r), q), prefetch, seeds, ef, upper_ef)
            }
            WalkCodes::Int8 => {
                links.search_by(|r| self.quant.sim(r, &q.codes), |r| self.quant.prefetch(r), seeds, ef, upper_ef)
            }
            // A graph over a subset of the rows reads its own node-ordered copy (no node → row lookup).
            WalkCodes::Int4 => match links.codes4() {
                Some(c4) => links.search_nodes(|n| c4.sim(n, &q.codes4), |n| c4.prefetch(n), seeds, ef, upper_ef),
                None => {
                    links.search_by(|r| self.quant4.sim(r, &q.codes4), |r| self.quant4.prefetch(r), seeds, ef, upper_ef)
                }
            },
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

    /// Task `t`'s graph walked from `ef` (at least k), doubled until it returns min(k, rows) rows; an exact scan of the
    /// task when it still comes up short at `ef_max`. `seeds`: rows (of any task) that may seed the walk.
    pub(super) fn walk_task(&self, t: u32, links: &Links, q: &Query, seeds: &[u32], ef: usize, k: usize) -> TaskWalk {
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

/// What one task graph's walk returned.
pub(super) struct TaskWalk {
    pub(super) found: Vec<Scored>,
    pub(super) tries: u32,
    pub(super) ef: usize,
    pub(super) scored: u64,
    pub(super) fell_back: bool,
}

#[cfg(test)]
mod tests {
    use crate::index::tests::small_index;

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
}
