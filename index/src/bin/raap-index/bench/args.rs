//! The bench's command line: sizes, queries, data and graph settings, and the planner lists whose
//! combinations are measured on one build.

use std::path::PathBuf;

use clap::Args;
use raap_index::{GraphParams, PlannerConfig, RefineStart, Threads, WalkCodes};

/// `raap-index bench`.
#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Comma-separated sizes, e.g. 10000,100000,1000000.
    #[arg(long, value_delimiter = ',', default_values_t = vec![10_000usize, 100_000])]
    pub sizes: Vec<usize>,
    #[arg(long, default_value_t = 200)]
    pub queries: usize,
    /// Comma-separated ef values for the forced-HNSW rows.
    #[arg(long, value_delimiter = ',', default_values_t = vec![64usize, 128])]
    pub efs: Vec<usize>,
    /// Planner settings (lists: every combination is measured on the same build).
    #[command(flatten)]
    pub planner: PlannerArgs,
    /// Comma-separated selectivities (fractions of the rows allowed).
    #[arg(long, value_delimiter = ',')]
    pub selectivities: Option<Vec<f64>>,
    #[arg(long, default_value_t = GraphParams::default().m)]
    pub m: usize,
    #[arg(long, default_value_t = GraphParams::default().ef_construction)]
    pub ef_construction: usize,
    /// Tasks above this many rows get their own graph.
    #[arg(long, default_value_t = raap_index::graph::DEFAULT_TASK_GRAPH_MIN_ROWS)]
    pub task_graph_min_rows: usize,
    /// Per-dimension noise of the synthetic clusters.
    #[arg(long)]
    pub noise: Option<f32>,
    /// Dimension of each cluster's noise subspace (384 = isotropic noise, the hardest case).
    #[arg(long)]
    pub intrinsic_dim: Option<usize>,
    /// Keep each size's built index under DIR/n<size> and reuse it on the next run of the same data and
    /// graph settings (only query-side settings then change).
    #[arg(long, value_name = "DIR")]
    pub snapshot: Option<PathBuf>,
    /// Write the Markdown report here as well.
    #[arg(long)]
    pub report: Option<PathBuf>,
}

/// The bench's planner lists: the first value of each is "the planner", every other combination a variant.
#[derive(Args, Debug)]
pub struct PlannerArgs {
    /// Planner exact-scan limit (rows). Comma-separated values: the first is the planner's, every
    /// other combination of the planner lists is measured as a variant on the same build.
    #[arg(long, value_delimiter = ',')]
    exact_max_rows: Vec<usize>,
    /// Planner: tasks of at most this many rows are scanned exactly in the task-graphs plan (list).
    #[arg(long, value_delimiter = ',')]
    task_exact_max_rows: Vec<usize>,
    /// Planner first ef of the global graph (list).
    #[arg(long, value_delimiter = ',')]
    ef: Vec<usize>,
    /// Planner first ef of task-graph walks (list).
    #[arg(long, value_delimiter = ',')]
    task_ef: Vec<usize>,
    /// Planner: allowed fraction from which the global graph is used (list).
    #[arg(long, value_delimiter = ',')]
    graph_min_fraction: Vec<f64>,
    /// Planner: what graph walks rank by: int4, int8 or f32 (list).
    #[arg(long, value_delimiter = ',')]
    walk_codes: Vec<WalkCodes>,
    /// Planner: where a search's independent walks run: parallel or serial (list).
    #[arg(long, value_delimiter = ',')]
    threads: Vec<Threads>,
    /// Planner: tasks of the global graph's top k whose own graphs are walked too (list).
    #[arg(long, value_delimiter = ',')]
    refine_tasks: Vec<usize>,
    /// Planner: ef of the task-graph probes, 0 for none (list).
    #[arg(long, value_delimiter = ',')]
    probe_ef: Vec<usize>,
    /// Planner: rows a quantised walk re-scores in f32, at least k; 0 for all (list).
    #[arg(long, value_delimiter = ',')]
    rescore: Vec<usize>,
    /// Planner: first ef of the refine step's task-graph walks (list).
    #[arg(long, value_delimiter = ',')]
    refine_ef: Vec<usize>,
    /// Planner: when refine walks run: after_global, or beside_global for the tasks guessed from the entry
    /// table (list).
    #[arg(long, value_delimiter = ',')]
    refine_start: Vec<RefineStart>,
    /// Planner: a global walk scans n / this many entry-table rows of a graph of n rows (list).
    #[arg(long, value_delimiter = ',')]
    table_stride: Vec<usize>,
    /// Planner: at most this many entry-table rows (list).
    #[arg(long, value_delimiter = ',')]
    table_max: Vec<usize>,
    /// Planner: beam width on the global graph's upper layers (list).
    #[arg(long, value_delimiter = ',')]
    upper_ef: Vec<usize>,
    /// Planner: beam width on the task graphs' upper layers (list).
    #[arg(long, value_delimiter = ',')]
    task_upper_ef: Vec<usize>,
}

impl PlannerArgs {
    /// Every combination of the settings given (an empty list keeps the default); the first takes the first
    /// value of every list.
    pub fn grid(&self) -> Vec<PlannerConfig> {
        fn expand<T: Copy>(
            grid: Vec<PlannerConfig>,
            values: &[T],
            set: impl Fn(&mut PlannerConfig, T),
        ) -> Vec<PlannerConfig> {
            if values.is_empty() {
                return grid;
            }
            let mut out = Vec::with_capacity(grid.len() * values.len());
            for p in grid {
                for &v in values {
                    let mut p = p;
                    set(&mut p, v);
                    out.push(p);
                }
            }
            out
        }
        let mut g = vec![PlannerConfig::default()];
        g = expand(g, &self.exact_max_rows, |p, v| p.exact_max_rows = v);
        g = expand(g, &self.task_exact_max_rows, |p, v| p.task_exact_max_rows = v);
        g = expand(g, &self.ef, |p, v| p.ef = v);
        g = expand(g, &self.task_ef, |p, v| p.task_ef = v);
        g = expand(g, &self.graph_min_fraction, |p, v| p.graph_min_fraction = v);
        g = expand(g, &self.walk_codes, |p, v| p.walk_codes = v);
        g = expand(g, &self.threads, |p, v| p.threads = v);
        g = expand(g, &self.refine_tasks, |p, v| p.refine_tasks = v);
        g = expand(g, &self.probe_ef, |p, v| p.probe_ef = v);
        g = expand(g, &self.refine_ef, |p, v| p.refine_ef = v);
        g = expand(g, &self.rescore, |p, v| p.rescore = v);
        g = expand(g, &self.refine_start, |p, v| p.refine_start = v);
        g = expand(g, &self.table_stride, |p, v| p.table_stride = v);
        g = expand(g, &self.table_max, |p, v| p.table_max = v);
        g = expand(g, &self.upper_ef, |p, v| p.upper_ef = v);
        expand(g, &self.task_upper_ef, |p, v| p.task_upper_ef = v)
    }
}
