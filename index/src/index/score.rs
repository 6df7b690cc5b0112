//! Scoring: the query's codes, the exact re-scoring of a walk's rows, int8 scans.

use crate::Index;
use crate::exact::{Scored, TopK, dot};
use crate::links::TableQuery;
use crate::planner::WalkCodes;
use crate::quant::{QuantQuery, prefetch_bytes};
use crate::quant4::Quant4Query;

impl Index {
    /// A unit query with its int8 (and, for 4-bit walks, 4-bit) codes, made once per search for every walk
    /// and scan.
    pub(super) fn query_of<'a>(&self, unit: &'a [f32]) -> Query<'a> {
        let codes4 =
            if self.planner.walk_codes == WalkCodes::Int4 { self.quant4.query(unit) } else { Quant4Query::none() };
        Query { unit, codes: self.quant.query(unit), codes4 }
    }

    /// The codes entry tables are scanned with: those the walks rank by (f32 walks use no table).
    pub(super) fn table_query<'q>(&self, q: &'q Query) -> TableQuery<'q> {
        match self.planner.walk_codes {
            WalkCodes::Int4 => TableQuery::Bits4(&q.codes4),
            WalkCodes::Int8 | WalkCodes::F32 => TableQuery::Int8(&q.codes),
        }
    }

    /// Rows of a walk's results re-scored exactly in f32: quantised walks rank by approximate similarities, so
    /// the first `keep` of `found` (best first by those) are re-scored, re-sorted and kept; the rest are
    /// dropped, so every row returned carries its exact similarity (4-bit walks' rows are all re-scored in
    /// int8 first). f32 walks are exact already.
    pub(super) fn rescore(&self, q: &Query, found: &mut Vec<Scored>, keep: usize) {
        match self.planner.walk_codes {
            WalkCodes::F32 => {
                found.truncate(keep);
                return;
            }
            WalkCodes::Int8 => {}
            WalkCodes::Int4 => {
                // 4-bit similarities err by more than the gaps among a walk's best rows: every row the walk
                // returns is re-scored in int8 (six lines a row, all known up front) before the best `keep`.
                for r in found.iter().take(PREFETCH_SCAN) {
                    self.quant.prefetch(r.row);
                }
                for i in 0..found.len() {
                    if let Some(ahead) = found.get(i + PREFETCH_SCAN) {
                        self.quant.prefetch(ahead.row);
                    }
                    found[i].sim = self.quant.sim(found[i].row, &q.codes);
                }
                found.sort_unstable_by(|a, b| b.cmp(a));
            }
        }
        found.truncate(keep);
        let prefetch_f32 = |r: u32| prefetch_bytes(bytemuck::cast_slice(self.vector(r)));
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

    /// Rows a quantised walk re-scores for a top k (`PlannerConfig::rescore`).
    pub(super) fn rescore_rows(&self, k: usize) -> usize {
        match self.planner.rescore {
            0 => usize::MAX,
            r => r.max(k),
        }
    }

    /// The top k of the rows of `lists` by an int8 scan (rows prefetched a few ahead), its best
    /// `rescore_rows(k)` re-scored in f32: a quarter of an exact scan's bytes, for the small tasks of the
    /// task-graphs plan and the refine step (an exact scan of a 3 000-row task took longer than the global
    /// walk it refines: docs/BENCHMARKS.md).
    pub(super) fn scan_int8(&self, q: &Query, lists: &[&[u32]], k: usize) -> Vec<Scored> {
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
}

/// A unit query (its f32 values, for exact scoring) and its int8 codes (for walks and int8 scans).
pub(super) struct Query<'a> {
    unit: &'a [f32],
    pub(super) codes: QuantQuery,
    /// 4-bit-row codes (`WalkCodes::Int4` only).
    pub(super) codes4: Quant4Query,
}

impl std::ops::Deref for Query<'_> {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        self.unit
    }
}

/// Rows an int8 scan prefetches ahead of the one it scores (as a walk does its neighbours).
const PREFETCH_SCAN: usize = 4;

#[cfg(test)]
mod tests {
    use crate::exact::scan_rows;
    use crate::index::tests::small_index;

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
