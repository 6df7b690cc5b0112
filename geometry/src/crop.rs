//! The segmented object crop at the contact frame: a foreground mask (the dataset's, or the segmenter's
//! probability map thresholded), the connected component that holds the contact (or is nearest to it),
//! and a crop box around that component with a margin.
//!
//! The stored crop is *segmented*: pixels outside the component are white (255), as in RAM's `masked_img`,
//! so the embedding describes the object and not the table around it. The mask is stored beside it.

use image::{GrayImage, Luma, Rgb, RgbImage};
use imageproc::region_labelling::{Connectivity, connected_components};
use raap_schemas::CropBox;

/// How masks become crops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CropParams {
    /// Foreground where the segmenter's probability is at least this (0–1).
    pub threshold: f32,
    /// Margin on each side: `max(margin_min_px, margin_frac × box side)`, then clamped to the frame.
    pub margin_frac: f32,
    pub margin_min_px: u32,
}

impl Default for CropParams {
    fn default() -> Self {
        Self { threshold: 0.5, margin_frac: 0.10, margin_min_px: 8 }
    }
}

/// Where an entry's mask came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskSource {
    Dataset,
    Segmenter,
}

/// A crop ready to embed and store.
#[derive(Debug, Clone)]
pub struct ObjectCrop {
    pub crop_box: CropBox,
    /// Segmented crop: background white.
    pub crop: RgbImage,
    /// Crop-sized binary mask (0 / 255) of the kept component.
    pub mask: GrayImage,
    pub contact_crop_px: [f32; 2],
    /// Whether the contact pixel lies on the kept component (else it was the nearest one).
    pub contact_on_object: bool,
    pub component_px: usize,
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CropError {
    #[error("contact {contact:?} lies outside the {width}x{height} frame")]
    ContactOutside { contact: [f32; 2], width: u32, height: u32 },
    #[error("mask is {mask:?}, frame is {frame:?}")]
    MaskSize { mask: [u32; 2], frame: [u32; 2] },
    #[error("mask has no foreground pixel")]
    EmptyMask,
    #[error("crop hint {hint:?} is empty, outside the {width}x{height} frame or does not hold the contact {contact:?}")]
    BadHint { hint: [u32; 4], width: u32, height: u32, contact: [f32; 2] },
}

impl CropError {
    pub fn kind(&self) -> &'static str {
        match self {
            Self::ContactOutside { .. } => "contact_outside_frame",
            Self::MaskSize { .. } => "mask_size",
            Self::EmptyMask => "empty_mask",
            Self::BadHint { .. } => "bad_crop_hint",
        }
    }
}

/// Foreground (255) where a 0–255 probability map is at least `threshold` (0–1).
pub fn binarize(prob: &GrayImage, threshold: f32) -> GrayImage {
    let t = (threshold.clamp(0.0, 1.0) * 255.0).round() as u8;
    GrayImage::from_fn(prob.width(), prob.height(), |x, y| Luma([if prob.get_pixel(x, y)[0] >= t { 255 } else { 0 }]))
}

/// A dataset mask (any non-zero value is the object) as 0 / 255.
pub fn nonzero(mask: &GrayImage) -> GrayImage {
    GrayImage::from_fn(mask.width(), mask.height(), |x, y| Luma([if mask.get_pixel(x, y)[0] > 0 { 255 } else { 0 }]))
}

/// The 8-connected component of `fg` holding `contact`, else the one with the foreground pixel nearest to it.
/// Returns the component as a 0/255 mask, its bbox `[x0, y0, x1, y1)`, its size and whether it holds the contact.
pub fn select_component(fg: &GrayImage, contact: [f32; 2]) -> Option<(GrayImage, [u32; 4], usize, bool)> {
    let labels = connected_components(fg, Connectivity::Eight, Luma([0u8]));
    let (w, h) = fg.dimensions();
    let (cx, cy) = (contact[0].floor(), contact[1].floor());
    let on =
        cx >= 0.0 && cy >= 0.0 && (cx as u32) < w && (cy as u32) < h && labels.get_pixel(cx as u32, cy as u32)[0] > 0;
    let label = if on {
        labels.get_pixel(cx as u32, cy as u32)[0]
    } else {
        // Nearest foreground pixel centre to the contact.
        let mut best: Option<(f32, u32)> = None;
        for (x, y, l) in labels.enumerate_pixels() {
            if l[0] == 0 {
                continue;
            }
            let d = (x as f32 + 0.5 - contact[0]).powi(2) + (y as f32 + 0.5 - contact[1]).powi(2);
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, l[0]));
            }
        }
        best?.1
    };
    let (mut x0, mut y0, mut x1, mut y1, mut n) = (w, h, 0, 0, 0);
    let mask = GrayImage::from_fn(w, h, |x, y| {
        if labels.get_pixel(x, y)[0] == label {
            (x0, y0, x1, y1, n) = (x0.min(x), y0.min(y), x1.max(x + 1), y1.max(y + 1), n + 1);
            Luma([255])
        } else {
            Luma([0])
        }
    });
    Some((mask, [x0, y0, x1, y1], n, on))
}

