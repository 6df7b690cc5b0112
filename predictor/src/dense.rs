//! Contact transfer by dense correspondence (the RAAP paper, "Contact transfer").
//!
//! Dense features are the backbone's patch tokens, each L2-normalised (so no token's norm dominates an
//! interpolation), read at any sub-patch point by bilinear interpolation. The reference feature is the mean
//! over a small window around its contact; the query contact is the query pixel whose interpolated feature has
//! the highest cosine with it. Bilinear interpolation is linear in the tokens, so per pixel the dot product is
//! the interpolated per-token dots and the squared norm the interpolated 4×4 Gram of the cell's corners: the
//! search over every crop pixel costs O(1) per pixel instead of O(d).
//!
//! Mirroring: DINOv2's last-layer tokens carry absolute position, so between an image and its mirror the
//! unmirrored place wins. When the reference also has the features of its horizontally mirrored crop
//! ([`DenseFeatures::with_mirror`]), the mirrored contact's feature is searched too and the higher cosine
//! peak is kept: the positional part then agrees with the query in whichever orientation it is.

use image::{GrayImage, RgbImage, imageops};
use raap_models::{ImageEncoder, ImageFeatures};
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
    /// Features of the horizontally mirrored image (same size), when computed.
    mirror: Option<Box<DenseFeatures>>,
}

/// Options of [`transfer_contact`].
#[derive(Debug, Clone)]
pub struct TransferOptions<'a> {
    /// Half-size of the reference window, in reference source pixels (a 3×3 sample grid spans it).
    pub window_px: f32,
    /// Only query pixels where this crop-sized mask is non-zero are candidates.
    pub query_mask: Option<&'a GrayImage>,
    /// Also search the mirrored reference's contact feature when the reference has mirror features.
    pub mirror: bool,
    /// Sub-pixel refinement: the cosine-weighted mean (softargmax) over this radius around the peak; 0 = off.
    pub refine_px: f32,
    /// Temperature of the softargmax (in cosine units).
    pub refine_temperature: f32,
}

impl Default for TransferOptions<'_> {
    fn default() -> Self {
        TransferOptions { window_px: 4.0, query_mask: None, mirror: true, refine_px: 0.0, refine_temperature: 0.02 }
    }
}

