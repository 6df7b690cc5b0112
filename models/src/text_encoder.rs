//! Task-text embeddings: a BERT sentence encoder (all-MiniLM-L6-v2 by default) run with candle.

use crate::config::TextEncoderSpec;
use crate::{ModelError, Result, manifest};
use candle_core::{DType, Device, Tensor};
use candle_nn::VarBuilder;
use candle_transformers::models::bert::{BertModel, Config};
use raap_schemas::ModelInfo;
use tokenizers::{PaddingParams, Tokenizer, TruncationParams};

/// A text encoder: one L2-normalised embedding per text.
pub trait TextEncoder: Send + Sync {
    fn info(&self) -> ModelInfo;
    fn dim(&self) -> usize;
    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>>;
}

pub struct BertTextEncoder {
    spec: TextEncoderSpec,
    model: BertModel,
    tokenizer: Tokenizer,
}

impl BertTextEncoder {
    pub fn new(spec: TextEncoderSpec) -> Result<Self> {
        manifest::verify_model_file(&spec.weights, spec.sha256.as_deref(), &spec.id)?;
        let cfg_text = std::fs::read_to_string(&spec.config)
            .map_err(|source| ModelError::Io { path: spec.config.clone(), source })?;
        let config: Config = serde_json::from_str(&cfg_text)
            .map_err(|e| ModelError::Config { path: spec.config.clone(), reason: e.to_string() })?;
        if config.hidden_size != spec.dim {
            return Err(ModelError::Config {
                path: spec.config.clone(),
                reason: format!("hidden_size {} but the spec says dim {}", config.hidden_size, spec.dim),
            });
        }
        let tok_err =
            |e: tokenizers::Error| ModelError::Tokenizer { path: spec.tokenizer.clone(), reason: e.to_string() };
        let mut tokenizer = Tokenizer::from_file(&spec.tokenizer).map_err(tok_err)?;
        tokenizer.with_padding(Some(PaddingParams::default()));
        tokenizer
            .with_truncation(Some(TruncationParams { max_length: spec.max_tokens, ..Default::default() }))
            .map_err(tok_err)?;
        // SAFETY: the weights file is verified above and not modified while mapped.
        let vb = unsafe { VarBuilder::from_mmaped_safetensors(&[&spec.weights], DType::F32, &Device::Cpu)? };
        let model = BertModel::load(vb, &config)?;
        Ok(Self { spec, model, tokenizer })
    }

    pub fn default_minilm() -> Result<Self> {
        Self::new(TextEncoderSpec::default_minilm()?)
    }
}

impl TextEncoder for BertTextEncoder {
    fn info(&self) -> ModelInfo {
        self.spec.model_info()
    }

    fn dim(&self) -> usize {
        self.spec.dim
    }

    fn encode(&self, texts: &[&str]) -> Result<Vec<Vec<f32>>> {
        if texts.is_empty() {
            return Ok(Vec::new());
        }
        let enc = self
            .tokenizer
            .encode_batch(texts.to_vec(), true)
            .map_err(|e| ModelError::Tokenizer { path: self.spec.tokenizer.clone(), reason: e.to_string() })?;
        let (b, n) = (enc.len(), enc[0].get_ids().len());
        let ids: Vec<u32> = enc.iter().flat_map(|e| e.get_ids().to_vec()).collect();
        let mask: Vec<u32> = enc.iter().flat_map(|e| e.get_attention_mask().to_vec()).collect();
        let ids = Tensor::from_vec(ids, (b, n), &Device::Cpu)?;
        let mask = Tensor::from_vec(mask, (b, n), &Device::Cpu)?;
        let hidden = self.model.forward(&ids, &ids.zeros_like()?, Some(&mask))?; // b × n × d
        // Mean over real tokens only: padding must not dilute short task names.
        let m = mask.to_dtype(DType::F32)?.unsqueeze(2)?;
        let summed = hidden.broadcast_mul(&m)?.sum(1)?;
        let pooled = summed.broadcast_div(&m.sum(1)?)?;
        let norm = pooled.sqr()?.sum_keepdim(1)?.sqrt()?;
        let unit = pooled.broadcast_div(&norm)?;
        Ok(unit.to_vec2::<f32>()?)
    }
}
