//! `raap-pipeline`: publish a memory as a Lance dataset, list and clean its versions.
//!
//! Exit codes: 0 ok (also "nothing new to publish"), 1 failure (unreadable memory, a dataset that does not
//! match the memory, storage errors), 2 usage; `run`, `plan`, `write-shard` and `commit` add 65 (bad input)
//! and 75 (try again later): see each one's `--help`.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use raap_cli::{OutputArgs, UsageError, emit, run_main};
use raap_pipelines::dataset::{self, IndexKind, IndexPolicy, PublishOptions};
use raap_pipelines::{DatasetLocation, rt};
use std::process::ExitCode;

mod bench;
mod run_cmd;
mod scale_cmd;

#[derive(Parser)]
#[command(
    name = "raap-pipeline",
    version,
    about = "The raap memory as a Lance dataset: scheduled ingest runs, publish, versions, cleanup"
)]
struct Cli {
    #[command(flatten)]
    out: OutputArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

/// Where the dataset lives.
#[derive(Args, Clone)]
struct DatasetArgs {
    /// A local folder or an object-store URI, e.g. `s3://bucket/raap.lance` (AWS_* environment variables apply).
    #[arg(long)]
    dataset: String,
    /// S3-compatible endpoint, e.g. `http://127.0.0.1:9000` (sets aws_endpoint; http:// also allows plain HTTP).
    #[arg(long)]
    endpoint: Option<String>,
    /// Extra object-store option KEY=VALUE (repeatable), e.g. `aws_region=eu-west-1`.
    #[arg(long = "storage-option", value_name = "KEY=VALUE")]
    storage_options: Vec<String>,
}

impl DatasetArgs {
    fn location(&self) -> Result<DatasetLocation> {
        let mut loc = DatasetLocation::new(&self.dataset);
        if let Some(e) = &self.endpoint {
            loc = loc.with_endpoint(e);
        }
        for kv in &self.storage_options {
            let (k, v) =
                kv.split_once('=').ok_or_else(|| UsageError(format!("--storage-option {kv:?}: expected KEY=VALUE")))?;
            loc = loc.with_option(k, v);
        }
        Ok(loc)
    }
}

#[derive(Subcommand)]
enum Cmd {
    /// Append the memory's entries the dataset lacks (by entry_id) as one new version; builds/extends indices.
    Publish {
        #[arg(long)]
        memory: PathBuf,
        #[command(flatten)]
        dataset: DatasetArgs,
        /// Tag the new version (check it out later by name).
        #[arg(long)]
        tag: Option<String>,
        /// Recorded in the version's transaction properties (default: from the time and pid).
        #[arg(long)]
        run_id: Option<String>,
        /// Build the vector index once the dataset holds this many rows.
        #[arg(long, default_value_t = IndexPolicy::default().vector_threshold)]
        index_threshold: usize,
        #[arg(long, value_enum, default_value_t = IndexPolicy::default().kind)]
        index_kind: IndexKind,
        /// Leave indices alone.
        #[arg(long)]
        no_index: bool,
    },
    /// One scheduled ingest run from a pipeline file: the episodes the memory lacks → memory → index → dataset.
    #[command(after_help = run_cmd::EXIT_HELP)]
    Run(run_cmd::RunArgs),
    /// Scale-out, step 1: split the episodes new since the last commit into shards (DIR/plan.json).
    #[command(after_help = scale_cmd::PLAN_HELP)]
    Plan(scale_cmd::PlanArgs),
    /// Scale-out, step 2 (one per shard, on any worker): ingest one shard, write its uncommitted files and receipt.
    #[command(after_help = scale_cmd::SHARD_HELP)]
    WriteShard(scale_cmd::ShardArgs),
    /// Scale-out, step 3 (once): check every receipt, merge the memory, commit all shards as one Lance version.
    #[command(after_help = scale_cmd::COMMIT_HELP)]
    Commit(scale_cmd::CommitArgs),
    /// Every version with what it added (run id, rows, source manifest, index work, tags).
    Versions {
        #[command(flatten)]
        dataset: DatasetArgs,
    },
    /// Publish rate, vector-index build and filtered-search latency/recall: pylance beside raap-index.
    Bench(bench::BenchArgs),
    /// Remove versions older than N days (tagged ones stay) and files no version references.
    Cleanup {
        #[command(flatten)]
        dataset: DatasetArgs,
        #[arg(long)]
        older_than_days: f64,
    },
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            Cmd::Publish { memory, dataset, tag, run_id, index_threshold, index_kind, no_index } => {
                let loc = dataset.location()?;
                let opts = PublishOptions {
                    run_id,
                    tag,
                    index: IndexPolicy { vector_threshold: index_threshold, kind: index_kind },
                    no_index,
                    ..Default::default()
                };
                let report = dataset::publish(&memory, &loc, &opts)?;
                emit(cli.out, &report, |r| {
                    let mut s = match r.version {
                        Some(v) => format!(
                            "published {} new rows of {} ({} already there) as version {v} of {}\n",
                            r.rows_added, r.memory_rows, r.already_published, r.dataset
                        ),
                        None => format!(
                            "nothing new: all {} rows of the memory are already in {} (no new version)\n",
                            r.memory_rows, r.dataset
                        ),
                    };
                    if r.tasks_added > 0 {
                        s += &format!("{} new tasks in {}\n", r.tasks_added, r.tasks_dataset);
                    }
                    for a in &r.index.actions {
                        s += &format!("index: {a}\n");
                    }
                    s += &format!("open it: {}\n", loc.pylance_command());
                    s
                })
            }
            Cmd::Versions { dataset } => {
                let loc = dataset.location()?;
                let list = rt::block_on(async {
                    let ds = dataset::open(&loc, None).await?;
                    dataset::versions(&ds).await
                })?;
                emit(cli.out, &list, |l| {
                    let mut s = String::new();
                    for v in l {
                        s += &v.summary();
                        s.push('\n');
                    }
                    s
                })
            }
            Cmd::Run(args) => run_cmd::command(args),
            Cmd::Plan(args) => scale_cmd::plan(args),
            Cmd::WriteShard(args) => scale_cmd::write_shard(args),
            Cmd::Commit(args) => scale_cmd::commit(args),
            Cmd::Bench(args) => {
                let report = bench::command(args)?;
                emit(cli.out, &report, bench::render)
            }
            Cmd::Cleanup { dataset, older_than_days } => {
                let loc = dataset.location()?;
                if older_than_days.is_nan() || older_than_days < 0.0 {
                    return Err(UsageError(format!("--older-than-days {older_than_days}: expected >= 0")).into());
                }
                let older = std::time::Duration::from_secs_f64(older_than_days * 86_400.0);
                let report = rt::block_on(async {
                    let ds = dataset::open(&loc, None).await?;
                    dataset::cleanup(&ds, older).await
                })?;
                emit(cli.out, &report, |r| {
                    format!(
                        "removed {} old versions, {} data files, {} bytes\n",
                        r.old_versions_removed, r.data_files_removed, r.bytes_removed
                    )
                })
            }
        }
    })
}
