//! The strokes every raap picture uses: thick lines, arrows (contact → direction) and ringed dots.

use image::{Rgb, RgbImage};
use imageproc::drawing::{draw_filled_circle_mut, draw_line_segment_mut};

/// A line `width` px thick (a square brush), clipped to the image.
pub fn line(img: &mut RgbImage, a: [f32; 2], b: [f32; 2], width: i32, colour: Rgb<u8>) {
    let r = width.max(1) / 2;
    for dx in -r..=r {
        for dy in -r..=r {
            let o = |p: [f32; 2]| (p[0] + dx as f32, p[1] + dy as f32);
            draw_line_segment_mut(img, o(a), o(b), colour);
        }
    }
}

/// An arrow from `from` along unit `dir`, `len` px long, `width` px thick, with two barbs at ±~29°.
pub fn arrow(img: &mut RgbImage, from: [f32; 2], dir: [f32; 2], len: f32, width: i32, colour: Rgb<u8>) {
    let to = [from[0] + dir[0] * len, from[1] + dir[1] * len];
    let head = len.min(60.0) * 0.3;
    let back = [-dir[0], -dir[1]];
    let (c, s) = (0.5f32.cos(), 0.5f32.sin());
    line(img, from, to, width, colour);
    for b in [
        [back[0] * c - back[1] * s, back[0] * s + back[1] * c],
        [back[0] * c + back[1] * s, -back[0] * s + back[1] * c],
    ] {
        line(img, to, [to[0] + b[0] * head, to[1] + b[1] * head], width, colour);
    }
}

/// A filled dot with a white ring, visible on any background.
pub fn dot(img: &mut RgbImage, at: [f32; 2], radius: i32, colour: Rgb<u8>) {
    let c = (at[0].round() as i32, at[1].round() as i32);
    draw_filled_circle_mut(img, c, radius + 2, Rgb([255, 255, 255]));
    draw_filled_circle_mut(img, c, radius, colour);
}

#[cfg(test)]
mod tests {
    use super::*;

    const RED: Rgb<u8> = Rgb([230, 40, 40]);

    #[test]
    fn arrow_points_where_it_should() {
        let mut img = RgbImage::new(100, 100);
        arrow(&mut img, [20.0, 50.0], [1.0, 0.0], 60.0, 3, RED);
        // Drawn to the right of the start, not to the left.
        let right = (60..80).filter(|x| img.get_pixel(*x, 50) == &RED).count();
        let left = (0..15).filter(|x| img.get_pixel(*x, 50) == &RED).count();
        assert!(right > 10 && left == 0, "right {right} left {left}");
    }

    #[test]
    fn dot_has_a_white_ring_and_lines_their_width() {
        let mut img = RgbImage::new(40, 40);
        dot(&mut img, [20.0, 20.0], 4, RED);
        assert_eq!(img.get_pixel(20, 20), &RED);
        assert_eq!(img.get_pixel(25, 20), &Rgb([255, 255, 255]));
        line(&mut img, [0.0, 5.0], [39.0, 5.0], 3, RED);
        assert!((4..=6).all(|y| img.get_pixel(30, y) == &RED) && img.get_pixel(30, 8) != &RED);
    }
}
