//! `raap-index`: build, inspect and query the task-filtered retrieval index of a memory; benchmark it.
//!
//! Exit codes: 0 ok, 1 failure (missing/stale index, no matching task, bad input), 2 usage.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_index::bench::{self, BenchConfig};
use raap_index::{
    BuildOptions, GraphParams, Index, MergeGroups, PlannerConfig, TaskFilterConfig, build_index, read_header,
};
use raap_models::{BertTextEncoder, ImageEncoder, ModelsConfig, OnnxImageEncoder};
use serde::Serialize;
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "raap-index", version, about = "Task-filtered top-K retrieval over a raap memory")]
struct Cli {
    /// Models config (TOML, see docs/MODELS.md); default: the offline models set-up installs.
    #[arg(long, global = true)]
    models: Option<PathBuf>,
    #[command(flatten)]
    out: OutputArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build the index beside a memory (<DIR>/index/), or add the memory's new parts to it.
    Build {
        #[arg(long)]
        memory: PathBuf,
        /// Rebuild from scratch even when the index could be extended.
        #[arg(long)]
        full: bool,
        /// HNSW links per node.
        #[arg(long, default_value_t = GraphParams::default().m)]
        m: usize,
        #[arg(long, default_value_t = GraphParams::default().ef_construction)]
        ef_construction: usize,
        /// Tasks above this many rows get their own graph (searched for filters to few tasks).
        #[arg(long, default_value_t = GraphParams::default().task_graph_min_rows)]
        task_graph_min_rows: usize,
    },
    /// Top-k entries of the tasks matching --task, by similarity to an image or to a stored entry.
    Search {
        #[arg(long)]
        memory: PathBuf,
        /// Query task text, e.g. "open the drawer".
        #[arg(long)]
        task: String,
        /// Query image (embedded with the memory's image model).
        #[arg(long, conflicts_with = "entry")]
        image: Option<PathBuf>,
        /// Query with the stored embedding of this entry id.
        #[arg(long)]
        entry: Option<String>,
        #[arg(short, default_value_t = 5)]
        k: usize,
        /// Task-text cosine threshold.
        #[arg(long, default_value_t = raap_index::DEFAULT_THRESHOLD)]
        threshold: f32,
        /// Merge-group config (TOML); default: the groups shipped in index/merge_groups.toml.
        #[arg(long)]
        groups: Option<PathBuf>,
    },
    /// Describe the index of a memory and whether it is usable.
    Info {
        #[arg(long)]
        memory: PathBuf,
    },
    /// Synthetic benchmark (run it in release): recall@k and latency against exact brute force.
    Bench {
        /// Comma-separated sizes, e.g. 10000,100000,1000000.
        #[arg(long, value_delimiter = ',', default_values_t = vec![10_000usize, 100_000])]
        sizes: Vec<usize>,
        #[arg(long, default_value_t = 200)]
        queries: usize,
        /// Comma-separated ef values for the forced-HNSW rows.
        #[arg(long, value_delimiter = ',', default_values_t = vec![64usize, 128])]
        efs: Vec<usize>,
        /// Planner settings (lists: every combination is measured on the same build).
        #[command(flatten)]
        planner: Box<PlannerArgs>,
        /// Comma-separated selectivities (fractions of the rows allowed).
        #[arg(long, value_delimiter = ',')]
        selectivities: Option<Vec<f64>>,
        #[arg(long, default_value_t = GraphParams::default().m)]
        m: usize,
        #[arg(long, default_value_t = GraphParams::default().ef_construction)]
        ef_construction: usize,
        /// Tasks above this many rows get their own graph.
        #[arg(long, default_value_t = raap_index::graph::DEFAULT_TASK_GRAPH_MIN_ROWS)]
        task_graph_min_rows: usize,
        /// Per-dimension noise of the synthetic clusters.
        #[arg(long)]
        noise: Option<f32>,
        /// Dimension of each cluster's noise subspace (384 = isotropic noise, the hardest case).
        #[arg(long)]
        intrinsic_dim: Option<usize>,
        /// Keep each size's built index under DIR/n<size> and reuse it on the next run of the same data and
        /// graph settings (only query-side settings then change).
        #[arg(long, value_name = "DIR")]
        snapshot: Option<PathBuf>,
        /// Write the Markdown report here as well.
        #[arg(long)]
        report: Option<PathBuf>,
    },
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            Cmd::Build { memory, full, m, ef_construction, task_graph_min_rows } => {
                let cfg = ModelsConfig::load(cli.models.as_deref())?;
                let text = BertTextEncoder::new(cfg.text)?;
                let opts = BuildOptions { graph: GraphParams { m, ef_construction, task_graph_min_rows }, full };
                let report = build_index(&memory, &text, &opts)?;
                emit(cli.out, &report, |r| {
                    format!(
                        "{:?}: {} rows ({} added), {} tasks ({}) in {:.1} s -> {}",
                        r.mode,
                        r.rows,
                        r.added_rows,
                        r.tasks,
                        r.task_text,
                        r.seconds,
                        r.index_dir.display()
                    )
                })
            }
            Cmd::Search { memory, task, image, entry, k, threshold, groups } => {
                search(cli.models.as_deref(), cli.out, &memory, &task, image, entry, k, threshold, groups)
            }
            Cmd::Info { memory } => info(cli.out, &memory),
            Cmd::Bench {
                sizes,
                queries,
                efs,
                planner,
                selectivities,
                m,
                ef_construction,
                task_graph_min_rows,
                noise,
                intrinsic_dim,
                snapshot,
                report,
            } => {
                let graph = GraphParams { m, ef_construction, task_graph_min_rows };
                let mut cfg = BenchConfig { sizes, queries, efs, graph, snapshot, ..Default::default() };
                if let Some(x) = selectivities {
                    cfg.selectivities = x;
                }
                if let Some(x) = noise {
                    cfg.noise = x;
                }
                if let Some(x) = intrinsic_dim {
                    cfg.intrinsic_dim = x;
                }
                let mut planners = planner.grid();
                cfg.planner = planners.remove(0);
                cfg.planner_variants = planners;
                if cfg!(debug_assertions) {
                    tracing::warn!("debug build: benchmark numbers are meaningless; use cargo run --release");
                }
                let reports = bench::run(&cfg, |line| tracing::info!("{line}"))?;
                let md = bench::markdown(&reports, &cfg);
                if let Some(path) = report {
                    std::fs::write(&path, &md).with_context(|| format!("writing {}", path.display()))?;
                }
                emit(cli.out, &reports, |_| md.clone())
            }
        }
    })
}

