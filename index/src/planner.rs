//! Query planning, as qdrant does it, from the exact size of the allowed set (the per-task row lists):
//! - a small allowed set is scanned exactly (cheaper than a graph walk, and exact);
//! - a dense one (a large fraction of all rows) goes through the global graph, post-filtered;
//! - anything between walks the allowed tasks' own graphs (each unfiltered, so a filter never starves the
//!   walk) and scans the allowed tasks too small to have one, then merges.
//!
//! Graph walks widen `ef` until k allowed rows come back; one that still comes up short at `ef_max` falls
//! back (global graph → task graphs; a task graph → an exact scan of that task).
//!
//! Switches that the benchmarks showed useless were removed with their code paths (docs/BENCHMARKS.md,
//! Index): what was measured better is what a search always does (neighbours prefetched, global walks from
//! the entry table, seeded refine walks, int8 scans of small tasks, the caller's thread taking part).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// What graph walks rank candidates by. Exact scans always use f32, and every row a search returns carries
/// its exact f32 similarity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WalkCodes {
    /// f32 rows throughout (24 cache lines a row at 384-d); global walks descend the upper layers and the
    /// task-graphs plan scans its small tasks in f32: the baseline the codes are measured against.
    F32,
    /// int8 codes (six lines a row), the best `rescore` re-scored in f32; global walks start from the entry
    /// table (scanned by int8 codes), small tasks are scanned by int8 codes.
    Int8,
    /// 4-bit codes (three lines a row), every returned row re-scored in int8 and the best `rescore` in f32;
    /// entry tables are scanned by 4-bit codes. Measured at 1M rows (docs/BENCHMARKS.md, Index): recall@10
    /// within 0.0005 of int8 walks or better, p99 at 33% 1.38–1.71 → 0.74–0.86 ms.
    #[default]
    Int4,
}

/// Where a search's independent walks (and scan) run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Threads {
    /// The caller's thread and rayon's pool share them (`par.rs`). Measured at 1M rows, 33%
    /// (docs/BENCHMARKS.md, Index): p50 2.28 → 1.38 ms against serial walks at ef 64.
    #[default]
    Parallel,
    /// One after the other on the caller's thread (the profiler's way to tell waiting from work).
    Serial,
}

/// When the global-graph plan's refine walks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RefineStart {
    /// After the global walk, for the tasks of its top k.
    #[default]
    AfterGlobal,
    /// With `Threads::Parallel` and quantised walks, the walks of the tasks of the entry table's best rows
    /// run beside the global walk (a task of its top k not guessed so is walked after it). Measured at 1M
    /// rows unfiltered (docs/BENCHMARKS.md, Index): first p99 2.7–3.1 vs 2.0–2.1 ms (through `rayon::join`),
    /// then, through `par.rs`, one run with p50 0.52 → 0.43 ms, p99 0.62 → 0.56: not enough to change the
    /// default, kept to be measured again.
    BesideGlobal,
}

/// The settings' names on the command line and in serialised configs.
macro_rules! named {
    ($ty:ty, $what:literal, $($variant:path => $name:literal),+) => {
        impl fmt::Display for $ty {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(match self { $($variant => $name),+ })
            }
        }

        impl FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                match s {
                    $($name => Ok($variant),)+
                    _ => Err(format!(concat!("unknown ", $what, " {:?} (one of: {})"), s, [$($name),+].join(", "))),
                }
            }
        }
    };
}

named!(WalkCodes, "walk codes", WalkCodes::F32 => "f32", WalkCodes::Int8 => "int8", WalkCodes::Int4 => "int4");
named!(Threads, "threads", Threads::Parallel => "parallel", Threads::Serial => "serial");
named!(RefineStart, "refine start", RefineStart::AfterGlobal => "after_global", RefineStart::BesideGlobal => "beside_global");

