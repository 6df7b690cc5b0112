//! `raap-pipeline plan | write-shard | commit`: the run split for a cluster (docs/pipelines.md "Scale-out").

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use clap::Args;
use raap_pipelines::PipelineError;
use raap_pipelines::run::{Outcome, PipelineFile, RunError, RunOptions};
use raap_pipelines::scale::{self, PlanOptions, ScaleError};

use crate::run_cmd::{EX_DATAERR, EX_TEMPFAIL, exit};

pub const PLAN_HELP: &str = "\
Exit codes: 0 planned (or nothing new, see --nothing-new-exit-code), 65 a bad pipeline file, 75 another run
holds the pipeline's lock, 1 failure, 2 usage. The last stdout line is a JSON summary.";
pub const SHARD_HELP: &str = "\
Exit codes: 0 the shard's receipt is written (or was already: rerunning a shard is safe; rejected episodes
are counted in it, not failures), 75 stopped by SIGTERM/SIGINT at an episode boundary (no receipt), 1 failure
(rerun it), 2 usage. The last stdout line is a JSON summary.";
pub const COMMIT_HELP: &str = "\
Exit codes: 0 committed (or already committed), 65 committed, and some episodes were rejected (the memory's
rejects.jsonl), 75 not committed: shards without a receipt (named) or another run holds the lock; rerun them
and commit again, 1 failure, 2 usage. The last stdout line is a JSON summary.";

#[derive(Args)]
pub struct PlanArgs {
    /// The pipeline file (TOML; docs/pipelines.md).
    pipeline: PathBuf,
    /// Split the new episodes into at most this many shards.
    #[arg(long)]
    shards: usize,
    /// A new folder for plan.json and the shards' folders (shared by every worker).
    #[arg(long)]
    out: PathBuf,
    /// The plan's id (also the run id its commit records); default from the time and pid.
    #[arg(long)]
    plan_id: Option<String>,
    /// Exit code when there is nothing new (Airflow's `skip_on_exit_code`, e.g. 99).
    #[arg(long, default_value_t = 0)]
    nothing_new_exit_code: u8,
}

#[derive(Args)]
pub struct ShardArgs {
    #[arg(long)]
    plan: PathBuf,
    /// The shard's number (`$SLURM_ARRAY_TASK_ID`, `$JOB_COMPLETION_INDEX`).
    #[arg(long)]
    shard: usize,
    #[arg(long, default_value_t = 16)]
    batch: usize,
    #[arg(long, default_value_t = 512)]
    part_rows: usize,
}

#[derive(Args)]
pub struct CommitArgs {
    #[arg(long)]
    plan: PathBuf,
    #[arg(long, default_value_t = 512)]
    part_rows: usize,
}

fn scale_exit(e: ScaleError) -> anyhow::Error {
    match e {
        ScaleError::Incomplete { .. } | ScaleError::Run(RunError::Locked(_)) => exit(EX_TEMPFAIL, e.to_string()),
        ScaleError::Pipeline(PipelineError::Config { .. })
        | ScaleError::Run(RunError::Pipeline(PipelineError::Config { .. })) => exit(EX_DATAERR, e.to_string()),
        e => e.into(),
    }
}

fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    Ok(stop)
}

pub fn plan(a: PlanArgs) -> Result<()> {
    let file = match PipelineFile::load(&a.pipeline) {
        Ok(f) => f,
        Err(e @ PipelineError::Config { .. }) => return Err(exit(EX_DATAERR, e.to_string())),
        Err(e) => return Err(e.into()),
    };
    let s = scale::plan(&file, &a.out, &PlanOptions { shards: a.shards, plan_id: a.plan_id }).map_err(scale_exit)?;
    eprintln!(
        "plan {}: {} new episodes in {} shards ({}) → {}",
        s.plan_id,
        s.new_episodes,
        s.shards.len(),
        s.shards.iter().map(usize::to_string).collect::<Vec<_>>().join(", "),
        s.plan.display()
    );
    println!("{}", serde_json::to_string(&s)?);
    if s.new_episodes == 0 && a.nothing_new_exit_code != 0 {
        return Err(exit(a.nothing_new_exit_code, ""));
    }
    Ok(())
}

pub fn write_shard(a: ShardArgs) -> Result<()> {
    if a.batch == 0 || a.part_rows == 0 {
        return Err(raap_cli::UsageError("--batch and --part-rows must be at least 1".into()).into());
    }
    let opts = RunOptions { run_id: None, stop: stop_flag()?, batch: a.batch, part_rows: a.part_rows };
    let s = scale::write_shard(&a.plan, a.shard, &opts).map_err(scale_exit)?;
    let what = match (s.reused, s.stopped) {
        (true, _) => "already written (receipt found)",
        (_, true) => "stopped by a signal: no receipt",
        _ => "written",
    };
    eprintln!(
        "shard {} of plan {}: {what}: {} units, {} entries, {} rejected, {} fragments, {:.1} s",
        s.shard,
        s.plan_id,
        s.units,
        s.entries,
        s.rejects.values().sum::<usize>(),
        s.fragments,
        s.seconds
    );
    println!("{}", serde_json::to_string(&s)?);
    if s.stopped {
        return Err(exit(EX_TEMPFAIL, ""));
    }
    Ok(())
}

pub fn commit(a: CommitArgs) -> Result<()> {
    let s = scale::commit(&a.plan, a.part_rows.max(1)).map_err(scale_exit)?;
    let what = match s.outcome {
        Outcome::Committed => "committed",
        Outcome::AlreadyCommitted => "already committed (no-op)",
        Outcome::NothingNew | Outcome::Stopped => "nothing new",
    };
    eprintln!(
        "plan {}: {what}: {} shards, {} new episodes, {} entries, {} rejected, memory {} rows, dataset version {}{}, {:.1} s",
        s.run_id,
        s.shards,
        s.new_episodes,
        s.entries,
        s.rejected(),
        s.memory_rows,
        s.dataset_version.map_or("-".into(), |v| v.to_string()),
        if s.shard_files_committed { " (the shards' files)" } else { "" },
        s.seconds
    );
    println!("{}", serde_json::to_string(&s)?);
    if s.rejected() > 0 && s.outcome == Outcome::Committed {
        return Err(exit(EX_DATAERR, ""));
    }
    Ok(())
}
