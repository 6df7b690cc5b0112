//! Ray casts against the rendered geometry: per-pixel labels (object / robot / background), contact
//! visibility, and surface points to check rendered depth against.

use crate::camera::PinholeCamera;
use crate::demo::Sim;
use image::GrayImage;
use mujoco_rs::prelude::*;
use nalgebra::Vector3;

/// Pixel labels: background (table, walls), the object, the robot.
pub const LABEL_BACKGROUND: u8 = 0;
pub const LABEL_OBJECT: u8 = 1;
pub const LABEL_ROBOT: u8 = 2;

/// The geom groups the renderer draws by default (0–2); collision capsules (group 3) are invisible.
const VISIBLE: [u8; 6] = [1, 1, 1, 0, 0, 0];

/// Which label each geom gets.
pub fn geom_labels(sim: &Sim) -> Vec<u8> {
    let m = &sim.model;
    let robot_root = m.name_to_id(MjtObjBase::mjOBJ_BODY, sim.idx.spec.base_body).map(|b| m.body_rootid()[b]);
    (0..m.ffi().ngeom as usize)
        .map(|g| {
            let name = m.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("");
            let body = m.geom_bodyid()[g] as usize;
            if name.starts_with(&sim.spec.object.geom_prefix) {
                LABEL_OBJECT
            } else if robot_root.is_some_and(|r| m.body_rootid()[body] == r) && body != 0 {
                LABEL_ROBOT
            } else {
                LABEL_BACKGROUND
            }
        })
        .collect()
}

/// First visible surface along a ray from the camera through pixel centre `(u, v)`: (geom, distance m).
pub fn cast(sim: &mut Sim, cam: &PinholeCamera, u: f64, v: f64) -> Option<(usize, f64)> {
    let dir = cam.pixel_ray(u, v);
    let (g, d) = sim.data.ray(&cam.center_m.into(), &dir.into(), Some(&VISIBLE), true, None, None);
    g.map(|g| (g, d))
}

/// Per-pixel labels of the current state, one ray per pixel centre.
pub fn label_image(sim: &mut Sim, cam: &PinholeCamera) -> GrayImage {
    let labels = geom_labels(sim);
    let (w, h) = (cam.intrinsics.width, cam.intrinsics.height);
    let dirs: Vec<[f64; 3]> = (0..h)
        .flat_map(|y| (0..w).map(move |x| (x, y)))
        .map(|(x, y)| cam.pixel_ray(f64::from(x) + 0.5, f64::from(y) + 0.5).into())
        .collect();
    let (geoms, _) = sim.data.multi_ray(&cam.center_m.into(), &dirs, Some(&VISIBLE), true, None, 20.0, None);
    let px = geoms.iter().map(|g| g.map_or(LABEL_BACKGROUND, |g| labels[g])).collect();
    GrayImage::from_raw(w, h, px).expect("size matches")
}

/// Whether the first surface seen towards `point` is an object geom within `tol_m` in front of it.
pub fn point_visible(sim: &mut Sim, cam: &PinholeCamera, point: Vector3<f64>, tol_m: f64) -> bool {
    let labels = geom_labels(sim);
    let to = point - cam.center_m;
    let (g, d) = sim.data.ray(&cam.center_m.into(), &to.normalize().into(), Some(&VISIBLE), true, None, None);
    g.is_some_and(|g| labels[g] == LABEL_OBJECT && d > to.norm() - tol_m)
}
