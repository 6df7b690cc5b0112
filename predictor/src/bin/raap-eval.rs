//! `raap-eval`: the paper's evaluation on a memory folder (Table 1, Table 2, K sweep), a drawn fixture
//! memory with known directions, and the training/inference benchmark.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use clap::{Parser, Subcommand};
use raap_models::{ImageEncoder, OnnxImageEncoder};
use raap_predictor::experiment::{TaskData, dense_features, evaluate, load_task, mean, ram_baseline, split};
use raap_predictor::run::{Protocol, train_model};
use raap_predictor::tables::{self, ABLATIONS, Errors, RAM};
use raap_predictor::train::{FitOptions, candidates};
use raap_predictor::{ModelConfig, RefInput, TransferOptions, WeightMode, transfer_contact};
use raap_schemas::MemoryDir;

#[derive(Debug, Parser)]
#[command(name = "raap-eval", version)]
struct Args {
    #[command(subcommand)]
    cmd: Cmd,
    #[command(flatten)]
    output: raap_cli::OutputArgs,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Write the drawn handle memory ("open drawer" / "close drawer", known directions).
    Fixture {
        #[arg(long)]
        out: PathBuf,
        #[arg(long, default_value_t = 30)]
        per_task: usize,
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Table 1, Table 2 and the K sweep over random splits; writes results.md, results.json, k_sweep.png.
    Tables {
        #[arg(long)]
        memory: PathBuf,
        /// Tasks to evaluate (default: every task key in the memory).
        #[arg(long)]
        task: Vec<String>,
        #[arg(long)]
        out_dir: PathBuf,
        #[arg(long, default_value_t = 3)]
        splits: usize,
        #[arg(long, default_value_t = 2)]
        layers: usize,
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        d_model: usize,
        /// Token pooling (4: 16×16 → 4×4; 2: → 8×8).
        #[arg(long, default_value_t = 4)]
        pool: usize,
    },
    /// Time training one DROID-sized task (`--train` samples) and one query's inference.
    Bench {
        #[arg(long)]
        memory: PathBuf,
        #[arg(long)]
        task: String,
        #[arg(long, default_value_t = 12)]
        train: usize,
        #[arg(long, default_value_t = 2)]
        layers: usize,
        #[arg(long, default_value_t = 50)]
        epochs: usize,
        #[arg(long, default_value_t = 64)]
        d_model: usize,
        /// Token pooling (4: 16×16 → 4×4; 2: → 8×8).
        #[arg(long, default_value_t = 4)]
        pool: usize,
    },
}

fn config(data: &TaskData, k: usize, layers: usize, d_model: usize, weights: WeightMode) -> ModelConfig {
    let (token_dim, n_tokens) = (data.token_dim, data.n_tokens);
    ModelConfig { token_dim, n_tokens, n_layers: layers, d_model, k, weights, ..ModelConfig::cpu_default() }
}

fn protocol(epochs: usize) -> Protocol {
    Protocol { fit: FitOptions { max_epochs: epochs, ..FitOptions::default() }, ..Protocol::default() }
}

fn main() -> ExitCode {
    raap_cli::run_main(|| {
        let a = Args::parse();
        let encoder = OnnxImageEncoder::default_dinov2().context("load the image backbone")?;
        match a.cmd {
            Cmd::Fixture { out, per_task, seed } => {
                let m = raap_predictor::fixture::write_fixture_memory(&out, per_task, seed, &encoder)?;
                let rows = m.manifest().rows;
                raap_cli::emit(a.output, &serde_json::json!({"memory": out, "rows": rows}), |_| {
                    format!("wrote {rows} entries to {}", out.display())
                })
            }
            Cmd::Tables { memory, task, out_dir, splits, layers, epochs, d_model, pool } => {
                let memory = MemoryDir::open(&memory).context("open memory")?;
                let tasks: Vec<String> = if task.is_empty() {
                    let mut keys: Vec<String> = memory.entries()?.into_iter().map(|e| e.task_key).collect();
                    keys.sort();
                    keys.dedup();
                    keys
                } else {
                    task.iter().map(|t| raap_schemas::task_key(t)).collect()
                };
                let mut errors = Errors::default();
                let runs = tasks.len() * splits * 8;
                let pb = raap_cli::bar(runs as u64, "models");
                for t in &tasks {
                    let data = load_task(&memory, t, &[], &encoder, pool, |_| {})?;
                    let dense = dense_features(&data.entries, &encoder)?;
                    for s in 0..splits as u64 {
                        let (train, test) = split(&data, 1000 + s);
                        errors.push(RAM, t, ram_baseline(&data, &dense, &train, &test)?);
                        let mut variants: Vec<(String, usize, WeightMode)> =
                            (0..=4).map(|k| (format!("RAAP K={k}"), k, WeightMode::FULL)).collect();
                        let modes = [WeightMode::NO_GATING, WeightMode::NO_SIMILARITY, WeightMode::UNIFORM];
                        for (name, mode) in ABLATIONS[1..].iter().zip(modes) {
                            variants.push((tables::ablation_key(name), 3, mode));
                        }
                        for (name, k, mode) in variants {
                            let cfg = config(&data, k, layers, d_model, mode);
                            let (model, _) = train_model(&data.samples, &train, &cfg, &protocol(epochs), s, |_, _| {})?;
                            let e = evaluate(&model, &data.samples, &train, &test, mode)?;
                            tracing::info!(task = %t, split = s, %name, mae = mean(&e), "evaluated");
                            errors.push(&name, t, e);
                            pb.inc(1);
                        }
                    }
                }
                pb.finish_and_clear();
                let tb = tables::tables(&errors, &tasks, splits, 4);
                std::fs::create_dir_all(&out_dir)?;
                let md = tables::markdown(&tb);
                std::fs::write(out_dir.join("results.md"), &md)?;
                std::fs::write(
                    out_dir.join("results.json"),
                    serde_json::to_vec_pretty(&serde_json::json!({"tables": tb, "errors": errors}))?,
                )?;
                raap_predictor::plot::k_sweep_png(&tb.k_sweep).save(out_dir.join("k_sweep.png"))?;
                raap_cli::emit(a.output, &tb, |_| md.clone())
            }
            Cmd::Bench { memory, task, train, layers, epochs, d_model, pool } => {
                let memory = MemoryDir::open(&memory).context("open memory")?;
                let data = load_task(&memory, &task, &[], &encoder, pool, |_| {})?;
                let (mut tr, mut te) = split(&data, 7);
                tr.append(&mut te);
                let test = tr.split_off(train.min(tr.len()));
                let cfg = config(&data, 3, layers, d_model, WeightMode::FULL);
                let (model, report) = train_model(&data.samples, &tr, &cfg, &protocol(epochs), 0, |_, _| {})?;
                // Per query: backbone on the crop, top-K references, the model, and the contact transfer.
                let q = test[0];
                let img = raap_predictor::cache::decode_crop(&data.entries[q])?;
                let t0 = Instant::now();
                let qf = encoder.encode(&[&img])?.remove(0);
                let t_backbone = t0.elapsed().as_secs_f64();
                let refs = candidates(&data.samples, &tr, q, 3);
                let ri: Vec<RefInput> = refs
                    .iter()
                    .map(|&(i, s)| RefInput {
                        tokens: &data.samples[i].tokens,
                        direction: data.samples[i].direction,
                        similarity: s,
                    })
                    .collect();
                let t1 = Instant::now();
                let n = 20;
                for _ in 0..n {
                    model.predict(&data.samples[q].tokens, &ri)?;
                }
                let t_model = t1.elapsed().as_secs_f64() / n as f64;
                let top = &data.entries[refs[0].0];
                let rf = encoder.encode(&[&raap_predictor::cache::decode_crop(top)?])?.remove(0);
                let (qd, rd) = (raap_predictor::DenseFeatures::new(&qf)?, raap_predictor::DenseFeatures::new(&rf)?);
                let t2 = Instant::now();
                transfer_contact(&qd, &rd, top.contact_crop_px, &TransferOptions::default())?;
                let t_transfer = t2.elapsed().as_secs_f64();
                let out = serde_json::json!({
                    "task": data.task_key, "train_samples": tr.len(), "episodes": report.episodes,
                    "epochs": report.epochs, "train_s": report.seconds, "layers": layers, "d_model": cfg.d_model,
                    "backbone_s": t_backbone, "model_s": t_model, "contact_transfer_s": t_transfer,
                });
                raap_cli::emit(a.output, &out, |o| {
                    format!(
                        "train {} samples ({} episodes/epoch), {} epochs, L={layers}: {:.1} s\nper query: backbone {:.3} s, model (K=3) {:.4} s, contact transfer {:.3} s",
                        o["train_samples"], o["episodes"], o["epochs"], report.seconds, t_backbone, t_model, t_transfer
                    )
                })
            }
        }
    })
}
