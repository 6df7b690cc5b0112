//! The calibrated pinhole camera and its projections.
//!
//! Frames: `world` is any right-handed metric frame (MuJoCo's is z up, metres). The camera frame is the
//! OpenCV one (x right, y down, z forward along the optical axis), so `world_from_camera` maps OpenCV camera
//! coordinates to world. Pixel coordinates have their origin at the top-left corner of the top-left pixel (its
//! centre is (0.5, 0.5)), x right, y down; depths are z along the optical axis in metres.

use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Vector2, Vector3};
use raap_schemas::Intrinsics;

/// Pixel (px) of a point in the camera frame (m); `None` when its depth is below `min_depth_m` (behind or
/// too near the camera) or not a number.
pub fn pixel_from_camera(k: &Intrinsics, p_camera: Vector3<f64>, min_depth_m: f64) -> Option<[f64; 2]> {
    if p_camera.z.is_nan() || p_camera.z < min_depth_m {
        return None;
    }
    Some([k.cx + k.fx * p_camera.x / p_camera.z, k.cy + k.fy * p_camera.y / p_camera.z])
}

/// The camera-frame point (m) seen at pixel `px` (continuous coordinates) at z-depth `depth_m`.
pub fn camera_from_pixel(k: &Intrinsics, px: [f64; 2], depth_m: f64) -> Vector3<f64> {
    Vector3::new((px[0] - k.cx) / k.fx * depth_m, (px[1] - k.cy) / k.fy * depth_m, depth_m)
}

/// A calibrated pinhole camera.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeCamera {
    pub intrinsics: Intrinsics,
    /// Rotation of the OpenCV camera frame in world.
    pub world_from_camera_rot: Rotation3<f64>,
    /// Camera centre in world (m).
    pub center_m: Vector3<f64>,
}

impl PinholeCamera {
    /// From intrinsics and the camera's pose in world (`world_from_camera`, OpenCV camera frame).
    pub fn new(intrinsics: Intrinsics, world_from_camera: &Isometry3<f64>) -> Self {
        PinholeCamera {
            intrinsics,
            world_from_camera_rot: world_from_camera.rotation.to_rotation_matrix(),
            center_m: world_from_camera.translation.vector,
        }
    }

    /// From a row-major 4×4 `world_from_camera` (as memory entries and `gt.json` store it).
    pub fn from_matrix(intrinsics: Intrinsics, world_from_camera: &[[f64; 4]; 4]) -> Self {
        let m = world_from_camera;
        let r = Matrix3::from_fn(|i, j| m[i][j]);
        PinholeCamera {
            intrinsics,
            // Orthonormalised: a stored pose carries rounding.
            world_from_camera_rot: Rotation3::from_matrix(&r),
            center_m: Vector3::new(m[0][3], m[1][3], m[2][3]),
        }
    }

