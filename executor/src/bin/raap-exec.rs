//! `raap-exec`: run RAAP affordances on the simulated UR5e — one trial with frames, or success-rate tables.

use anyhow::{Context, bail};
use clap::{Parser, Subcommand, ValueEnum};
use raap_cli::{OutputArgs, UsageError, bar, emit, run_main};
use raap_executor::eval::SuccessTable;
use raap_executor::trial::TrialScene;
use raap_executor::trial_log::TrialLog;
use raap_executor::viz::{annotate, trial_picture};
use raap_executor::{Affordance2d, Recorder, TrialOptions, TrialReport, ground_truth, run_trial, setup};
use raap_query::{DirectionMethod, Engine, EngineOptions, Query, QuerySegmenter, Region};
use raap_sim::robot::Arm;
use raap_sim::{Renderer, RobotFiles, Task};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Parser)]
#[command(name = "raap-exec", version, about = "Lift, grasp and execute affordances in MuJoCo; success rates")]
struct Cli {
    #[command(flatten)]
    output: OutputArgs,
    /// The robot: `ur5e` (UR5e + Robotiq 2F-85) or `fr3` (Franka FR3 + Franka Hand).
    #[arg(long, global = true, default_value = "ur5e")]
    arm: Arm,
    #[command(subcommand)]
    cmd: Cmd,
}

/// Where a trial's 2D affordance comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Method {
    /// The query engine: retrieval, contact transfer, the alignment model over K references.
    Raap,
    /// The query engine's RAM-style baseline (top-1 trajectory transfer).
    Ram,
    /// The benchmark's ground truth (the upper bound).
    Gt,
}

impl Method {
    fn label(self) -> &'static str {
        match self {
            Method::Raap => "RAAP",
            Method::Ram => "RAM (single-reference transfer)",
            Method::Gt => "ground-truth affordance",
        }
    }
}

#[derive(clap::Args, Clone)]
struct EngineArgs {
    /// Affordance memory folder (with its index and checkpoint); needed for raap and ram.
    #[arg(long)]
    memory: Option<PathBuf>,
    /// Predictor checkpoint folder for every task (default: the memory's registry, `<memory>/checkpoints.json`,
    /// picks each task's model; `<memory>/checkpoint` serves the tasks it does not cover).
    #[arg(long)]
    checkpoint: Option<PathBuf>,
    /// A task's own checkpoint, `TASK=DIR` (repeatable; RAAP trains one model per task): e.g.
    /// `--checkpoint-for pickup_mug=MEM/ckpt_pickup`. Other tasks use --checkpoint.
    #[arg(long, value_parser = parse_task_checkpoint)]
    checkpoint_for: Vec<(Task, PathBuf)>,
    /// References for the direction model.
    #[arg(short, long, default_value_t = 3)]
    k: usize,
}

#[derive(Subcommand)]
enum Cmd {
    /// One trial: render, get the affordance, lift, grasp, execute; writes frames, a picture and the outcome.
    Sim {
        #[arg(long)]
        task: Task,
        #[arg(long)]
        seed: u64,
        #[arg(long, value_enum, default_value = "raap")]
        method: Method,
        #[command(flatten)]
        engine: EngineArgs,
        /// Output folder: outcome.json, trial.png, frames/frame_NNNN.png.
        #[arg(long)]
        out: PathBuf,
        /// Reverse the 2D direction (a check that failure is detected).
        #[arg(long)]
        reverse: bool,
        /// Hold the part this long (s) after the motion, before releasing: e.g. 10 s to measure the grasp's
        /// stability (penetration, drift, the part's kinetic energy in outcome.json).
        #[arg(long)]
        hold_s: Option<f64>,
    },
    /// Trials per task over a split's test episodes (or fresh seeds), for each method; the success-rate table.
    Eval {
        /// `splits.json` written by `raap-sim generate` (its test episodes are the trials).
        #[arg(long, conflicts_with = "seed_start", required_unless_present = "seed_start")]
        split: Option<PathBuf>,
        /// Instead of a split: seeds seed_start.. for each of --tasks (every seed is a new procedural object,
        /// unseen if the memory was built from other seeds).
        #[arg(long, requires = "tasks")]
        seed_start: Option<u64>,
        /// Which split: unseen_object, or a cross-category name (e.g. microwave_to_cabinet).
        #[arg(long, default_value = "unseen_object")]
        split_name: String,
        /// Comma-separated task ids (default: every task of the split).
        #[arg(long)]
        tasks: Option<String>,
        /// Trials per task (the first N test episodes).
        #[arg(long, default_value_t = 5)]
        trials: usize,
        /// Comma-separated methods.
        #[arg(long, value_delimiter = ',', default_value = "raap,ram,gt")]
        methods: Vec<Method>,
        #[command(flatten)]
        engine: EngineArgs,
        /// Output folder: results.json, table.md, one picture per trial and `failures/<method>_<reason>.png`
        /// (the first trial of each failure reason).
        #[arg(long)]
        out: PathBuf,
        /// Frames recorded per simulated second for the trial pictures (rendering costs ~0.1 s a frame).
        #[arg(long, default_value_t = 2.0)]
        fps: f64,
    },
}

