//! One task's checkpoint from a memory (what `raap-train` does): the task's samples with their DINOv2 tokens,
//! the paper's training protocol, an optional held-out 30 %, and the checkpoint folder the query engine opens.

use std::path::PathBuf;

use raap_models::{BertTextEncoder, ImageEncoder, OnnxImageEncoder, TextEncoder};
use raap_predictor::{CheckpointConfig, ModelConfig, PredictorError, Result, WeightMode, save_checkpoint};
use raap_schemas::MemoryDir;
use serde::Serialize;

use crate::experiment::{evaluate, load_task, load_tasks_conditioned, mean, split};
use crate::run::{Protocol, train_model};
use crate::train::FitOptions;

/// What to train; [`TrainRequest::new`] gives `raap-train`'s defaults.
#[derive(Debug, Clone)]
pub struct TrainRequest {
    pub memory: PathBuf,
    pub task: String,
    /// Tasks merged with it: their entries train too (queries and references), none is held out.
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
    /// Train on every entry of the task and of the merged tasks (no held-out 30 %).
    pub all: bool,
    pub flip: bool,
    /// One model for the task and every merged task, conditioned on the task text (MiniLM), each task
    /// retrieving from its own entries; all of them are split (or all train).
    pub multi_task: bool,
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
            multi_task: false,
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
    let text = if req.multi_task { Some(BertTextEncoder::default_minilm()?) } else { None };
    let data = match &text {
        Some(text) => {
            let tasks: Vec<String> = std::iter::once(req.task.clone()).chain(req.merge.iter().cloned()).collect();
            load_tasks_conditioned(&memory, &tasks, &encoder, text, req.pool, &mut on_tokens)?
        }
        None => load_task(&memory, &req.task, &req.merge, &encoder, req.pool, &mut on_tokens)?,
    };
    // The merged tasks always train (the registry lets this model answer them); only the task's own entries
    // are held out.
    let (train, test) = if req.all { ((0..data.entries.len()).collect(), Vec::new()) } else { split(&data, req.seed) };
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
        task_dim: text.as_ref().map_or(0, |t| t.dim()),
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
        "test_mae_deg": test_mae_deg, "multi_task": req.multi_task,
    });
    let ckpt = CheckpointConfig {
        model: config,
        backbone_id: encoder.info().id,
        token_pool: req.pool,
        training: training.clone(),
        text_model_id: text.as_ref().map(|t| t.info().id),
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

#[cfg(test)]
mod tests {
    use super::*;

    /// The merged task trains with the task: every entry under `all`, all but the task's held-out 30 % without.
    #[test]
    fn merged_tasks_train_with_and_without_a_held_out_part() {
        let dir = tempfile::tempdir().unwrap();
        let encoder = OnnxImageEncoder::default_dinov2().unwrap();
        crate::fixture::write_fixture_memory(&dir.path().join("m"), 6, 1, &encoder).unwrap();
        let train = |all: bool| {
            let req = TrainRequest {
                merge: vec!["close drawer".into()],
                epochs: 1,
                all,
                ..TrainRequest::new(dir.path().join("m"), "open drawer", dir.path().join(format!("ck{all}")))
            };
            train_checkpoint(&req, |_| {}, |_, _| {}).unwrap()
        };
        let all = train(true);
        assert_eq!(all.train, 12, "both tasks' 6 entries");
        assert!(all.test_mae_deg.is_none());
        let split = train(false);
        assert_eq!(split.train, 6 + 4, "the merged 6 and 70 % of the task's own 6");
        assert_eq!(split.training["test_ids"].as_array().unwrap().len(), 2);
    }

    /// "open drawer" moves toward the knob, "close drawer" away from it: the same crops, opposite directions.
    /// Without references only the task text can tell them apart, so a multi-task K = 0 model must turn its
    /// answer round when the task changes, paraphrased as an operator would.
    #[test]
    fn a_multi_task_model_tells_the_tasks_apart_by_their_text() {
        let dir = tempfile::tempdir().unwrap();
        let encoder = OnnxImageEncoder::default_dinov2().unwrap();
        let memory = crate::fixture::write_fixture_memory(&dir.path().join("m"), 16, 2, &encoder).unwrap();
        let req = TrainRequest {
            merge: vec!["close drawer".into()],
            k: 0,
            epochs: 30,
            all: true,
            multi_task: true,
            ..TrainRequest::new(dir.path().join("m"), "open drawer", dir.path().join("ck"))
        };
        let t = train_checkpoint(&req, |_| {}, |_, _| {}).unwrap();
        assert_eq!(t.train, 32);
        let (model, cfg) = raap_predictor::load_checkpoint(&dir.path().join("ck")).unwrap();
        let text = BertTextEncoder::default_minilm().unwrap();
        assert_eq!(cfg.model.task_dim, text.dim());
        assert_eq!(cfg.text_model_id, Some(text.info().id));
        let said = text.encode(&["open drawer", "close drawer"]).unwrap();
        let tasks = ["open drawer".to_string()];
        let data = crate::experiment::load_tasks_conditioned(&memory, &tasks, &encoder, &text, 4, |_| {}).unwrap();
        let (mut apart, mut err) = (Vec::new(), Vec::new());
        for s in &data.samples {
            let p = |e: &[f32]| model.predict_for_task(&s.tokens, &[], Some(e), cfg.model.weights).unwrap().direction;
            let (open, close) = (p(&said[0]), p(&said[1]));
            apart.push(raap_geometry::angle_deg(open, close));
            err.push(raap_geometry::angle_deg(open, s.direction));
        }
        let (apart, err) = (mean(&apart), mean(&err));
        eprintln!("multi-task K = 0: open and close answers {apart:.1}° apart, open drawer MAE {err:.1}°");
        assert!(apart > 90.0, "open and close answers only {apart:.1}° apart");
        assert!(err < 45.0, "open drawer MAE {err:.1}°");
        // Without the task's embedding the model refuses rather than guessing.
        assert!(model.predict_for_task(&data.samples[0].tokens, &[], None, cfg.model.weights).is_err());
    }
}
