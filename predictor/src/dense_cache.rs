//! Full-grid reference tokens cached per memory entry, so a query's contact transfer reads its references'
//! dense features instead of running the backbone on their crops (two passes a query: crop and mirror).
//!
//! ```text
//! <memory>/token_cache/<model id>-dense/cache.json               what the files hold (checked on open)
//! <memory>/token_cache/<model id>-dense/<entry id>.safetensors   "tokens", "tokens_flip": (rows·cols)×D f16,
//!                                                                "geometry": 9 f32 (see GEOMETRY)
//! ```
//! Filled lazily by queries (each entry the first time it is a top reference) or at once by
//! `raap-query cache`. With DINOv2-S at 224² an entry is 2 × 256 × 384 × 2 B ≈ 393 KB (1 800 entries ≈ 0.7 GB).

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor};
use image::RgbImage;
use raap_models::{ImageEncoder, ImageFeatures};
use raap_schemas::MemoryEntry;
use serde::{Deserialize, Serialize};

use crate::cache::{decode_crop, load, open_dir, read, sanitize, save_atomic};
use crate::{DenseFeatures, PredictorError, Result};

/// What the "geometry" tensor holds, in order: the patch (px), the model input width and height (px), the
/// content box x0, y0, x1, y1 (input px) and the source crop's width and height (px).
const GEOMETRY: usize = 9;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct DenseInfo {
    model_id: String,
    /// Token grid `[rows, cols]`.
    grid: [usize; 2],
    token_dim: usize,
    dtype: String,
}

pub struct DenseCache {
    dir: PathBuf,
    info: DenseInfo,
    /// False when the folder could not be made ready (a read-only memory): nothing is read or written, and
    /// queries encode their references as before.
    usable: bool,
}

fn geometry(f: &ImageFeatures) -> [f32; GEOMETRY] {
    let [x0, y0, x1, y1] = f.content_box;
    let ([iw, ih], [sw, sh]) = (f.input_size, f.source_size);
    [f.patch as f32, iw as f32, ih as f32, x0, y0, x1, y1, sw as f32, sh as f32]
}

impl DenseCache {
    /// Opens (creating or resetting) the dense cache of `memory_root` for an encoder with this grid and width;
    /// a folder that cannot be made ready is warned about and the cache is left unused.
    pub fn open(memory_root: &Path, model_id: &str, grid: [usize; 2], token_dim: usize) -> Result<Self> {
        let dir = memory_root.join("token_cache").join(format!("{}-dense", sanitize(model_id)));
        let info = DenseInfo { model_id: model_id.into(), grid, token_dim, dtype: "f16".into() };
        let usable = match open_dir(&dir, &info) {
            Ok(()) => true,
            Err(e) => {
                tracing::warn!(dir = %dir.display(), "dense token cache unavailable, references are encoded per query: {e}");
                false
            }
        };
        Ok(DenseCache { dir, info, usable })
    }

    fn path(&self, entry_id: &str) -> PathBuf {
        self.dir.join(format!("{}.safetensors", sanitize(entry_id)))
    }

    /// The entry's dense features with their mirror's, if cached.
    pub fn get(&self, entry_id: &str) -> Result<Option<DenseFeatures>> {
        let path = self.path(entry_id);
        if !self.usable || !path.exists() {
            return Ok(None);
        }
        let t = load(&path)?;
        let [rows, cols] = self.info.grid;
        let n = rows * cols * self.info.token_dim;
        let g = read(&t, &path, "geometry", GEOMETRY)?;
        let feats = |name: &str| -> Result<ImageFeatures> {
            Ok(ImageFeatures {
                global: Vec::new(),
                tokens: read(&t, &path, name, n)?,
                grid: self.info.grid,
                token_dim: self.info.token_dim,
                patch: g[0] as u32,
                input_size: [g[1] as u32, g[2] as u32],
                content_box: [g[3], g[4], g[5], g[6]],
                source_size: [g[7] as u32, g[8] as u32],
            })
        };
        DenseFeatures::with_mirror(&feats("tokens")?, &feats("tokens_flip")?).map(Some)
    }

    /// Stores the features of an entry's crop and of its mirror image.
    pub fn put(&self, entry_id: &str, plain: &ImageFeatures, mirrored: &ImageFeatures) -> Result<()> {
        if !self.usable {
            return Err(PredictorError::Input(format!("the dense token cache {} is unavailable", self.dir.display())));
        }
        let shape = (self.info.grid[0] * self.info.grid[1], self.info.token_dim);
        for f in [plain, mirrored] {
            if f.grid != self.info.grid || f.token_dim != self.info.token_dim {
                return Err(PredictorError::Input(format!(
                    "entry {entry_id}: tokens of a {:?} grid, {} wide; the cache holds {:?}, {} wide",
                    f.grid, f.token_dim, self.info.grid, self.info.token_dim
                )));
            }
        }
        let f16 =
            |v: &[f32]| -> Result<Tensor> { Ok(Tensor::from_slice(v, shape, &Device::Cpu)?.to_dtype(DType::F16)?) };
        let map = HashMap::from([
            ("tokens".to_string(), f16(&plain.tokens)?),
            ("tokens_flip".to_string(), f16(&mirrored.tokens)?),
            ("geometry".to_string(), Tensor::from_slice(&geometry(plain), GEOMETRY, &Device::Cpu)?),
        ]);
        save_atomic(&self.dir, &self.path(entry_id), &map)
    }

    /// Whether the entry's features are cached.
    pub fn contains(&self, entry_id: &str) -> bool {
        self.usable && self.path(entry_id).exists()
    }