/// The bench's planner lists: the first value of each is "the planner", every other combination a variant.
#[derive(Args, Debug)]
struct PlannerArgs {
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
    /// Planner: walk graphs on int8 codes, re-scoring in f32 (list of true/false).
    #[arg(long, value_delimiter = ',')]
    int8_walk: Vec<bool>,
    /// Planner: prefetch neighbours' rows during graph walks (list of true/false).
    #[arg(long, value_delimiter = ',')]
    prefetch: Vec<bool>,
    /// Planner: the caller's thread takes part in parallel walks (list of true/false).
    #[arg(long, value_delimiter = ',')]
    inline_walks: Vec<bool>,
    /// Planner: walk task graphs in parallel (list of true/false).
    #[arg(long, value_delimiter = ',')]
    parallel_walks: Vec<bool>,
    /// Planner: tasks of the global graph's top k whose own graphs are walked too (list).
    #[arg(long, value_delimiter = ',')]
    refine_tasks: Vec<usize>,
    /// Planner: refine walks start from the global graph's results (list of true/false).
    #[arg(long, value_delimiter = ',')]
    refine_seeded: Vec<bool>,
    /// Planner: task-graph walks start from their entry table (list of true/false).
    #[arg(long, value_delimiter = ',')]
    task_entry_table: Vec<bool>,
    /// Planner: global-graph walks start from the entry table instead of the upper layers (list of true/false).
    #[arg(long, value_delimiter = ',')]
    entry_table: Vec<bool>,
    /// Planner: ef of the task-graph probes, 0 for none (list).
    #[arg(long, value_delimiter = ',')]
    probe_ef: Vec<usize>,
    /// Planner: rows an int8 walk re-scores in f32, at least k; 0 for all (list).
    #[arg(long, value_delimiter = ',')]
    rescore: Vec<usize>,
    /// Planner: bits per code of int8 walks' ranking, 4 or 8 (list).
    #[arg(long, value_delimiter = ',')]
    walk_bits: Vec<u8>,
    /// Planner: the refine step scans tasks without a graph by int8 codes (list of true/false).
    #[arg(long, value_delimiter = ',')]
    refine_int8_scan: Vec<bool>,
    /// Planner: the task-graphs plan scans tasks without a graph by int8 codes (list of true/false).
    #[arg(long, value_delimiter = ',')]
    task_int8_scan: Vec<bool>,
    /// Planner: probes start from their task's rows of the global entry table (list of true/false).
    #[arg(long, value_delimiter = ',')]
    probe_from_table: Vec<bool>,
    /// Planner: first ef of the refine step's task-graph walks (list).
    #[arg(long, value_delimiter = ',')]
    refine_ef: Vec<usize>,
    /// Planner: refine walks of the guessed tasks run beside the global walk (list of true/false).
    #[arg(long, value_delimiter = ',')]
    refine_ahead: Vec<bool>,
    /// Planner: a walk scans n / this many entry-table rows of a graph of n rows (list).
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
    fn grid(&self) -> Vec<PlannerConfig> {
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
        g = expand(g, &self.int8_walk, |p, v| p.int8_walk = v);
        g = expand(g, &self.prefetch, |p, v| p.prefetch = v);
        g = expand(g, &self.inline_walks, |p, v| p.inline_walks = v);
        g = expand(g, &self.parallel_walks, |p, v| p.parallel_walks = v);
        g = expand(g, &self.refine_tasks, |p, v| p.refine_tasks = v);
        g = expand(g, &self.refine_seeded, |p, v| p.refine_seeded = v);
        g = expand(g, &self.entry_table, |p, v| p.entry_table = v);
        g = expand(g, &self.task_entry_table, |p, v| p.task_entry_table = v);
        g = expand(g, &self.probe_ef, |p, v| p.probe_ef = v);
        g = expand(g, &self.refine_ef, |p, v| p.refine_ef = v);
        g = expand(g, &self.rescore, |p, v| p.rescore = v);
        g = expand(g, &self.walk_bits, |p, v| p.walk_bits = v);
        g = expand(g, &self.probe_from_table, |p, v| p.probe_from_table = v);
        g = expand(g, &self.refine_int8_scan, |p, v| p.refine_int8_scan = v);
        g = expand(g, &self.task_int8_scan, |p, v| p.task_int8_scan = v);
        g = expand(g, &self.refine_ahead, |p, v| p.refine_ahead = v);
        g = expand(g, &self.table_stride, |p, v| p.table_stride = v);
        g = expand(g, &self.table_max, |p, v| p.table_max = v);
        g = expand(g, &self.upper_ef, |p, v| p.upper_ef = v);
        expand(g, &self.task_upper_ef, |p, v| p.task_upper_ef = v)
    }
}

