//! Global embeddings of a crop other than the backbone's [CLS]: pooled patch tokens, over the whole crop or
//! the object's mask only, for the retrieval study (issue 23: is [CLS] the weak link?).

use image::GrayImage;
use raap_models::ImageFeatures;
use serde::Serialize;

/// How one crop becomes one vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Pooling {
    /// The encoder's global embedding (DINOv2: the [CLS] token), what the memory stores and the index searches.
    Cls,
    /// Mean of the patch tokens.
    Mean,
    /// Generalised mean (p = 3) of the patch tokens, each clamped at a small positive floor (Radenović et al.).
    Gem,
    /// Mean of the patch tokens whose centre lies on the object's mask.
    MaskedMean,
}

pub const GEM_P: f32 = 3.0;

fn unit(mut v: Vec<f32>) -> Vec<f32> {
    let n = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if n > 0.0 {
        v.iter_mut().for_each(|x| *x /= n);
    }
    v
}

/// The crop pixel at the centre of token `(r, c)`.
fn token_centre_px(f: &ImageFeatures, r: usize, c: usize) -> [f32; 2] {
    let [x0, y0, x1, y1] = f.content_box;
    let (ix, iy) = ((c as f32 + 0.5) * f.patch as f32, (r as f32 + 0.5) * f.patch as f32);
    [(ix - x0) * f.source_size[0] as f32 / (x1 - x0), (iy - y0) * f.source_size[1] as f32 / (y1 - y0)]
}

/// The L2-normalised embedding of `f` by `pooling`; `mask` (crop-sized, non-zero = object) is used by
/// [`Pooling::MaskedMean`], which falls back to every token when no token centre lies on it.
pub fn embed(f: &ImageFeatures, mask: Option<&GrayImage>, pooling: Pooling) -> Vec<f32> {
    let d = f.token_dim;
    let [rows, cols] = f.grid;
    let tokens = |keep: &dyn Fn(usize, usize) -> bool| -> Vec<&[f32]> {
        (0..rows * cols).filter(|i| keep(i / cols, i % cols)).map(|i| &f.tokens[i * d..(i + 1) * d]).collect()
    };
    let mean = |ts: &[&[f32]], pow: f32| -> Vec<f32> {
        let mut out = vec![0.0f32; d];
        for t in ts {
            for (o, &x) in out.iter_mut().zip(t.iter()) {
                *o += if pow == 1.0 { x } else { x.max(1e-6).powf(pow) };
            }
        }
        out.iter().map(|s| s / ts.len().max(1) as f32).map(|m| if pow == 1.0 { m } else { m.powf(1.0 / pow) }).collect()
    };
    match pooling {
        Pooling::Cls => unit(f.global.clone()),
        Pooling::Mean => unit(mean(&tokens(&|_, _| true), 1.0)),
        Pooling::Gem => unit(mean(&tokens(&|_, _| true), GEM_P)),
        Pooling::MaskedMean => {
            let on = |r: usize, c: usize| {
                mask.is_some_and(|m| {
                    let [x, y] = token_centre_px(f, r, c);
                    let (x, y) = (x.floor() as u32, y.floor() as u32);
                    x < m.width() && y < m.height() && m.get_pixel(x, y)[0] > 0
                })
            };
            let masked = tokens(&on);
            let kept = if masked.is_empty() { tokens(&|_, _| true) } else { masked };
            unit(mean(&kept, 1.0))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::Luma;

    /// A 2×2 grid of 2-wide tokens over a 28×28 crop (patch 14, squashed: the content fills the input).
    fn feats() -> ImageFeatures {
        ImageFeatures {
            global: vec![3.0, 4.0],
            tokens: vec![1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 8.0],
            grid: [2, 2],
            token_dim: 2,
            patch: 14,
            input_size: [28, 28],
            content_box: [0.0, 0.0, 28.0, 28.0],
            source_size: [28, 28],
        }
    }

    #[test]
    fn poolings_differ_as_designed() {
        let f = feats();
        assert_eq!(embed(&f, None, Pooling::Cls), vec![0.6, 0.8]);
        // Mean (0.5, 2.25) → unit.
        let m = embed(&f, None, Pooling::Mean);
        let n = (0.25f32 + 2.25 * 2.25).sqrt();
        assert!((m[0] - 0.5 / n).abs() < 1e-6 && (m[1] - 2.25 / n).abs() < 1e-6);
        // GeM weighs the large 8 more than the mean does.
        assert!(embed(&f, None, Pooling::Gem)[1] > m[1]);
        // Only the top row on the mask: its tokens are (1, 0) twice.
        let mask = GrayImage::from_fn(28, 28, |_, y| Luma([if y < 14 { 255 } else { 0 }]));
        assert_eq!(embed(&f, Some(&mask), Pooling::MaskedMean), vec![1.0, 0.0]);
        // An empty mask falls back to every token.
        assert_eq!(embed(&f, Some(&GrayImage::new(28, 28)), Pooling::MaskedMean), m);
    }
}
