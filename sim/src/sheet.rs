//! Pictures: a frame with its ground-truth contact (red dot) and direction (yellow arrow), optionally the
//! recorded gripper path after contact (cyan), and a contact sheet of such tiles.

use crate::gt::GroundTruth;
use image::{Rgb, RgbImage, imageops};
use imageproc::drawing::draw_line_segment_mut;
use raap_geometry::draw::{arrow, dot};

const RED: Rgb<u8> = Rgb([230, 30, 30]);
const YELLOW: Rgb<u8> = Rgb([255, 220, 0]);
const CYAN: Rgb<u8> = Rgb([0, 220, 255]);

/// `img` with the contact, the direction arrow (`arrow_px` long) and the optional path drawn on it.
pub fn overlay(img: &RgbImage, gt: &GroundTruth, path_px: Option<&[[f64; 2]]>, arrow_px: f32) -> RgbImage {
    let mut out = img.clone();
    if let Some(path) = path_px {
        for w in path.windows(2) {
            draw_line_segment_mut(&mut out, (w[0][0] as f32, w[0][1] as f32), (w[1][0] as f32, w[1][1] as f32), CYAN);
        }
    }
    let c = [gt.contact_px[0] as f32, gt.contact_px[1] as f32];
    let d = [gt.direction_px[0] as f32, gt.direction_px[1] as f32];
    arrow(&mut out, c, d, arrow_px, 3, YELLOW);
    dot(&mut out, c, 4, RED);
    out
}

/// Tiles in a grid of `cols` columns (tiles of different sizes are placed on the largest cell).
pub fn contact_sheet(tiles: &[RgbImage], cols: usize) -> RgbImage {
    let cols = cols.max(1);
    let w = tiles.iter().map(|t| t.width()).max().unwrap_or(1);
    let h = tiles.iter().map(|t| t.height()).max().unwrap_or(1);
    let rows = tiles.len().div_ceil(cols).max(1);
    let gap = 4;
    let mut sheet =
        RgbImage::from_pixel(cols as u32 * (w + gap) + gap, rows as u32 * (h + gap) + gap, Rgb([24, 24, 24]));
    for (i, t) in tiles.iter().enumerate() {
        let (x, y) = ((i % cols) as u32 * (w + gap) + gap, (i / cols) as u32 * (h + gap) + gap);
        imageops::overlay(&mut sheet, t, i64::from(x), i64::from(y));
    }
    sheet
}

#[cfg(test)]
mod tests {
    use super::*;
    use raap_schemas::Intrinsics;

    #[test]
    fn overlay_marks_contact_and_arrow_tip() {
        let img = RgbImage::from_pixel(100, 80, Rgb([0, 0, 0]));
        let gt = GroundTruth {
            episode_id: "x".into(),
            task: "open_drawer".into(),
            task_label: "open drawer".into(),
            instruction: String::new(),
            category: "drawer_cabinet".into(),
            seed: 0,
            split: None,
            contact_world_m: [0.0; 3],
            motion_world: [1.0, 0.0, 0.0],
            motion_type: "slide".into(),
            contact_px: [30.0, 40.0],
            direction_px: [1.0, 0.0],
            tangent_direction_px: [1.0, 0.0],
            contact_visible: true,
            planned_contact_path_px: vec![],
            intrinsics: Intrinsics { fx: 1.0, fy: 1.0, cx: 50.0, cy: 40.0, width: 100, height: 80 },
            world_from_camera: [[0.0; 4]; 4],
            fps: 15.0,
            n_frames: 1,
            contact_frame: 0,
            params: serde_json::Value::Null,
        };
        let out = overlay(&img, &gt, None, 40.0);
        assert_eq!(*out.get_pixel(30, 40), RED);
        assert_eq!(*out.get_pixel(60, 40), YELLOW, "arrow runs to the right");
        assert_eq!(*out.get_pixel(30, 10), Rgb([0, 0, 0]), "nothing drawn away from contact and arrow");
        let sheet = contact_sheet(&[out.clone(), out], 2);
        assert_eq!(sheet.width(), 2 * 104 + 4);
    }
}
