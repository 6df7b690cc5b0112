//! `raap-pipeline run PIPELINE.toml`: one scheduled ingest run, with the exit codes schedulers act on.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use anyhow::Result;
use clap::Args;
use raap_cli::ExitWith;
use raap_pipelines::PipelineError;
use raap_pipelines::run::{Outcome, PipelineFile, RunError, RunOptions, RunSummary, run};

pub const EXIT_HELP: &str = "\
Exit codes:
   0  committed, or nothing new (see --nothing-new-exit-code)
  65  bad input: a bad pipeline file (nothing ran), or rejected episodes / unreadable sources (the good
      episodes still landed; the rejected ones are in the memory's rejects.jsonl, sources in the summary)
  75  try again later: another run holds the pipeline's lock (its pid, host and start are printed), or
      SIGTERM/SIGINT stopped this run at an episode boundary before it committed
   1  failure (models, storage, a memory or dataset that cannot be used)
   2  usage
The last line on stdout is the run's summary as one JSON object.";

pub const EX_DATAERR: u8 = 65;
pub const EX_TEMPFAIL: u8 = 75;

#[derive(Args)]
pub struct RunArgs {
    /// The pipeline file (TOML; docs/pipelines.md).
    pipeline: PathBuf,
    /// This run's id, recorded in the memory manifest and the dataset version; a run id that already
    /// committed makes the run a no-op.
    #[arg(long)]
    run_id: Option<String>,
    /// Exit code when there is nothing new (Airflow's `skip_on_exit_code`, e.g. 99).
    #[arg(long, default_value_t = 0)]
    nothing_new_exit_code: u8,
    /// Candidates segmented and embedded together.
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Entries per memory part (each part is committed when full).
    #[arg(long, default_value_t = 512)]
    part_rows: usize,
}

pub fn exit(code: u8, message: impl Into<String>) -> anyhow::Error {
    ExitWith { code, message: message.into() }.into()
}

fn human(s: &RunSummary) -> String {
    let what = match s.outcome {
        Outcome::Committed => "committed",
        Outcome::NothingNew => "nothing new",
        Outcome::AlreadyCommitted => "already committed (no-op)",
        Outcome::Stopped => "stopped by a signal before committing",
    };
    let mut out = format!(
        "run {}: {what}: {} new episodes, {} entries, {} rejected, memory {} rows, dataset version {}, {:.1} s\n",
        s.run_id,
        s.new_episodes,
        s.entries,
        s.rejected(),
        s.memory_rows,
        s.dataset_version.map_or("-".into(), |v| v.to_string()),
        s.seconds
    );
    for src in &s.sources {
        match &src.error {
            Some(e) => out += &format!("  {} {}: not read: {e}\n", src.kind, src.path),
            None => {
                out += &format!(
                    "  {} {}: {} units, {} new, {} entries\n",
                    src.kind, src.path, src.units, src.new_units, src.entries
                )
            }
        }
    }
    if s.rejected() > 0 {
        out += &format!("  rejects: {}\n", s.rejects_file);
    }
    out
}

pub fn command(a: RunArgs) -> Result<()> {
    if a.batch == 0 || a.part_rows == 0 {
        return Err(raap_cli::UsageError("--batch and --part-rows must be at least 1".into()).into());
    }
    let file = match PipelineFile::load(&a.pipeline) {
        Ok(f) => f,
        Err(e @ PipelineError::Config { .. }) => return Err(exit(EX_DATAERR, e.to_string())),
        Err(e) => return Err(e.into()),
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(sig, stop.clone())?;
    }
    let opts = RunOptions { run_id: a.run_id, stop, batch: a.batch, part_rows: a.part_rows };
    let summary = match run(&file, &opts) {
        Ok(s) => s,
        Err(RunError::Locked(e)) => return Err(exit(EX_TEMPFAIL, e.to_string())),
        Err(e) => return Err(e.into()),
    };
    eprint!("{}", human(&summary));
    println!("{}", serde_json::to_string(&summary)?);
    match summary.outcome {
        Outcome::Stopped => Err(exit(EX_TEMPFAIL, "")),
        _ if summary.rejected() > 0 => Err(exit(EX_DATAERR, "")),
        Outcome::NothingNew | Outcome::AlreadyCommitted if a.nothing_new_exit_code != 0 => {
            Err(exit(a.nothing_new_exit_code, ""))
        }
        _ => Ok(()),
    }
}
