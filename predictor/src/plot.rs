//! The K-sweep figure as a PNG, drawn with the image crate (a line with dots, axes, grid lines, digit labels).

use image::{Rgb, RgbImage};

/// 3×5 digit glyphs, one row per u8 (3 low bits, MSB left).
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

fn text(img: &mut RgbImage, x: i32, y: i32, s: &str, scale: i32) {
    for (i, ch) in s.chars().enumerate() {
        let Some(d) = ch.to_digit(10) else { continue };
        for (r, bits) in DIGITS[d as usize].iter().enumerate() {
            for c in 0..3 {
                if bits >> (2 - c) & 1 == 1 {
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(img, x + (i as i32 * 4 + c) * scale + dx, y + r as i32 * scale + dy, [0, 0, 0]);
                        }
                    }
                }
            }
        }
    }
}

fn put(img: &mut RgbImage, x: i32, y: i32, c: [u8; 3]) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, Rgb(c));
    }
}

fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: [u8; 3], w: i32) {
    let n = ((b.0 - a.0).abs().max((b.1 - a.1).abs()) as i32).max(1);
    for i in 0..=n {
        let t = i as f32 / n as f32;
        let (x, y) = ((a.0 + t * (b.0 - a.0)) as i32, (a.1 + t * (b.1 - a.1)) as i32);
        for d in -(w / 2)..=(w / 2) {
            put(img, x + d, y, c);
            put(img, x, y + d, c);
        }
    }
}

/// MAE (degrees) against K = 0.. as a PNG: x ticks are K, y grid lines every 10°, labelled.
pub fn k_sweep_png(mae: &[f32]) -> RgbImage {
    let (w, h, l, r, t, b) = (640.0f32, 400.0f32, 60.0, 20.0, 20.0, 50.0);
    let mut img = RgbImage::from_pixel(w as u32, h as u32, Rgb([255, 255, 255]));
    let finite: Vec<f32> = mae.iter().copied().filter(|v| v.is_finite()).collect();
    let top = (finite.iter().fold(10.0f32, |m, v| m.max(*v)) / 10.0).ceil() * 10.0;
    let x = |k: usize| l + (w - l - r) * k as f32 / (mae.len().max(2) - 1) as f32;
    let y = |v: f32| h - b - (h - t - b) * v / top;
    let mut g = 0.0;
    while g <= top + 0.1 {
        line(&mut img, (l, y(g)), (w - r, y(g)), [220, 220, 220], 1);
        text(&mut img, 8, y(g) as i32 - 5, &format!("{}", g as i32), 2);
        g += 10.0;
    }
    line(&mut img, (l, t), (l, h - b), [0, 0, 0], 1);
    line(&mut img, (l, h - b), (w - r, h - b), [0, 0, 0], 1);
    for k in 0..mae.len() {
        text(&mut img, x(k) as i32 - 3, (h - b) as i32 + 12, &k.to_string(), 3);
    }
    for k in 1..mae.len() {
        if mae[k - 1].is_finite() && mae[k].is_finite() {
            line(&mut img, (x(k - 1), y(mae[k - 1])), (x(k), y(mae[k])), [30, 90, 200], 3);
        }
    }
    for (k, v) in mae.iter().enumerate().filter(|(_, v)| v.is_finite()) {
        for dy in -5..=5 {
            for dx in -5..=5 {
                if dx * dx + dy * dy <= 25 {
                    put(&mut img, x(k) as i32 + dx, y(*v) as i32 + dy, [200, 40, 30]);
                }
            }
        }
    }
    img
}

#[cfg(test)]
mod tests {
    #[test]
    fn draws_points_where_the_values_are() {
        let img = super::k_sweep_png(&[40.0, 30.0, 20.0]);
        assert_eq!(img.dimensions(), (640, 400));
        // K = 0 at x = 60; 40° of a 40° axis is the top (y = 20): a red dot.
        assert_eq!(img.get_pixel(60, 20).0, [200, 40, 30]);
        assert_eq!(img.get_pixel(300, 100).0, [255, 255, 255]);
    }
}
