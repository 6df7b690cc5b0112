//! Query planning, as qdrant does it, from the exact size of the allowed set (the per-task row lists):
//! - a small allowed set is scanned exactly (cheaper than a graph walk, and exact);
//! - a dense one (a large fraction of all rows) goes through the global graph, post-filtered;
//! - anything between walks the allowed tasks' own graphs (each unfiltered, so a filter never starves the
//!   walk) and scans the allowed tasks too small to have one, then merges.
//!
//! Graph walks widen `ef` until k allowed rows come back; one that still comes up short at `ef_max` falls
//! back (global graph → task graphs; a task graph → an exact scan of that task).

use serde::{Deserialize, Serialize};

/// Planner settings. Defaults come from `raap-index bench` on this machine (docs/BENCHMARKS.md, Index).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)] // fields a stored config lacks take the defaults below
pub struct PlannerConfig {
    /// Allowed sets of at most this many rows are scanned exactly.
    pub exact_max_rows: usize,
    /// In the task-graphs plan, a task of at most this many rows is scanned exactly even when it has a graph
    /// (an exact scan of a small task costs less than a graph walk, and is exact).
    pub task_exact_max_rows: usize,
    /// Graph walks rank candidates by int8 codes of the vectors (a quarter of the memory traffic) and
    /// re-score their results exactly; exact scans always use f32.
    pub int8_walk: bool,
    /// Task-graphs plan: walk the task graphs (and scan the small tasks) in parallel on rayon's pool.
    pub parallel_walks: bool,
    /// Global-graph plan: also walk the own graphs (or scan) of up to this many tasks of its top k, and merge.
    pub refine_tasks: usize,
    /// Beam width of the global graph's walks on its upper layers.
    pub upper_ef: usize,
    /// Beam width of task-graph walks on their upper layers.
    pub task_upper_ef: usize,
    /// Sets of at least this fraction of the index go to the global graph (its beam widened by
    /// 1/fraction); smaller ones to the per-task graphs.
    pub graph_min_fraction: f64,
    /// First `ef` of a global-graph search (raised to k when k is larger).
    pub ef: usize,
    /// First `ef` of a task-graph walk (raised to k when k is larger).
    pub task_ef: usize,
    /// `ef` is doubled up to this before the exact fallback.
    pub ef_max: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            exact_max_rows: DEFAULT_EXACT_MAX_ROWS,
            task_exact_max_rows: DEFAULT_EXACT_MAX_ROWS,
            int8_walk: true,
            parallel_walks: true,
            refine_tasks: DEFAULT_REFINE_TASKS,
            upper_ef: crate::links::UPPER_EF,
            task_upper_ef: DEFAULT_TASK_UPPER_EF,
            graph_min_fraction: DEFAULT_GRAPH_MIN_FRACTION,
            ef: DEFAULT_EF,
            task_ef: DEFAULT_TASK_EF,
            ef_max: 4096,
        }
    }
}

/// Measured (docs/BENCHMARKS.md, Index): exact scans are memory-bound at ~0.1 µs a row, so 3 000 rows cost
/// ~0.3 ms; 10 000 rows cost 1.3–5.6 ms p50 at 1M (two machines), where the task graphs answer in 0.3–0.4 ms.
pub const DEFAULT_EXACT_MAX_ROWS: usize = 3_000;
/// Measured (docs/BENCHMARKS.md, Index): at 1M rows and 33% the post-filtered global graph gave recall@10
/// 0.9975 at 6.1 ms p50 (ef 128), the task graphs 0.9985 at 2.4 ms (ef 64).
pub const DEFAULT_GRAPH_MIN_FRACTION: f64 = 0.5;
/// Starting `ef` of a global-graph search (raised until k allowed rows are found). Measured at 1M rows
/// (docs/BENCHMARKS.md, Index): unfiltered recall@10 0.984 at 128 and 0.9765 at 64 (0.995 / 0.988 with the
/// refine step), so 64 would miss the 0.99 goal.
pub const DEFAULT_EF: usize = 128;

/// Starting `ef` of a task-graph walk. Measured at 1M rows (docs/BENCHMARKS.md, Index): at 10% / 33%
/// selectivity 64 gave recall@10 0.999 / 0.9985 at p99 1.27 / 2.42 ms, 128 gave 1.0 / 0.9995 at ~2 / ~5 ms.
pub const DEFAULT_TASK_EF: usize = 64;
/// Upper-layer beam of a task-graph walk: a task graph's few clusters are reached by a narrow beam (1M
/// rows, 10%: recall 0.999 at 16 and at 64, p99 1.27 vs 1.60 ms), unlike the global graph's (`links::UPPER_EF`).
pub const DEFAULT_TASK_UPPER_EF: usize = 16;

/// Measured (docs/BENCHMARKS.md, Index): at 1M rows the global graph alone reached unfiltered recall@10
/// 0.984 (upper beam 64, ef 128); merging in the own graphs of the first 2 tasks among its top 10 gave 0.995,
/// for ~2 ms more p50 on the 2026-12-17 machine (on the earlier, √d-noise data 4 tasks were no better than 2).
pub const DEFAULT_REFINE_TASKS: usize = 2;

/// Which path a search took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plan {
    /// Exact scan of the allowed rows.
    Exact,
    /// The global graph, post-filtered.
    Graph,
    /// The allowed tasks' own graphs, plus exact scans of the allowed tasks without one.
    TaskGraphs,
}

/// Forces a plan (benchmarks and tests); `None` lets the planner choose.
pub type ForcePlan = Option<Plan>;

/// What a search did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchStats {
    pub plan: Plan,
    /// Rows the task filter allows.
    pub allowed_rows: usize,
    /// Widest `ef` of the graph searches (0 for an exact scan).
    pub ef: usize,
    /// Graph searches run (tries of the global graph, or one per task graph and `ef`).
    pub graph_tries: u32,
    /// A graph returned fewer than k allowed rows at `ef_max` and its fallback answered (global graph →
    /// task graphs; task graph → exact scan of that task).
    pub exact_fallback: bool,
}

/// The plan for an allowed set of `allowed_rows` of `total_rows` rows.
pub fn choose(cfg: &PlannerConfig, allowed_rows: usize, total_rows: usize, force: ForcePlan) -> Plan {
    let dense = allowed_rows as f64 >= cfg.graph_min_fraction * total_rows as f64;
    force.unwrap_or(if allowed_rows <= cfg.exact_max_rows {
        Plan::Exact
    } else if dense {
        Plan::Graph
    } else {
        Plan::TaskGraphs
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_sets_scan_exactly() {
        let cfg = PlannerConfig::default();
        let n = 10 * cfg.exact_max_rows;
        assert_eq!(choose(&cfg, 10, n, None), Plan::Exact);
        assert_eq!(choose(&cfg, cfg.exact_max_rows, cfg.exact_max_rows, None), Plan::Exact);
        assert_eq!(choose(&cfg, cfg.exact_max_rows + 1, cfg.exact_max_rows + 1, None), Plan::Graph);
        assert_eq!(choose(&cfg, n / 10 + 1, n, None), Plan::TaskGraphs, "10% is sparse");
        assert_eq!(choose(&cfg, n / 2, n, None), Plan::Graph);
        assert_eq!(choose(&cfg, n, n, None), Plan::Graph);
        assert_eq!(choose(&cfg, 10, n, Some(Plan::Graph)), Plan::Graph);
    }
}
