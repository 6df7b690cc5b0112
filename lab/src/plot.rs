//! The K-sweep figure as a PNG: a line with dots, axes, grid lines, tick labels, axis labels and a title.
//! Text is DejaVu Sans (as the query overlay draws it); without the font the figure is drawn without text.

use ab_glyph::{FontVec, PxScale};
use image::{Rgb, RgbImage, imageops};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut, draw_text_mut, text_size};

const FONT_PATHS: &[&str] = &["/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf", "/usr/share/fonts/TTF/DejaVuSans.ttf"];
const INK: Rgb<u8> = Rgb([0, 0, 0]);
const GRID: Rgb<u8> = Rgb([220, 220, 220]);
const LINE: Rgb<u8> = Rgb([30, 90, 200]);
const DOT: Rgb<u8> = Rgb([200, 40, 30]);

fn font() -> Option<FontVec> {
    FONT_PATHS.iter().find_map(|p| std::fs::read(p).ok()).and_then(|b| FontVec::try_from_vec(b).ok())
}

/// Where values land: the plot area inside the margins, K on x, MAE on y from 0 to `top`.
struct Frame {
    w: f32,
    h: f32,
    left: f32,
    right: f32,
    top_px: f32,
    bottom: f32,
    n: usize,
    top: f32,
    /// Degrees between grid lines.
    step: f32,
}

impl Frame {
    fn new(mae: &[f32]) -> Self {
        let max = mae.iter().copied().filter(|v| v.is_finite()).fold(10.0f32, f32::max);
        // Headroom above the highest dot for its value label; finer grid lines on a short axis.
        let step = if max + 4.0 <= 30.0 { 5.0 } else { 10.0 };
        let top = ((max + 4.0) / step).ceil() * step;
        Frame { w: 640.0, h: 420.0, left: 70.0, right: 30.0, top_px: 44.0, bottom: 62.0, n: mae.len(), top, step }
    }
    fn x(&self, k: usize) -> f32 {
        self.left + (self.w - self.left - self.right) * k as f32 / (self.n.max(2) - 1) as f32
    }
    fn y(&self, v: f32) -> f32 {
        self.h - self.bottom - (self.h - self.top_px - self.bottom) * v / self.top
    }
}

fn thick_line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: Rgb<u8>, w: i32) {
    raap_geometry::draw::line(img, [a.0, a.1], [b.0, b.1], w, c);
}

/// Text with its anchor: `ax`, `ay` in 0..1 of the text's width / height (0.5, 0.5 centres it on (x, y)).
fn label(img: &mut RgbImage, font: &FontVec, size: f32, x: f32, y: f32, (ax, ay): (f32, f32), s: &str) {
    let scale = PxScale::from(size);
    let (tw, th) = text_size(scale, font, s);
    let (x, y) = ((x - ax * tw as f32).round() as i32, (y - ay * th as f32).round() as i32);
    draw_text_mut(img, INK, x, y, scale, font, s);
}

/// Text turned 90° counter-clockwise (reads bottom to top), centred on (x, y).
fn vertical_label(img: &mut RgbImage, font: &FontVec, size: f32, x: f32, y: f32, s: &str) {
    let scale = PxScale::from(size);
    let (tw, th) = text_size(scale, font, s);
    let mut tile = RgbImage::from_pixel(tw + 4, th + 4, Rgb([255, 255, 255]));
    draw_text_mut(&mut tile, INK, 2, 2, scale, font, s);
    let tile = imageops::rotate270(&tile);
    let (x0, y0) = (x - tile.width() as f32 / 2.0, y - tile.height() as f32 / 2.0);
    imageops::replace(img, &tile, x0.round() as i64, y0.round() as i64);
}

