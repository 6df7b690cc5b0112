//! The retrieval-augmented alignment model (the RAAP paper, "Direction"), in candle.
//!
//! Tokens (N×T backbone features, pooled) are projected to width d and get a learnable position embedding
//! **(raap)** (pooled DINOv2 tokens carry little absolute position, and a direction is a spatial quantity).
//! References: FiLM from their direction (γ = 1 + Δγ so an untrained FiLM is the identity **(raap)**), plus
//! the reference-ID embedding E_k. Dual weights ŵ_k enter the cross-attention as `log ŵ_k` added to the
//! logits of every key of reference k **(raap)**. Then `[CLS]` + L encoder layers + an MLP head → (x, y).
//! A multi-task model (`task_dim > 0`) **(raap)** is FiLM-conditioned on the task text's embedding (MiniLM):
//! the query tokens and the `[CLS]` feature before the head are each scaled and shifted by an MLP of it, so
//! one model serves tasks whose directions differ for the same-looking object (open vs close: a sign, which
//! an additive bias cannot give; measured, docs/predictor.md).

use candle_core::{D, DType, Device, Module, Tensor};
use candle_nn::{Init, Linear, VarBuilder, VarMap, linear};
use serde::{Deserialize, Serialize};

use crate::Result;
use crate::nn::{Attention, EncoderLayer, Ln, Mlp};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

/// Which of the dual weights are on. Both off is the "uniform weights" ablation (ŵ_k = 1/K).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct WeightMode {
    pub gating: bool,
    pub similarity: bool,
}

impl WeightMode {
    pub const FULL: WeightMode = WeightMode { gating: true, similarity: true };
    pub const NO_GATING: WeightMode = WeightMode { gating: false, similarity: true };
    pub const NO_SIMILARITY: WeightMode = WeightMode { gating: true, similarity: false };
    pub const UNIFORM: WeightMode = WeightMode { gating: false, similarity: false };
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelConfig {
    /// Backbone token width (384 for DINOv2-S).
    pub token_dim: usize,
    /// Tokens per image after pooling (64 = 8×8).
    pub n_tokens: usize,
    /// Model width d.
    pub d_model: usize,
    pub n_heads: usize,
    /// Transformer encoder layers L (paper: 6).
    pub n_layers: usize,
    /// Hidden width of every MLP, as a multiple of d.
    pub mlp_ratio: usize,
    /// Size of the reference-ID table E (the most references one query may use).
    pub max_refs: usize,
    /// References per query K at training and inference (0: no cross-attention).
    pub k: usize,
    pub weights: WeightMode,
    /// Temperature τ of softmax(s/τ) over retrieval similarities (paper: plain softmax, τ = 1).
    pub sim_temperature: f32,
    /// Width of the task-text embedding the model is conditioned on (0: not conditioned; older checkpoints).
    #[serde(default)]
    pub task_dim: usize,
}

impl ModelConfig {
    /// The CPU default: d = 64, 4 heads, L = 2, K = 3, 4×4 pooled DINOv2-S tokens (fits the 85 s training budget
    /// on 2 cores; d = 128 with 8×8 tokens is ≈ 18× slower per epoch).
    pub fn cpu_default() -> Self {
        ModelConfig {
            token_dim: 384,
            n_tokens: 16,
            d_model: 64,
            n_heads: 4,
            n_layers: 2,
            mlp_ratio: 2,
            max_refs: 8,
            k: 3,
            weights: WeightMode::FULL,
            sim_temperature: 1.0,
            task_dim: 0,
        }
    }
}

/// A batch of episodes with the same K. Shapes: query B×N×T, refs B×K×N×T, dirs B×K×2, sims B×K, and the
/// queries' task embeddings B×task_dim for a multi-task model.
pub struct Batch {
    pub query: Tensor,
    pub refs: Option<(Tensor, Tensor, Tensor)>,
    pub task: Option<Tensor>,
}

/// Outputs: raw B×2 direction; per-reference gate w_k and final weight ŵ_k (B×K) when K > 0.
pub struct Output {
    pub raw: Tensor,
    pub gate: Option<Tensor>,
    pub weight: Option<Tensor>,
}

pub struct AlignmentModel {
    pub config: ModelConfig,
    pub varmap: VarMap,
    proj: Linear,
    /// Task embedding → (γ, β) for the query tokens and (γ, β) for the head's input, 4d (multi-task only).
    task_film: Option<Mlp>,
    pos: Tensor,
    film: Mlp,
    ref_id: Tensor,
    gate: Mlp,
    ln_q: Ln,
    ln_kv: Ln,
    cross: Attention,
    cls: Tensor,
    layers: Vec<EncoderLayer>,
    ln_out: Ln,
    head: Mlp,
}

impl AlignmentModel {
    /// A new model with weights drawn from `seed` (candle's CPU RNG cannot be seeded, so init is ours).
    pub fn new(config: ModelConfig, seed: u64) -> Result<Self> {
        let varmap = VarMap::new();
        let m = Self::build(config, varmap)?;
        m.init_weights(seed)?;
        Ok(m)
    }

