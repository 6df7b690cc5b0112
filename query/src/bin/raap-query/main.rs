//! `raap-query`: an image and a task in, an affordance out.
//!
//! Exit codes: 0 ok; 1 failure (unreadable file, empty memory, model ids that disagree, no similar task in
//! memory — the message names the tasks that exist); 2 usage.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_query::{
    Answer, ContactMode, Engine, EngineOptions, QueryFiles, QuerySegmenter, RequestError, picture, serve,
};

mod bench;
mod eval;

#[derive(Parser)]
#[command(name = "raap-query", version, about = "Predict where to act and how to move for an image and a task")]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    cmd: Option<Cmd>,
    #[command(flatten)]
    engine: EngineArgs,
    #[command(flatten)]
    query: QueryArgs,
    #[command(flatten)]
    out: OutputArgs,
}

#[derive(Args, Clone)]
struct EngineArgs {
    /// Memory folder (made by raap-ingest, indexed by raap-index build).
    #[arg(long)]
    memory: Option<PathBuf>,
    /// Predictor checkpoint folder (made by raap-train) for every task; default: the memory's registry
    /// (`<memory>/checkpoints.json`) picks each task's model, `<memory>/checkpoint` serves the others.
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// Models config (TOML); default: the offline models.
    #[arg(long)]
    models: Option<PathBuf>,
    /// Segmenter for queries without --mask/--box.
    #[arg(long, value_enum, default_value = "saliency")]
    segmenter: QuerySegmenter,
    /// Task merge groups (TOML, see docs/index.md); default: the shipped groups.
    #[arg(long)]
    task_groups: Option<PathBuf>,
    /// Task-text similarity threshold; default: the index's.
    #[arg(long)]
    task_threshold: Option<f32>,
    /// Contact transfer on crops encoded at this square size (px, multiple of 14; 448 → a 32×32 token grid):
    /// finer correspondence, one more backbone pass per query at that size.
    #[arg(long)]
    dense_size: Option<u32>,
}

