//! The task-graphs plan: each allowed task's own graph (probed first when there are several) and scans of
//! the small tasks, merged.

use super::score::Query;
use super::walk::TaskWalk;
use crate::Index;
use crate::exact::{Scored, TopK, scan_rows};
use crate::links::Links;
use crate::par;
use crate::planner::{SearchStats, Threads, WalkCodes};

impl Index {
    /// Each allowed task's own graph (unfiltered walks), exact scans of the allowed tasks without one (or
    /// small enough to scan, or whose graph came up short at `ef_max`), merged. With `Threads::Parallel` the
    /// walks and the scan run on rayon's pool (each is independent; the merge is the same).
    /// `seeds` (sorted or not) start each walk on layer 0 where they are nodes of its graph.
    /// `refining` (the refine step, which improves an approximate answer): every task with a graph walks it.
    /// With quantised walks the tasks without one are scanned by int8 codes (see [`Index::scan_int8`]).
    pub(super) fn search_task_graphs(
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
        let int8_scan = self.planner.walk_codes != WalkCodes::F32;
        let scan = || {
            if int8_scan {
                self.scan_int8(q, &small, k)
            } else {
                scan_rows(self.vectors.as_slice(), self.dim, small.iter().copied(), q, k)
            }
        };
        let parallel = self.planner.threads == Threads::Parallel;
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
        // Pieces: one walk per graph, then the scan (when there are small tasks). Worth a thread hop only
        // with two or more.
        let pieces = graphs.len() + usize::from(!small.is_empty());
        let piece = |i: usize| match graphs.get(i) {
            Some(&(t, links)) => Piece::Walk(self.walk_task(t, links, q, seeds, first_ef, k)),
            None => Piece::Scan(scan()),
        };
        let mut walks: Vec<TaskWalk> = Vec::with_capacity(graphs.len());
        let mut merged: Vec<Scored> = Vec::new();
        let done: Vec<Piece> = if parallel { par::run_all(pieces, piece) } else { (0..pieces).map(piece).collect() };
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
            let again: Vec<TaskWalk> =
                if parallel { par::run_all(placed.len(), full) } else { (0..placed.len()).map(full).collect() };
            again.iter().for_each(|w| note(w, &mut merged));
        }
        let mut top = TopK::new(k);
        // A row found by several walks carries the same exact similarity: keep it once.
        merged.sort_unstable_by(|a, b| b.cmp(a));
        merged.dedup_by_key(|s| s.row);
        merged.into_iter().for_each(|s| top.push(s));
        top.into_sorted()
    }
}

/// One piece of the task-graphs plan's work.
enum Piece {
    Walk(TaskWalk),
    Scan(Vec<Scored>),
}
