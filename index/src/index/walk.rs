//! Graph walks: one walk of a graph by the planner's codes, and a task graph's walk widened until it
//! returns k rows (an exact scan of the task when it never does).

use super::score::Query;
use crate::Index;
use crate::exact::{Scored, dot, scan_rows};
use crate::links::Links;
use crate::quant::prefetch_bytes;

impl Index {
    /// The `ef` best rows of one graph walk, best first: ranked by the int8 codes (approximate similarities;
    /// see [`Index::rescore`]) when the planner says so, else scored exactly in f32 throughout.
    /// `seeds`: nodes of `links` near `q` that start the walk on layer 0 (see [`Links::search_by`]; from
    /// [`Index::seed_nodes`]); without them an int8 walk starts from the entry table where it has one.
    /// Returns the rows and how many rows the walk scored.
    pub(super) fn walk(
        &self,
        links: &Links,
        q: &Query,
        seeds: &[u32],
        ef: usize,
        upper_ef: usize,
    ) -> (Vec<Scored>, u32) {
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
