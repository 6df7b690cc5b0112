//! Frozen-backbone tokens cached per memory entry, beside the memory:
//!
//! ```text
//! <memory>/token_cache/<model id>-pool<p>/cache.json          what the files hold (checked on open)
//! <memory>/token_cache/<model id>-pool<p>/<entry id>.safetensors  "tokens", "tokens_flip": N×T f16
//! ```
//! Keyed by model id (folder) and entry id (file); a folder whose `cache.json` disagrees with the encoder
//! (other token width, grid or pooling) is emptied and rebuilt. `tokens_flip` are the tokens of the
//! horizontally mirrored crop (the flip augmentation), computed once. With DINOv2-S and the default 4×4
//! pooling an entry is 2 × 16 × 384 × 2 B = 24,576 B (+152 B header), so 100k entries take ≈ 2.5 GB
//! (2×2 pooling: 98,304 B, ≈ 9.8 GB).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use image::RgbImage;
use raap_models::{ImageEncoder, ImageFeatures};
use raap_schemas::MemoryEntry;
use serde::{Deserialize, Serialize};

use crate::{PredictorError, Result};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CacheInfo {
    pub model_id: String,
    pub pool: usize,
    /// Pooled grid `[rows, cols]`.
    pub grid: [usize; 2],
    pub token_dim: usize,
    pub dtype: String,
}

/// Pooled tokens of one entry and of its mirror image, f32, N×T row-major.
#[derive(Debug, Clone)]
pub struct EntryTokens {
    pub tokens: Vec<f32>,
    pub tokens_flip: Vec<f32>,
}

/// Average-pools the token grid by `pool` × `pool` (1: unchanged). Returns (tokens, pooled grid).
pub fn pool_tokens(f: &ImageFeatures, pool: usize) -> (Vec<f32>, [usize; 2]) {
    let [rows, cols] = f.grid;
    let p = pool.max(1);
    let (pr, pc, d) = (rows / p, cols / p, f.token_dim);
    let mut out = vec![0.0; pr * pc * d];
    for r in 0..pr * p {
        for c in 0..pc * p {
            let o = ((r / p) * pc + c / p) * d;
            for (x, t) in out[o..o + d].iter_mut().zip(f.token(r, c)) {
                *x += t / (p * p) as f32;
            }
        }
    }
    (out, [pr, pc])
}

pub(crate) fn sanitize(id: &str) -> String {
    id.chars().map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect()
}

/// Makes `dir` hold a cache described by `info`: a folder whose `cache.json` says otherwise (another model,
/// grid or width) is emptied first.
pub(crate) fn open_dir<I: Serialize + serde::de::DeserializeOwned + PartialEq>(dir: &Path, info: &I) -> Result<()> {
    let meta = dir.join("cache.json");
    let current = std::fs::read(&meta).ok().and_then(|b| serde_json::from_slice::<I>(&b).ok());
    if current.as_ref() == Some(info) {
        return Ok(());
    }
    if dir.exists() {
        tracing::info!(dir = %dir.display(), "token cache is for another model or layout: rebuilding");
        std::fs::remove_dir_all(dir).map_err(PredictorError::io(dir))?;
    }
    std::fs::create_dir_all(dir).map_err(PredictorError::io(dir))?;
    let json = serde_json::to_vec_pretty(info).expect("cache info serialises");
    raap_schemas::write_atomic(&meta, |f| std::io::Write::write_all(f, &json)).map_err(PredictorError::io(&meta))
}

