//! Contact transfer measured on real photos under known warps (crop, scale, horizontal flip): reference
//! points on a grid are transferred to the warped image and compared with where the warp sends them.

use image::{RgbImage, imageops};
use raap_models::ImageEncoder;
use serde::Serialize;

use raap_predictor::Result;
use raap_predictor::dense::{DenseFeatures, TransferOptions, transfer_contact};

/// A known warp from reference pixels to query pixels.
#[derive(Debug, Clone, Copy, Serialize)]
pub enum Warp {
    /// Keep `[x0, y0, x1, y1]` as fractions of the image.
    Crop([f32; 4]),
    Scale(f32),
    FlipH,
    /// Crop, then flip horizontally (the query is not an exact mirror of the reference).
    CropFlip([f32; 4]),
    /// Crop, then scale.
    CropScale([f32; 4], f32),
}

impl Warp {
    pub fn name(&self) -> String {
        match self {
            Warp::Crop(_) => "crop".into(),
            Warp::Scale(s) => format!("scale {s}"),
            Warp::FlipH => "flip".into(),
            Warp::CropFlip(_) => "crop+flip".into(),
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
            Warp::CropFlip(f) => {
                let (crop, map) = Warp::Crop(f).apply(img);
                let cw = crop.width() as f32;
                (imageops::flip_horizontal(&crop), Box::new(move |p: [f32; 2]| map(p).map(|q| [cw - q[0], q[1]])))
            }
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
    /// How many of the points were matched through the mirrored reference.
    pub mirrored: usize,
    /// [`DenseFeatures::agreement`] of the query with the reference and with its mirror.
    pub agreement: [f32; 2],
}

/// One photo under one warp, encoded once (the reference with its mirror) so transfer options can be compared.
pub struct WarpCase {
    photo: String,
    warp: Warp,
    size: [u32; 2],
    reference: DenseFeatures,
    query: DenseFeatures,
    query_px_per_patch: f32,
    map: Box<dyn Fn([f32; 2]) -> Option<[f32; 2]>>,
}

impl WarpCase {
    /// Warps `img` and encodes it, the warped query and (for mirror-robust transfer) the mirrored reference.
    pub fn new(encoder: &dyn ImageEncoder, name: &str, img: &RgbImage, warp: Warp) -> Result<Self> {
        let (query_img, map) = warp.apply(img);
        let mut d = DenseFeatures::encode(encoder, &[img, &query_img], true)?;
        let query = d.pop().expect("two images");
        let reference = d.pop().expect("two images");
        Ok(WarpCase {
            photo: name.into(),
            warp,
            size: [img.width(), img.height()],
            query_px_per_patch: query.source_px_per_patch(),
            reference,
            query,
            map,
        })
    }

    /// Transfers a `grid`×`grid` lattice of reference points (10 %–90 % of the image) through the warp.
    pub fn errors(&self, grid: usize, opts: &TransferOptions<'_>) -> Result<WarpErrors> {
        let [w, h] = self.size;
        let (mut errors_px, mut mirrored) = (Vec::new(), 0);
        for i in 0..grid {
            for j in 0..grid {
                let f = |k: usize| 0.1 + 0.8 * k as f32 / (grid - 1).max(1) as f32;
                let p = [f(j) * w as f32, f(i) * h as f32];
                let Some(gt) = (self.map)(p) else { continue };
                let t = transfer_contact(&self.query, &self.reference, p, opts)?;
                mirrored += t.mirrored as usize;
                errors_px.push((t.query_px[0] - gt[0]).hypot(t.query_px[1] - gt[1]));
            }
        }
        Ok(WarpErrors {
            photo: self.photo.clone(),
            warp: self.warp.name(),
            query_px_per_patch: self.query_px_per_patch,
            errors_px,
            mirrored,
            agreement: [self.query.agreement(&self.reference)?, self.query.agreement(self.reference.mirrored()?)?],
        })
    }
}

/// Transfers a `grid`×`grid` lattice of reference points (10 %–90 % of the image) through `warp`.
pub fn check_photo(
    encoder: &dyn ImageEncoder,
    name: &str,
    img: &RgbImage,
    warp: Warp,
    grid: usize,
    opts: &TransferOptions<'_>,
) -> Result<WarpErrors> {
    WarpCase::new(encoder, name, img, warp)?.errors(grid, opts)
}

/// The `q`-quantile (0..1) of `v`: [`raap_geometry::quantile`] (nearest rank) of f32 errors.
pub fn quantile(v: &[f32], q: f32) -> f32 {
    let v: Vec<f64> = v.iter().map(|&x| f64::from(x)).collect();
    raap_geometry::quantile(&v, f64::from(q)) as f32
}

/// The standard warps of the check.
pub fn standard_warps() -> Vec<Warp> {
    vec![
        Warp::Crop([0.15, 0.1, 0.85, 0.9]),
        Warp::Scale(0.6),
        Warp::FlipH,
        Warp::CropScale([0.1, 0.1, 0.8, 0.8], 1.4),
        Warp::CropFlip([0.05, 0.05, 0.8, 0.95]),
    ]
}