/// The component's box grown by the margin, clamped to the frame, and grown further to hold the contact.
pub fn crop_box_for(bbox: [u32; 4], contact: [f32; 2], frame: [u32; 2], p: &CropParams) -> CropBox {
    let [x0, y0, x1, y1] = bbox;
    let mx = ((p.margin_frac * (x1 - x0) as f32).round() as u32).max(p.margin_min_px);
    let my = ((p.margin_frac * (y1 - y0) as f32).round() as u32).max(p.margin_min_px);
    let (cx, cy) = (contact[0].floor() as u32, contact[1].floor() as u32);
    CropBox {
        x0: x0.saturating_sub(mx).min(cx),
        y0: y0.saturating_sub(my).min(cy),
        x1: (x1 + mx).min(frame[0]).max(cx + 1),
        y1: (y1 + my).min(frame[1]).max(cy + 1),
    }
}

fn check_contact(frame: &RgbImage, contact: [f32; 2]) -> Result<(), CropError> {
    let (w, h) = frame.dimensions();
    let inside = contact[0] >= 0.0 && contact[1] >= 0.0 && contact[0] < w as f32 && contact[1] < h as f32;
    if inside { Ok(()) } else { Err(CropError::ContactOutside { contact, width: w, height: h }) }
}

/// Crops `frame` around the component of `fg` (frame-sized 0/255) nearest the contact.
pub fn crop_from_mask(
    frame: &RgbImage,
    fg: &GrayImage,
    contact: [f32; 2],
    p: &CropParams,
) -> Result<ObjectCrop, CropError> {
    check_contact(frame, contact)?;
    if fg.dimensions() != frame.dimensions() {
        return Err(CropError::MaskSize { mask: fg.dimensions().into(), frame: frame.dimensions().into() });
    }
    let (comp, bbox, n, on) = select_component(fg, contact).ok_or(CropError::EmptyMask)?;
    let b = crop_box_for(bbox, contact, frame.dimensions().into(), p);
    Ok(cut(frame, &comp, b, contact, n, on))
}

/// RAM-style crop: the given box; `fg_in_box` is the box-sized 0/255 foreground (dataset mask or segmenter).
pub fn crop_from_hint(
    frame: &RgbImage,
    hint: [u32; 4],
    fg_in_box: &GrayImage,
    contact: [f32; 2],
) -> Result<ObjectCrop, CropError> {
    check_contact(frame, contact)?;
    let b = CropBox::from_array(hint);
    let (w, h) = frame.dimensions();
    if b.is_empty() || b.x1 > w || b.y1 > h || !b.contains(contact) {
        return Err(CropError::BadHint { hint, width: w, height: h, contact });
    }
    if fg_in_box.dimensions() != (b.width(), b.height()) {
        return Err(CropError::MaskSize { mask: fg_in_box.dimensions().into(), frame: [b.width(), b.height()] });
    }
    let local = [contact[0] - b.x0 as f32, contact[1] - b.y0 as f32];
    let (comp, _, n, on) = select_component(fg_in_box, local).ok_or(CropError::EmptyMask)?;
    // Put the box-sized component back into frame coordinates for `cut`.
    let mut full = GrayImage::new(w, h);
    image::imageops::replace(&mut full, &comp, i64::from(b.x0), i64::from(b.y0));
    Ok(cut(frame, &full, b, contact, n, on))
}