#[derive(Args, Clone)]
struct QueryArgs {
    /// The RGB image (PNG or JPEG).
    #[arg(long)]
    image: Option<PathBuf>,
    /// The task, e.g. "open the drawer".
    #[arg(long)]
    task: Option<String>,
    /// References for the direction model (0 = the K=0 model).
    #[arg(short, long, default_value_t = 3)]
    k: usize,
    /// Object mask (frame-sized, non-zero = object).
    #[arg(long, conflicts_with = "bbox")]
    mask: Option<PathBuf>,
    /// Object box x0,y0,x1,y1 in frame pixels.
    #[arg(long = "box")]
    bbox: Option<String>,
    /// Write the overlay picture here (PNG).
    #[arg(long)]
    viz: Option<PathBuf>,
    /// Depth of the image (16-bit PNG, millimetres): the answer is also lifted to 3D (metres).
    #[arg(long, requires = "intrinsics")]
    depth: Option<PathBuf>,
    /// Camera intrinsics (JSON: fx, fy, cx, cy, width, height in px).
    #[arg(long, requires = "depth")]
    intrinsics: Option<PathBuf>,
    /// The camera's pose (JSON, row-major 4×4 world_from_camera, m): the 3D answer also in the world frame.
    #[arg(long, requires = "depth")]
    world_from_camera: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Cmd {
    /// Keep the engine loaded and answer JSON-line requests on a Unix socket.
    Serve {
        #[command(flatten)]
        engine: EngineArgs,
        #[arg(long)]
        socket: PathBuf,
        /// A client silent this long mid-request (or idle between requests) is disconnected (s).
        #[arg(long, default_value_t = 30.0)]
        read_timeout_s: f64,
        /// Longest request line accepted (bytes).
        #[arg(long, default_value_t = 1 << 20)]
        max_request_bytes: usize,
        /// Clients connected at once; one more is told the server is busy.
        #[arg(long, default_value_t = 64)]
        max_clients: usize,
    },
    /// Send one query to a serving engine.
    Ask {
        #[arg(long)]
        socket: PathBuf,
        #[command(flatten)]
        query: QueryArgs,
    },
    /// End-to-end latency: cold start and warm p50/p99 per stage over repeated queries.
    Bench {
        #[command(flatten)]
        engine: EngineArgs,
        #[command(flatten)]
        query: QueryArgs,
        #[arg(long, default_value_t = 20)]
        runs: usize,
    },
    /// Encode every memory entry's full-grid tokens for contact transfer now (queries otherwise do it the
    /// first time an entry is their top reference); prints how many were encoded.
    Cache {
        #[command(flatten)]
        engine: EngineArgs,
    },
    /// Score the engine on ground-truth scenes (raap-sim's gt layout): contact error, direction error,
    /// same-category precision@K, per task; writes eval.json and eval.md with --out.
    Eval {
        #[command(flatten)]
        engine: EngineArgs,
        /// A scene folder (gt.json), a benchmark folder (gt/<episode>/) or a folder of scenes; repeatable.
        #[arg(long, required = true)]
        scenes: Vec<PathBuf>,
        /// Contact rules to compare, each asked of every scene.
        #[arg(long, value_enum, value_delimiter = ',', default_value = "top1,vote")]
        contact: Vec<ContactMode>,
        #[arg(short, long, default_value_t = 3)]
        k: usize,
        #[arg(long, value_enum, default_value = "segment")]
        region: eval::EvalRegion,
        /// The first N scenes only.
        #[arg(long)]
        limit: Option<usize>,
        /// Also measure same-category precision@K of exact task-filtered retrieval under these global
        /// embeddings (each memory crop encoded once more).
        #[arg(long, value_enum, value_delimiter = ',')]
        retrieval: Vec<raap_query::eval::pooling::Pooling>,
        #[arg(long)]
        out: Option<PathBuf>,
    },
}

impl EngineArgs {
    fn options(&self) -> Result<EngineOptions> {
        let memory = self.memory.clone().ok_or_else(|| UsageError("--memory DIR is required".into()))?;
        Ok(EngineOptions {
            checkpoint: self.checkpoint.clone().unwrap_or_else(|| memory.join("checkpoint")),
            use_registry: self.checkpoint.is_none(),
            memory,
            models: self.models.clone(),
            segmenter: self.segmenter,
            task_groups: self.task_groups.clone(),
            task_threshold: self.task_threshold,
            dense_size_px: self.dense_size,
        })
    }
}

impl QueryArgs {
    fn files(&self) -> Result<QueryFiles> {
        Ok(QueryFiles {
            image: self.image.clone().ok_or_else(|| UsageError("--image IMG is required".into()))?,
            task: self.task.clone().ok_or_else(|| UsageError("--task TEXT is required".into()))?,
            k: self.k,
            mask: self.mask.clone(),
            bbox: self.bbox.clone(),
            viz: self.viz.clone(),
            depth: self.depth.clone(),
            intrinsics: self.intrinsics.clone(),
            world_from_camera: self.world_from_camera.clone(),
        })
    }
}

/// A malformed --box or -k is a usage error (exit 2); unreadable files stay failures (exit 1).
fn as_usage(e: RequestError) -> anyhow::Error {
    match e {
        RequestError::Box { .. } | RequestError::K(..) | RequestError::EmptyTask | RequestError::DepthArgs => {
            UsageError(e.to_string()).into()
        }
        other => other.into(),
    }
}

pub fn render(a: &Answer) -> String {
    let mut s = format!(
        "task {:?}\ncontact  ({:.1}, {:.1}) px   (match cosine {:.2})\ndirection ({:+.3}, {:+.3})  {:.1}°  (model {})\nreferences:\n",
        a.task,
        a.contact_px[0],
        a.contact_px[1],
        a.contact_score,
        a.direction[0],
        a.direction[1],
        a.angle_deg,
        a.checkpoint
    );
    for r in &a.references {
        s += &format!(
            "  {}  {:<24} sim {:.3}  gate {:.3}  weight {:.3}\n",
            r.entry_id, r.task, r.similarity, r.gate, r.weight
        );
    }
    if let Some(l) = &a.lifted {
        let v = |p: [f64; 3]| format!("({:+.3}, {:+.3}, {:+.3})", p[0], p[1], p[2]);
        s += &format!(
            "3D ({:?}): contact {} m, direction {} (camera frame)\n",
            l.source,
            v(l.contact_camera_m),
            v(l.direction_camera)
        );
        if let (Some(c), Some(d)) = (l.contact_world_m, l.direction_world) {
            s += &format!("           contact {} m, direction {} (world frame)\n", v(c), v(d));
        }
    }
    if let Some(e) = &a.lift_error {
        s += &format!("3D: not lifted: {e}\n");
    }
    s += "time (ms):";
    for (k, v) in &a.timings_ms {
        s += &format!(" {k} {v:.0}");
    }
    s
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            None => {
                let files = cli.query.files()?;
                // Inputs are checked before the (slow) engine start; the engine checks k against the model.
                let q = files.load(usize::MAX).map_err(as_usage)?;
                let engine = Engine::open(&cli.engine.options()?)?;
                let (answer, _) = engine.query(&q)?;
                if let Some(path) = &files.viz {
                    picture(&engine, &q.image, &answer)?
                        .save(path)
                        .with_context(|| format!("writing {}", path.display()))?;
                }
                emit(cli.out, &answer, render)
            }
            Some(Cmd::Serve { engine, socket, read_timeout_s, max_request_bytes, max_clients }) => {
                anyhow::ensure!(read_timeout_s > 0.0, UsageError("--read-timeout-s must be positive".into()));
                let limits = serve::Limits {
                    max_request_bytes,
                    read_timeout: std::time::Duration::from_secs_f64(read_timeout_s),
                    max_clients,
                };
                let engine = Engine::open(&engine.options()?)?;
                serve::serve(&engine, &socket, None, &limits)
                    .with_context(|| format!("serving on {}", socket.display()))
            }
            Some(Cmd::Ask { socket, query }) => {
                let reply = serve::ask(&socket, &query.files()?)
                    .with_context(|| format!("asking the engine on {}", socket.display()))?;
                if reply["ok"] != true {
                    anyhow::bail!("{}", reply["error"].as_str().unwrap_or("unknown error"));
                }
                let answer = &reply["answer"];
                emit(cli.out, answer, |a| serde_json::to_string_pretty(a).unwrap_or_default())
            }
            Some(Cmd::Bench { engine, query, runs }) => {
                anyhow::ensure!(runs > 0, UsageError("--runs must be at least 1".into()));
                let report = bench::run(&engine.options()?, &query.files()?, runs)?;
                emit(cli.out, &report, bench::render)
            }
            Some(Cmd::Cache { engine }) => {
                let engine = Engine::open(&engine.options()?)?;
                let bar = raap_cli::bar(engine.entries().len() as u64, "dense tokens");
                let encoded = engine.fill_dense_cache(|n| bar.inc(n as u64))?;
                bar.finish_and_clear();
                let report = serde_json::json!({ "entries": engine.entries().len(), "encoded": encoded });
                emit(cli.out, &report, |r| format!("{} entries, {} encoded", r["entries"], r["encoded"]))
            }
            Some(Cmd::Eval { engine, scenes, contact, k, region, limit, retrieval, out }) => {
                anyhow::ensure!(!contact.is_empty(), UsageError("--contact needs at least one rule".into()));
                let report = eval::run(&engine.options()?, &scenes, &contact, k, region, limit, &retrieval)?;
                if let Some(dir) = &out {
                    eval::write(&report, dir)?;
                }
                emit(cli.out, &report, |r| r.markdown.clone())
            }
        }
    })
}
