//! `raap-train`: trains the alignment model on one task of a memory folder with the paper's protocol and
//! writes a checkpoint folder (model.safetensors + config.json).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Parser;
use raap_lab::experiment::{evaluate, load_task, mean, split};
use raap_lab::run::{Protocol, train_model};
use raap_lab::train::FitOptions;
use raap_models::{ImageEncoder, OnnxImageEncoder};
use raap_predictor::{CheckpointConfig, ModelConfig, WeightMode, save_checkpoint};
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
    /// Task to train (matched by task key).
    #[arg(long)]
    task: String,
    /// Tasks merged with it for retrieval (repeatable); they only serve as references.
    #[arg(long)]
    merge: Vec<String>,
    /// Checkpoint folder to write.
    #[arg(long)]
    out: PathBuf,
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
    /// Train on every entry of the task (no held-out 30 %).
    #[arg(long)]
    all: bool,
    #[arg(long)]
    no_flip: bool,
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
        let encoder = OnnxImageEncoder::default_dinov2().context("load the image backbone")?;
        let n = memory.manifest().rows as u64;
        let pb = raap_cli::bar(n, "tokens");
        let data = load_task(&memory, &a.task, &a.merge, &encoder, a.pool, |k| pb.inc(k as u64))?;
        pb.finish_and_clear();
        let (train, test) = if a.all { (data.own.clone(), Vec::new()) } else { split(&data, a.seed) };
        tracing::info!(task = %data.task_key, train = train.len(), test = test.len(), "training");
        let config = ModelConfig {
            token_dim: data.token_dim,
            n_tokens: data.n_tokens,
            d_model: a.d_model,
            n_heads: a.heads,
            n_layers: a.layers,
            k: a.k,
            weights: a.weights.into(),
            max_refs: a.k.max(8),
            ..ModelConfig::cpu_default()
        };
        let protocol = Protocol {
            candidates: a.candidates,
            samplings: a.samplings,
            flip: !a.no_flip,
            fit: FitOptions {
                max_epochs: a.epochs,
                patience: a.patience,
                lr: a.lr,
                batch_size: a.batch,
                ..FitOptions::default()
            },
        };
        let pb = raap_cli::bar(a.epochs as u64, "epochs");
        let (model, report) = train_model(&data.samples, &train, &config, &protocol, a.seed, |_, l| {
            pb.set_message(format!("loss {l:.4}"));
            tracing::debug!(loss = l, "epoch");
            pb.inc(1);
        })?;
        pb.finish_and_clear();
        let test_errors = evaluate(&model, &data.samples, &train, &test, config.weights)?;
        let test_ids: Vec<&str> = test.iter().map(|&i| data.samples[i].id.as_str()).collect();
        let training = serde_json::json!({
            "task_key": data.task_key, "merged": a.merge, "memory": a.memory, "seed": a.seed,
            "train": train.len(), "test_ids": test_ids, "protocol": protocol, "report": report,
            "test_mae_deg": if test.is_empty() { None } else { Some(mean(&test_errors)) },
        });
        let ckpt = CheckpointConfig {
            model: config,
            backbone_id: encoder.info().id,
            token_pool: a.pool,
            training: training.clone(),
        };
        save_checkpoint(&a.out, &model, &ckpt)?;
        raap_cli::emit(a.output, &training, |t| {
            format!(
                "trained {} on {} samples: {} epochs in {:.1} s, final loss {:.4}, test MAE {}\ncheckpoint: {}",
                data.task_key,
                t["train"],
                report.epochs,
                report.seconds,
                report.epoch_losses.last().copied().unwrap_or(f32::NAN),
                t["test_mae_deg"].as_f64().map_or("n/a".into(), |m| format!("{m:.2}°")),
                a.out.display()
            )
        })
    })
}