fn parse_task_checkpoint(s: &str) -> Result<(Task, PathBuf), String> {
    let (t, dir) = s.split_once('=').ok_or_else(|| format!("{s:?}: expected TASK=DIR"))?;
    Ok((t.parse().map_err(|e: raap_sim::SimError| e.to_string())?, PathBuf::from(dir)))
}

/// Query engines, one per checkpoint, opened when first needed.
struct Engines {
    args: EngineArgs,
    open: std::collections::BTreeMap<PathBuf, Engine>,
}

impl Engines {
    /// The checkpoint named for `task` (`--checkpoint-for`, else `--checkpoint`), and whether it was named:
    /// an unnamed one is `<memory>/checkpoint` with the memory's registry choosing per task.
    fn checkpoint(&self, task: Task) -> anyhow::Result<(PathBuf, bool)> {
        let Some(memory) = &self.args.memory else {
            return Err(UsageError("--memory is needed for the raap and ram methods".into()).into());
        };
        let named = self
            .args
            .checkpoint_for
            .iter()
            .find(|(t, _)| *t == task)
            .map(|(_, d)| d.clone())
            .or_else(|| self.args.checkpoint.clone());
        Ok(match named {
            Some(d) => (d, true),
            None => (memory.join("checkpoint"), false),
        })
    }

    fn get(&mut self, task: Task) -> anyhow::Result<&Engine> {
        let (ckpt, named) = self.checkpoint(task)?;
        if !self.open.contains_key(&ckpt) {
            let engine = open_engine(&self.args, &ckpt, !named)?;
            self.open.insert(ckpt.clone(), engine);
        }
        Ok(&self.open[&ckpt])
    }
}

fn open_engine(args: &EngineArgs, checkpoint: &Path, use_registry: bool) -> anyhow::Result<Engine> {
    let Some(memory) = &args.memory else {
        return Err(UsageError("--memory is needed for the raap and ram methods".into()).into());
    };
    let checkpoint = checkpoint.to_path_buf();
    let opts = EngineOptions {
        memory: memory.clone(),
        checkpoint,
        use_registry,
        models: None,
        segmenter: QuerySegmenter::Saliency,
        task_groups: None,
        task_threshold: None,
        dense_size_px: None,
    };
    Engine::open(&opts)
        .with_context(|| format!("opening the query engine on {} with {}", memory.display(), opts.checkpoint.display()))
}

/// The 2D affordance of `method` for the scene.
fn affordance(scene: &TrialScene, method: Method, engine: Option<&Engine>, k: usize) -> anyhow::Result<Affordance2d> {
    if method == Method::Gt {
        return Ok(ground_truth(scene)?);
    }
    let engine = engine.context("no engine")?;
    let q = Query {
        image: scene.frame.rgb.clone(),
        task: scene.sim.spec.task.instruction().into(),
        k,
        region: Region::Mask(scene.mask.clone()),
        // The trial lifts the 2D answer itself, with the scene's depth.
        depth: None,
    };
    let dm = if method == Method::Ram { DirectionMethod::Ram } else { DirectionMethod::Raap };
    let (a, _) = engine.query_with(&q, dm)?;
    Ok(Affordance2d {
        contact_px: [f64::from(a.contact_px[0]), f64::from(a.contact_px[1])],
        direction_px: [f64::from(a.direction[0]), f64::from(a.direction[1])],
    })
}

/// Runs one trial with its episode log (`DIR/episode.mcap`, the daemon's MCAP), then writes the pictures and
/// `outcome.json` (last).
fn logged_trial(
    dir: &Path,
    scene: &mut TrialScene,
    label: &str,
    aff: Affordance2d,
    opts: &TrialOptions,
    renderer: Option<&mut Renderer>,
    frames: bool,
) -> anyhow::Result<TrialReport> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut log = TrialLog::create(&dir.join("episode.mcap"), scene, label)?;
    let mut rec = Recorder::new(renderer);
    rec.monitor = Some(&mut log);
    let report = run_trial(scene, label, aff, opts, &mut rec)?;
    rec.monitor = None;
    write_outputs(dir, scene, &report, &rec, frames)?;
    drop(rec);
    log.finish(scene.sim.data.time(), &report)?;
    Ok(report)
}