fn cut(frame: &RgbImage, comp: &GrayImage, b: CropBox, contact: [f32; 2], n: usize, on: bool) -> ObjectCrop {
    let mask = image::imageops::crop_imm(comp, b.x0, b.y0, b.width(), b.height()).to_image();
    let crop = RgbImage::from_fn(b.width(), b.height(), |x, y| {
        if mask.get_pixel(x, y)[0] > 0 { *frame.get_pixel(b.x0 + x, b.y0 + y) } else { Rgb([255, 255, 255]) }
    });
    ObjectCrop {
        crop_box: b,
        crop,
        mask,
        contact_crop_px: [contact[0] - b.x0 as f32, contact[1] - b.y0 as f32],
        contact_on_object: on,
        component_px: n,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn blob_mask(w: u32, h: u32, rects: &[[u32; 4]]) -> GrayImage {
        GrayImage::from_fn(w, h, |x, y| {
            Luma([if rects.iter().any(|r| x >= r[0] && x < r[2] && y >= r[1] && y < r[3]) { 255 } else { 0 }])
        })
    }

    #[test]
    fn keeps_the_component_under_the_contact() {
        let frame = RgbImage::from_pixel(200, 100, Rgb([10, 20, 30]));
        let fg = blob_mask(200, 100, &[[10, 10, 50, 40], [120, 30, 180, 90]]);
        let p = CropParams::default();
        let c = crop_from_mask(&frame, &fg, [130.5, 50.25], &p).unwrap();
        // bbox 120..180 × 30..90, margin max(8, 6) = 8, clamped to the frame.
        assert_eq!(c.crop_box.to_array(), [112, 22, 188, 98]);
        assert!(c.contact_on_object);
        assert_eq!(c.component_px, 60 * 60);
        assert_eq!(c.contact_crop_px, [18.5, 28.25]);
        assert_eq!(c.mask.dimensions(), (76, 76));
        // Background white, object pixels from the frame.
        assert_eq!(c.crop.get_pixel(0, 0), &Rgb([255, 255, 255]));
        assert_eq!(c.crop.get_pixel(18, 28), &Rgb([10, 20, 30]));
    }

    #[test]
    fn nearest_component_when_the_contact_misses_and_box_holds_contact() {
        let frame = RgbImage::new(200, 100);
        let fg = blob_mask(200, 100, &[[10, 10, 50, 40], [120, 30, 180, 90]]);
        let p = CropParams { margin_frac: 0.0, margin_min_px: 0, ..Default::default() };
        let c = crop_from_mask(&frame, &fg, [60.0, 20.0], &p).unwrap();
        assert!(!c.contact_on_object);
        // The left blob, grown to hold the contact pixel (60, 20).
        assert_eq!(c.crop_box.to_array(), [10, 10, 61, 40]);
        assert!(c.crop_box.contains([60.0, 20.0]));
    }

    #[test]
    fn threshold_and_errors() {
        let prob = GrayImage::from_fn(4, 1, |x, _| Luma([[0, 127, 128, 255][x as usize]]));
        assert_eq!(binarize(&prob, 0.5).into_raw(), vec![0, 0, 255, 255]);
        let frame = RgbImage::new(20, 20);
        let p = CropParams::default();
        assert_eq!(crop_from_mask(&frame, &GrayImage::new(20, 20), [5.0, 5.0], &p).unwrap_err().kind(), "empty_mask");
        assert_eq!(crop_from_mask(&frame, &GrayImage::new(10, 20), [5.0, 5.0], &p).unwrap_err().kind(), "mask_size");
        let fg = blob_mask(20, 20, &[[0, 0, 5, 5]]);
        assert_eq!(crop_from_mask(&frame, &fg, [20.0, 5.0], &p).unwrap_err().kind(), "contact_outside_frame");
    }

    #[test]
    fn hint_box_is_kept() {
        let frame = RgbImage::from_pixel(100, 80, Rgb([1, 2, 3]));
        let fg = blob_mask(40, 30, &[[5, 5, 20, 25]]);
        let c = crop_from_hint(&frame, [30, 20, 70, 50], &fg, [40.0, 30.0]).unwrap();
        assert_eq!(c.crop_box.to_array(), [30, 20, 70, 50]);
        assert_eq!(c.contact_crop_px, [10.0, 10.0]);
        assert!(c.contact_on_object);
        assert_eq!(c.crop.get_pixel(10, 10), &Rgb([1, 2, 3]));
        assert_eq!(c.crop.get_pixel(30, 10), &Rgb([255, 255, 255]));
        let err = crop_from_hint(&frame, [30, 20, 70, 50], &fg, [10.0, 10.0]).unwrap_err();
        assert_eq!(err.kind(), "bad_crop_hint");
    }
}
