//! Query planning, as qdrant does it: a small allowed set is scanned exactly (cheaper than a graph walk
//! and always exact); a large one goes through the HNSW graph with the task filter, widening `ef` until
//! k allowed rows come back, and falling back to the exact scan if the graph still returns too few.

use serde::{Deserialize, Serialize};

/// Planner settings. Defaults come from `raap-index bench` on this machine (docs/BENCHMARKS.md, Index).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PlannerConfig {
    /// Allowed sets of at most this many rows are scanned exactly.
    pub exact_max_rows: usize,
    /// Larger sets go to the graph only when they are at least this fraction of the index: hnsw_rs's
    /// filtered walk visits ~ef/fraction nodes at microseconds each, so below it the exact scan is faster.
    pub graph_min_fraction: f64,
    /// First `ef` of a graph search (raised to k when k is larger).
    pub ef: usize,
    /// `ef` is doubled up to this before the exact fallback.
    pub ef_max: usize,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            exact_max_rows: DEFAULT_EXACT_MAX_ROWS,
            graph_min_fraction: DEFAULT_GRAPH_MIN_FRACTION,
            ef: DEFAULT_EF,
            ef_max: 4096,
        }
    }
}

/// Measured crossover (docs/BENCHMARKS.md, Index): below it an exact scan beats a filtered graph search.
pub const DEFAULT_EXACT_MAX_ROWS: usize = 8_000;
/// Measured (docs/BENCHMARKS.md, Index): at 11% of 10k rows the filtered graph took 9–15 ms, the exact scan 0.05 ms.
pub const DEFAULT_GRAPH_MIN_FRACTION: f64 = 0.3;
/// Starting `ef` of a graph search (raised until k allowed rows are found). 256, not the 128 that first
/// reached 0.99: at 128 the unfiltered recall@10 on 5k–10k clustered vectors sat at 0.992–0.996, too close to
/// the 0.99 goal (parallel inserts make each graph a little different).
pub const DEFAULT_EF: usize = 256;

/// Which path a search took.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Plan {
    Exact,
    Graph,
}

/// Forces a plan (benchmarks and tests); `None` lets the planner choose.
pub type ForcePlan = Option<Plan>;

/// What a search did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchStats {
    pub plan: Plan,
    /// Rows the task filter allows.
    pub allowed_rows: usize,
    /// `ef` of the last graph search (0 for an exact scan).
    pub ef: usize,
    /// Graph searches run.
    pub graph_tries: u32,
    /// The graph returned fewer than k allowed rows at `ef_max`, so the rows were scanned exactly.
    pub exact_fallback: bool,
}

/// The plan for an allowed set of `allowed_rows` of `total_rows` rows.
pub fn choose(cfg: &PlannerConfig, allowed_rows: usize, total_rows: usize, force: ForcePlan) -> Plan {
    let small = allowed_rows <= cfg.exact_max_rows;
    let sparse = (allowed_rows as f64) < cfg.graph_min_fraction * total_rows as f64;
    force.unwrap_or(if small || sparse { Plan::Exact } else { Plan::Graph })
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
        assert_eq!(choose(&cfg, n / 10 + 1, n, None), Plan::Exact, "10% is sparse");
        assert_eq!(choose(&cfg, n / 2, n, None), Plan::Graph);
        assert_eq!(choose(&cfg, 10, n, Some(Plan::Graph)), Plan::Graph);
    }
}
