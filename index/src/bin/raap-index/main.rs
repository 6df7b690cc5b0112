//! `raap-index`: build, inspect and query the task-filtered retrieval index of a memory; benchmark it.
//!
//! Exit codes: 0 ok, 1 failure (missing/stale index, no matching task, bad input), 2 usage.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_index::{BuildOptions, GraphParams, Index, MergeGroups, TaskFilterConfig, build_index, read_header};
use raap_models::{BertTextEncoder, ImageEncoder, ModelsConfig, OnnxImageEncoder};
use serde::Serialize;
use std::process::ExitCode;

mod bench;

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
    Bench(Box<bench::BenchArgs>),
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
            Cmd::Bench(args) => bench::command(*args, cli.out),
        }
    })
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
