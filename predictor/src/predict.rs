//! Inference on one query: the library call the query CLI makes.

use std::path::Path;

use candle_core::{Device, Tensor};
use serde::{Deserialize, Serialize};

use crate::model::{AlignmentModel, Batch, ModelConfig, WeightMode};
use crate::{PredictorError, Result};

/// One retrieved reference: its pooled tokens (N×T, row-major), its direction and retrieval similarity.
#[derive(Debug, Clone, Copy)]
pub struct RefInput<'a> {
    pub tokens: &'a [f32],
    pub direction: [f32; 2],
    pub similarity: f32,
}

/// A predicted direction (unit) with the raw regression and each reference's gate w_k and weight ŵ_k.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    pub direction: [f32; 2],
    pub raw: [f32; 2],
    pub gates: Vec<f32>,
    pub weights: Vec<f32>,
}

/// Rows of `v` (each `n`×`t`) stacked into a tensor of shape `shape`, checking the length.
pub fn tensor(v: Vec<f32>, shape: &[usize]) -> Result<Tensor> {
    let n: usize = shape.iter().product();
    if v.len() != n {
        return Err(PredictorError::Input(format!("{} floats for shape {shape:?}", v.len())));
    }
    Ok(Tensor::from_vec(v, shape, &Device::Cpu)?)
}

/// Normalises a 2-vector (left as is when zero).
pub fn unit(v: [f32; 2]) -> [f32; 2] {
    let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
    if n > 0.0 { [v[0] / n, v[1] / n] } else { v }
}

impl AlignmentModel {
    /// Predicts the direction for one query from `refs` (K = refs.len(); empty is the K = 0 model),
    /// with the weight mode the model was trained with.
    pub fn predict(&self, query_tokens: &[f32], refs: &[RefInput<'_>]) -> Result<Prediction> {
        self.predict_with(query_tokens, refs, self.config.weights)
    }

    pub fn predict_with(&self, query_tokens: &[f32], refs: &[RefInput<'_>], mode: WeightMode) -> Result<Prediction> {
        self.predict_for_task(query_tokens, refs, None, mode)
    }

    /// [`Self::predict_with`] with the task text's embedding, which a multi-task model (`task_dim > 0`) needs
    /// and any other model ignores.
    pub fn predict_for_task(
        &self,
        query_tokens: &[f32],
        refs: &[RefInput<'_>],
        task: Option<&[f32]>,
        mode: WeightMode,
    ) -> Result<Prediction> {
        let ModelConfig { n_tokens: n, token_dim: t, max_refs, task_dim, .. } = self.config;
        if refs.len() > max_refs {
            return Err(PredictorError::Input(format!(
                "{} references, the model takes at most {max_refs}",
                refs.len()
            )));
        }
        let query = tensor(query_tokens.to_vec(), &[1, n, t])?;
        let k = refs.len();
        let refs_t = if k == 0 {
            None
        } else {
            let toks: Vec<f32> = refs.iter().flat_map(|r| r.tokens.iter().copied()).collect();
            let dirs: Vec<f32> = refs.iter().flat_map(|r| r.direction).collect();
            let sims: Vec<f32> = refs.iter().map(|r| r.similarity).collect();
            Some((tensor(toks, &[1, k, n, t])?, tensor(dirs, &[1, k, 2])?, tensor(sims, &[1, k])?))
        };
        let task = match task {
            Some(e) if task_dim > 0 => Some(tensor(e.to_vec(), &[1, task_dim])?),
            _ => None,
        };
        let out = self.forward(&Batch { query, refs: refs_t, task }, mode)?;
        let raw: Vec<f32> = out.raw.flatten_all()?.to_vec1()?;
        let row = |t: Option<Tensor>| -> Result<Vec<f32>> {
            Ok(match t {
                Some(t) => t.flatten_all()?.to_vec1()?,
                None => Vec::new(),
            })
        };
        let raw = [raw[0], raw[1]];
        Ok(Prediction { direction: unit(raw), raw, gates: row(out.gate)?, weights: row(out.weight)? })
    }
}

/// What a checkpoint folder's `config.json` holds beside `model.safetensors`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointConfig {
    pub model: ModelConfig,
    /// Id of the image backbone whose tokens the model was trained on.
    pub backbone_id: String,
    /// Token pooling factor applied to the backbone grid (2: 16×16 → 8×8).
    pub token_pool: usize,
    /// How it was trained (task, split, epochs, losses), for people.
    pub training: serde_json::Value,
    /// Id of the text encoder whose task embeddings a multi-task model was trained on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub text_model_id: Option<String>,
}

pub const WEIGHTS_FILE: &str = "model.safetensors";
pub const CONFIG_FILE: &str = "config.json";

/// Writes `model.safetensors` then `config.json` (the file a loader looks for first) atomically.
pub fn save_checkpoint(dir: &Path, model: &AlignmentModel, config: &CheckpointConfig) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(PredictorError::io(dir))?;
    let weights = dir.join(WEIGHTS_FILE);
    let tmp = dir.join(format!(".{WEIGHTS_FILE}.{}.tmp", std::process::id()));
    model.save(&tmp)?;
    std::fs::rename(&tmp, &weights).map_err(PredictorError::io(&weights))?;
    let json = serde_json::to_vec_pretty(config).expect("config serialises");
    let path = dir.join(CONFIG_FILE);
    raap_schemas::write_atomic(&path, |f| std::io::Write::write_all(f, &json)).map_err(PredictorError::io(&path))
}

/// Loads a checkpoint folder written by [`save_checkpoint`].
pub fn load_checkpoint(dir: &Path) -> Result<(AlignmentModel, CheckpointConfig)> {
    let path = dir.join(CONFIG_FILE);
    let raw = std::fs::read(&path).map_err(PredictorError::io(&path))?;
    let config: CheckpointConfig = serde_json::from_slice(&raw)
        .map_err(|e| PredictorError::Format { path: path.clone(), reason: format!("checkpoint config: {e}") })?;
    let model = AlignmentModel::load(config.model.clone(), &dir.join(WEIGHTS_FILE))?;
    Ok((model, config))
}
