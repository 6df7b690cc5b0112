//! One task's checkpoint from a memory (what `raap-train` does): the task's samples with their DINOv2 tokens,
//! the paper's training protocol, an optional held-out 30 %, and the checkpoint folder the query engine opens.

use std::path::PathBuf;

use raap_models::{ImageEncoder, OnnxImageEncoder};
use raap_predictor::{CheckpointConfig, ModelConfig, PredictorError, Result, WeightMode, save_checkpoint};
use raap_schemas::MemoryDir;
use serde::Serialize;

use crate::experiment::{evaluate, load_task, mean, split};
use crate::run::{Protocol, train_model};
use crate::train::FitOptions;

/// What to train; [`TrainRequest::new`] gives `raap-train`'s defaults.
#[derive(Debug, Clone)]
pub struct TrainRequest {
    pub memory: PathBuf,
    pub task: String,
    /// Tasks merged with it for retrieval; they only serve as references.
    pub merge: Vec<String>,
    pub out: PathBuf,
    pub k: usize,
    pub layers: usize,
    pub d_model: usize,
    pub heads: usize,
    pub pool: usize,
    pub weights: WeightMode,
    pub epochs: usize,
    pub patience: usize,
    pub samplings: usize,
    pub candidates: usize,
    pub lr: f64,
    pub batch: usize,
    pub seed: u64,
    /// Train on every entry of the task (no held-out 30 %).
    pub all: bool,
    pub flip: bool,
}

impl TrainRequest {
    pub fn new(memory: impl Into<PathBuf>, task: impl Into<String>, out: impl Into<PathBuf>) -> Self {
        Self {
            memory: memory.into(),
            task: task.into(),
            merge: Vec::new(),
            out: out.into(),
            k: 3,
            layers: 2,
            d_model: 64,
            heads: 4,
            pool: 4,
            weights: WeightMode::FULL,
            epochs: 50,
            patience: 5,
            samplings: 5,
            candidates: 15,
            lr: 1e-3,
            batch: 16,
            seed: 0,
            all: false,
            flip: true,
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct TrainOutcome {
    pub task_key: String,
    pub train: usize,
    pub epochs: usize,
    pub seconds: f64,
    pub final_loss: Option<f32>,
    pub test_mae_deg: Option<f32>,
    /// Recorded in the checkpoint's config.json.
    pub training: serde_json::Value,
}

/// Trains and writes `req.out`. `on_tokens(n)` counts crops encoded, `on_epoch(epoch, loss)` each epoch.
pub fn train_checkpoint(
    req: &TrainRequest,
    mut on_tokens: impl FnMut(usize),
    on_epoch: impl FnMut(usize, f32),
) -> Result<TrainOutcome> {
    if req.heads == 0 || !req.d_model.is_multiple_of(req.heads) {
        return Err(PredictorError::Input(format!(
            "d_model {} must be a multiple of heads {}",
            req.d_model, req.heads
        )));
    }
    let memory = MemoryDir::open(&req.memory)?;
    let encoder = OnnxImageEncoder::default_dinov2()?;
    let data = load_task(&memory, &req.task, &req.merge, &encoder, req.pool, &mut on_tokens)?;
    let (train, test) = if req.all { (data.own.clone(), Vec::new()) } else { split(&data, req.seed) };
    tracing::info!(task = %data.task_key, train = train.len(), test = test.len(), "training");
    let config = ModelConfig {
        token_dim: data.token_dim,
        n_tokens: data.n_tokens,
        d_model: req.d_model,
        n_heads: req.heads,
        n_layers: req.layers,
        k: req.k,
        weights: req.weights,
        max_refs: req.k.max(8),
        ..ModelConfig::cpu_default()
    };
    let protocol = Protocol {
        candidates: req.candidates,
        samplings: req.samplings,
        flip: req.flip,
        fit: FitOptions {
            max_epochs: req.epochs,
            patience: req.patience,
            lr: req.lr,
            batch_size: req.batch,
            ..FitOptions::default()
        },
    };
    let (model, report) = train_model(&data.samples, &train, &config, &protocol, req.seed, on_epoch)?;
    let test_errors = evaluate(&model, &data.samples, &train, &test, config.weights)?;
    let test_ids: Vec<&str> = test.iter().map(|&i| data.samples[i].id.as_str()).collect();
    let test_mae_deg = (!test.is_empty()).then(|| mean(&test_errors));
    let training = serde_json::json!({
        "task_key": data.task_key, "merged": req.merge, "memory": req.memory, "seed": req.seed,
        "train": train.len(), "test_ids": test_ids, "protocol": protocol, "report": report,
        "test_mae_deg": test_mae_deg,
    });
    let ckpt = CheckpointConfig {
        model: config,
        backbone_id: encoder.info().id,
        token_pool: req.pool,
        training: training.clone(),
    };
    save_checkpoint(&req.out, &model, &ckpt)?;
    Ok(TrainOutcome {
        task_key: data.task_key,
        train: train.len(),
        epochs: report.epochs,
        seconds: report.seconds,
        final_loss: report.epoch_losses.last().copied(),
        test_mae_deg,
        training,
    })
}
