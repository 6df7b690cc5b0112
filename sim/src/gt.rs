//! Ground-truth affordances of an episode: the contact (3D and pixel) and the motion (3D and its 2D
//! dominant direction in the exterior image), as RAAP's memory defines them.

use crate::demo::{Episode, FPS};
use crate::objects::Articulation;
use nalgebra::{Matrix2, Vector2, Vector3};
use raap_schemas::Intrinsics;
use serde::{Deserialize, Serialize};

/// Dominant orientation of a 2D path: the principal axis of its points, oriented from the first point
/// towards the last. `None` when the path spans less than `min_extent_px` along that axis.
pub fn dominant_direction(points: &[Vector2<f64>], min_extent_px: f64) -> Option<Vector2<f64>> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let mean = points.iter().sum::<Vector2<f64>>() / n;
    let mut cov = Matrix2::zeros();
    for p in points {
        let d = p - mean;
        cov += d * d.transpose();
    }
    let eig = cov.symmetric_eigen();
    let i = if eig.eigenvalues[0] >= eig.eigenvalues[1] { 0 } else { 1 };
    let mut axis: Vector2<f64> = eig.eigenvectors.column(i).into();
    let (lo, hi) =
        points.iter().map(|p| (p - mean).dot(&axis)).fold((f64::MAX, f64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    if hi - lo < min_extent_px {
        return None;
    }
    let first_last = points[points.len() - 1] - points[0];
    if first_last.dot(&axis) < 0.0 {
        axis = -axis;
    }
    Some(axis.normalize())
}

/// Angle between two 2D directions (degrees).
pub fn angle_deg(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    (a.normalize().dot(&b.normalize())).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The evaluation record of one episode (`gt.json`).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct GroundTruth {
    pub episode_id: String,
    pub task: String,
    pub task_label: String,
    pub instruction: String,
    pub category: String,
    pub seed: u64,
    /// Filled by the split assignment (`splits.json` holds the same).
    pub split: Option<String>,
    /// Contact point in world (m): the handle / grasp point the pinch point goes to.
    pub contact_world_m: [f64; 3],
    /// Unit post-contact motion in world at the contact: the drawer axis, the door arc's tangent at the
    /// handle, or +z for a lift.
    pub motion_world: [f64; 3],
    /// Motion type: slide, hinge or lift.
    pub motion_type: String,
    /// Contact pixel in the exterior image (x right, y down; pixel centres at +0.5).
    pub contact_px: [f64; 2],
    /// Unit 2D direction: the dominant direction of the planned contact path projected into the image.
    pub direction_px: [f64; 2],
    /// The projection of `motion_world` at the contact (differs from `direction_px` on a door's arc).
    pub tangent_direction_px: [f64; 2],
    /// Whether the contact is the first surface a ray from the camera meets (not hidden behind the object).
    pub contact_visible: bool,
    pub planned_contact_path_px: Vec<[f64; 2]>,
    pub intrinsics: Intrinsics,
    /// Row-major 4×4, OpenCV camera frame (x right, y down, z forward) to world.
    pub world_from_camera: [[f64; 4]; 4],
    pub fps: f64,
    pub n_frames: usize,
    /// First frame after the fingers closed (the post-contact trajectory starts here).
    pub contact_frame: usize,
    /// Every randomised parameter of the scene.
    pub params: serde_json::Value,
}

impl GroundTruth {
    pub fn episode_id_for(task: &str, seed: u64) -> String {
        format!("{task}_{seed:06}")
    }

    pub fn from_episode(ep: &Episode) -> Self {
        let spec = &ep.spec;
        let cam = &ep.camera;
        let obj = &spec.object;
        let contact = Vector3::from(obj.grasp.point_m);
        let (motion, motion_type) = match &obj.articulation {
            Articulation::Slide { axis, .. } => (Vector3::from(*axis), "slide"),
            Articulation::Hinge { anchor_m, axis, .. } => {
                let a = Vector3::from(*axis).normalize();
                (a.cross(&(contact - Vector3::from(*anchor_m))).normalize(), "hinge")
            }
            Articulation::Free { .. } => (Vector3::z(), "lift"),
        };
        let path_px: Vec<Vector2<f64>> =
            ep.planned_contact_path_m.iter().filter_map(|p| cam.project(Vector3::from(*p))).collect();
        let c_px = cam.project(contact).unwrap_or_default();
        let dir = dominant_direction(&path_px, 1.0).unwrap_or_default();
        let tangent = cam.project_direction(contact, motion).unwrap_or_default();
        GroundTruth {
            episode_id: Self::episode_id_for(spec.task.id(), spec.seed),
            task: spec.task.id().into(),
            task_label: spec.task.label(),
            instruction: spec.task.instruction().into(),
            category: spec.task.category().into(),
            seed: spec.seed,
            split: None,
            contact_world_m: contact.into(),
            motion_world: motion.into(),
            motion_type: motion_type.into(),
            contact_px: c_px.into(),
            direction_px: dir.into(),
            tangent_direction_px: tangent.into(),
            contact_visible: ep.contact_visible,
            planned_contact_path_px: path_px.iter().map(|p| [p.x, p.y]).collect(),
            intrinsics: cam.intrinsics,
            world_from_camera: cam.world_from_camera(),
            fps: FPS,
            n_frames: ep.frames.len(),
            contact_frame: ep.contact_frame,
            params: serde_json::json!({
                "object_kind": obj.kind,
                "object": obj.params,
                "articulation": obj.articulation,
                "grasp": obj.grasp,
                "camera": spec.camera,
                "lighting": spec.lighting,
                "table_rgb": spec.table_rgb,
                "wall_rgb": spec.wall_rgb,
                "start_offset_m": spec.start_offset_m,
            }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dominant_direction_is_oriented_by_point_order() {
        let pts: Vec<_> =
            (0..10).map(|i| Vector2::new(i as f64, 0.5 * i as f64 + if i % 2 == 0 { 0.1 } else { -0.1 })).collect();
        let d = dominant_direction(&pts, 1.0).unwrap();
        assert!(angle_deg(d, Vector2::new(1.0, 0.5)) < 1.0, "{d:?}");
        let rev: Vec<_> = pts.iter().rev().copied().collect();
        assert!(angle_deg(dominant_direction(&rev, 1.0).unwrap(), Vector2::new(-1.0, -0.5)) < 1.0);
        // Vertical paths are fine (no y = m·x fit).
        let vert: Vec<_> = (0..5).map(|i| Vector2::new(3.0, -(i as f64))).collect();
        assert!(angle_deg(dominant_direction(&vert, 1.0).unwrap(), Vector2::new(0.0, -1.0)) < 1e-6);
        assert!(dominant_direction(&[Vector2::new(1.0, 1.0), Vector2::new(1.2, 1.0)], 1.0).is_none());
    }
}
