//! Turning RGB images into a model's input tensor, as each model's spec says.

use image::{RgbImage, imageops::FilterType};
use ndarray::Array4;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// How an image is brought to the model's input size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Resize {
    /// Stretch to exactly `size` (aspect ratio not kept). CLIP/SigLIP-style square inputs.
    Squash,
    /// Fit inside `size` keeping the aspect ratio, top-left aligned, the rest filled with the mean colour
    /// (zero after normalisation). The content box says which input pixels hold the image.
    Letterbox,
}

/// A model's input preprocessing: `x_in = (pixel / 255 - mean) / std`, channels RGB, layout NCHW.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Preprocessing {
    pub resize: Resize,
    /// Model input width and height in pixels.
    pub size: [u32; 2],
    pub mean: [f32; 3],
    pub std: [f32; 3],
    /// Input sides must be multiples of this (the ViT patch size; 1 for none).
    pub patch: u32,
}

/// Where the source image landed in the model input: `[x0, y0, x1, y1]` in input pixels.
pub type ContentBox = [f32; 4];

impl Preprocessing {
    /// ImageNet statistics, as DINOv2 was trained with.
    pub const IMAGENET_MEAN: [f32; 3] = [0.485, 0.456, 0.406];
    pub const IMAGENET_STD: [f32; 3] = [0.229, 0.224, 0.225];

    /// Checks the spec is usable (positive sizes, multiples of the patch, non-zero std).
    pub fn check(&self) -> Result<(), String> {
        let [w, h] = self.size;
        if w == 0 || h == 0 || self.patch == 0 {
            return Err(format!("size {w}x{h} and patch {} must be positive", self.patch));
        }
        if w % self.patch != 0 || h % self.patch != 0 {
            return Err(format!("size {w}x{h} is not a multiple of the patch size {}", self.patch));
        }
        if self.std.iter().any(|s| *s == 0.0 || !s.is_finite()) || self.mean.iter().any(|m| !m.is_finite()) {
            return Err(format!("mean {:?} / std {:?} must be finite with std non-zero", self.mean, self.std));
        }
        Ok(())
    }

    /// Resizes one image and returns it with its content box.
    pub fn resize_image(&self, img: &RgbImage) -> (RgbImage, ContentBox) {
        let [w, h] = self.size;
        match self.resize {
            Resize::Squash => {
                (image::imageops::resize(img, w, h, FilterType::Triangle), [0.0, 0.0, w as f32, h as f32])
            }
            Resize::Letterbox => {
                let scale = (w as f32 / img.width() as f32).min(h as f32 / img.height() as f32);
                let nw = ((img.width() as f32 * scale).round() as u32).clamp(1, w);
                let nh = ((img.height() as f32 * scale).round() as u32).clamp(1, h);
                let fill = image::Rgb(self.mean.map(|m| (m * 255.0).round().clamp(0.0, 255.0) as u8));
                let mut canvas = RgbImage::from_pixel(w, h, fill);
                let scaled = image::imageops::resize(img, nw, nh, FilterType::Triangle);
                image::imageops::replace(&mut canvas, &scaled, 0, 0);
                (canvas, [0.0, 0.0, nw as f32, nh as f32])
            }
        }
    }

    /// Normalised NCHW tensor of a batch (images resized in parallel) and each image's content box.
    pub fn batch(&self, images: &[&RgbImage]) -> (Array4<f32>, Vec<ContentBox>) {
        let [w, h] = self.size;
        let (hw, w_us) = ((h * w) as usize, w as usize);
        let mut out = Array4::<f32>::zeros((images.len(), 3, h as usize, w as usize));
        let flat = out.as_slice_mut().expect("fresh arrays are contiguous");
        let boxes: Vec<ContentBox> = flat
            .par_chunks_mut(3 * hw)
            .zip(images.par_iter())
            .map(|(chw, img)| {
                let (resized, content) = self.resize_image(img);
                for (x, y, px) in resized.enumerate_pixels() {
                    let at = y as usize * w_us + x as usize;
                    for c in 0..3 {
                        chw[c * hw + at] = (px[c] as f32 / 255.0 - self.mean[c]) / self.std[c];
                    }
                }
                content
            })
            .collect();
        (out, boxes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(resize: Resize) -> Preprocessing {
        Preprocessing {
            resize,
            size: [28, 14],
            mean: Preprocessing::IMAGENET_MEAN,
            std: Preprocessing::IMAGENET_STD,
            patch: 14,
        }
    }

    #[test]
    fn normalises_with_mean_and_std() {
        let img = RgbImage::from_pixel(10, 10, image::Rgb([255, 0, 128]));
        let (t, boxes) = spec(Resize::Squash).batch(&[&img]);
        assert_eq!(t.shape(), &[1, 3, 14, 28]);
        assert!((t[[0, 0, 3, 3]] - (1.0 - 0.485) / 0.229).abs() < 1e-5);
        assert!((t[[0, 1, 3, 3]] - (0.0 - 0.456) / 0.224).abs() < 1e-5);
        assert_eq!(boxes[0], [0.0, 0.0, 28.0, 14.0]);
    }

    #[test]
    fn letterbox_keeps_aspect_and_pads_to_zero() {
        let img = RgbImage::from_pixel(10, 10, image::Rgb([200, 200, 200]));
        let (t, boxes) = spec(Resize::Letterbox).batch(&[&img]);
        assert_eq!(boxes[0], [0.0, 0.0, 14.0, 14.0]);
        // The padding is the mean colour, which normalises to ~0 (8-bit rounding of the mean).
        assert!(t[[0, 0, 7, 20]].abs() < 0.01, "{}", t[[0, 0, 7, 20]]);
        assert!(t[[0, 0, 7, 7]] > 1.0);
    }

    #[test]
    fn check_rejects_non_patch_multiples() {
        let mut s = spec(Resize::Squash);
        s.size = [30, 14];
        assert!(s.check().unwrap_err().contains("multiple"));
    }
}