/// Planner settings. Defaults come from `raap-index bench` on this machine (docs/BENCHMARKS.md, Index).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)] // fields a stored config lacks take the defaults below
pub struct PlannerConfig {
    /// Allowed sets of at most this many rows are scanned exactly.
    pub exact_max_rows: usize,
    /// In the task-graphs plan, a task of at most this many rows is scanned exactly even when it has a graph
    /// (an exact scan of a small task costs less than a graph walk, and is exact).
    pub task_exact_max_rows: usize,
    /// Sets of at least this fraction of the index go to the global graph (its beam widened by
    /// 1/fraction); smaller ones to the per-task graphs.
    pub graph_min_fraction: f64,
    /// What graph walks rank candidates by (and small tasks are scanned by).
    pub walk_codes: WalkCodes,
    /// Quantised walks re-score only their best max(k, `rescore`) rows in f32 (0: all `ef`): a row's f32 is
    /// 24 cache lines at 384-d, its int8 record 6, and the int8 ranking errs by far less than the gap
    /// between a top-k row and the rows ranked this far down.
    pub rescore: usize,
    /// Where the task-graphs plan's walks and scan (and the refine walks run ahead) run.
    pub threads: Threads,
    /// Global-graph plan: also walk the own graphs (or scan) of up to this many tasks of its top k, and merge
    /// (the refine step). The refine walks start on layer 0 from the global walk's rows of their task.
    pub refine_tasks: usize,
    /// First `ef` of the refine step's task-graph walks.
    pub refine_ef: usize,
    /// When the refine walks run.
    pub refine_start: RefineStart,
    /// Entry-table rows scanned by a global walk over n rows: n / `table_stride`, within
    /// [`table_min`, `table_max`] (and the table's size).
    pub table_stride: usize,
    pub table_min: usize,
    pub table_max: usize,
    /// Quantised global-graph walks start on layer 0 from the `upper_ef` rows of its entry table most
    /// similar to the query (f32 walks: the beam width on the upper layers).
    pub upper_ef: usize,
    /// Task-graph walks: the beam width on their upper layers.
    pub task_upper_ef: usize,
    /// Task-graphs plan over several graphs: first walk each at this `ef` (0: no probe), then walk at
    /// `task_ef` only those that placed a row in the merged top k.
    pub probe_ef: usize,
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
            graph_min_fraction: DEFAULT_GRAPH_MIN_FRACTION,
            walk_codes: WalkCodes::default(),
            rescore: DEFAULT_RESCORE,
            threads: Threads::default(),
            refine_tasks: DEFAULT_REFINE_TASKS,
            refine_ef: DEFAULT_REFINE_EF,
            refine_start: RefineStart::default(),
            // 2 048 rows from 32k rows up. Without the refine step, at 1M a 2 048-row prefix gave unfiltered
            // recall@10 0.9825, 3 906 rows 0.9925; with it (and 4-bit walks) 2 048 gave the recall of 4 096 on
            // three query sets for 6–11% lower p50. At 100k 390 rows gave 0.995 where the descent gave 1.0.
            table_stride: 16,
            table_min: 64,
            table_max: 2048,
            upper_ef: DEFAULT_UPPER_EF,
            task_upper_ef: DEFAULT_TASK_UPPER_EF,
            // Measured at 1M rows (docs/BENCHMARKS.md, Index), with task_upper_ef 8: at 36% 12 gave the recall@10
            // of 16 on two query sets for ~15% fewer rows scored; 8 lost 0.0005 on one. On 2026-12-18's
            // slower machine 8 kept the recall@10 of 12 (0.9990 at 33%) for 5% fewer rows and 15% less time.
            probe_ef: 8,
            ef: DEFAULT_EF,
            task_ef: DEFAULT_TASK_EF,
            ef_max: 4096,
        }
    }
}

