//! A scene for (task, seed): the robot, one procedural object, table, walls, lights and the exterior camera,
//! compiled into a MuJoCo model. Everything random is drawn from one ChaCha8 stream seeded by (task, seed).

use crate::camera::CameraPlacement;
use crate::error::{Result, SimError};
use crate::objects::{self, ObjectModel};
use crate::robot::RobotFiles;
use crate::task::Task;
use mujoco_rs::prelude::*;
use nalgebra::{Rotation3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Render size of the exterior camera (px).
pub const WIDTH: u32 = 320;
pub const HEIGHT: u32 = 240;
pub const CAMERA: &str = "ext";

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Lighting {
    pub ambient: f64,
    pub headlight: f64,
    pub key_dir: [f64; 3],
    pub key_diffuse: f64,
}

/// Noslip solver iterations with robot contacts on (docs/sim.md, "Contacts"): MuJoCo's soft friction lets a
/// pinched mug creep (0.5 mm/s down, 0.5°/s turning on its handle, measured); 4 post-solver iterations make
/// static friction hold exactly, for about a third more time per step.
pub const NOSLIP_ITERATIONS: u32 = 4;

/// Everything drawn for one episode, before compiling.
#[derive(Debug, Clone)]
pub struct SceneSpec {
    pub task: Task,
    pub seed: u64,
    pub object: ObjectModel,
    pub camera: CameraPlacement,
    pub lighting: Lighting,
    pub table_rgb: [f64; 3],
    pub wall_rgb: [f64; 3],
    /// Offset of the robot's start pose from the pre-grasp pose (m, world).
    pub start_offset_m: [f64; 3],
    /// Robot–object contacts: off for the scripted demonstrations (their grasp is kinematic), on for the
    /// executor, whose gripper holds parts by friction. Not drawn from the seed: the same scene either way.
    pub robot_contacts: bool,
    /// Clutter on the table (none unless asked for: [`SceneSpec::with_distractors`]).
    pub distractors: Vec<crate::distractors::Distractor>,
}

/// The RNG stream of one (task, seed): seeds differ per task so `--seed` spans every task independently.
pub fn episode_rng(task: Task, seed: u64) -> ChaCha8Rng {
    let tag = task.id().bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3));
    ChaCha8Rng::seed_from_u64(seed ^ tag.rotate_left(17))
}

impl SceneSpec {
    pub fn generate(task: Task, seed: u64) -> Self {
        let mut rng = episode_rng(task, seed);
        let object = objects::generate(task.object(), &mut rng);
        let camera = camera_for(&object, task, &mut rng);
        let el = rng.random_range(0.5..1.2f64);
        let az = rng.random_range(0.0..std::f64::consts::TAU);
        let lighting = Lighting {
            ambient: rng.random_range(0.15..0.35),
            headlight: rng.random_range(0.25..0.5),
            key_dir: [-el.cos() * az.cos(), -el.cos() * az.sin(), -el.sin()],
            key_diffuse: rng.random_range(0.3..0.6),
        };
        let table_rgb = objects::random_colour(&mut rng, (0.0, 0.35), (0.35, 0.8));
        let wall_rgb = objects::random_colour(&mut rng, (0.0, 0.2), (0.6, 0.95));
        // Back along the approach and up, so the hand starts clear of the object in frame 0.
        let back = -Vector3::from(object.grasp.approach);
        let lateral = Vector3::new(-back.y, back.x, 0.0) * rng.random_range(-0.08..0.08);
        let start_offset_m =
            (back * rng.random_range(0.12..0.2) + lateral + Vector3::z() * rng.random_range(0.08..0.16)).into();
        SceneSpec {
            task,
            seed,
            object,
            camera,
            lighting,
            table_rgb,
            wall_rgb,
            start_offset_m,
            robot_contacts: false,
            distractors: Vec::new(),
        }
    }

    /// The same scene with up to `n` distractor objects on the table (their own draws; see
    /// [`crate::distractors`]).
    pub fn with_distractors(mut self, n: usize) -> Self {
        self.distractors = crate::distractors::draw(self.task, self.seed, &self.object, &self.camera, n);
        self
    }