    /// From MuJoCo's camera pose (`cam_xpos`, row-major `cam_xmat` whose columns are MuJoCo's camera axes)
    /// and vertical field of view; MuJoCo renders square pixels with the principal point at the centre.
    pub fn from_mujoco(cam_xpos: [f64; 3], cam_xmat: [f64; 9], fovy_deg: f64, width: u32, height: u32) -> Self {
        let mj = Matrix3::from_row_slice(&cam_xmat);
        let cv = mj * Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, -1.0));
        let f = f64::from(height) / 2.0 / (fovy_deg.to_radians() / 2.0).tan();
        PinholeCamera {
            intrinsics: Intrinsics {
                fx: f,
                fy: f,
                cx: f64::from(width) / 2.0,
                cy: f64::from(height) / 2.0,
                width,
                height,
            },
            world_from_camera_rot: Rotation3::from_matrix_unchecked(cv),
            center_m: Vector3::from(cam_xpos),
        }
    }

    /// 4×4 row-major `world_from_camera` (OpenCV camera frame).
    pub fn world_from_camera(&self) -> [[f64; 4]; 4] {
        let r = self.world_from_camera_rot.matrix();
        let t = self.center_m;
        let mut m = [[0.0; 4]; 4];
        for i in 0..3 {
            for j in 0..3 {
                m[i][j] = r[(i, j)];
            }
            m[i][3] = t[i];
        }
        m[3][3] = 1.0;
        m
    }

    /// 3×3 row-major intrinsic matrix K.
    pub fn k_matrix(&self) -> [[f64; 3]; 3] {
        let i = &self.intrinsics;
        [[i.fx, 0.0, i.cx], [0.0, i.fy, i.cy], [0.0, 0.0, 1.0]]
    }

    pub fn camera_from_world(&self, p_world: Vector3<f64>) -> Vector3<f64> {
        self.world_from_camera_rot.inverse() * (p_world - self.center_m)
    }

    /// Pixel of a world point, `None` behind the camera.
    pub fn project(&self, p_world: Vector3<f64>) -> Option<Vector2<f64>> {
        pixel_from_camera(&self.intrinsics, self.camera_from_world(p_world), 1e-9).map(Vector2::from)
    }

    /// Unit image direction (x right, y down) of a small world displacement `dir` starting at `p_world`.
    pub fn project_direction(&self, p_world: Vector3<f64>, dir: Vector3<f64>) -> Option<Vector2<f64>> {
        let eps = 1e-3;
        let a = self.project(p_world)?;
        let b = self.project(p_world + dir.normalize() * eps)?;
        let d = b - a;
        (d.norm() > 1e-9).then(|| d.normalize())
    }

    /// World point seen at pixel `(u, v)` (continuous coordinates) with z-depth `depth_m` along the optical axis.
    pub fn back_project(&self, u: f64, v: f64, depth_m: f64) -> Vector3<f64> {
        self.world_from_camera_rot * camera_from_pixel(&self.intrinsics, [u, v], depth_m) + self.center_m
    }

    /// Unit ray direction in world through pixel `(u, v)`.
    pub fn pixel_ray(&self, u: f64, v: f64) -> Vector3<f64> {
        (self.back_project(u, v, 1.0) - self.center_m).normalize()
    }

    pub fn center(&self) -> Point3<f64> {
        Point3::from(self.center_m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> PinholeCamera {
        // Looking along world +x from the origin: MuJoCo camera x = -y_world, y = z_world, -z = +x_world.
        let xmat = [0.0, 0.0, -1.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0];
        PinholeCamera::from_mujoco([0.0; 3], xmat, 60.0, 320, 240)
    }

    #[test]
    fn projects_forward_point_to_centre_and_round_trips() {
        let c = cam();
        let px = c.project(Vector3::new(2.0, 0.0, 0.0)).unwrap();
        assert!((px - Vector2::new(160.0, 120.0)).norm() < 1e-9);
        // A point up and to the left (world +y is camera left) lands up-left in the image.
        let p = Vector3::new(2.0, 0.3, 0.2);
        let px = c.project(p).unwrap();
        assert!(px.x < 160.0 && px.y < 120.0, "{px:?}");
        let depth = c.camera_from_world(p).z;
        assert!((c.back_project(px.x, px.y, depth) - p).norm() < 1e-9);
        assert!(c.project(Vector3::new(-1.0, 0.0, 0.0)).is_none());
    }

    #[test]
    fn focal_length_follows_fovy() {
        let c = cam();
        assert!((c.intrinsics.fy - 120.0 / (30f64.to_radians().tan())).abs() < 1e-9);
        let dir = c.project_direction(Vector3::new(2.0, 0.0, 0.0), Vector3::z()).unwrap();
        assert!((dir - Vector2::new(0.0, -1.0)).norm() < 1e-6, "up in world is up (−y) in the image");
    }

    #[test]
    fn pose_constructors_agree() {
        let c = cam();
        let m = c.world_from_camera();
        let d = PinholeCamera::from_matrix(c.intrinsics, &m);
        let iso = Isometry3::from_parts(c.center_m.into(), c.world_from_camera_rot.into());
        let e = PinholeCamera::new(c.intrinsics, &iso);
        let p = Vector3::new(2.0, 0.3, -0.1);
        for other in [d, e] {
            assert!((other.project(p).unwrap() - c.project(p).unwrap()).norm() < 1e-9);
        }
        let k = c.intrinsics;
        let pc = camera_from_pixel(&k, [10.0, 20.0], 1.5);
        let px = pixel_from_camera(&k, pc, 0.01).unwrap();
        assert!((px[0] - 10.0).abs() < 1e-9 && (px[1] - 20.0).abs() < 1e-9);
        assert!(pixel_from_camera(&k, Vector3::new(0.0, 0.0, 0.005), 0.01).is_none());
    }
}