    fn build(config: ModelConfig, varmap: VarMap) -> Result<Self> {
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let (d, h) = (config.d_model, config.d_model * config.mlp_ratio);
        let emb = Init::Randn { mean: 0.0, stdev: 0.02 };
        let layers = (0..config.n_layers)
            .map(|i| EncoderLayer::new(d, config.n_heads, h, vb.pp(format!("enc{i}"))))
            .collect::<candle_core::Result<Vec<_>>>()?;
        Ok(AlignmentModel {
            proj: linear(config.token_dim, d, vb.pp("proj"))?,
            task_film: if config.task_dim > 0 {
                Some(Mlp::new(config.task_dim, h, 4 * d, vb.pp("task_film"))?)
            } else {
                None
            },
            pos: vb.get_with_hints((config.n_tokens, d), "pos_emb", emb)?,
            film: Mlp::new(2, h, 2 * d, vb.pp("film"))?,
            ref_id: vb.get_with_hints((config.max_refs, d), "ref_id_emb", emb)?,
            gate: Mlp::new(2 * d, h, 1, vb.pp("gate"))?,
            ln_q: Ln::new(d, vb.pp("ln_q"))?,
            ln_kv: Ln::new(d, vb.pp("ln_kv"))?,
            cross: Attention::new(d, config.n_heads, vb.pp("cross"))?,
            cls: vb.get_with_hints((1, 1, d), "cls_emb", emb)?,
            layers,
            ln_out: Ln::new(d, vb.pp("ln_out"))?,
            head: Mlp::new(d, h, 2, vb.pp("head"))?,
            varmap,
            config,
        })
    }

    fn init_weights(&self, seed: u64) -> Result<()> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let data = self.varmap.data().lock().expect("varmap lock");
        let mut names: Vec<&String> = data.keys().collect();
        names.sort();
        for name in names {
            let var = &data[name];
            let dims = var.dims().to_vec();
            let n: usize = dims.iter().product();
            let values: Vec<f32> = if name.ends_with("_emb") {
                (0..n).map(|_| 0.02 * rng.sample::<f32, _>(StandardNormal)).collect()
            } else if dims.len() == 2 {
                let bound = 1.0 / (dims[1] as f32).sqrt();
                (0..n).map(|_| bound * (2.0 * rng.random::<f32>() - 1.0)).collect()
            } else if name.ends_with(".bias") {
                vec![0.0; n]
            } else {
                continue; // layer-norm scales stay 1
            };
            var.set(&Tensor::from_vec(values, dims, &Device::Cpu)?)?;
        }
        Ok(())
    }

    /// Loads `model.safetensors` written by [`AlignmentModel::save`] for `config`.
    pub fn load(config: ModelConfig, weights: &std::path::Path) -> Result<Self> {
        let mut varmap = VarMap::new();
        let m = Self::build(config, varmap.clone())?;
        varmap.load(weights)?;
        Ok(m)
    }

    pub fn save(&self, weights: &std::path::Path) -> Result<()> {
        Ok(self.varmap.save(weights)?)
    }

