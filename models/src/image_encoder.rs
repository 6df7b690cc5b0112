use crate::Result;
use crate::preprocess::ContentBox;
use image::RgbImage;
use raap_schemas::ModelInfo;
use serde::{Deserialize, Serialize};

/// How an encoder's global (retrieval) embedding is formed.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GlobalFrom {
    /// The first output token ([CLS] of DINOv2 and CLIP vision towers).
    FirstToken,
    /// The mean of the patch tokens (models without a [CLS], e.g. SigLIP's last hidden state).
    MeanPatches,
    /// A separate graph output of shape B×D (CLIP's `image_embeds`, SigLIP's `pooler_output`).
    Output(String),
}

/// What an image encoder gives for one image.
#[derive(Debug, Clone)]
pub struct ImageFeatures {
    /// The global embedding, L2-normalised (cosine = dot product).
    pub global: Vec<f32>,
    /// Patch tokens, row-major over the grid, `token_dim` floats each, as the model gave them.
    pub tokens: Vec<f32>,
    /// Token grid `[rows, cols]`; each token covers `patch × patch` input pixels.
    pub grid: [usize; 2],
    pub token_dim: usize,
    pub patch: u32,
    /// Model input `[width, height]` in pixels and where the source image lies in it.
    pub input_size: [u32; 2],
    pub content_box: ContentBox,
    /// The source image's `[width, height]` in pixels.
    pub source_size: [u32; 2],
}

impl ImageFeatures {
    /// The patch token at grid row `r`, column `c`.
    pub fn token(&self, r: usize, c: usize) -> &[f32] {
        let i = (r * self.grid[1] + c) * self.token_dim;
        &self.tokens[i..i + self.token_dim]
    }

    /// Maps a source-image pixel `(x, y)` to continuous token-grid coordinates `(col, row)`, token centres
    /// at integers (used by dense correspondence).
    pub fn source_px_to_grid(&self, x: f32, y: f32) -> (f32, f32) {
        let [x0, y0, x1, y1] = self.content_box;
        let ix = x0 + x * (x1 - x0) / self.source_size[0] as f32;
        let iy = y0 + y * (y1 - y0) / self.source_size[1] as f32;
        (ix / self.patch as f32 - 0.5, iy / self.patch as f32 - 0.5)
    }
}

/// An image encoder: one global embedding and a grid of patch tokens per image.
pub trait ImageEncoder: Send + Sync {
    /// Model id and preprocessing, as recorded in a memory's metadata.
    fn info(&self) -> ModelInfo;
    /// Length of the global embedding.
    fn dim(&self) -> usize;
    /// Encodes images, batching internally; one result per input, in order.
    fn encode(&self, images: &[&RgbImage]) -> Result<Vec<ImageFeatures>>;
}