/// A transferred point: where in the query source image, and its cosine similarity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transfer {
    pub query_px: [f32; 2],
    pub cosine: f32,
    /// The match came from the mirrored reference (the query shows the object mirrored).
    pub mirrored: bool,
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
        Ok(DenseFeatures { tokens, rows, cols, dim, feats: feats.clone(), mirror: None })
    }

    /// Dense features with those of the horizontally mirrored image (`mirrored`, encoded from the flipped image).
    pub fn with_mirror(feats: &ImageFeatures, mirrored: &ImageFeatures) -> Result<Self> {
        if feats.source_size != mirrored.source_size {
            return Err(PredictorError::Input(format!(
                "mirror features are of a {:?} image, the image is {:?}",
                mirrored.source_size, feats.source_size
            )));
        }
        let mut d = DenseFeatures::new(feats)?;
        d.mirror = Some(Box::new(DenseFeatures::new(mirrored)?));
        Ok(d)
    }

    /// Encodes `images` (with their mirrors in the same batches when `mirror`) into dense features.
    pub fn encode(encoder: &dyn ImageEncoder, images: &[&RgbImage], mirror: bool) -> Result<Vec<Self>> {
        if !mirror {
            return encoder.encode(images)?.iter().map(DenseFeatures::new).collect();
        }
        let flipped: Vec<RgbImage> = images.iter().map(|i| imageops::flip_horizontal(*i)).collect();
        let all: Vec<&RgbImage> = images.iter().copied().chain(flipped.iter()).collect();
        let feats = encoder.encode(&all)?;
        let (plain, mirrored) = feats.split_at(images.len());
        plain.iter().zip(mirrored).map(|(f, m)| DenseFeatures::with_mirror(f, m)).collect()
    }

    /// Source pixels per patch token along x (the correspondence's native resolution).
    pub fn source_px_per_patch(&self) -> f32 {
        let [x0, _, x1, _] = self.feats.content_box;
        self.feats.patch as f32 * self.feats.source_size[0] as f32 / (x1 - x0).max(1e-6)
    }

    /// The mirrored image's features (see [`DenseFeatures::with_mirror`]).
    pub fn mirrored(&self) -> Result<&DenseFeatures> {
        self.mirror.as_deref().ok_or_else(|| PredictorError::Input("no mirror features were computed".into()))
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
        Ok(self.best_matches(&[feat], mask)?[0])
    }

    /// [`DenseFeatures::best_match`] for several features in one pass (the cells' Gram matrices are shared).
    pub fn best_matches(&self, feats: &[&[f32]], mask: Option<&GrayImage>) -> Result<Vec<Transfer>> {
        if let Some(f) = feats.iter().find(|f| f.len() != self.dim) {
            return Err(PredictorError::Input(format!("feature has {} values, tokens {}", f.len(), self.dim)));
        }
        let [sw, sh] = self.feats.source_size;
        if let Some(m) = mask
            && m.dimensions() != (sw, sh)
        {
            return Err(PredictorError::Input(format!("mask is {:?}, query crop is {sw}x{sh}", m.dimensions())));
        }
        let n = self.rows * self.cols;
        // dots[i * n + t]: feature i against token t.
        let dots: Vec<f32> =
            feats.iter().flat_map(|f| self.tokens.chunks_exact(self.dim).map(move |t| dot(t, f))).collect();
        // Per cell, the Gram matrix of its 4 corner tokens, computed lazily (most cells are visited).
        let mut grams: Vec<Option<[[f32; 4]; 4]>> = vec![None; n];
        let none = Transfer { query_px: [f32::NAN; 2], cosine: f32::NEG_INFINITY, mirrored: false };
        let mut best = vec![none; feats.len()];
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
                let n2: f32 = (0..4).map(|i| (0..4).map(|j| w[i] * w[j] * g[i][j]).sum::<f32>()).sum();
                let inv = 1.0 / n2.max(1e-12).sqrt();
                for (k, b) in best.iter_mut().enumerate() {
                    let d: f32 = (0..4).map(|i| w[i] * dots[k * n + idx[i]]).sum();
                    if d * inv > b.cosine {
                        *b = Transfer { query_px: [x, y], cosine: d * inv, mirrored: false };
                    }
                }
            }
        }
        if !best[0].cosine.is_finite() {
            return Err(PredictorError::Input("the query mask selects no pixel".into()));
        }
        Ok(best)
    }

    /// How well `other`'s tokens find a match here: the mean over its tokens of the best cosine with ours.
    /// Between an image and a mirrored view, the view in the same orientation agrees more (content and the
    /// tokens' positional part both match), so comparing it for a reference and its mirror tells orientation.
    pub fn agreement(&self, other: &DenseFeatures) -> Result<f32> {
        if other.dim != self.dim {
            return Err(PredictorError::Input(format!("token widths differ: {} vs {}", other.dim, self.dim)));
        }
        let dev = candle_core::Device::Cpu;
        let a = candle_core::Tensor::from_slice(&self.tokens, (self.rows * self.cols, self.dim), &dev)?;
        let b = candle_core::Tensor::from_slice(&other.tokens, (other.rows * other.cols, other.dim), &dev)?;
        Ok(b.matmul(&a.t()?)?.max(1)?.mean_all()?.to_scalar::<f32>()?)
    }

    /// Cosine of `feat` with the interpolated feature at a source pixel point.
    fn cosine_at(&self, feat: &[f32], x: f32, y: f32) -> f32 {
        let s = self.sample(x, y);
        dot(&s, feat) / dot(&s, &s).max(1e-12).sqrt()
    }

    /// The softargmax of the cosine over pixels within `refine_px` of the peak (and inside the mask).
    fn soft_argmax(&self, feat: &[f32], peak: Transfer, opts: &TransferOptions<'_>) -> [f32; 2] {
        let [sw, sh] = self.feats.source_size;
        let r = opts.refine_px;
        let [cx, cy] = peak.query_px;
        let (mut sx, mut sy, mut sw_) = (0.0, 0.0, 0.0);
        let (x0, x1) = ((cx - r).floor().max(0.0) as u32, ((cx + r).ceil() as u32).min(sw));
        let (y0, y1) = ((cy - r).floor().max(0.0) as u32, ((cy + r).ceil() as u32).min(sh));
        for py in y0..y1 {
            for px in x0..x1 {
                let (x, y) = (px as f32 + 0.5, py as f32 + 0.5);
                if (x - cx).hypot(y - cy) > r || opts.query_mask.is_some_and(|m| m.get_pixel(px, py)[0] == 0) {
                    continue;
                }
                let w = ((self.cosine_at(feat, x, y) - peak.cosine) / opts.refine_temperature).exp();
                (sx, sy, sw_) = (sx + w * x, sy + w * y, sw_ + w);
            }
        }
        if sw_ > 0.0 { [sx / sw_, sy / sw_] } else { peak.query_px }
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
    let [x, y] = ref_contact_px;
    let mirrored = match reference.mirror.as_deref().filter(|_| opts.mirror) {
        Some(m) => {
            let [plain, mirror] = [reference, m].map(|r| query.agreement(r));
            mirror? > plain?
        }
        None => false,
    };
    let f = match (mirrored, reference.mirror.as_deref()) {
        (true, Some(m)) => m.window(reference.feats.source_size[0] as f32 - x, y, opts.window_px),
        _ => reference.window(x, y, opts.window_px),
    };
    let mut best = Transfer { mirrored, ..query.best_match(&f, opts.query_mask)? };
    if opts.refine_px > 0.0 {
        best.query_px = query.soft_argmax(&f, best, opts);
    }
    Ok(best)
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

    /// Tokens = content one-hot + a heavier position one-hot (as DINOv2's carry absolute position); with
    /// `mirror` the content is that of the horizontally mirrored image, the position is not.
    fn positional_feats(mirror: bool) -> ImageFeatures {
        let mut f = onehot_feats();
        let (n, dim) = (16, 32);
        f.tokens = vec![0.0; n * dim];
        f.token_dim = dim;
        for r in 0..4 {
            for c in 0..4 {
                let content = r * 4 + if mirror { 3 - c } else { c };
                f.tokens[(r * 4 + c) * dim + content] = 1.0;
                f.tokens[(r * 4 + c) * dim + 16 + r * 4 + c] = 1.2;
            }
        }
        f
    }

    #[test]
    fn a_mirrored_query_is_matched_through_the_mirror() {
        let reference = DenseFeatures::with_mirror(&positional_feats(false), &positional_feats(true)).unwrap();
        // Within 3 px: a token is 28 source px wide here, the wrong side 28 px away.
        let near = |t: Transfer, p: [f32; 2]| (t.query_px[0] - p[0]).hypot(t.query_px[1] - p[1]) <= 3.0;
        // Token (1, 1) is at source (42, 42); in the mirrored query its content is at (112 − 42, 42).
        let flipped = DenseFeatures::new(&positional_feats(true)).unwrap();
        let t = transfer_contact(&flipped, &reference, [42.0, 42.0], &TransferOptions::default()).unwrap();
        assert!(t.mirrored && near(t, [70.0, 42.0]), "{t:?}");
        // Without the mirror search the positional part pulls it off the mirrored place (towards the unmirrored).
        let off = TransferOptions { mirror: false, ..Default::default() };
        let t = transfer_contact(&flipped, &reference, [42.0, 42.0], &off).unwrap();
        assert!(!t.mirrored && t.query_px[0] < 60.0, "{t:?}");
        // An unmirrored query stays unmirrored.
        let same = DenseFeatures::new(&positional_feats(false)).unwrap();
        let t = transfer_contact(&same, &reference, [42.0, 42.0], &TransferOptions::default()).unwrap();
        assert!(!t.mirrored && near(t, [42.0, 42.0]), "{t:?}");
        let small = ImageFeatures { source_size: [56, 56], ..positional_feats(true) };
        assert!(DenseFeatures::with_mirror(&positional_feats(false), &small).is_err());
    }

    #[test]
    fn crop_to_frame_scales_and_offsets() {
        let b = CropBox { x0: 100, y0: 50, x1: 300, y1: 150 };
        assert_eq!(crop_px_to_frame(&b, [100, 50], [10.0, 20.0]), [120.0, 90.0]);
    }
}
