//! `raap-train`: trains the alignment model on one task of a memory folder with the paper's protocol and
//! writes a checkpoint folder (model.safetensors + config.json).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use raap_lab::checkpoint::{TrainRequest, train_checkpoint};
use raap_predictor::WeightMode;
use raap_schemas::MemoryDir;

#[derive(Debug, Clone, Copy, clap::ValueEnum)]
enum Weights {
    Full,
    NoGating,
    NoSimilarity,
    Uniform,
}

impl From<Weights> for WeightMode {
    fn from(w: Weights) -> Self {
        match w {
            Weights::Full => WeightMode::FULL,
            Weights::NoGating => WeightMode::NO_GATING,
            Weights::NoSimilarity => WeightMode::NO_SIMILARITY,
            Weights::Uniform => WeightMode::UNIFORM,
        }
    }
}

/// Train the RAAP alignment model on one task.
#[derive(Debug, Parser)]
#[command(name = "raap-train", version)]
struct Args {
    /// Memory folder (manifest.json, entries/); tokens are cached in its token_cache/.
    #[arg(long)]
    memory: PathBuf,
    /// Task to train (matched by task key); with --multi-task, `all` is every task of the memory.
    #[arg(long)]
    task: String,
    /// Tasks merged with it (repeatable): their entries are training queries and references too, and the
    /// registry lets the checkpoint answer them.
    #[arg(long)]
    merge: Vec<String>,
    /// Checkpoint folder to write (default: `<memory>/checkpoints/<task key>`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Do not record the checkpoint in the memory's registry (`<memory>/checkpoints.json`), through which the
    /// query engine picks each task's model: for experiments.
    #[arg(long)]
    no_register: bool,
    /// References per query K (0: the no-reference model).
    #[arg(long, default_value_t = 3)]
    k: usize,
    /// Transformer encoder layers L (paper: 6).
    #[arg(long, default_value_t = 2)]
    layers: usize,
    #[arg(long, default_value_t = 64)]
    d_model: usize,
    #[arg(long, default_value_t = 4)]
    heads: usize,
    /// Token pooling (4: 16×16 → 4×4; 2: → 8×8).
    #[arg(long, default_value_t = 4)]
    pool: usize,
    #[arg(long, value_enum, default_value = "full")]
    weights: Weights,
    #[arg(long, default_value_t = 50)]
    epochs: usize,
    #[arg(long, default_value_t = 5)]
    patience: usize,
    #[arg(long, default_value_t = 5)]
    samplings: usize,
    #[arg(long, default_value_t = 15)]
    candidates: usize,
    #[arg(long, default_value_t = 1e-3)]
    lr: f64,
    #[arg(long, default_value_t = 16)]
    batch: usize,
    /// Seed of init, episodes and the 70/30 split.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Train on every entry of the task and the merged tasks (no held-out 30 %).
    #[arg(long)]
    all: bool,
    #[arg(long)]
    no_flip: bool,
    /// One model for --task and every --merge task, conditioned on the task text (its MiniLM embedding),
    /// each task retrieving from its own entries (docs/predictor.md, "One model for every task").
    #[arg(long)]
    multi_task: bool,
    #[command(flatten)]
    output: raap_cli::OutputArgs,
}

fn main() -> ExitCode {
    raap_cli::run_main(|| {
        let a = Args::parse();
        if a.heads == 0 || a.d_model % a.heads != 0 {
            return Err(raap_cli::UsageError(format!(
                "--d-model {} must be a multiple of --heads {}",
                a.d_model, a.heads
            ))
            .into());
        }
        let memory = MemoryDir::open(&a.memory).with_context(|| format!("open memory {}", a.memory.display()))?;
        let n = memory.manifest().rows;
        let (task, merge) = if a.multi_task && a.task == "all" {
            let mut keys: Vec<String> = memory.entries()?.into_iter().map(|e| e.task_key).collect();
            keys.sort();
            keys.dedup();
            anyhow::ensure!(!keys.is_empty(), "memory {}: it has no entries to train on", a.memory.display());
            let first = keys.remove(0);
            (first, keys)
        } else {
            (a.task.clone(), a.merge.clone())
        };
        let key = raap_schemas::task_key(&task);
        let out = a.out.clone().unwrap_or_else(|| a.memory.join("checkpoints").join(key.replace(' ', "_")));
        let req = TrainRequest {
            merge: merge.clone(),
            k: a.k,
            layers: a.layers,
            d_model: a.d_model,
            heads: a.heads,
            pool: a.pool,
            weights: a.weights.into(),
            epochs: a.epochs,
            patience: a.patience,
            samplings: a.samplings,
            candidates: a.candidates,
            lr: a.lr,
            batch: a.batch,
            seed: a.seed,
            all: a.all,
            flip: !a.no_flip,
            multi_task: a.multi_task,
            ..TrainRequest::new(&a.memory, &task, &out)
        };
        let tokens = raap_cli::bar(n as u64, "tokens");
        let epochs = raap_cli::bar(a.epochs as u64, "epochs");
        let t = train_checkpoint(
            &req,
            |k| tokens.inc(k as u64),
            |_, l| {
                tokens.finish_and_clear();
                epochs.set_message(format!("loss {l:.4}"));
                tracing::debug!(loss = l, "epoch");
                epochs.inc(1);
            },
        )?;
        epochs.finish_and_clear();
        if !a.no_register {
            let merged: Vec<String> = merge.iter().map(|m| raap_schemas::task_key(m)).collect();
            raap_predictor::Registry::register(&a.memory, &t.task_key, &merged, &out)
                .context("registering the checkpoint in the memory")?;
        }
        raap_cli::emit(a.output, &t.training, |_| {
            format!(
                "trained {} on {} samples: {} epochs in {:.1} s, final loss {:.4}, test MAE {}\ncheckpoint: {}",
                t.task_key,
                t.train,
                t.epochs,
                t.seconds,
                t.final_loss.unwrap_or(f32::NAN),
                t.test_mae_deg.map_or("n/a".into(), |m| format!("{m:.2}°")),
                out.display()
            )
        })
    })
}