    /// The whole MJCF document.
    pub fn mjcf(&self, robot: &RobotFiles) -> Result<String> {
        let l = &self.lighting;
        let head = format!(
            r#"  <option cone="elliptic" impratio="10" noslip_iterations="{noslip}"/>
  <statistic center="0.4 0 0.3" extent="1.5"/>
  <!-- near clip 8 cm (znear × extent): the software depth buffer may be 16-bit, so a far-off near plane buys precision. -->
  <visual>
    <global offwidth="{WIDTH}" offheight="{HEIGHT}"/>
    <quality shadowsize="0" offsamples="0"/>
    <headlight ambient="{a:.3} {a:.3} {a:.3}" diffuse="{h:.3} {h:.3} {h:.3}" specular="0.05 0.05 0.05"/>
    <map znear="0.0533" zfar="4"/>
  </visual>
"#,
            a = l.ambient,
            h = l.headlight,
            noslip = if self.robot_contacts { NOSLIP_ITERATIONS } else { 0 },
        );
        let (t, w) = (self.table_rgb, self.wall_rgb);
        let object_world = if self.robot_contacts {
            self.object.world.replace(objects::mjcf::OBJECT_CONTACT, objects::mjcf::OBJECT_CONTACT_WITH_ROBOT)
        } else {
            self.object.world.clone()
        };
        let d = l.key_dir;
        let world = format!(
            r#"    <light name="key" directional="true" castshadow="false" dir="{:.4} {:.4} {:.4}" diffuse="{k:.3} {k:.3} {k:.3}" specular="0.1 0.1 0.1"/>
    <geom name="table" type="plane" size="3 3 0.05" rgba="{:.3} {:.3} {:.3} 1" contype="2" conaffinity="2" priority="3" condim="3" friction="0.5 0.005 0.0001" solref="0.005 1" solimp="0.95 0.99 0.001"/>
    <geom name="wall_back" type="plane" size="3 2 0.05" pos="2.2 0 0" zaxis="-1 0 0" rgba="{:.3} {:.3} {:.3} 1" contype="0" conaffinity="0"/>
    <geom name="wall_left" type="plane" size="3 2 0.05" pos="0 2.2 0" zaxis="0 -1 0" rgba="{:.3} {:.3} {:.3} 1" contype="0" conaffinity="0"/>
    <geom name="wall_right" type="plane" size="3 2 0.05" pos="0 -2.2 0" zaxis="0 1 0" rgba="{:.3} {:.3} {:.3} 1" contype="0" conaffinity="0"/>
    <geom name="wall_front" type="plane" size="3 2 0.05" pos="-1.8 0 0" zaxis="1 0 0" rgba="{:.3} {:.3} {:.3} 1" contype="0" conaffinity="0"/>
    {}
{}{}"#,
            d[0],
            d[1],
            d[2],
            t[0],
            t[1],
            t[2],
            w[0],
            w[1],
            w[2],
            w[0],
            w[1],
            w[2],
            w[0],
            w[1],
            w[2],
            w[0],
            w[1],
            w[2],
            self.camera.mjcf(CAMERA),
            object_world,
            crate::distractors::mjcf(&self.distractors),
            k = l.key_diffuse,
        );
        robot.compose(&head, &self.object.assets, &world, "")
    }

    /// Compiles the model.
    pub fn compile(&self, robot: &RobotFiles) -> Result<Arc<MjModel>> {
        let xml = self.mjcf(robot)?;
        let model = MjModel::from_xml_string(&xml).map_err(|e| SimError::Compile {
            task: self.task.id().into(),
            seed: self.seed,
            message: e.to_string(),
        })?;
        Ok(Arc::new(model))
    }
}

/// The camera lenses: a scene draws one of these vertical fields of view (deg), so the episodes share four
/// calibrations, like HOI4D's four cameras.
pub const FOVY_DEG: [f64; 4] = [45.0, 49.0, 53.0, 57.0];

/// HOI4D camera number (1–4) of a field of view.
pub fn camera_number(fovy_deg: f64) -> u32 {
    FOVY_DEG.iter().position(|f| (f - fovy_deg).abs() < 1e-9).map_or(1, |i| i as u32 + 1)
}

/// An exterior viewpoint that sees the object's working side, off to one side of the robot.
fn camera_for(object: &ObjectModel, task: Task, rng: &mut impl Rng) -> CameraPlacement {
    let target = Vector3::from(object.look_at_m)
        + Vector3::new(rng.random_range(-0.04..0.04), rng.random_range(-0.04..0.04), rng.random_range(-0.03..0.03));
    // Horizontal direction from the object towards the robot side it is worked from.
    let (toward, az_range, el_range, dist_range) = if task.is_pickup() {
        // Mostly side-on to the robot–object line, so the robot's bulk stays out of the near field.
        (-target.xy().normalize(), (0.9, 2.0), (0.5, 0.9), (0.45, 0.7))
    } else {
        (-Vector3::from(object.grasp.approach).xy().normalize(), (0.5, 1.1), (0.3, 0.6), (0.95, 1.3))
    };
    let side = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    let az = side * rng.random_range(az_range.0..az_range.1);
    let el: f64 = rng.random_range(el_range.0..el_range.1);
    let dist = rng.random_range(dist_range.0..dist_range.1) + object.extent_m * 0.5;
    let h = Rotation3::from_axis_angle(&Vector3::z_axis(), az) * Vector3::new(toward.x, toward.y, 0.0);
    let dir = h * el.cos() + Vector3::z() * el.sin();
    let pos = target + dir * dist;
    CameraPlacement {
        pos_m: pos.into(),
        target_m: target.into(),
        fovy_deg: FOVY_DEG[rng.random_range(0..FOVY_DEG.len())],
    }
}