fn write_outputs(
    dir: &Path,
    scene: &TrialScene,
    report: &TrialReport,
    rec: &Recorder,
    frames: bool,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let annotated = annotate(&scene.frame.rgb, &scene.camera, report);
    let pic = dir.join("trial.png");
    trial_picture(&annotated, &rec.frames, 8).save(&pic).with_context(|| format!("writing {}", pic.display()))?;
    if frames {
        let fdir = dir.join("frames");
        std::fs::create_dir_all(&fdir)?;
        for (i, f) in rec.frames.iter().enumerate() {
            let p = fdir.join(format!("frame_{i:04}.png"));
            f.rgb.save(&p).with_context(|| format!("writing {}", p.display()))?;
        }
    }
    // Written last: a folder with outcome.json is complete.
    let tmp = dir.join(".outcome.json.tmp");
    std::fs::write(&tmp, serde_json::to_vec_pretty(report)?)?;
    std::fs::rename(&tmp, dir.join("outcome.json"))?;
    Ok(())
}

fn summary(r: &TrialReport) -> String {
    let o = &r.outcome;
    format!(
        "{} seed {} [{}]: {} ({}) — moved {:.3} {} (needs {:.3}), grasped {}, held {}, {} grasps sampled\n",
        r.task,
        r.seed,
        r.method,
        if o.success { "SUCCESS" } else { "FAIL" },
        o.reason,
        o.object_motion,
        o.unit,
        o.threshold,
        o.grasped,
        o.held_at_end,
        r.grasps_sampled
    )
}

/// `(task, seed)` of an episode id `<task>_<seed:06>`.
fn parse_episode(id: &str) -> anyhow::Result<(Task, u64)> {
    let (task, seed) = id.rsplit_once('_').with_context(|| format!("episode id {id:?}: expected <task>_<seed>"))?;
    Ok((task.parse()?, seed.parse().with_context(|| format!("episode id {id:?}: seed is not a number"))?))
}

fn test_episodes(split: &Path, name: &str) -> anyhow::Result<Vec<(Task, u64)>> {
    let text = std::fs::read_to_string(split).with_context(|| format!("reading {}", split.display()))?;
    let s: raap_sim::splits::Splits =
        serde_json::from_str(&text).with_context(|| format!("{}: not a raap-sim splits.json", split.display()))?;
    let ids: Vec<String> = if name == "unseen_object" {
        s.unseen_object.values().flat_map(|tt| tt.test.clone()).collect()
    } else {
        let c = s.cross_category.iter().find(|c| c.name == name).ok_or_else(|| {
            let names: Vec<_> = s.cross_category.iter().map(|c| c.name.as_str()).collect();
            UsageError(format!(
                "--split-name {name}: not in {} (has unseen_object, {})",
                split.display(),
                names.join(", ")
            ))
        })?;
        c.episodes.test.clone()
    };
    ids.iter().map(|id| parse_episode(id)).collect()
}

