//! The global-graph plan: the post-filtered walk of the graph over every row, and its refine step.

use super::score::Query;
use crate::Index;
use crate::exact::Scored;
use crate::par;
use crate::planner::{RefineStart, SearchStats, Threads, WalkCodes};

impl Index {
    /// The global graph, post-filtered: its beam is widened by 1/fraction so it holds about `ef` allowed
    /// rows. (hnsw_rs's own filtered walk has no early stop: it visits most of the graph.) `None` when it
    /// came up short at `ef_max`.
    pub(super) fn search_global(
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
        let table_seeds = if self.planner.walk_codes != WalkCodes::F32 {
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
        if self.planner.refine_start == RefineStart::BesideGlobal && self.planner.threads == Threads::Parallel {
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
                let mut pieces = par::run_all(2, |i| match i {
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
                let seeds: Vec<u32> = found.iter().map(|s| s.row).collect();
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
    /// task walks (the whole allowed beam).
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
}

/// The two pieces of a global search with refine-ahead: the global walk (rows, rows scored) and the
/// refine walks of the guessed tasks with their stats.
enum Ahead {
    Global((Vec<Scored>, u32)),
    Refined(Vec<Scored>, SearchStats),
}
