//! Contact transfer by dense correspondence (RAAP.md "Contact transfer").
//!
//! Dense features are the backbone's patch tokens, each L2-normalised (so no token's norm dominates an
//! interpolation), read at any sub-patch point by bilinear interpolation. The reference feature is the mean
//! over a small window around its contact; the query contact is the query pixel whose interpolated feature has
//! the highest cosine with it. Bilinear interpolation is linear in the tokens, so per pixel the dot product is
//! the interpolated per-token dots and the squared norm the interpolated 4×4 Gram of the cell's corners: the
//! search over every crop pixel costs O(1) per pixel instead of O(d).

use image::GrayImage;
use raap_models::ImageFeatures;
use raap_schemas::CropBox;

use crate::{PredictorError, Result};

/// Patch tokens of one image, normalised, with the geometry to read them at source pixels.
#[derive(Debug, Clone)]
pub struct DenseFeatures {
    tokens: Vec<f32>,
    rows: usize,
    cols: usize,
    dim: usize,
    feats: ImageFeatures,
}

/// Options of [`transfer_contact`].
#[derive(Debug, Clone)]
pub struct TransferOptions<'a> {
    /// Half-size of the reference window, in reference source pixels (a 3×3 sample grid spans it).
    pub window_px: f32,
    /// Only query pixels where this crop-sized mask is non-zero are candidates.
    pub query_mask: Option<&'a GrayImage>,
}

impl Default for TransferOptions<'_> {
    fn default() -> Self {
        TransferOptions { window_px: 4.0, query_mask: None }
    }
}

/// A transferred point: where in the query source image, and its cosine similarity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transfer {
    pub query_px: [f32; 2],
    pub cosine: f32,
}

impl DenseFeatures {
    pub fn new(feats: &ImageFeatures) -> Result<Self> {
        let [rows, cols] = feats.grid;
        let dim = feats.token_dim;
        if rows < 2 || cols < 2 || dim == 0 || feats.tokens.len() != rows * cols * dim {
            return Err(PredictorError::Input(format!(
                "patch tokens: {} floats for a {rows}x{cols} grid of {dim}-d tokens (need ≥ 2x2)",
                feats.tokens.len()
            )));
        }
        let mut tokens = feats.tokens.clone();
        for t in tokens.chunks_exact_mut(dim) {
            raap_models::similarity::l2_normalize(t);
        }
        Ok(DenseFeatures { tokens, rows, cols, dim, feats: feats.clone() })
    }

    pub fn source_size(&self) -> [u32; 2] {
        self.feats.source_size
    }

    fn token(&self, r: usize, c: usize) -> &[f32] {
        let i = (r * self.cols + c) * self.dim;
        &self.tokens[i..i + self.dim]
    }

    /// The cell (top-left corner token) and bilinear weights for a source pixel point.
    fn cell(&self, x: f32, y: f32) -> (usize, usize, [f32; 4]) {
        let (gx, gy) = self.feats.source_px_to_grid(x, y);
        let gx = gx.clamp(0.0, (self.cols - 1) as f32);
        let gy = gy.clamp(0.0, (self.rows - 1) as f32);
        let c0 = (gx.floor() as usize).min(self.cols - 2);
        let r0 = (gy.floor() as usize).min(self.rows - 2);
        let (fx, fy) = (gx - c0 as f32, gy - r0 as f32);
        (r0, c0, [(1.0 - fx) * (1.0 - fy), fx * (1.0 - fy), (1.0 - fx) * fy, fx * fy])
    }

    /// The interpolated (not renormalised) feature at a source pixel point.
    pub fn sample(&self, x: f32, y: f32) -> Vec<f32> {
        let (r0, c0, w) = self.cell(x, y);
        let mut out = vec![0.0; self.dim];
        for (k, (dr, dc)) in [(0, 0), (0, 1), (1, 0), (1, 1)].into_iter().enumerate() {
            for (o, t) in out.iter_mut().zip(self.token(r0 + dr, c0 + dc)) {
                *o += w[k] * t;
            }
        }
        out
    }

    /// Mean feature over a 3×3 grid of points spanning `±half_px` around `(x, y)`, clamped to the image.
    pub fn window(&self, x: f32, y: f32, half_px: f32) -> Vec<f32> {
        let [w, h] = self.feats.source_size.map(|v| v as f32);
        let mut out = vec![0.0; self.dim];
        for dy in [-1.0, 0.0, 1.0] {
            for dx in [-1.0, 0.0, 1.0] {
                let s = self.sample((x + dx * half_px).clamp(0.0, w), (y + dy * half_px).clamp(0.0, h));
                out.iter_mut().zip(&s).for_each(|(o, v)| *o += v / 9.0);
            }
        }
        out
    }

