//! Distractor objects on the table: boxes, cylinders and spheres of random size and colour around the task's
//! object, clear of the robot's way to the grasp and of the camera's view of the object, so retrieval and
//! segmentation see clutter while the demonstration stays the same.
//!
//! Visual only (no collisions: the scripted demonstrations and the executor's trials never touch them), and
//! drawn from their own RNG stream of the episode's (task, seed), so a scene's object, camera and lighting are
//! the same with or without them.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::camera::CameraPlacement;
use crate::objects::{self, ObjectModel};
use crate::scene::episode_rng;
use crate::task::Task;

/// Name prefix of the distractors' geoms (labelled background in masks).
pub const GEOM_PREFIX: &str = "distractor_";
/// Placement attempts per distractor before it is left out (a crowded scene gets fewer).
const TRIES: usize = 60;
/// Clearance (m, in the table plane) from the robot base–grasp line, where the arm reaches in.
const ARM_CLEARANCE_M: f64 = 0.12;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Shape {
    Box,
    Cylinder,
    Sphere,
}

/// One distractor standing on the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Distractor {
    pub shape: Shape,
    /// Centre (m, world).
    pub pos_m: [f64; 3],
    pub yaw_rad: f64,
    /// MuJoCo's `size`: half-extents for a box, (radius, half-height) for a cylinder, (radius) for a sphere (m).
    pub size_m: Vec<f64>,
    pub rgb: [f64; 3],
}

impl Distractor {
    /// Height of the centre above the table (m): half the height, so it stands on it.
    fn half_height_m(&self) -> f64 {
        match self.shape {
            Shape::Box => self.size_m[2],
            Shape::Cylinder => self.size_m[1],
            Shape::Sphere => self.size_m[0],
        }
    }

    /// Radius of the bounding circle in the table plane (m).
    fn footprint_m(&self) -> f64 {
        match self.shape {
            Shape::Box => self.size_m[0].hypot(self.size_m[1]),
            Shape::Cylinder | Shape::Sphere => self.size_m[0],
        }
    }

    /// Radius of the bounding sphere (m).
    fn bound_m(&self) -> f64 {
        self.size_m.iter().map(|s| s * s).sum::<f64>().sqrt()
    }

    fn mjcf(&self, i: usize) -> String {
        let kind = match self.shape {
            Shape::Box => "box",
            Shape::Cylinder => "cylinder",
            Shape::Sphere => "sphere",
        };
        let size: Vec<String> = self.size_m.iter().map(|s| format!("{s:.4}")).collect();
        let [x, y, z] = self.pos_m;
        let [r, g, b] = self.rgb;
        format!(
            r#"<geom name="{GEOM_PREFIX}{i}" type="{kind}" size="{}" pos="{x:.4} {y:.4} {z:.4}" euler="0 0 {:.4}" rgba="{r:.3} {g:.3} {b:.3} 1" contype="0" conaffinity="0"/>"#,
            size.join(" "),
            self.yaw_rad,
        )
    }
}

/// The `<worldbody>` geoms of the distractors.
pub fn mjcf(distractors: &[Distractor]) -> String {
    distractors.iter().enumerate().map(|(i, d)| format!("    {}\n", d.mjcf(i))).collect()
}

fn random_shape(rng: &mut impl Rng) -> (Shape, Vec<f64>) {
    match rng.random_range(0..3) {
        0 => {
            (Shape::Box, vec![rng.random_range(0.02..0.06), rng.random_range(0.02..0.06), rng.random_range(0.02..0.07)])
        }
        1 => (Shape::Cylinder, vec![rng.random_range(0.02..0.045), rng.random_range(0.03..0.08)]),
        _ => (Shape::Sphere, vec![rng.random_range(0.025..0.05)]),
    }
}

/// Distance (m) from `p` to the segment `a`–`b`.
fn to_segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared().max(1e-12)).clamp(0.0, 1.0);
    (p - (a + ab * t)).norm()
}

