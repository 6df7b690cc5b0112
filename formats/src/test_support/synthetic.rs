//! A synthetic DROID episode with known geometry: a static exterior camera looking at the table, the end
//! effector reaching an object, the gripper closing (contact), a lift along a known world direction, and
//! the gripper opening. Every frame shows a red disk where the end effector projects, so tests can check
//! that the contact frame returned is the frame of the contact step.

use crate::droid::pose::{look_at_world_from_camera, pose6_from_isometry};
use crate::droid::{DroidEpisode, DroidStep, RotationConvention, zed2_fallback_intrinsics};
use image::{Rgb, RgbImage};
use nalgebra::{Isometry3, Point3};
use raap_schemas::Intrinsics;

pub const STEPS: usize = 30;
/// Open (0) until step 8, closing 0.2 → 0.8 over steps 9..=13; halfway (0.4) is first exceeded at step 11;
/// it opens (0.1) at step 26.
pub const CONTACT_STEP: usize = 11;
pub const RELEASE_STEP: usize = 26;

pub fn gripper(step: usize) -> f64 {
    match step {
        0..=8 => 0.0,
        9 => 0.2,
        10 => 0.35,
        11 => 0.6,
        12 => 0.75,
        13..=25 => 0.8,
        _ => 0.1,
    }
}

pub fn ee_world(step: usize) -> [f64; 3] {
    let grasp = [0.55, 0.05, 0.12];
    if step < CONTACT_STEP {
        let s = (CONTACT_STEP - step) as f64;
        [grasp[0] - 0.01 * s, grasp[1] - 0.005 * s, grasp[2] + 0.02 * s]
    } else {
        // Lift: up 1.5 cm and left 1 cm per step.
        let s = (step - CONTACT_STEP) as f64;
        [grasp[0], grasp[1] + 0.01 * s, grasp[2] + 0.015 * s]
    }
}

pub fn world_from_camera() -> Isometry3<f64> {
    look_at_world_from_camera([1.3, -0.35, 0.75], [0.5, 0.05, 0.15])
}

/// Pinhole projection written out here, independent of the crate's `extract`.
pub fn project(k: &Intrinsics, p: [f64; 3]) -> [f64; 2] {
    let c = world_from_camera().inverse_transform_point(&Point3::from(p));
    [k.fx * c.x / c.z + k.cx, k.fy * c.y / c.z + k.cy]
}

pub fn draw_frame(k: &Intrinsics, step: usize) -> RgbImage {
    let mut img = RgbImage::from_fn(k.width, k.height, |x, y| Rgb([40 + (x % 50) as u8, 90 + (y % 40) as u8, 120]));
    let [u, v] = project(k, ee_world(step));
    let r = (k.width as f64 / 80.0).max(3.0);
    for y in 0..k.height {
        for x in 0..k.width {
            if (x as f64 - u).powi(2) + (y as f64 - v).powi(2) <= r * r {
                img.put_pixel(x, y, Rgb([250, 10, 10]));
            }
        }
    }
    img
}

/// Centroid of the red disk (px).
pub fn red_centroid(img: &RgbImage) -> [f64; 2] {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for (x, y, p) in img.enumerate_pixels() {
        if p.0[0] > 180 && p.0[1] < 90 && p.0[2] < 90 {
            sx += x as f64;
            sy += y as f64;
            n += 1.0;
        }
    }
    assert!(n > 0.0, "no red disk in the frame");
    [sx / n, sy / n]
}

pub fn episode(width: u32, height: u32, instruction: &str, intrinsics: Option<Intrinsics>) -> DroidEpisode {
    let k = intrinsics.unwrap_or_else(|| zed2_fallback_intrinsics(width, height));
    let steps = (0..STEPS)
        .map(|i| {
            let p = ee_world(i);
            DroidStep {
                exterior_image_1: draw_frame(&k, i),
                exterior_image_2: None,
                wrist_image: None,
                cartesian_position: [p[0], p[1], p[2], std::f64::consts::PI, 0.0, 0.1 * i as f64],
                gripper_position: gripper(i),
                joint_position: [0.1 * i as f64; 7],
            }
        })
        .collect();
    let mut ep = DroidEpisode::new(steps, instruction);
    ep.extrinsics_exterior_1 = pose6_from_isometry(&world_from_camera(), RotationConvention::EulerXyz);
    ep.extrinsics_exterior_2 = ep.extrinsics_exterior_1;
    ep.intrinsics_exterior_1 = intrinsics;
    ep
}

/// Angle (deg) between two 2D directions.
pub fn angle_deg(a: [f64; 2], b: [f64; 2]) -> f64 {
    let dot = a[0] * b[0] + a[1] * b[1];
    let cross = a[0] * b[1] - a[1] * b[0];
    cross.atan2(dot).abs().to_degrees()
}

/// The expected image direction of the lift: last minus first projected point, normalised.
pub fn expected_direction(k: &Intrinsics) -> [f64; 2] {
    let a = project(k, ee_world(CONTACT_STEP));
    let b = project(k, ee_world(RELEASE_STEP - 1));
    let n = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    [(b[0] - a[0]) / n, (b[1] - a[1]) / n]
}