    pub fn forward(&self, batch: &Batch, mode: WeightMode) -> Result<Output> {
        let c = &self.config;
        let (b, n, _) = batch.query.dims3()?;
        let q = self.proj.forward(&batch.query)?.broadcast_add(&self.pos)?;
        // FiLM of the task: γ = 1 + Δγ, so an untrained one is the identity (as the references' FiLM).
        let task_film = match (&self.task_film, &batch.task) {
            (Some(f), Some(t)) => {
                let f = f.forward(t)?; // B×4d
                let part = |i: usize| f.narrow(D::Minus1, i * c.d_model, c.d_model);
                Some([(part(0)? + 1.0)?, part(1)?, (part(2)? + 1.0)?, part(3)?])
            }
            (None, _) => None,
            (Some(_), None) => {
                return Err(crate::PredictorError::Input(
                    "the model is conditioned on the task: its text embedding is missing".into(),
                ));
            }
        };
        let q = match &task_film {
            Some([g, b, _, _]) => q.broadcast_mul(&g.unsqueeze(1)?)?.broadcast_add(&b.unsqueeze(1)?)?,
            None => q,
        };
        let (mut x, gate, weight) = match &batch.refs {
            None => (q, None, None),
            Some((refs, dirs, sims)) => {
                let k = refs.dim(1)?;
                let r = self.proj.forward(&refs.reshape((b * k, n, c.token_dim))?)?.broadcast_add(&self.pos)?;
                let r = r.reshape((b, k, n, c.d_model))?;
                let film = self.film.forward(dirs)?; // B×K×2d
                let gamma = (film.narrow(D::Minus1, 0, c.d_model)? + 1.0)?.unsqueeze(2)?;
                let beta = film.narrow(D::Minus1, c.d_model, c.d_model)?.unsqueeze(2)?;
                let ids = self.ref_id.narrow(0, 0, k)?.reshape((1, k, 1, c.d_model))?;
                let r = r.broadcast_mul(&gamma)?.broadcast_add(&beta)?.broadcast_add(&ids)?;
                let z_q = q.mean(1)?.unsqueeze(1)?.broadcast_as((b, k, c.d_model))?;
                let z_k = r.mean(2)?;
                let g = self.gate.forward(&Tensor::cat(&[&z_q, &z_k], D::Minus1)?)?.squeeze(D::Minus1)?;
                let g = candle_nn::ops::sigmoid(&g)?;
                let w = self.final_weights(&g, sims, mode)?;
                let bias = (&w + 1e-8)?.log()?.unsqueeze(2)?.broadcast_as((b, k, n))?.contiguous()?;
                let bias = bias.reshape((b, 1, 1, k * n))?;
                let kv = self.ln_kv.forward(&r.reshape((b, k * n, c.d_model))?)?;
                let fused = (&q + self.cross.forward(&self.ln_q.forward(&q)?, &kv, Some(&bias))?)?;
                (fused, Some(g), Some(w))
            }
        };
        x = Tensor::cat(&[&self.cls.broadcast_as((b, 1, c.d_model))?, &x], 1)?;
        for layer in &self.layers {
            x = layer.forward(&x)?;
        }
        let mut cls = self.ln_out.forward(&x.narrow(1, 0, 1)?.squeeze(1)?)?;
        if let Some([_, _, g, b]) = &task_film {
            cls = ((cls * g)? + b)?;
        }
        Ok(Output { raw: self.head.forward(&cls)?, gate, weight })
    }

    /// ŵ_k = softmax(s/τ)_k·w_k / (Σ_j softmax(s/τ)_j·w_j + ε); a switched-off factor is replaced by 1.
    fn final_weights(&self, gate: &Tensor, sims: &Tensor, mode: WeightMode) -> Result<Tensor> {
        let ones = gate.ones_like()?;
        let ps = if mode.similarity {
            candle_nn::ops::softmax(&(sims / f64::from(self.config.sim_temperature))?, D::Minus1)?
        } else {
            ones.clone()
        };
        let g = if mode.gating { gate.clone() } else { ones };
        let num = (ps * g)?;
        let den = (num.sum_keepdim(D::Minus1)? + 1e-6)?;
        Ok(num.broadcast_div(&den)?)
    }
}

/// ½‖a_pred − a_gt‖², averaged over the batch.
pub fn loss(raw: &Tensor, target: &Tensor) -> Result<Tensor> {
    Ok(((raw - target)?.sqr()?.sum(D::Minus1)? * 0.5)?.mean_all()?)
}