    /// The source pixel (centre, continuous coordinates) whose feature has the highest cosine with `feat`.
    pub fn best_match(&self, feat: &[f32], mask: Option<&GrayImage>) -> Result<Transfer> {
        if feat.len() != self.dim {
            return Err(PredictorError::Input(format!("feature has {} values, tokens {}", feat.len(), self.dim)));
        }
        let [sw, sh] = self.feats.source_size;
        if let Some(m) = mask
            && m.dimensions() != (sw, sh)
        {
            return Err(PredictorError::Input(format!("mask is {:?}, query crop is {sw}x{sh}", m.dimensions())));
        }
        let dots: Vec<f32> = self.tokens.chunks_exact(self.dim).map(|t| dot(t, feat)).collect();
        // Per cell, the Gram matrix of its 4 corner tokens, computed lazily (most cells are visited).
        let mut grams: Vec<Option<[[f32; 4]; 4]>> = vec![None; self.rows * self.cols];
        let mut best = Transfer { query_px: [f32::NAN; 2], cosine: f32::NEG_INFINITY };
        for py in 0..sh {
            for px in 0..sw {
                if mask.is_some_and(|m| m.get_pixel(px, py)[0] == 0) {
                    continue;
                }
                let (x, y) = (px as f32 + 0.5, py as f32 + 0.5);
                let (r0, c0, w) = self.cell(x, y);
                let idx = [(r0, c0), (r0, c0 + 1), (r0 + 1, c0), (r0 + 1, c0 + 1)].map(|(r, c)| r * self.cols + c);
                let g = grams[r0 * self.cols + c0].get_or_insert_with(|| {
                    let mut g = [[0.0; 4]; 4];
                    for i in 0..4 {
                        for j in i..4 {
                            let v = dot(self.token_at(idx[i]), self.token_at(idx[j]));
                            g[i][j] = v;
                            g[j][i] = v;
                        }
                    }
                    g
                });
                let d: f32 = (0..4).map(|i| w[i] * dots[idx[i]]).sum();
                let n2: f32 = (0..4).map(|i| (0..4).map(|j| w[i] * w[j] * g[i][j]).sum::<f32>()).sum();
                let cos = d / n2.max(1e-12).sqrt();
                if cos > best.cosine {
                    best = Transfer { query_px: [x, y], cosine: cos };
                }
            }
        }
        if !best.cosine.is_finite() {
            return Err(PredictorError::Input("the query mask selects no pixel".into()));
        }
        Ok(best)
    }

    fn token_at(&self, i: usize) -> &[f32] {
        &self.tokens[i * self.dim..(i + 1) * self.dim]
    }
}

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Transfers the reference contact (reference source pixels) to the query (query source pixels).
pub fn transfer_contact(
    query: &DenseFeatures,
    reference: &DenseFeatures,
    ref_contact_px: [f32; 2],
    opts: &TransferOptions<'_>,
) -> Result<Transfer> {
    let f = reference.window(ref_contact_px[0], ref_contact_px[1], opts.window_px);
    query.best_match(&f, opts.query_mask)
}

/// Maps a point in crop-image pixels to full-frame pixels (the crop image may have been resized from its box).
pub fn crop_px_to_frame(crop_box: &CropBox, crop_size: [u32; 2], px: [f32; 2]) -> [f32; 2] {
    let sx = crop_box.width() as f32 / crop_size[0].max(1) as f32;
    let sy = crop_box.height() as f32 / crop_size[1].max(1) as f32;
    [crop_box.x0 as f32 + px[0] * sx, crop_box.y0 as f32 + px[1] * sy]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 4×4 grid of one-hot-ish tokens over a 56×56 squashed image: token (r, c) = e_{r*4+c}.
    fn onehot_feats() -> ImageFeatures {
        let (rows, cols, dim) = (4, 4, 16);
        let mut tokens = vec![0.0; rows * cols * dim];
        for i in 0..rows * cols {
            tokens[i * dim + i] = 1.0;
        }
        ImageFeatures {
            global: vec![1.0],
            tokens,
            grid: [rows, cols],
            token_dim: dim,
            patch: 14,
            input_size: [56, 56],
            content_box: [0.0, 0.0, 56.0, 56.0],
            source_size: [112, 112],
        }
    }

    #[test]
    fn matches_token_centres_exactly() {
        let d = DenseFeatures::new(&onehot_feats()).unwrap();
        // Token (1, 2) has its centre at input (35, 21) = source (70, 42).
        let t = d.best_match(&d.sample(70.0, 42.0), None).unwrap();
        assert!((t.query_px[0] - 70.0).abs() <= 1.0 && (t.query_px[1] - 42.0).abs() <= 1.0, "{t:?}");
        assert!(t.cosine > 0.99, "{t:?}");
    }

    #[test]
    fn mask_restricts_the_search() {
        let d = DenseFeatures::new(&onehot_feats()).unwrap();
        let mut mask = GrayImage::new(112, 112);
        for y in 0..112 {
            for x in 0..56 {
                mask.put_pixel(x, y, image::Luma([255]));
            }
        }
        let t = d.best_match(&d.sample(98.0, 42.0), Some(&mask)).unwrap();
        assert!(t.query_px[0] < 56.0, "{t:?}");
        let empty = GrayImage::new(112, 112);
        assert!(d.best_match(&d.sample(98.0, 42.0), Some(&empty)).is_err());
    }

    #[test]
    fn crop_to_frame_scales_and_offsets() {
        let b = CropBox { x0: 100, y0: 50, x1: 300, y1: 150 };
        assert_eq!(crop_px_to_frame(&b, [100, 50], [10.0, 20.0]), [120.0, 90.0]);
    }
}
