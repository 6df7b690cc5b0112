//! Ground-truth affordances of an episode: the contact (3D and pixel) and the motion (3D and its 2D
//! dominant direction in the exterior image), as RAAP's memory defines them.

use crate::demo::{Episode, FPS};
use crate::objects::Articulation;
use nalgebra::{Vector2, Vector3};
use raap_geometry::dominant_direction;
use raap_schemas::Intrinsics;
use serde::{Deserialize, Serialize};

/// The unit post-contact motion (world) at `contact` and its type: the drawer's axis (`slide`), the door
/// arc's tangent at the handle (`hinge`), or +z for a lift (`lift`).
pub fn motion_at(articulation: &Articulation, contact: Vector3<f64>) -> (Vector3<f64>, &'static str) {
    match articulation {
        Articulation::Slide { axis, .. } => (Vector3::from(*axis), "slide"),
        Articulation::Hinge { anchor_m, axis, .. } => {
            let a = Vector3::from(*axis).normalize();
            (a.cross(&(contact - Vector3::from(*anchor_m))).normalize(), "hinge")
        }
        Articulation::Free { .. } => (Vector3::z(), "lift"),
    }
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
    /// Unit 2D direction: the dominant direction ([`raap_geometry::dominant_direction`]) of the planned
    /// contact path projected into the image.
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
        let (motion, motion_type) = motion_at(&obj.articulation, contact);
        let path_px: Vec<Vector2<f64>> =
            ep.planned_contact_path_m.iter().filter_map(|p| cam.project(Vector3::from(*p))).collect();
        let c_px = cam.project(contact).unwrap_or_default();
        let path: Vec<[f64; 2]> = path_px.iter().map(|p| [p.x, p.y]).collect();
        let dir = dominant_direction(&path, 1.0).unwrap_or_default();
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
            direction_px: dir,
            tangent_direction_px: tangent.into(),
            contact_visible: ep.contact_visible,
            planned_contact_path_px: path,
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
                "distractors": spec.distractors,
            }),
        }
    }
}
