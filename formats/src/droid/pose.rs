//! DROID's 6-number poses (`[x, y, z, r0, r1, r2]`, m and rad) as rigid transforms.
//!
//! The rotation part is ambiguous in public code, so it is an explicit option. The default is
//! [`RotationConvention::EulerXyz`]: DROID's own code (`droid/misc/transformations.py`) converts with
//! scipy's `R.from_euler("xyz", euler)`, lowercase = *extrinsic* rotations about the fixed x, then y, then z
//! axes, i.e. `R = Rz(r2) · Ry(r1) · Rx(r0)`; the robot's `cartesian_position` uses the same convention.
//! [`RotationConvention::RotationVector`] reads `(r0, r1, r2)` as an axis × angle (scipy `from_rotvec`).
//!
//! Extrinsics are `world_from_camera` (the camera's pose in the robot base frame, which is raap's "world"
//! for DROID), camera axes as OpenCV: x right, y down, z forward (the ZED calibration DROID uses).

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RotationConvention {
    /// scipy `from_euler("xyz")`: extrinsic x, y, z; `R = Rz · Ry · Rx`.
    #[default]
    EulerXyz,
    /// scipy `from_rotvec`: axis × angle (rad).
    RotationVector,
}

impl std::str::FromStr for RotationConvention {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "euler_xyz" | "euler" => Ok(Self::EulerXyz),
            "rotation_vector" | "rotvec" => Ok(Self::RotationVector),
            other => Err(format!("unknown rotation convention `{other}` (expected euler_xyz or rotation_vector)")),
        }
    }
}

pub fn rotation_from(r: [f64; 3], convention: RotationConvention) -> Rotation3<f64> {
    match convention {
        // nalgebra's roll/pitch/yaw composes as Rz(yaw) · Ry(pitch) · Rx(roll): scipy's extrinsic "xyz".
        RotationConvention::EulerXyz => Rotation3::from_euler_angles(r[0], r[1], r[2]),
        RotationConvention::RotationVector => Rotation3::new(Vector3::new(r[0], r[1], r[2])),
    }
}

/// `parent_from_child` for a 6-number pose (for extrinsics: `world_from_camera`).
pub fn isometry_from_pose6(pose: &[f64; 6], convention: RotationConvention) -> Isometry3<f64> {
    let rotation = rotation_from([pose[3], pose[4], pose[5]], convention);
    Isometry3::from_parts(Translation3::new(pose[0], pose[1], pose[2]), UnitQuaternion::from_rotation_matrix(&rotation))
}

/// The inverse of [`isometry_from_pose6`]: what the writers store.
pub fn pose6_from_isometry(iso: &Isometry3<f64>, convention: RotationConvention) -> [f64; 6] {
    let t = iso.translation.vector;
    let r = match convention {
        RotationConvention::EulerXyz => {
            let (roll, pitch, yaw) = iso.rotation.euler_angles();
            [roll, pitch, yaw]
        }
        RotationConvention::RotationVector => iso.rotation.scaled_axis().into(),
    };
    [t.x, t.y, t.z, r[0], r[1], r[2]]
}

/// Row-major 4×4 of an isometry (the `Candidate::world_from_camera` layout).
pub fn row_major_4x4(iso: &Isometry3<f64>) -> [f64; 16] {
    let m = iso.to_homogeneous();
    let mut out = [0.0; 16];
    for r in 0..4 {
        for c in 0..4 {
            out[r * 4 + c] = m[(r, c)];
        }
    }
    out
}

/// A camera at `eye` looking at `target` with image-down roughly along world `-z` (OpenCV axes), for
/// writers and tests that place a camera by eye.
pub fn look_at_world_from_camera(eye: [f64; 3], target: [f64; 3]) -> Isometry3<f64> {
    let eye = Vector3::from(eye);
    let z = (Vector3::from(target) - eye).normalize();
    let mut down = Vector3::new(0.0, 0.0, -1.0);
    if z.cross(&down).norm() < 1e-6 {
        down = Vector3::new(0.0, 1.0, 0.0);
    }
    let x = down.cross(&z).normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(Translation3::from(eye), UnitQuaternion::from_rotation_matrix(&rot))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_xyz_is_extrinsic_z_y_x_product() {
        let (a, b, c) = (0.3, -0.7, 1.9);
        let rx = Rotation3::from_axis_angle(&Vector3::x_axis(), a);
        let ry = Rotation3::from_axis_angle(&Vector3::y_axis(), b);
        let rz = Rotation3::from_axis_angle(&Vector3::z_axis(), c);
        let expected = rz * ry * rx;
        let got = rotation_from([a, b, c], RotationConvention::EulerXyz);
        assert!((got.matrix() - expected.matrix()).abs().max() < 1e-12);
        // scipy: R.from_euler("xyz", [0, 0, pi/2]).apply([1, 0, 0]) == [0, 1, 0].
        let r = rotation_from([0.0, 0.0, std::f64::consts::FRAC_PI_2], RotationConvention::EulerXyz);
        assert!((r * Vector3::x() - Vector3::y()).norm() < 1e-12);
    }

    #[test]
    fn pose6_round_trips_both_conventions() {
        let pose = [0.1, -0.4, 0.6, 0.5, -0.3, 2.0];
        for conv in [RotationConvention::EulerXyz, RotationConvention::RotationVector] {
            let back = pose6_from_isometry(&isometry_from_pose6(&pose, conv), conv);
            for (x, y) in pose.iter().zip(back) {
                assert!((x - y).abs() < 1e-9, "{conv:?}: {pose:?} vs {back:?}");
            }
        }
        // The two conventions are genuinely different readings of the same numbers.
        let e = isometry_from_pose6(&pose, RotationConvention::EulerXyz);
        let v = isometry_from_pose6(&pose, RotationConvention::RotationVector);
        assert!(e.rotation.angle_to(&v.rotation) > 0.1);
    }

    #[test]
    fn look_at_points_z_at_target() {
        let iso = look_at_world_from_camera([1.0, 0.0, 0.8], [0.4, 0.0, 0.1]);
        let target_cam = iso.inverse_transform_point(&[0.4, 0.0, 0.1].into());
        assert!(target_cam.x.abs() < 1e-9 && target_cam.y.abs() < 1e-9 && target_cam.z > 0.0);
        // World up (+z) appears as image up (-y).
        let up_cam = iso.inverse_transform_vector(&Vector3::z());
        assert!(up_cam.y < 0.0);
    }
}
