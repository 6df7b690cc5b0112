//! `raap-sim`: generate the simulation benchmark, draw a contact sheet, time episodes.

use anyhow::Context;
use clap::{Parser, Subcommand};
use raap_cli::{OutputArgs, UsageError, bar, emit, run_main};
use raap_sim::generate::{GenerateConfig, Layout, generate, sheet_tile};
use raap_sim::{GroundTruth, RobotFiles, Task, run_episode};
use serde::Serialize;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

#[derive(Parser)]
#[command(
    name = "raap-sim",
    version,
    about = "Procedural MuJoCo benchmark (UR5e + 2F-85) with ground-truth affordances"
)]
struct Cli {
    #[command(flatten)]
    output: OutputArgs,
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Record demonstrations and write them in the chosen layouts.
    Generate {
        /// Comma-separated task ids, or `all`.
        #[arg(long, default_value = "all")]
        tasks: String,
        /// Episodes per task.
        #[arg(long, default_value_t = 10)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
        /// Comma-separated: gt, droid-rlds, droid-raw, hoi4d.
        #[arg(long, default_value = "gt")]
        layout: String,
        /// Also write OUT/sheet.png.
        #[arg(long)]
        sheet: bool,
        /// Distractor objects on the table per scene (visual only; their own random draws, so the scenes are
        /// otherwise those of --distractors 0).
        #[arg(long, default_value_t = 0)]
        distractors: usize,
    },
    /// A contact sheet PNG: first frames with the ground-truth contact, direction and recorded gripper path.
    Sheet {
        #[arg(long, default_value = "all")]
        tasks: String,
        /// Episodes per task.
        #[arg(long, default_value_t = 2)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
        #[arg(long)]
        out: PathBuf,
    },
    /// Print the compiled scene's MJCF of (task, seed) to stdout, e.g. to open it in MuJoCo's viewer.
    Mjcf {
        #[arg(long)]
        task: Task,
        #[arg(long)]
        seed: u64,
        /// With robot–object contacts on (the executor's physical grasping), as `raap-exec` compiles it.
        #[arg(long)]
        robot_contacts: bool,
    },
    /// List the tasks: one id per line (with --instructions: id, a tab, the instruction, a tab, the category).
    Tasks {
        #[arg(long)]
        instructions: bool,
    },
    /// Time whole episodes (scene build, IK, physics, 15 Hz RGB-D rendering) per task.
    Bench {
        #[arg(long, default_value = "all")]
        tasks: String,
        #[arg(long, default_value_t = 3)]
        episodes: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
}

fn tasks(s: &str) -> anyhow::Result<Vec<Task>> {
    Task::parse_list(s).map_err(|e| UsageError(e.to_string()).into())
}

#[derive(Serialize)]
struct BenchRow {
    task: String,
    episodes: usize,
    frames_per_episode: f64,
    seconds_per_episode: f64,
    failures: usize,
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        if let Cmd::Tasks { instructions } = cli.cmd {
            let rows: Vec<serde_json::Value> = Task::ALL
                .iter()
                .map(|t| serde_json::json!({"id": t.id(), "instruction": t.instruction(), "category": t.category()}))
                .collect();
            return emit(cli.output, &rows, |_| {
                let line = |t: &Task| {
                    if instructions {
                        format!("{}\t{}\t{}", t.id(), t.instruction(), t.category())
                    } else {
                        t.id().into()
                    }
                };
                Task::ALL.iter().map(line).collect::<Vec<_>>().join("\n")
            });
        }
        let robot = RobotFiles::locate().context("robot models (run `make setup`, or set RAAP_SIM_ROBOTS)")?;
        match cli.cmd {
            Cmd::Generate { tasks: t, episodes, seed, out, layout, sheet, distractors } => {
                let layouts = layout
                    .split(',')
                    .map(|l| l.parse::<Layout>())
                    .collect::<Result<Vec<_>, _>>()
                    .map_err(|e| UsageError(e.to_string()))?;
                let cfg = GenerateConfig { tasks: tasks(&t)?, episodes, seed, out, layouts, sheet, distractors };
                let pb = bar((cfg.tasks.len() * cfg.episodes) as u64, "episodes");
                let report = generate(&cfg, &robot, |task| {
                    pb.set_message(task.to_string());
                    pb.inc(1);
                })?;
                pb.finish_and_clear();
                emit(cli.output, &report, |r| {
                    format!(
                        "{} episodes ({} skipped) in {:.1} s ({:.2} s/episode) -> {}\n",
                        r.episodes.len(),
                        r.failures.len(),
                        r.seconds_total,
                        r.seconds_per_episode,
                        r.out.display()
                    )
                })
            }
            Cmd::Sheet { tasks: t, episodes, seed, out } => {
                let tasks = tasks(&t)?;
                let pb = bar((tasks.len() * episodes) as u64, "episodes");
                let mut renderer = None;
                let mut tiles = Vec::new();
                for task in &tasks {
                    for s in seed..seed + episodes as u64 {
                        match run_episode(*task, s, &robot, &mut renderer) {
                            Ok(ep) => tiles.push(sheet_tile(&ep, &GroundTruth::from_episode(&ep))),
                            Err(e) => tracing::warn!(task = task.id(), seed = s, "episode skipped: {e}"),
                        }
                        pb.inc(1);
                    }
                }
                pb.finish_and_clear();
                let img = raap_sim::sheet::contact_sheet(&tiles, 4);
                img.save(&out).with_context(|| format!("writing {}", out.display()))?;
                emit(cli.output, &serde_json::json!({"out": out, "tiles": tiles.len()}), |_| {
                    format!("{} tiles -> {}\n", tiles.len(), out.display())
                })
            }
            Cmd::Mjcf { task, seed, robot_contacts } => {
                let mut spec = raap_sim::SceneSpec::generate(task, seed);
                spec.robot_contacts = robot_contacts;
                print!("{}", spec.mjcf(&robot)?);
                Ok(())
            }
            Cmd::Tasks { .. } => unreachable!("answered before the robot files are located"),
            Cmd::Bench { tasks: t, episodes, seed } => {
                let mut renderer = None;
                let mut rows = Vec::new();
                for task in tasks(&t)? {
                    let (mut secs, mut frames, mut ok, mut failed) = (0.0, 0usize, 0usize, 0usize);
                    for s in seed..seed + episodes as u64 {
                        let t0 = Instant::now();
                        match run_episode(task, s, &robot, &mut renderer) {
                            Ok(ep) => {
                                secs += t0.elapsed().as_secs_f64();
                                frames += ep.frames.len();
                                ok += 1;
                            }
                            Err(_) => failed += 1,
                        }
                    }
                    let n = ok.max(1) as f64;
                    rows.push(BenchRow {
                        task: task.id().into(),
                        episodes: ok,
                        frames_per_episode: frames as f64 / n,
                        seconds_per_episode: secs / n,
                        failures: failed,
                    });
                }
                emit(cli.output, &rows, |rows| {
                    let mut s = String::from(
                        "| task | episodes | frames/episode | s/episode | skipped |\n|---|---|---|---|---|\n",
                    );
                    for r in rows {
                        s += &format!(
                            "| {} | {} | {:.0} | {:.2} | {} |\n",
                            r.task, r.episodes, r.frames_per_episode, r.seconds_per_episode, r.failures
                        );
                    }
                    s
                })
            }
        }
    })
}