#[derive(Serialize)]
struct SearchReport {
    task: String,
    allowed: Vec<raap_index::TaskMatch>,
    stats: raap_index::SearchStats,
    hits: Vec<raap_index::Hit>,
}

#[allow(clippy::too_many_arguments)]
fn search(
    models: Option<&Path>,
    out: OutputArgs,
    memory: &Path,
    task: &str,
    image: Option<PathBuf>,
    entry: Option<String>,
    k: usize,
    threshold: f32,
    groups: Option<PathBuf>,
) -> Result<()> {
    let groups = match groups {
        Some(p) => MergeGroups::load(&p)?,
        None => MergeGroups::default_groups(),
    };
    let index = Index::open(memory)?;
    let cfg = ModelsConfig::load(models)?;
    let query = match (image, entry) {
        (Some(path), None) => {
            let encoder = OnnxImageEncoder::new(cfg.image.clone())?;
            let id = encoder.info().id;
            if id != index.model_id() {
                anyhow::bail!("image model {id:?} differs from the memory's {:?}", index.model_id());
            }
            let img = image::open(&path).with_context(|| format!("reading {}", path.display()))?.to_rgb8();
            encoder.encode(&[&img])?.remove(0).global
        }
        (None, Some(id)) => {
            let row = index.row_of(&id).with_context(|| format!("entry {id:?} is not in the index"))?;
            index.vector(row).to_vec()
        }
        _ => return Err(UsageError("give exactly one of --image IMG or --entry ID".into()).into()),
    };
    let text = BertTextEncoder::new(cfg.text)?;
    let filter = index.allowed_tasks_with(&text, task, &TaskFilterConfig { threshold, groups })?;
    let (hits, stats) = index.search_planned(&query, &filter, k, None)?;
    let report = SearchReport { task: task.to_string(), allowed: filter.matches, stats, hits };
    emit(out, &report, |r| {
        let mut s = String::from("allowed tasks:\n");
        for m in &r.allowed {
            s += &format!("  {:<28} {:>6} rows  cos {:.2}  {:?}\n", m.task, m.rows, m.score, m.reason);
        }
        s += &format!("{:?} search over {} rows:\n", r.stats.plan, r.stats.allowed_rows);
        for (i, h) in r.hits.iter().enumerate() {
            s += &format!("  {:>2}. {}  {:.4}  {}\n", i + 1, h.entry_id, h.similarity, h.task);
        }
        s
    })
}

#[derive(Serialize)]
struct InfoReport {
    header: raap_index::Header,
    usable: bool,
    problem: Option<String>,
}

fn info(out: OutputArgs, memory: &Path) -> Result<()> {
    let header = read_header(memory)?;
    let problem = Index::open(memory).err().map(|e| e.to_string());
    let report = InfoReport { usable: problem.is_none(), header, problem };
    emit(out, &report, |r| {
        let h = &r.header;
        let mut s = format!(
            "index format {} of {} rows, image model {:?} ({}-d), text model {:?}, HNSW M={} ef_construction={}, \
             {} task graphs (tasks of > {} rows)\n",
            h.format_version,
            h.count,
            h.model_id,
            h.dim,
            h.text_model_id,
            h.graph.m,
            h.graph.ef_construction,
            h.task_graphs.len(),
            h.graph.task_graph_min_rows
        );
        s += &format!("{} tasks:\n", h.tasks.len());
        for t in &h.tasks {
            s += &format!("  {:<28} {:>7} rows\n", t.key, t.rows);
        }
        s += &match &r.problem {
            None => "usable: yes\n".to_string(),
            Some(p) => format!("usable: no: {p}\n"),
        };
        s
    })
}