    /// The features of each entry's crop and of its mirror image, fresh from the encoder (one batch).
    fn encode(entries: &[&MemoryEntry], encoder: &dyn ImageEncoder) -> Result<Vec<(ImageFeatures, ImageFeatures)>> {
        let crops = entries.iter().map(|e| decode_crop(e)).collect::<Result<Vec<RgbImage>>>()?;
        let flipped: Vec<RgbImage> = crops.iter().map(image::imageops::flip_horizontal).collect();
        let mut feats = encoder.encode(&crops.iter().chain(&flipped).collect::<Vec<_>>())?;
        let mirrored = feats.split_off(crops.len());
        Ok(feats.into_iter().zip(mirrored).collect())
    }

    /// Encodes and stores every entry not cached yet, 8 at a time; returns how many were encoded.
    /// `progress` gets the entries done since its last call.
    pub fn fill(
        &self,
        entries: &[&MemoryEntry],
        encoder: &dyn ImageEncoder,
        mut progress: impl FnMut(usize),
    ) -> Result<usize> {
        let missing: Vec<&MemoryEntry> = entries.iter().copied().filter(|e| !self.contains(&e.entry_id)).collect();
        progress(entries.len() - missing.len());
        for chunk in missing.chunks(8) {
            for (e, (plain, mirrored)) in chunk.iter().zip(Self::encode(chunk, encoder)?) {
                self.put(&e.entry_id, &plain, &mirrored)?;
            }
            progress(chunk.len());
        }
        Ok(missing.len())
    }

    /// Dense features of a few entries (a query's references), encoding those not cached yet in one batch and
    /// storing them; returns them with how many were encoded. A cache that cannot be written (a read-only
    /// memory) is warned about and the fresh features are used.
    pub fn get_or_build(
        &self,
        entries: &[&MemoryEntry],
        encoder: &dyn ImageEncoder,
    ) -> Result<(Vec<DenseFeatures>, usize)> {
        let mut out: Vec<Option<DenseFeatures>> =
            entries.iter().map(|e| self.get(&e.entry_id)).collect::<Result<_>>()?;
        let missing: Vec<usize> = (0..entries.len()).filter(|&i| out[i].is_none()).collect();
        if !missing.is_empty() {
            let fresh = Self::encode(&missing.iter().map(|&i| entries[i]).collect::<Vec<_>>(), encoder)?;
            for (&i, (plain, mirrored)) in missing.iter().zip(&fresh) {
                let id = &entries[i].entry_id;
                // Hand back what the cache holds (f16-rounded), so a first query and a repeat agree exactly.
                out[i] = Some(match self.put(id, plain, mirrored).and_then(|()| self.get(id)) {
                    Ok(Some(d)) => d,
                    other => {
                        let why = other.err().map_or("gone after writing".to_string(), |e| e.to_string());
                        tracing::warn!(entry = %id, "dense token cache not written: {why}");
                        DenseFeatures::with_mirror(plain, mirrored)?
                    }
                });
            }
        }
        Ok((out.into_iter().map(|d| d.expect("cached or fresh")).collect(), missing.len()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feats(offset: f32) -> ImageFeatures {
        ImageFeatures {
            global: vec![1.0],
            tokens: (0..3 * 2 * 2).map(|i| i as f32 * 0.5 + offset).collect(),
            grid: [3, 2],
            token_dim: 2,
            patch: 14,
            input_size: [28, 42],
            content_box: [0.0, 0.0, 28.0, 30.0],
            source_size: [40, 43],
        }
    }

    #[test]
    fn round_trips_tokens_and_geometry() {
        let dir = tempfile::tempdir().unwrap();
        let c = DenseCache::open(dir.path(), "model/a", [3, 2], 2).unwrap();
        assert!(c.get("e1").unwrap().is_none());
        let (plain, mirrored) = (feats(0.0), feats(1.0));
        c.put("e1", &plain, &mirrored).unwrap();
        let back = c.get("e1").unwrap().unwrap();
        let want = DenseFeatures::with_mirror(&plain, &mirrored).unwrap();
        // Halves are exact in f16, so the cached features read as the fresh ones at every point, mirror included.
        for (x, y) in [(0.0, 0.0), (13.5, 20.0), (39.0, 42.0)] {
            assert_eq!(back.sample(x, y), want.sample(x, y));
            assert_eq!(back.mirrored().unwrap().sample(x, y), want.mirrored().unwrap().sample(x, y));
        }
        assert_eq!(back.source_size(), [40, 43]);
        assert_eq!(back.source_px_per_patch(), want.source_px_per_patch());
        // Another grid: refused, and another layout resets the folder.
        assert!(c.put("e2", &ImageFeatures { grid: [2, 3], ..feats(0.0) }, &mirrored).is_err());
        let c2 = DenseCache::open(dir.path(), "model/a", [3, 2], 4).unwrap();
        assert!(c2.get("e1").unwrap().is_none());
    }

    #[test]
    fn a_memory_it_cannot_write_to_leaves_the_cache_unused() {
        // A file where the memory folder should be: the cache folder cannot be made (as on a read-only memory).
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("not_a_folder");
        std::fs::write(&root, b"").unwrap();
        let c = DenseCache::open(&root, "model/a", [3, 2], 2).unwrap();
        assert!(c.put("e1", &feats(0.0), &feats(1.0)).is_err());
        assert!(c.get("e1").unwrap().is_none());
        assert!(!c.contains("e1"));
    }
}
