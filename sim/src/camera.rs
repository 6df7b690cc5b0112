//! The exterior camera's placement (MJCF). The calibrated camera and its projections are
//! [`raap_geometry::PinholeCamera`] (re-exported here).
//!
//! Frames: `world` is MuJoCo's (z up, metres). The camera frame is the OpenCV one (x right, y down, z forward
//! along the optical axis), so `world_from_camera` maps OpenCV camera coordinates to world. MuJoCo's own
//! camera frame (x right, y up, looking along −z) differs by a flip of y and z. Pixel coordinates have
//! their origin at the top-left corner of the top-left pixel (its centre is (0.5, 0.5)), x right, y down.

use nalgebra::Vector3;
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

pub use raap_geometry::PinholeCamera;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placement_axes_are_right_handed() {
        let p = CameraPlacement { pos_m: [1.0, -1.0, 1.0], target_m: [0.5, 0.0, 0.2], fovy_deg: 50.0 };
        let (x, y, f) = p.mj_axes();
        assert!((x.cross(&y) + f).norm() < 1e-9, "x × y = −forward (MuJoCo looks along −z)");
        assert!(p.mjcf("ext").contains("xyaxes"));
    }
}
