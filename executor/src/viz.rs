//! The trial picture: what the camera saw with the 2D affordance (red contact, yellow arrow), the lifted 3D
//! direction projected back (cyan) and the grasp's closing axis (green), then a strip of execution frames.

use crate::trial::TrialReport;
use image::{Rgb, RgbImage};
use imageproc::drawing::draw_filled_circle_mut;
use nalgebra::Vector3;
use raap_sim::{PinholeCamera, RgbdFrame};

fn line(img: &mut RgbImage, a: (f32, f32), b: (f32, f32), c: Rgb<u8>) {
    raap_geometry::draw::line(img, [a.0, a.1], [b.0, b.1], 2, c);
}

/// The annotated first frame.
pub fn annotate(rgb: &RgbImage, camera: &PinholeCamera, report: &TrialReport) -> RgbImage {
    let mut out = rgb.clone();
    let a = &report.affordance_2d;
    let c = (a.contact_px[0] as f32, a.contact_px[1] as f32);
    line(
        &mut out,
        c,
        (c.0 + a.direction_px[0] as f32 * 40.0, c.1 + a.direction_px[1] as f32 * 40.0),
        Rgb([255, 220, 0]),
    );
    if let Some(l) = &report.affordance_3d {
        let p = Vector3::from(l.contact_world_m);
        if let (Some(p0), Some(p1)) = (camera.project(p), camera.project(p + Vector3::from(l.direction_world) * 0.12)) {
            line(&mut out, (p0.x as f32, p0.y as f32), (p1.x as f32, p1.y as f32), Rgb([0, 220, 255]));
        }
    }
    if let Some(g) = &report.grasp {
        let p = Vector3::from(g.pinch_m);
        let half = Vector3::from(g.closing) * (g.width_m / 2.0 + 0.01);
        if let (Some(p0), Some(p1)) = (camera.project(p - half), camera.project(p + half)) {
            line(&mut out, (p0.x as f32, p0.y as f32), (p1.x as f32, p1.y as f32), Rgb([40, 220, 60]));
        }
    }
    draw_filled_circle_mut(&mut out, (c.0.round() as i32, c.1.round() as i32), 4, Rgb([230, 30, 30]));
    out
}

/// The annotated frame beside up to `n` evenly spaced execution frames, in a grid of 3 columns.
pub fn trial_picture(annotated: &RgbImage, frames: &[RgbdFrame], n: usize) -> RgbImage {
    let mut tiles = vec![annotated.clone()];
    if !frames.is_empty() && n > 0 {
        let step = (frames.len() as f64 / n as f64).max(1.0);
        let mut i = step;
        while (i.round() as usize) < frames.len() && tiles.len() <= n {
            tiles.push(frames[i.round() as usize].rgb.clone());
            i += step;
        }
        if tiles.len() <= n {
            tiles.push(frames[frames.len() - 1].rgb.clone());
        }
    }
    raap_sim::sheet::contact_sheet(&tiles, 3)
}
