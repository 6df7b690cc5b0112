//! The DROID export agrees with what the camera rendered: the exported end-effector path (robot base frame),
//! carried into the exported camera (extrinsics in the same base frame, intrinsics), lands on the gripper
//! the frames show (per-frame ray-cast labels of the real geometry).
#![cfg(feature = "formats")]

use nalgebra::{Isometry3, Point3, Rotation3, UnitQuaternion, Vector3};
use raap_formats::droid::RotationConvention;
use raap_formats::droid::pose::isometry_from_pose6;
use raap_sim::demo::{RecordOptions, run_episode_with};
use raap_sim::export::droid_episode;
use raap_sim::raycast::LABEL_ROBOT;
use raap_sim::{RobotFiles, Task};

/// A point inside the 2F-85's base housing: 10 cm behind the pinch point along the approach axis (the pinch
/// site sits 14.5 cm in front of the gripper's mount, the housing spans its first ~7 cm).
const HOUSING_BEHIND_PINCH_M: f64 = 0.10;

/// Distance (px) from `(u, v)` to the nearest robot pixel within `r` px, if any.
fn nearest_robot_px(labels: &image::GrayImage, u: f64, v: f64, r: i64) -> Option<f64> {
    let (w, h) = (i64::from(labels.width()), i64::from(labels.height()));
    let (ui, vi) = (u.floor() as i64, v.floor() as i64);
    let mut best: Option<f64> = None;
    for y in (vi - r).max(0)..=(vi + r).min(h - 1) {
        for x in (ui - r).max(0)..=(ui + r).min(w - 1) {
            if labels.get_pixel(x as u32, y as u32)[0] != LABEL_ROBOT {
                continue;
            }
            // Distance to the pixel's square, 0 inside it.
            let dx = (x as f64 - u).max(u - (x as f64 + 1.0)).max(0.0);
            let dy = (y as f64 - v).max(v - (y as f64 + 1.0)).max(0.0);
            let d = dx.hypot(dy);
            best = Some(best.map_or(d, |b: f64| b.min(d)));
        }
    }
    best
}

#[test]
fn exported_droid_path_lands_on_the_rendered_gripper() {
    let robot = RobotFiles::locate().expect("robot models installed by `make setup`");
    let mut renderer = None;
    for (task, seed) in [(Task::OpenDrawer, 31), (Task::PickupMug, 32), (Task::OpenCabinet, 33)] {
        let ep = run_episode_with(
            task,
            seed,
            &robot,
            &mut renderer,
            RecordOptions { labels_every_frame: true, ..Default::default() },
        )
        .unwrap_or_else(|e| panic!("{task} {seed}: {e}"));
        let droid = droid_episode(&ep);
        let base_from_camera = isometry_from_pose6(&droid.extrinsics_exterior_1, RotationConvention::EulerXyz);
        let k = droid.intrinsics_exterior_1.expect("intrinsics exported");
        let project = |base_from_ee: &Isometry3<f64>| -> Option<(f64, f64)> {
            let p = base_from_camera.inverse() * (base_from_ee * Point3::new(0.0, 0.0, -HOUSING_BEHIND_PINCH_M));
            (p.z > 0.05).then(|| (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy))
        };
        // The old convention (base = the Menagerie `base` body, Rz π) on the end-effector alone: it must land
        // far off, so the 3 px check tells the frames apart.
        let turned = Isometry3::from_parts(
            Default::default(),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_axis_angle(&Vector3::z_axis(), std::f64::consts::PI)),
        );
        let (mut checked, mut worst, mut misses_turned) = (0usize, 0.0f64, 0usize);
        for (i, step) in droid.steps.iter().enumerate() {
            let base_from_ee = isometry_from_pose6(&step.cartesian_position, RotationConvention::EulerXyz);
            let Some((u, v)) = project(&base_from_ee) else { continue };
            let labels = &ep.labels[i];
            if u < 0.0 || v < 0.0 || u >= f64::from(labels.width()) || v >= f64::from(labels.height()) {
                continue;
            }
            let Some(d) = nearest_robot_px(labels, u, v, 12) else { continue };
            checked += 1;
            worst = worst.max(d);
            // The same pose in a half-turned base frame lands far from where it should (or behind the camera).
            let far = project(&(turned * base_from_ee)).is_none_or(|(ut, vt)| (ut - u).hypot(vt - v) > 20.0);
            misses_turned += usize::from(far);
        }
        // Frames where the housing point is out of the image or the gripper hidden are not checked; most are.
        assert!(checked * 10 >= droid.steps.len() * 6, "{task}: only {checked}/{} frames in view", droid.steps.len());
        eprintln!("{task} seed {seed}: {checked}/{} frames, worst {worst:.2} px", droid.steps.len());
        assert!(worst <= 3.0, "{task} seed {seed}: exported path up to {worst:.1} px off the rendered gripper");
        assert_eq!(misses_turned, checked, "{task}: a base frame turned by π lands within 20 px");
    }
}
