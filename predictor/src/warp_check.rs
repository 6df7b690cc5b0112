//! Contact transfer measured on real photos under known warps (crop, scale, horizontal flip): reference
//! points on a grid are transferred to the warped image and compared with where the warp sends them.

use image::{RgbImage, imageops};
use raap_models::ImageEncoder;
use serde::Serialize;

use crate::Result;
use crate::dense::{DenseFeatures, TransferOptions, transfer_contact};

/// A known warp from reference pixels to query pixels.
#[derive(Debug, Clone, Copy, Serialize)]
pub enum Warp {
    /// Keep `[x0, y0, x1, y1]` as fractions of the image.
    Crop([f32; 4]),
    Scale(f32),
    FlipH,
    /// Crop, then scale.
    CropScale([f32; 4], f32),
}

impl Warp {
    pub fn name(&self) -> String {
        match self {
            Warp::Crop(_) => "crop".into(),
            Warp::Scale(s) => format!("scale {s}"),
            Warp::FlipH => "flip".into(),
            Warp::CropScale(_, s) => format!("crop+scale {s}"),
        }
    }

    /// The warped image and a map from reference pixels to query pixels (None outside the query).
    #[allow(clippy::type_complexity)]
    pub fn apply(&self, img: &RgbImage) -> (RgbImage, Box<dyn Fn([f32; 2]) -> Option<[f32; 2]>>) {
        let (w, h) = img.dimensions();
        match *self {
            Warp::Crop(f) | Warp::CropScale(f, _) => {
                let [x0, y0, x1, y1] =
                    [f[0] * w as f32, f[1] * h as f32, f[2] * w as f32, f[3] * h as f32].map(|v| v.round());
                let crop = imageops::crop_imm(img, x0 as u32, y0 as u32, (x1 - x0) as u32, (y1 - y0) as u32).to_image();
                let s = if let Warp::CropScale(_, s) = *self { s } else { 1.0 };
                let (cw, ch) = (((x1 - x0) * s).round() as u32, ((y1 - y0) * s).round() as u32);
                let out = if s == 1.0 { crop } else { imageops::resize(&crop, cw, ch, imageops::FilterType::Triangle) };
                let (sx, sy) = (cw as f32 / (x1 - x0), ch as f32 / (y1 - y0));
                let map = move |p: [f32; 2]| {
                    let q = [(p[0] - x0) * sx, (p[1] - y0) * sy];
                    (q[0] >= 0.0 && q[1] >= 0.0 && q[0] < cw as f32 && q[1] < ch as f32).then_some(q)
                };
                (out, Box::new(map))
            }
            Warp::Scale(s) => {
                let (nw, nh) = ((w as f32 * s).round() as u32, (h as f32 * s).round() as u32);
                let out = imageops::resize(img, nw, nh, imageops::FilterType::Triangle);
                let (sx, sy) = (nw as f32 / w as f32, nh as f32 / h as f32);
                (out, Box::new(move |p: [f32; 2]| Some([p[0] * sx, p[1] * sy])))
            }
            Warp::FlipH => (imageops::flip_horizontal(img), Box::new(move |p: [f32; 2]| Some([w as f32 - p[0], p[1]]))),
        }
    }
}

/// Errors (query pixels) of one photo under one warp.
#[derive(Debug, Clone, Serialize)]
pub struct WarpErrors {
    pub photo: String,
    pub warp: String,
    /// Query-image pixels per patch token along x (the correspondence's native resolution).
    pub query_px_per_patch: f32,
    pub errors_px: Vec<f32>,
}

/// Transfers a `grid`×`grid` lattice of reference points (10 %–90 % of the image) through `warp`.
pub fn check_photo(
    encoder: &dyn ImageEncoder,
    name: &str,
    img: &RgbImage,
    warp: Warp,
    grid: usize,
) -> Result<WarpErrors> {
    let (query, map) = warp.apply(img);
    let feats = encoder.encode(&[img, &query])?;
    let (rf, qf) = (DenseFeatures::new(&feats[0])?, DenseFeatures::new(&feats[1])?);
    let (w, h) = img.dimensions();
    let mut errors_px = Vec::new();
    for i in 0..grid {
        for j in 0..grid {
            let f = |k: usize| 0.1 + 0.8 * k as f32 / (grid - 1).max(1) as f32;
            let p = [f(j) * w as f32, f(i) * h as f32];
            let Some(gt) = map(p) else { continue };
            let t = transfer_contact(&qf, &rf, p, &TransferOptions::default())?;
            errors_px.push((t.query_px[0] - gt[0]).hypot(t.query_px[1] - gt[1]));
        }
    }
    Ok(WarpErrors {
        photo: name.into(),
        warp: warp.name(),
        query_px_per_patch: query.width() as f32 / feats[1].grid[1] as f32,
        errors_px,
    })
}

/// The `q`-quantile (0..1) of `v` (nearest rank).
pub fn quantile(v: &[f32], q: f32) -> f32 {
    let mut s = v.to_vec();
    s.sort_by(f32::total_cmp);
    if s.is_empty() {
        return f32::NAN;
    }
    s[((q * (s.len() - 1) as f32).round() as usize).min(s.len() - 1)]
}

/// The standard warps of the check.
pub fn standard_warps() -> Vec<Warp> {
    vec![Warp::Crop([0.15, 0.1, 0.85, 0.9]), Warp::Scale(0.6), Warp::FlipH, Warp::CropScale([0.1, 0.1, 0.8, 0.8], 1.4)]
}