/// Up to `n` distractors for the scene of (`task`, `seed`) with this object and camera.
pub fn draw(task: Task, seed: u64, object: &ObjectModel, camera: &CameraPlacement, n: usize) -> Vec<Distractor> {
    if n == 0 {
        return Vec::new();
    }
    // Its own stream: the scene's other draws do not move when distractors are added.
    let mut rng = episode_rng(task, seed);
    rng.set_stream(0xd157_ac70);
    let centre = Vector3::from(object.look_at_m);
    let grasp = Vector3::from(object.grasp.point_m);
    let cam = Vector3::from(camera.pos_m);
    let to_target = Vector3::from(camera.target_m) - cam;
    let half_fov = camera.fovy_deg.to_radians() / 2.0;
    // What the object occupies around its look-at point, seen from the camera.
    let object_r = object.extent_m * 0.6;
    let mut out: Vec<Distractor> = Vec::new();
    for _ in 0..n {
        for _ in 0..TRIES {
            let (shape, size_m) = random_shape(&mut rng);
            let r = object_r + rng.random_range(0.04..0.4);
            let a = rng.random_range(0.0..std::f64::consts::TAU);
            let mut d = Distractor {
                shape,
                pos_m: [centre.x + r * a.cos(), centre.y + r * a.sin(), 0.0],
                yaw_rad: rng.random_range(0.0..std::f64::consts::PI),
                size_m,
                rgb: objects::random_colour(&mut rng, (0.2, 0.9), (0.25, 0.9)),
            };
            d.pos_m[2] = d.half_height_m();
            let p = Vector3::from(d.pos_m);
            let (foot, bound) = (d.footprint_m(), d.bound_m());
            let clear_of_object = (p.xy() - centre.xy()).norm() > object_r + foot
                && (p.xy() - grasp.xy()).norm() > object.extent_m.max(0.15) + foot;
            let clear_of_arm = to_segment(p.xy(), Vector2::zeros(), grasp.xy()) > ARM_CLEARANCE_M + foot;
            let to_p = p - cam;
            let angle = to_p.angle(&to_target);
            let in_view = angle + (bound / to_p.norm()).asin() < half_fov * 0.9;
            // In front of the object and within its silhouette (grown by the distractor's own): it would hide it.
            let hides = to_p.norm() < to_target.norm() + object_r
                && angle < (object_r / to_target.norm()).min(1.0).asin() + (bound / to_p.norm()).min(1.0).asin();
            let clear_of_others =
                out.iter().all(|o| (Vector3::from(o.pos_m).xy() - p.xy()).norm() > o.footprint_m() + foot + 0.01);
            if clear_of_object && clear_of_arm && in_view && !hides && clear_of_others {
                out.push(d);
                break;
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::SceneSpec;

    #[test]
    fn distractors_keep_clear_and_leave_the_scene_unchanged() {
        for task in Task::ALL {
            for seed in 0..5 {
                let plain = SceneSpec::generate(task, seed);
                let with = SceneSpec::generate(task, seed).with_distractors(3);
                assert!(plain.distractors.is_empty());
                assert_eq!(plain.object.params, with.object.params, "{task} {seed}: the object moved");
                assert_eq!(plain.camera.pos_m, with.camera.pos_m);
                assert!(!with.distractors.is_empty(), "{task} {seed}: no distractor found room");
                let again = SceneSpec::generate(task, seed).with_distractors(3);
                assert_eq!(with.distractors, again.distractors, "a pure function of (task, seed)");
                let grasp = Vector3::from(with.object.grasp.point_m);
                for d in &with.distractors {
                    let p = Vector3::from(d.pos_m);
                    assert!(to_segment(p.xy(), Vector2::zeros(), grasp.xy()) > ARM_CLEARANCE_M, "{task} {seed}: {d:?}");
                    assert!(p.z > 0.0 && p.z == d.half_height_m(), "stands on the table");
                }
            }
        }
    }
}