fn main() -> ExitCode {
    run_main(|| {
        let cli = Cli::parse();
        let robot =
            RobotFiles::locate_arm(cli.arm).context("robot models (run `make setup`, or set RAAP_SIM_ROBOTS)")?;
        let opts = TrialOptions::for_arm(cli.arm);
        match cli.cmd {
            Cmd::Sim { task, seed, method, engine, out, reverse, hold_s } => {
                let mut opts = opts;
                if let Some(h) = hold_s {
                    opts.exec.hold_s = h;
                }
                let k = engine.k;
                let mut engines = Engines { args: engine, open: Default::default() };
                let eng = if method == Method::Gt { None } else { Some(engines.get(task)?) };
                let mut renderer: Option<Renderer> = None;
                let mut scene = setup(task, seed, &robot, &mut renderer)?;
                let mut aff = affordance(&scene, method, eng, k)?;
                if reverse {
                    aff.direction_px = [-aff.direction_px[0], -aff.direction_px[1]];
                }
                let label = format!("{}{}", method.label(), if reverse { " (reversed)" } else { "" });
                let report = logged_trial(&out, &mut scene, &label, aff, &opts, renderer.as_mut(), true)?;
                emit(cli.output, &report, summary)
            }
            Cmd::Eval { split, seed_start, split_name, tasks, trials, methods, engine, out, fps } => {
                let mut opts = opts;
                opts.exec.fps = fps;
                let want = tasks.as_deref().map(Task::parse_list).transpose().map_err(|e| UsageError(e.to_string()))?;
                let (mut episodes, source) = match (&split, seed_start) {
                    (Some(split), _) => (test_episodes(split, &split_name)?, split.display().to_string()),
                    (None, Some(s0)) => {
                        let tasks = want.clone().unwrap_or_default();
                        let eps = tasks.iter().flat_map(|t| (s0..s0 + trials as u64).map(move |s| (*t, s))).collect();
                        (eps, format!("seeds {s0}..{}", s0 + trials as u64))
                    }
                    (None, None) => bail!(UsageError("give --split or --seed-start".into())),
                };
                if let Some(want) = &want {
                    episodes.retain(|(task, _)| want.contains(task));
                }
                let mut per_task: std::collections::BTreeMap<Task, Vec<u64>> = Default::default();
                for (t, s) in episodes {
                    per_task.entry(t).or_default().push(s);
                }
                let chosen: Vec<(Task, u64)> =
                    per_task.iter().flat_map(|(t, s)| s.iter().take(trials).map(move |s| (*t, *s))).collect();
                if chosen.is_empty() {
                    bail!(UsageError(format!("{source}: no test episodes for the chosen tasks")));
                }
                let k = engine.k;
                let mut engines = Engines { args: engine, open: Default::default() };
                let mut table = SuccessTable::default();
                let mut reports = Vec::new();
                let mut walls = Vec::new();
                let mut pictures: std::collections::BTreeMap<(String, String), PathBuf> = Default::default();
                let mut renderer: Option<Renderer> = None;
                let pb = bar((chosen.len() * methods.len()) as u64, "trials");
                for (task, seed) in &chosen {
                    for m in &methods {
                        pb.set_message(format!("{task} {seed} {m:?}"));
                        let t0 = std::time::Instant::now();
                        let dir = out.join(format!("{}_{seed:06}_{m:?}", task.id()).to_lowercase());
                        let mut scene = setup(*task, *seed, &robot, &mut renderer)?;
                        let eng = if *m == Method::Gt { None } else { Some(engines.get(*task)?) };
                        let result = affordance(&scene, *m, eng, k).and_then(|aff| {
                            logged_trial(&dir, &mut scene, m.label(), aff, &opts, renderer.as_mut(), false)
                        });
                        match result {
                            Ok(r) => {
                                if !r.outcome.success {
                                    let key = (format!("{m:?}").to_lowercase(), r.outcome.reason.clone());
                                    pictures.entry(key).or_insert_with(|| dir.join("trial.png"));
                                }
                                table.add(&r);
                                reports.push(r);
                                walls.push(t0.elapsed().as_secs_f64());
                            }
                            Err(e) => tracing::warn!(task = task.id(), seed, method = ?m, "trial skipped: {e:#}"),
                        }
                        pb.inc(1);
                    }
                }
                pb.finish_and_clear();
                std::fs::create_dir_all(&out)?;
                let md = format!("Robot: {}\n\n{}", cli.arm.spec().title, table.markdown());
                std::fs::write(out.join("table.md"), &md)?;
                let fdir = out.join("failures");
                std::fs::create_dir_all(&fdir)?;
                for ((m, reason), pic) in &pictures {
                    std::fs::copy(pic, fdir.join(format!("{m}_{reason}.png")))
                        .with_context(|| format!("copying {}", pic.display()))?;
                }
                let mut sorted = walls.clone();
                sorted.sort_by(f64::total_cmp);
                let wall = serde_json::json!({
                    "mean_s": walls.iter().sum::<f64>() / walls.len().max(1) as f64,
                    "median_s": sorted.get(sorted.len() / 2),
                    "max_s": sorted.last(),
                });
                let json = serde_json::json!({
                    "arm": cli.arm, "table": &table, "trials": &reports, "trial_wall_s": &walls, "wall": wall
                });
                std::fs::write(out.join("results.json"), serde_json::to_vec_pretty(&json)?)?;
                emit(cli.output, &json, |j| {
                    format!(
                        "Success rate over {} episodes:\n\n{md}\nfailures by reason: {}\ntrial wall time (s): {}\n",
                        chosen.len(),
                        serde_json::to_string(&table.failures).unwrap_or_default(),
                        j["wall"]
                    )
                })
            }
        }
    })
}
