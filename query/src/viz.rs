//! The picture a person reads at a glance: the query with its contact point and direction arrow, beside the
//! K reference crops with their own contacts, arrows, similarities and weights.

use ab_glyph::{FontVec, PxScale};
use image::{Rgb, RgbImage, imageops};
use imageproc::drawing::draw_text_mut;

const FONT_PATHS: &[&str] = &["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"];
const QUERY_COLOUR: Rgb<u8> = Rgb([230, 40, 40]);
const REF_COLOUR: Rgb<u8> = Rgb([40, 170, 255]);
const LIFTED_COLOUR: Rgb<u8> = Rgb([0, 230, 200]);
const PANEL_H: u32 = 360;
const TILE: u32 = 160;
const LABEL_H: u32 = 40;

/// One reference tile: its crop, contact (crop px), direction and the numbers to print.
pub struct RefTile<'a> {
    pub crop: &'a RgbImage,
    pub contact_px: [f32; 2],
    pub direction: [f32; 2],
    pub label: String,
}

fn font() -> Option<FontVec> {
    FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).and_then(|b| FontVec::try_from_vec(b).ok())
}

pub use raap_geometry::draw::{arrow, dot};

fn scale_to_height(img: &RgbImage, h: u32) -> (RgbImage, f32) {
    let s = h as f32 / img.height().max(1) as f32;
    let w = ((img.width() as f32 * s).round() as u32).max(1);
    (imageops::resize(img, w, h, imageops::FilterType::Triangle), s)
}

fn fit_tile(img: &RgbImage, side: u32) -> (RgbImage, f32) {
    let s = side as f32 / img.width().max(img.height()).max(1) as f32;
    let (w, h) = (((img.width() as f32 * s) as u32).max(1), ((img.height() as f32 * s) as u32).max(1));
    (imageops::resize(img, w, h, imageops::FilterType::Triangle), s)
}

/// The overlay: query (contact in frame px, unit direction; the lifted 3D direction projected back, when
/// there is one, as a second, cyan arrow) on the left, reference tiles on the right, a caption line of text
/// under each.
pub fn overlay(
    query: &RgbImage,
    contact_px: [f32; 2],
    direction: [f32; 2],
    lifted_direction: Option<[f32; 2]>,
    caption: &str,
    refs: &[RefTile],
) -> RgbImage {
    let (q, s) = scale_to_height(query, PANEL_H);
    let cols = refs.len().div_ceil(2).max(1) as u32;
    let right_w = if refs.is_empty() { 0 } else { cols * (TILE + 8) + 8 };
    let mut canvas = RgbImage::from_pixel(q.width() + right_w, PANEL_H + LABEL_H, Rgb([32, 32, 32]));
    imageops::replace(&mut canvas, &q, 0, 0);
    let c = [contact_px[0] * s, contact_px[1] * s];
    arrow(&mut canvas, c, direction, PANEL_H as f32 * 0.25, 5, QUERY_COLOUR);
    if let Some(d) = lifted_direction {
        arrow(&mut canvas, c, d, PANEL_H as f32 * 0.18, 3, LIFTED_COLOUR);
    }
    dot(&mut canvas, c, 6, QUERY_COLOUR);
    let font = font();
    let text = |canvas: &mut RgbImage, x: u32, y: u32, size: f32, t: &str| {
        if let Some(f) = &font {
            draw_text_mut(canvas, Rgb([240, 240, 240]), x as i32, y as i32, PxScale::from(size), f, t);
        }
    };
    text(&mut canvas, 6, PANEL_H + 10, 18.0, caption);
    for (i, r) in refs.iter().enumerate() {
        let (col, row) = ((i / 2) as u32, (i % 2) as u32);
        let (x0, y0) = (q.width() + 8 + col * (TILE + 8), 8 + row * (TILE + 20));
        let (tile, ts) = fit_tile(r.crop, TILE);
        imageops::replace(&mut canvas, &tile, x0 as i64, y0 as i64);
        let rc = [x0 as f32 + r.contact_px[0] * ts, y0 as f32 + r.contact_px[1] * ts];
        arrow(&mut canvas, rc, r.direction, TILE as f32 * 0.3, 3, REF_COLOUR);
        dot(&mut canvas, rc, 4, REF_COLOUR);
        text(&mut canvas, x0, y0 + TILE + 2, 13.0, &r.label);
    }
    canvas
}

#[cfg(test)]
mod tests {
    use super::*;

    fn count(img: &RgbImage, c: Rgb<u8>) -> usize {
        img.pixels().filter(|p| **p == c).count()
    }

    #[test]
    fn overlay_has_query_and_reference_marks() {
        let q = RgbImage::from_pixel(320, 240, Rgb([90, 90, 90]));
        let crop = RgbImage::from_pixel(80, 60, Rgb([120, 120, 120]));
        let refs: Vec<RefTile> = (0..3)
            .map(|i| RefTile {
                crop: &crop,
                contact_px: [40.0, 30.0],
                direction: [0.0, 1.0],
                label: format!("ref {i}"),
            })
            .collect();
        let img = overlay(&q, [160.0, 120.0], [0.6, -0.8], None, "open drawer", &refs);
        assert_eq!(img.height(), PANEL_H + LABEL_H);
        assert!(img.width() > 480);
        assert!(count(&img, QUERY_COLOUR) > 100);
        assert!(count(&img, REF_COLOUR) > 3 * 30);
        assert_eq!(count(&img, LIFTED_COLOUR), 0);
        let lifted = overlay(&q, [160.0, 120.0], [0.6, -0.8], Some([0.0, 1.0]), "open drawer", &refs);
        assert!(count(&lifted, LIFTED_COLOUR) > 50, "the lifted direction is drawn");
    }
}
