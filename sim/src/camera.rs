//! The exterior camera: placement (MJCF), intrinsics from MuJoCo's `fovy`, extrinsics, projection.
//!
//! Frames: `world` is MuJoCo's (z up, metres). The camera frame is the OpenCV one (x right, y down, z forward
//! along the optical axis), so `world_from_camera` maps OpenCV camera coordinates to world. MuJoCo's own
//! camera frame (x right, y up, looking along −z) differs by a flip of y and z. Pixel coordinates have
//! their origin at the top-left corner of the top-left pixel (its centre is (0.5, 0.5)), x right, y down.

use nalgebra::{Matrix3, Point3, Rotation3, Vector2, Vector3};
use raap_schemas::Intrinsics;
use serde::{Deserialize, Serialize};

/// Where a camera looks from and at, before it is written into MJCF.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraPlacement {
    pub pos_m: [f64; 3],
    pub target_m: [f64; 3],
    pub fovy_deg: f64,
}

impl CameraPlacement {
    /// `<camera>` element; `xyaxes` gives MuJoCo's camera x (right) and y (up) in world.
    pub fn mjcf(&self, name: &str) -> String {
        let (x, y, _) = self.mj_axes();
        let p = self.pos_m;
        format!(
            "<camera name=\"{name}\" pos=\"{} {} {}\" xyaxes=\"{} {} {} {} {} {}\" fovy=\"{}\"/>",
            p[0], p[1], p[2], x[0], x[1], x[2], y[0], y[1], y[2], self.fovy_deg
        )
    }

    /// (right, up, forward) unit vectors in world.
    fn mj_axes(&self) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
        let f = (Vector3::from(self.target_m) - Vector3::from(self.pos_m)).normalize();
        let x = f.cross(&Vector3::z()).normalize();
        let y = x.cross(&f);
        (x, y, f)
    }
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
        let c = self.camera_from_world(p_world);
        if c.z <= 1e-9 {
            return None;
        }
        let i = &self.intrinsics;
        Some(Vector2::new(i.cx + i.fx * c.x / c.z, i.cy + i.fy * c.y / c.z))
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
        let i = &self.intrinsics;
        let c = Vector3::new((u - i.cx) / i.fx * depth_m, (v - i.cy) / i.fy * depth_m, depth_m);
        self.world_from_camera_rot * c + self.center_m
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
    fn placement_axes_are_right_handed() {
        let p = CameraPlacement { pos_m: [1.0, -1.0, 1.0], target_m: [0.5, 0.0, 0.2], fovy_deg: 50.0 };
        let (x, y, f) = p.mj_axes();
        assert!((x.cross(&y) + f).norm() < 1e-9, "x × y = −forward (MuJoCo looks along −z)");
        assert!(p.mjcf("ext").contains("xyaxes"));
    }
}