/// MAE (degrees) against K = 0.. as a PNG: x ticks are K, y grid lines every 10° (5° up to 30°), labelled.
pub fn k_sweep_png(mae: &[f32]) -> RgbImage {
    let f = Frame::new(mae);
    let mut img = RgbImage::from_pixel(f.w as u32, f.h as u32, Rgb([255, 255, 255]));
    let font = font();
    let (x_end, y_axis) = (f.w - f.right, f.h - f.bottom);
    let mut g = 0.0f32;
    while g <= f.top + 0.1 {
        draw_line_segment_mut(&mut img, (f.left, f.y(g)), (x_end, f.y(g)), GRID);
        if let Some(font) = &font {
            label(&mut img, font, 15.0, f.left - 8.0, f.y(g), (1.0, 0.5), &format!("{}", g as i32));
        }
        g += f.step;
    }
    draw_line_segment_mut(&mut img, (f.left, f.top_px), (f.left, y_axis), INK);
    draw_line_segment_mut(&mut img, (f.left, y_axis), (x_end, y_axis), INK);
    for k in 0..mae.len() {
        draw_line_segment_mut(&mut img, (f.x(k), y_axis), (f.x(k), y_axis + 5.0), INK);
        if let Some(font) = &font {
            label(&mut img, font, 15.0, f.x(k), y_axis + 9.0, (0.5, 0.0), &k.to_string());
        }
    }
    for k in 1..mae.len() {
        if mae[k - 1].is_finite() && mae[k].is_finite() {
            thick_line(&mut img, (f.x(k - 1), f.y(mae[k - 1])), (f.x(k), f.y(mae[k])), LINE, 3);
        }
    }
    for (k, v) in mae.iter().enumerate().filter(|(_, v)| v.is_finite()) {
        draw_filled_circle_mut(&mut img, (f.x(k).round() as i32, f.y(*v).round() as i32), 5, DOT);
        if let Some(font) = &font {
            // Value above the dot; the first and last are nudged inwards so they stay inside the figure.
            let ax = if k == 0 {
                0.2
            } else if k + 1 == mae.len() {
                0.8
            } else {
                0.5
            };
            label(&mut img, font, 13.0, f.x(k), f.y(*v) - 9.0, (ax, 1.0), &format!("{v:.1}"));
        }
    }
    if let Some(font) = &font {
        let mid = (f.left + x_end) / 2.0;
        label(&mut img, font, 19.0, f.w / 2.0, 12.0, (0.5, 0.0), "Overall MAE by number of references K");
        label(&mut img, font, 16.0, mid, f.h - 8.0, (0.5, 1.0), "K (number of references)");
        vertical_label(&mut img, font, 16.0, 16.0, (f.top_px + y_axis) / 2.0, "MAE (deg)");
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dark(img: &RgbImage, x: std::ops::Range<u32>, y: std::ops::Range<u32>) -> usize {
        y.flat_map(|y| x.clone().map(move |x| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0[0] < 100).count()
    }

    #[test]
    fn draws_points_where_the_values_are() {
        let mae = [40.0, 30.0, 20.0];
        let img = k_sweep_png(&mae);
        let f = Frame::new(&mae);
        assert_eq!(img.dimensions(), (640, 420));
        // Dots at (K, MAE): K = 0 on the left axis, 40° and 20° at their heights.
        assert_eq!(img.get_pixel(f.x(0) as u32, f.y(40.0) as u32).0, DOT.0);
        assert_eq!(img.get_pixel(f.x(2) as u32, f.y(20.0) as u32).0, DOT.0);
        assert_eq!(img.get_pixel(470, 315).0, [255, 255, 255]);
    }

    #[test]
    fn labels_the_axes_when_the_font_is_there() {
        if font().is_none() {
            eprintln!("no DejaVu font: text not drawn, not checked");
            return;
        }
        let img = k_sweep_png(&[40.0, 30.0, 20.0]);
        // Title strip, x-axis label strip and the y-axis label column hold ink; a plot-area patch does not.
        assert!(dark(&img, 100..540, 0..40) > 100, "title");
        assert!(dark(&img, 200..500, 390..420) > 50, "x label");
        assert!(dark(&img, 0..30, 150..300) > 50, "y label");
        assert_eq!(dark(&img, 450..500, 300..330), 0);
    }
}
