//! Contact frame and post-contact 2D path from a DROID episode's robot state, shared by both readers.
//!
//! Contact = the first step whose `gripper_position` rises above `open + fraction · (closed − open)`, with
//! `open`/`closed` the episode's min/max gripper reading and `fraction` 0.5 by default. Why relative and
//! halfway: DROID's gripper reading is normalised (0 open, 1 fully shut) but on an object it stops early
//! (often 0.3–0.8 depending on the object's width), so a fixed absolute threshold misses thin or wide
//! grasps; halfway between the episode's own extremes is far from both the resting noise and the
//! squeeze plateau, and since the fingers close within a few 15 Hz steps, any fraction in 0.3–0.7 moves the
//! contact by at most a step or two. An episode whose gripper moves less than [`MIN_CLOSE_RANGE`] never
//! grasps and is rejected.
//!
//! The path is the end-effector position (world = robot base, m) from contact to the end, or until the
//! gripper drops below the threshold again (released), projected with `camera_from_world` (inverse of the
//! exterior camera's `world_from_camera` at the contact step; the exterior cameras are static) and the
//! pinhole intrinsics. Points behind the camera (depth < [`MIN_DEPTH_M`]) are dropped; the contact itself
//! must project in front of the camera and inside the image.

use std::ops::Range;

use nalgebra::{Isometry3, Point3};
use raap_schemas::Intrinsics;

pub const DEFAULT_CONTACT_FRACTION: f64 = 0.5;
/// Gripper travel (normalised units) below which an episode counts as never closing.
pub const MIN_CLOSE_RANGE: f64 = 0.1;
/// Nearest depth in front of the camera a point may have (m).
pub const MIN_DEPTH_M: f64 = 0.01;

/// A field and why it failed, for the reader to wrap into an `EpisodeError`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ExtractError {
    pub field: &'static str,
    pub reason: String,
}

fn err(field: &'static str, reason: impl Into<String>) -> ExtractError {
    ExtractError { field, reason: reason.into() }
}

/// The steps from contact while the gripper stays closed (`start` = contact step).
pub fn contact_range(gripper: &[f64], fraction: f64, stop_when_opens: bool) -> Result<Range<usize>, ExtractError> {
    const FIELD: &str = "gripper_position";
    if gripper.is_empty() {
        return Err(err(FIELD, "episode has no steps"));
    }
    if let Some(i) = gripper.iter().position(|g| !g.is_finite()) {
        return Err(err(FIELD, format!("step {i} is not finite ({})", gripper[i])));
    }
    let open = gripper.iter().copied().fold(f64::INFINITY, f64::min);
    let closed = gripper.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if closed - open < MIN_CLOSE_RANGE {
        return Err(err(FIELD, format!("gripper never closes (range {open:.3}..{closed:.3} < {MIN_CLOSE_RANGE})")));
    }
    let threshold = open + fraction * (closed - open);
    let start = gripper.iter().position(|&g| g > threshold).expect("the max exceeds the threshold");
    let end = if stop_when_opens {
        gripper[start..].iter().position(|&g| g <= threshold).map_or(gripper.len(), |k| start + k)
    } else {
        gripper.len()
    };
    Ok(start..end)
}

/// Pinhole projection of a world point; `None` when behind (or too near) the camera.
pub fn project(camera_from_world: &Isometry3<f64>, k: &Intrinsics, p_world: [f64; 3]) -> Option<[f64; 2]> {
    let p = camera_from_world.transform_point(&Point3::from(p_world));
    raap_geometry::camera::pixel_from_camera(k, p.coords, MIN_DEPTH_M)
}

/// What extraction found: the contact step and the path in frame pixels (first point = contact).
#[derive(Debug, Clone, PartialEq)]
pub struct Extracted {
    pub contact_step: usize,
    pub trajectory_px: Vec<[f32; 2]>,
    /// Post-contact steps dropped because they projected behind the camera.
    pub dropped_behind: usize,
}

/// Contact and projected path from per-step gripper and end-effector xyz.
pub fn extract(
    gripper: &[f64],
    ee_world: &[[f64; 3]],
    world_from_camera: &Isometry3<f64>,
    k: &Intrinsics,
    fraction: f64,
    stop_when_opens: bool,
) -> Result<Extracted, ExtractError> {
    if gripper.len() != ee_world.len() {
        return Err(err("cartesian_position", format!("{} steps but gripper has {}", ee_world.len(), gripper.len())));
    }
    let range = contact_range(gripper, fraction, stop_when_opens)?;
    let camera_from_world = world_from_camera.inverse();
    let mut trajectory_px = Vec::with_capacity(range.len());
    let mut dropped_behind = 0;
    for step in range.clone() {
        let p = ee_world[step];
        if p.iter().any(|v| !v.is_finite()) {
            return Err(err("cartesian_position", format!("step {step} is not finite ({p:?})")));
        }
        match project(&camera_from_world, k, p) {
            Some(px) => trajectory_px.push([px[0] as f32, px[1] as f32]),
            None if step == range.start => {
                return Err(err("cartesian_position", format!("contact (step {step}) projects behind the camera")));
            }
            None => dropped_behind += 1,
        }
    }
    let c = trajectory_px[0];
    if !(c[0] >= 0.0 && c[1] >= 0.0 && c[0] < k.width as f32 && c[1] < k.height as f32) {
        return Err(err(
            "cartesian_position",
            format!("contact (step {}) projects outside the {}×{} image at {c:?}", range.start, k.width, k.height),
        ));
    }
    Ok(Extracted { contact_step: range.start, trajectory_px, dropped_behind })
}