/// Rows a quantised walk re-scores in f32 (at least k). Measured at 1M rows (docs/BENCHMARKS.md, Index).
pub const DEFAULT_RESCORE: usize = 32;
/// Measured (docs/BENCHMARKS.md, Index): exact scans are memory-bound at ~0.1 µs a row, so 3 000 rows cost
/// ~0.3 ms; 10 000 rows cost 1.3–5.6 ms p50 at 1M (two machines), where the task graphs answer in 0.3–0.4 ms.
pub const DEFAULT_EXACT_MAX_ROWS: usize = 3_000;
/// Measured (docs/BENCHMARKS.md, Index, before the entry table and probes): at 1M rows and 33% the
/// post-filtered global graph gave recall@10 0.9975 at 6.1 ms p50 (ef 128), the task graphs 0.9985 at 2.4 ms.
pub const DEFAULT_GRAPH_MIN_FRACTION: f64 = 0.5;
/// Starting `ef` of a global-graph search (raised until k allowed rows are found). Measured at 1M rows
/// (docs/BENCHMARKS.md, Index), entry table on: unfiltered recall@10 0.9925 at 128, 0.9935 at 64 only with
/// a refine walk (and 0.9765 at 64 with the earlier descent). With 4-bit walks and the refine step, 96
/// gave 0.9955 / 0.999 on two query sets (128: 0.997 / 1.0) for 12–17% lower p50: the unfiltered tail
/// was the one nearest the 1 ms goal, and 96 keeps a margin to the 0.99 one.
pub const DEFAULT_EF: usize = 96;

/// Seeds of a global-graph walk taken from the entry table. Measured at 1M rows (docs/BENCHMARKS.md,
/// Index): 32 gave the recall@10 of 64 with and without `ef` 96, 3–8% lower p50.
pub const DEFAULT_UPPER_EF: usize = 32;

/// Starting `ef` of a task-graph walk. Measured at 1M rows (docs/BENCHMARKS.md, Index): at 10% / 33%
/// selectivity 64 gave recall@10 0.999 / 0.9985 at p99 1.27 / 2.42 ms, 128 gave 1.0 / 0.9995 at ~2 / ~5 ms.
pub const DEFAULT_TASK_EF: usize = 64;
/// Upper-layer beam of a task-graph walk: a task graph's few clusters are reached from a few seeds (1M
/// rows, 10%: recall 0.999 at 16 and at 64), unlike the global graph's (`links::UPPER_EF`). With six-line
/// int8 records 8 kept the recall@10 of 16 at 11% and 36% on two query sets for ~7% fewer rows scored and
/// a lower p50.
pub const DEFAULT_TASK_UPPER_EF: usize = 8;

/// Measured at 1M rows, unfiltered, entry table on (docs/BENCHMARKS.md, Index; two query sets): the global
/// graph alone gave recall@10 0.9925 / 0.995; one seeded refine walk at ef 16 gave 1.0 for ~0.4 ms more
/// p50, two at ef 64 the same recall for ~1 ms more.
pub const DEFAULT_REFINE_TASKS: usize = 1;
/// First `ef` of a refine walk: it starts from the global walk's rows of its task, so a narrow beam
/// suffices (see `DEFAULT_REFINE_TASKS`: ef 16, 32 and 64 all gave recall@10 1.0 at 1M rows).
pub const DEFAULT_REFINE_EF: usize = 16;

impl PlannerConfig {
    /// Entry-table rows a walk of a graph of `n` rows scans.
    pub fn table_rows(&self, n: usize) -> usize {
        (n / self.table_stride.max(1)).clamp(self.table_min.min(self.table_max), self.table_max)
    }
}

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
    /// Rows scored by graph walks (int8 or f32; entry-table scans and the f32 re-scoring not included):
    /// the walks' cost, independent of the machine.
    pub rows_scored: u64,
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

    #[test]
    fn choices_parse_the_names_they_print() {
        for c in [WalkCodes::F32, WalkCodes::Int8, WalkCodes::Int4] {
            assert_eq!(c.to_string().parse::<WalkCodes>(), Ok(c));
        }
        for t in [Threads::Parallel, Threads::Serial] {
            assert_eq!(t.to_string().parse::<Threads>(), Ok(t));
        }
        for r in [RefineStart::AfterGlobal, RefineStart::BesideGlobal] {
            assert_eq!(r.to_string().parse::<RefineStart>(), Ok(r));
            // The same names in serialised configs.
            assert_eq!(serde_json::to_string(&r).unwrap(), format!("\"{r}\""));
        }
        assert!("int16".parse::<WalkCodes>().unwrap_err().contains("int4"), "names the choices");
    }
}
