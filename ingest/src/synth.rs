//! Synthetic DROID episodes with known truth, for the CLI tests and the benchmark: a static exterior camera
//! looking at a coloured box on a plain table; the gripper closes on the box, then the end effector moves in
//! a straight 3D line, whose projection is the true post-contact path (straight in the image too).

use image::{Rgb, RgbImage};
use raap_formats::droid::extract::project;
use raap_formats::droid::pose::{look_at_world_from_camera, pose6_from_isometry};
use raap_formats::droid::{DroidEpisode, DroidStep, RecordedAt, RotationConvention, zed2_fallback_intrinsics};

/// RLDS image size.
pub const WIDTH: u32 = 320;
pub const HEIGHT: u32 = 180;
const EYE: [f64; 3] = [1.1, 0.0, 0.7];
const TARGET: [f64; 3] = [0.5, 0.0, 0.1];

/// An episode and what ingest must find in it.
pub struct SynthEpisode {
    pub episode: DroidEpisode,
    pub contact_step: usize,
    /// Contact in frame px (the end effector at the contact step, projected).
    pub contact_px: [f64; 2],
    /// Unit direction of the projected post-contact path, image axes.
    pub direction: [f64; 2],
}

/// Episode `i` (distinct contact, direction, colour and recording time per `i`) of `steps` steps (≥ 6).
pub fn droid_episode(i: usize, steps: usize) -> SynthEpisode {
    let steps = steps.max(6);
    let world_from_camera = look_at_world_from_camera(EYE, TARGET);
    let camera_from_world = world_from_camera.inverse();
    // The RLDS reader falls back to these (RLDS stores no intrinsics).
    let k = zed2_fallback_intrinsics(WIDTH, HEIGHT);
    let fi = i as f64;
    let p0 = [0.5 + 0.08 * (fi * 0.7).sin(), 0.12 * (fi * 1.3).cos(), 0.1];
    let theta = fi * 2.399_963; // golden angle: directions spread over the circle
    let delta = [0.15 * theta.cos(), 0.15 * theta.sin(), 0.04];
    let contact_step = steps / 3;
    let ee = |s: usize| -> [f64; 3] {
        if s < contact_step {
            let up = 0.15 * (contact_step - s) as f64 / contact_step as f64;
            [p0[0], p0[1], p0[2] + up]
        } else {
            let t = (s - contact_step) as f64 / (steps - 1 - contact_step) as f64;
            [p0[0] + t * delta[0], p0[1] + t * delta[1], p0[2] + t * delta[2]]
        }
    };
    let contact_px = project(&camera_from_world, &k, p0).expect("in front of the camera");
    let end_px = project(&camera_from_world, &k, ee(steps - 1)).expect("in front of the camera");
    let (dx, dy) = (end_px[0] - contact_px[0], end_px[1] - contact_px[1]);
    let n = dx.hypot(dy);
    let frame = scene(i, contact_px);
    let steps_v = (0..steps)
        .map(|s| {
            let p = ee(s);
            DroidStep {
                exterior_image_1: frame.clone(),
                exterior_image_2: None,
                wrist_image: None,
                cartesian_position: [p[0], p[1], p[2], std::f64::consts::PI, 0.0, 0.0],
                gripper_position: if s < contact_step { 0.02 } else { 0.8 },
                joint_position: [0.0; 7],
            }
        })
        .collect();
    let mut episode = DroidEpisode::new(steps_v, TASKS[i % TASKS.len()]);
    let pose = pose6_from_isometry(&world_from_camera, RotationConvention::EulerXyz);
    episode.extrinsics_exterior_1 = pose;
    episode.extrinsics_exterior_2 = pose;
    episode.recorded_at = RecordedAt {
        year: 2023,
        month: 7,
        day: 1 + (i / 86_400 % 28) as u32,
        hour: (i / 3600 % 24) as u32,
        minute: (i / 60 % 60) as u32,
        second: (i % 60) as u32,
    };
    SynthEpisode { episode, contact_step, contact_px, direction: [dx / n, dy / n] }
}

const TASKS: [&str; 4] = ["Open the drawer", "Pick up the red block", "Push the box to the left", "Close the drawer"];

/// A light table with a saturated box (56 × 40 px) centred on the contact.
fn scene(i: usize, contact: [f64; 2]) -> RgbImage {
    let colours = [[200, 40, 30], [30, 60, 190], [20, 150, 60], [220, 170, 20]];
    let c = colours[i % colours.len()];
    let (cx, cy) = (contact[0] as i64, contact[1] as i64);
    RgbImage::from_fn(WIDTH, HEIGHT, |x, y| {
        let (x, y) = (i64::from(x), i64::from(y));
        if (x - cx).abs() < 28 && (y - cy).abs() < 20 {
            Rgb(c)
        } else {
            let shade = 205 + ((x + 2 * y) % 16) as u8;
            Rgb([shade, shade, shade - 8])
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_is_inside_the_frame_and_varies() {
        let mut dirs = Vec::new();
        for i in 0..20 {
            let s = droid_episode(i, 24);
            let [x, y] = s.contact_px;
            assert!(x > 40.0 && x < (WIDTH - 40) as f64 && y > 30.0 && y < (HEIGHT - 30) as f64, "{i}: {x}, {y}");
            assert!((s.direction[0].hypot(s.direction[1]) - 1.0).abs() < 1e-9);
            dirs.push(s.direction);
            assert_eq!(s.episode.steps.len(), 24);
        }
        assert!(dirs.iter().any(|d| d[0] > 0.5) && dirs.iter().any(|d| d[0] < -0.5));
        let a = droid_episode(0, 24).episode.relative_folder();
        assert_ne!(a, droid_episode(1, 24).episode.relative_folder());
    }
}