/// [`extract`] with the reader options' threshold and stop rule, from full 6-number poses: the one call
/// every DROID reader (RLDS, raw, LeRobot) makes, so they agree.
pub fn extract_with(
    opts: &super::DroidOptions,
    gripper: &[f64],
    cartesian: &[[f64; 6]],
    world_from_camera: &Isometry3<f64>,
    k: &Intrinsics,
) -> Result<Extracted, ExtractError> {
    let ee: Vec<[f64; 3]> = cartesian.iter().map(|p| [p[0], p[1], p[2]]).collect();
    extract(gripper, &ee, world_from_camera, k, opts.contact_fraction, opts.stop_when_gripper_opens)
}

/// The reader's own name for the field an [`ExtractError`] is about (each format spells the keys its way).
pub fn extract_error_field<'a>(e: &ExtractError, gripper_key: &'a str, cartesian_key: &'a str) -> &'a str {
    if e.field == "gripper_position" { gripper_key } else { cartesian_key }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::droid::pose::look_at_world_from_camera;
    use crate::droid::zed2_fallback_intrinsics;

    #[test]
    fn contact_is_halfway_crossing_and_path_ends_on_release() {
        let g = [0.0, 0.01, 0.0, 0.2, 0.5, 0.7, 0.72, 0.71, 0.7, 0.2, 0.0];
        // open 0, closed 0.72, threshold 0.36: first above is step 4, released at step 9.
        assert_eq!(contact_range(&g, 0.5, true).unwrap(), 4..9);
        assert_eq!(contact_range(&g, 0.5, false).unwrap(), 4..11);
        assert!(contact_range(&[0.0, 0.05, 0.02], 0.5, true).unwrap_err().reason.contains("never closes"));
        assert!(contact_range(&[0.0, f64::NAN], 0.5, true).unwrap_err().reason.contains("step 1"));
    }

    #[test]
    fn projection_of_known_points() {
        let k = zed2_fallback_intrinsics(1280, 720);
        let wfc = look_at_world_from_camera([1.0, 0.0, 0.5], [0.0, 0.0, 0.5]);
        let cfw = wfc.inverse();
        // The look-at target sits on the optical axis → the principal point.
        let c = project(&cfw, &k, [0.0, 0.0, 0.5]).unwrap();
        assert!((c[0] - k.cx).abs() < 1e-9 && (c[1] - k.cy).abs() < 1e-9);
        // 0.1 m up at 1 m depth → fy · 0.1 px up the image.
        let up = project(&cfw, &k, [0.0, 0.0, 0.6]).unwrap();
        assert!((up[1] - (k.cy - k.fy * 0.1)).abs() < 1e-9, "{up:?}");
        assert!(project(&cfw, &k, [2.0, 0.0, 0.5]).is_none(), "behind the camera");
    }

    #[test]
    fn extract_drops_points_behind_and_rejects_contact_outside() {
        let k = zed2_fallback_intrinsics(1280, 720);
        let wfc = look_at_world_from_camera([1.0, 0.0, 0.5], [0.0, 0.0, 0.5]);
        let g = [0.0, 1.0, 1.0, 1.0];
        let ee = [[0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [0.0, 0.1, 0.5], [1.5, 0.0, 0.5]];
        let got = extract(&g, &ee, &wfc, &k, 0.5, true).unwrap();
        assert_eq!(got.contact_step, 1);
        assert_eq!(got.trajectory_px.len(), 2);
        assert_eq!(got.dropped_behind, 1);
        let far = [[0.0, 0.0, 0.5], [0.0, 5.0, 0.5], [0.0, 0.1, 0.5], [0.0, 0.0, 0.5]];
        assert!(extract(&g, &far, &wfc, &k, 0.5, true).unwrap_err().reason.contains("outside"));
        let nan = [[0.0, 0.0, 0.5], [0.0, 0.0, 0.5], [f64::NAN, 0.1, 0.5], [0.0, 0.0, 0.5]];
        let e = extract(&g, &nan, &wfc, &k, 0.5, true).unwrap_err();
        assert_eq!(e.field, "cartesian_position");
        assert!(e.reason.contains("step 2 is not finite"), "{e:?}");
    }
}
