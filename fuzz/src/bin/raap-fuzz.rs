//! `raap-fuzz`: runs the fuzz targets for a bounded time, lists them, or writes their seed corpora.
//!
//! Exit codes: 0 no finding; 1 a finding (a panic or a stale seed) or an error; 2 bad usage. A hang or an
//! allocation past the cap aborts the process (SIGABRT, naming the target and input number).

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use raap_cli::{ExitWith, OutputArgs};
use raap_fuzz::{Budget, DriveOptions, Report};

#[derive(Parser)]
#[command(name = "raap-fuzz", about = "Fuzz raap's readers with mutated real-layout files (bounded, seeded)")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Runs targets: the named ones, or every one with --all.
    Run {
        targets: Vec<String>,
        #[arg(long)]
        all: bool,
        /// Inputs per target (the seeds count too).
        #[arg(long, default_value_t = 2000)]
        iterations: u64,
        /// Seconds per target (whichever limit comes first).
        #[arg(long, default_value_t = 60.0)]
        seconds: f64,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Seed corpora and templates (default: the checked-in fuzz/corpus).
        #[arg(long)]
        corpus: Option<PathBuf>,
        /// Where each finding's input is written (and `<target>.current`, the input running now).
        #[arg(long, default_value = "target/fuzz-findings")]
        findings: PathBuf,
        /// One input running longer than this aborts the run as a hang (s).
        #[arg(long, default_value_t = 20.0)]
        hang_limit_s: f64,
        /// Live Rust heap one input may take (MiB).
        #[arg(long, default_value_t = 256)]
        alloc_cap_mib: usize,
        #[command(flatten)]
        out: OutputArgs,
    },
    /// Lists the targets and what each reads.
    List {
        #[command(flatten)]
        out: OutputArgs,
    },
    /// Writes the seed corpora and templates with raap's writers (needs `make setup`'s MiniLM).
    Seeds {
        #[arg(long, default_value = "fuzz/corpus")]
        out: PathBuf,
    },
}

fn table(reports: &[Report]) -> String {
    let mut s = String::from(
        "| target | seeds | inputs | accepted | refused | panics | peak heap (MiB) | slowest (ms) | s |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        s += &format!(
            "| {} | {} | {} | {} | {} | {} | {:.1} | {:.0} | {:.1} |\n",
            r.target,
            r.seeds,
            r.inputs,
            r.accepted,
            r.refused,
            r.panics.len(),
            r.peak_alloc_bytes as f64 / (1 << 20) as f64,
            r.slowest_input_ms,
            r.seconds
        );
    }
    for r in reports {
        for f in &r.panics {
            s += &format!("\nPANIC {} input #{} ({} B): {}", r.target, f.input_number, f.input_len, f.message);
            if let Some(p) = &f.input_file {
                s += &format!(" [{}]", p.display());
            }
        }
        for st in &r.stale_seeds {
            s += &format!("\nSTALE SEED {}: {st}", r.target);
        }
    }
    s
}

fn main() -> std::process::ExitCode {
    // Damaged inputs make readers warn on nearly every input: the run's stderr keeps to errors unless asked.
    if std::env::var_os("RUST_LOG").is_none() {
        // SAFETY: the first thing main does, before any thread exists.
        unsafe { std::env::set_var("RUST_LOG", "error") };
    }
    raap_cli::run_main(|| {
        let cli = Cli::parse();
        match cli.cmd {
            Cmd::List { out } => {
                let rows: Vec<_> =
                    raap_fuzz::all().iter().map(|t| serde_json::json!({"target": t.name, "reads": t.reads})).collect();
                let text: String = raap_fuzz::all().iter().map(|t| format!("{:<22} {}\n", t.name, t.reads)).collect();
                raap_cli::emit(out, &rows, |_| text)?;
            }
            Cmd::Seeds { out } => {
                raap_fuzz::seeds::write_all(&out)?;
                eprintln!("seed corpora and templates written to {}", out.display());
            }
            Cmd::Run {
                targets,
                all,
                iterations,
                seconds,
                seed,
                corpus,
                findings,
                hang_limit_s,
                alloc_cap_mib,
                out,
            } => {
                let chosen = if all {
                    raap_fuzz::all()
                } else {
                    anyhow::ensure!(!targets.is_empty(), "name targets, or --all (raap-fuzz list)");
                    targets.iter().map(|t| raap_fuzz::find(t)).collect::<anyhow::Result<_>>()?
                };
                let opts = DriveOptions {
                    budget: Budget { iterations, seconds },
                    seed,
                    corpus: corpus.unwrap_or_else(raap_fuzz::targets::default_corpus),
                    findings_dir: Some(findings),
                    hang_limit: Duration::from_secs_f64(hang_limit_s),
                    alloc_cap: alloc_cap_mib << 20,
                    keep_current: true,
                };
                let mut reports = Vec::new();
                for t in &chosen {
                    let bar = raap_cli::bar(iterations, t.name);
                    let r = raap_fuzz::drive(t, &opts, &|n| bar.set_position(n)).with_context(|| t.name)?;
                    bar.finish_and_clear();
                    // As each target ends, so a later abort leaves the earlier figures.
                    eprintln!("{}", table(std::slice::from_ref(&r)).lines().nth(2).unwrap_or_default());
                    reports.push(r);
                }
                raap_cli::emit(out, &reports, |r| table(r))?;
                let bad = reports.iter().filter(|r| !r.panics.is_empty() || !r.stale_seeds.is_empty()).count();
                if bad > 0 {
                    return Err(ExitWith {
                        code: raap_cli::EXIT_FAILURE,
                        message: format!("{bad} target(s) with findings"),
                    }
                    .into());
                }
            }
        }
        Ok(())
    })
}