/// Writes the tensors beside `path`, then renames: a crash never leaves a half-written entry visible, and two
/// threads filling the same entry (a serving engine) never share a temporary file.
pub(crate) fn save_atomic(dir: &Path, path: &Path, map: &HashMap<String, Tensor>) -> Result<()> {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path.file_name().map(|f| f.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.{n}.tmp", std::process::id()));
    candle_core::safetensors::save(map, &tmp)?;
    std::fs::rename(&tmp, path).map_err(PredictorError::io(path))
}

/// The tensors of one cache file.
pub(crate) fn load(path: &Path) -> Result<HashMap<String, Tensor>> {
    candle_core::safetensors::load(path, &Device::Cpu)
        .map_err(|e| PredictorError::Format { path: path.to_path_buf(), reason: e.to_string() })
}

/// Tensor `name` of a cache file as f32, which must hold `n` values.
pub(crate) fn read(t: &HashMap<String, Tensor>, path: &Path, name: &str, n: usize) -> Result<Vec<f32>> {
    let bad = |reason: String| PredictorError::Format { path: path.to_path_buf(), reason };
    let v: Vec<f32> = t
        .get(name)
        .ok_or_else(|| bad(format!("no tensor {name:?}")))?
        .to_dtype(DType::F32)?
        .flatten_all()?
        .to_vec1()?;
    if v.len() != n { Err(bad(format!("{name} has {} values, expected {n}", v.len()))) } else { Ok(v) }
}

pub struct TokenCache {
    dir: PathBuf,
    pub info: CacheInfo,
}

impl TokenCache {
    /// Opens (creating or resetting) the cache of `memory_root` for an encoder with this grid and width.
    pub fn open(memory_root: &Path, model_id: &str, pool: usize, grid: [usize; 2], token_dim: usize) -> Result<Self> {
        let p = pool.max(1);
        let dir = memory_root.join("token_cache").join(format!("{}-pool{p}", sanitize(model_id)));
        let info = CacheInfo {
            model_id: model_id.into(),
            pool: p,
            grid: [grid[0] / p, grid[1] / p],
            token_dim,
            dtype: "f16".into(),
        };
        open_dir(&dir, &info)?;
        Ok(TokenCache { dir, info })
    }

    fn path(&self, entry_id: &str) -> PathBuf {
        self.dir.join(format!("{}.safetensors", sanitize(entry_id)))
    }

    pub fn get(&self, entry_id: &str) -> Result<Option<EntryTokens>> {
        let path = self.path(entry_id);
        if !path.exists() {
            return Ok(None);
        }
        let t = load(&path)?;
        let n = self.info.grid[0] * self.info.grid[1] * self.info.token_dim;
        Ok(Some(EntryTokens { tokens: read(&t, &path, "tokens", n)?, tokens_flip: read(&t, &path, "tokens_flip", n)? }))
    }

    pub fn put(&self, entry_id: &str, t: &EntryTokens) -> Result<()> {
        let shape = (self.info.grid[0] * self.info.grid[1], self.info.token_dim);
        let f16 =
            |v: &[f32]| -> Result<Tensor> { Ok(Tensor::from_slice(v, shape, &Device::Cpu)?.to_dtype(DType::F16)?) };
        let map =
            HashMap::from([("tokens".to_string(), f16(&t.tokens)?), ("tokens_flip".to_string(), f16(&t.tokens_flip)?)]);
        save_atomic(&self.dir, &self.path(entry_id), &map)
    }

    /// Tokens of every entry, encoding (crop and mirrored crop) only those not cached yet.
    pub fn get_or_build(
        &self,
        entries: &[MemoryEntry],
        encoder: &dyn ImageEncoder,
        mut progress: impl FnMut(usize),
    ) -> Result<Vec<EntryTokens>> {
        let mut out: Vec<Option<EntryTokens>> = entries.iter().map(|e| self.get(&e.entry_id)).collect::<Result<_>>()?;
        let missing: Vec<usize> = (0..entries.len()).filter(|&i| out[i].is_none()).collect();
        progress(entries.len() - missing.len());
        for chunk in missing.chunks(8) {
            let mut imgs: Vec<RgbImage> = Vec::new();
            for &i in chunk {
                let img = decode_crop(&entries[i])?;
                imgs.push(image::imageops::flip_horizontal(&img));
                imgs.insert(imgs.len() - 1, img);
            }
            let refs: Vec<&RgbImage> = imgs.iter().collect();
            let feats = encoder.encode(&refs)?;
            for (j, &i) in chunk.iter().enumerate() {
                let t = EntryTokens {
                    tokens: pool_tokens(&feats[2 * j], self.info.pool).0,
                    tokens_flip: pool_tokens(&feats[2 * j + 1], self.info.pool).0,
                };
                self.put(&entries[i].entry_id, &t)?;
                // Hand back what the cache holds (f16-rounded), so a first query and a repeat agree exactly.
                out[i] = Some(EntryTokens { tokens: f16_round(&t.tokens)?, tokens_flip: f16_round(&t.tokens_flip)? });
            }
            progress(chunk.len());
        }
        Ok(out.into_iter().map(|t| t.expect("filled above")).collect())
    }
}

/// `v` as stored: through f16 and back.
fn f16_round(v: &[f32]) -> Result<Vec<f32>> {
    Ok(Tensor::from_slice(v, v.len(), &Device::Cpu)?.to_dtype(DType::F16)?.to_dtype(DType::F32)?.to_vec1()?)
}

/// The entry's crop as RGB.
pub fn decode_crop(e: &MemoryEntry) -> Result<RgbImage> {
    image::load_from_memory(&e.crop_png)
        .map(|i| i.to_rgb8())
        .map_err(|err| PredictorError::Input(format!("entry {}: crop_png: {err}", e.entry_id)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feats() -> ImageFeatures {
        let tokens: Vec<f32> = (0..4 * 4 * 2).map(|i| i as f32).collect();
        ImageFeatures {
            global: vec![1.0],
            tokens,
            grid: [4, 4],
            token_dim: 2,
            patch: 14,
            input_size: [56, 56],
            content_box: [0.0, 0.0, 56.0, 56.0],
            source_size: [56, 56],
        }
    }

    #[test]
    fn pooling_averages_blocks() {
        let (p, g) = pool_tokens(&feats(), 2);
        assert_eq!(g, [2, 2]);
        // Block (0,0) holds tokens 0, 1, 4, 5: channel 0 values 0, 2, 8, 10.
        assert_eq!(p[0], 5.0);
        assert_eq!(p.len(), 8);
    }

    #[test]
    fn round_trips_in_f16_and_resets_on_model_change() {
        let dir = tempfile::tempdir().unwrap();
        let c = TokenCache::open(dir.path(), "model/a", 2, [4, 4], 2).unwrap();
        let t = EntryTokens { tokens: vec![0.5, 1.0, -2.0, 3.25, 0.0, 1.5, 2.0, 4.0], tokens_flip: vec![1.0; 8] };
        c.put("e1", &t).unwrap();
        let back = c.get("e1").unwrap().unwrap();
        assert_eq!(back.tokens, t.tokens); // these values are exact in f16
        assert!(c.get("e2").unwrap().is_none());
        let c2 = TokenCache::open(dir.path(), "model/a", 2, [4, 4], 2).unwrap();
        assert!(c2.get("e1").unwrap().is_some(), "same model: kept");
        // Same folder name, other layout (token width): the folder is rebuilt.
        let c3 = TokenCache::open(dir.path(), "model/a", 2, [4, 4], 3).unwrap();
        assert!(c3.get("e1").unwrap().is_none());
    }
}
