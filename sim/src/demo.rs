//! Scripted demonstrations: IK to a pre-grasp, approach, close the gripper, perform the task's motion, all
//! with the arm under position control (Menagerie servos, gravity feed-forward in `ctrl`), recorded by the
//! exterior camera at 15 Hz.
//!
//! The grasp is kinematic: once the fingers are closed, the held part follows the pinch point (a drawer
//! along its slide, a door about its hinge, a free object rigidly). Robot–object contacts are off (see
//! `objects::mjcf::OBJECT_CONTACT`), so the demonstration never fails on contact physics.

use crate::camera::PinholeCamera;
use crate::error::{Result, SimError};
use crate::ik::{ArmIndex, Ik, Pose, site_pose};
use crate::objects::Articulation;
use crate::render::{Renderer, RgbdFrame};
use crate::robot::{ArmQ, RobotFiles};
use crate::scene::{CAMERA, HEIGHT, SceneSpec, WIDTH};
use crate::task::Task;
use mujoco_rs::prelude::*;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use raap_geometry::smoothstep;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Recording rate (DROID's control rate).
pub const FPS: f64 = 15.0;
/// Phase durations (s).
pub const REACH_S: f64 = 0.5;
pub const APPROACH_S: f64 = 0.35;
pub const CLOSE_S: f64 = 0.25;
pub const MOTION_S: f64 = 0.9;
/// Holding still at the end, so the servo catches up with the last waypoint.
pub const HOLD_S: f64 = 0.2;
/// Pre-grasp stand-off along the approach axis (m).
pub const PREGRASP_M: f64 = 0.09;
const MOTION_WAYPOINTS: usize = 12;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    Reach,
    Approach,
    Close,
    Motion,
}

/// Robot state of one recorded frame.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct FrameState {
    pub t_s: f64,
    pub phase: Phase,
    pub joint_position_rad: ArmQ,
    pub joint_velocity_rad_s: ArmQ,
    /// Commanded joint targets (rad).
    pub joint_target_rad: ArmQ,
    /// 0 open … 1 closed (the gripper joint over its range).
    pub gripper_position: f64,
    pub gripper_command: f64,
    /// Pinch point pose in world: position (m), quaternion (w, x, y, z), Euler xyz (rad, extrinsic).
    pub ee_pos_m: [f64; 3],
    pub ee_quat_wxyz: [f64; 4],
    pub ee_euler_xyz_rad: [f64; 3],
    /// The held part's joint value (m for a slide, rad for a hinge, lift height in m for a free object).
    pub object_q: f64,
}

/// A recorded demonstration.
pub struct Episode {
    pub spec: SceneSpec,
    pub camera: PinholeCamera,
    pub states: Vec<FrameState>,
    pub frames: Vec<RgbdFrame>,
    /// Planned contact path (world, m) over the motion, from rest to the end.
    pub planned_contact_path_m: Vec<[f64; 3]>,
    /// Index of the first frame after the fingers closed.
    pub contact_frame: usize,
    /// Whether the contact point is the first surface the camera sees along its ray at frame 0.
    pub contact_visible: bool,
    /// Per-pixel labels (`raycast::LABEL_*`) of frame 0, or of every frame with `RecordOptions::labels_every_frame`.
    pub labels: Vec<image::GrayImage>,
}

/// What to record beyond RGB-D and robot state.
#[derive(Debug, Clone, Copy, Default)]
pub struct RecordOptions {
    /// Ray-cast a label image for every frame (HOI4D's 2D masks), not only the first.
    pub labels_every_frame: bool,
    /// Distractor objects to place on the table ([`SceneSpec::with_distractors`]).
    pub distractors: usize,
}

/// A compiled scene ready to step.
pub struct Sim {
    pub spec: SceneSpec,
    pub model: Arc<MjModel>,
    pub data: MjData<Arc<MjModel>>,
    pub idx: ArmIndex,
    pub camera_id: usize,
}

impl Sim {
    pub fn new(spec: SceneSpec, robot: &RobotFiles) -> Result<Self> {
        let model = spec.compile(robot)?;
        let idx = ArmIndex::new(&model, robot.spec())?;
        let camera_id = model
            .name_to_id(MjtObjBase::mjOBJ_CAMERA, CAMERA)
            .ok_or_else(|| SimError::MissingName { kind: "camera", name: CAMERA.into() })?;
        let data = MjData::new(model.clone());
        Ok(Sim { spec, model, data, idx, camera_id })
    }

    /// The exterior camera as MuJoCo places it (call after `forward`).
    pub fn camera(&self) -> PinholeCamera {
        PinholeCamera::from_mujoco(
            self.data.cam_xpos()[self.camera_id],
            self.data.cam_xmat()[self.camera_id],
            self.model.cam_fovy()[self.camera_id],
            WIDTH,
            HEIGHT,
        )
    }

    pub fn set_arm(&mut self, q: &[f64]) {
        for (i, &qi) in q.iter().enumerate() {
            self.data.qpos_mut()[self.idx.qpos[i]] = qi;
            self.data.ctrl_mut()[self.idx.act[i]] = qi;
        }
    }

    pub fn arm_q(&self) -> ArmQ {
        self.gather(self.data.qpos(), &self.idx.qpos)
    }

    /// Joint velocities of the arm (rad/s).
    pub fn arm_qvel(&self) -> ArmQ {
        self.gather(self.data.qvel(), &self.idx.dof)
    }

    /// The arm's entries of a MuJoCo state vector, by address.
    fn gather(&self, from: &[f64], adr: &[usize]) -> ArmQ {
        let mut q = ArmQ::zeros(adr.len());
        for (qi, &a) in q.iter_mut().zip(adr) {
            *qi = from[a];
        }
        q
    }

    /// Position command with gravity/Coriolis feed-forward: a servo `kp (ctrl − q) − kv q̇` then holds
    /// `q_des`. `close`: the gripper's closing command, 0 open … 1 fully closed (squeezing at its limit).
    pub fn command(&mut self, q_des: &[f64], close: f64) {
        let spec = self.idx.spec;
        for (i, &q) in q_des.iter().enumerate().take(self.idx.dof()) {
            let bias = self.data.qfrc_bias()[self.idx.dof[i]];
            self.data.ctrl_mut()[self.idx.act[i]] = q + bias / spec.kp[i];
        }
        self.data.ctrl_mut()[self.idx.gripper_act] = spec.gripper_ctrl(close);
    }

    /// The gripper's closing command in force now (0 open … 1 fully closed).
    pub fn gripper_close_command(&self) -> f64 {
        self.idx.spec.gripper_close_of_ctrl(self.data.ctrl()[self.idx.gripper_act])
    }

    /// How far the gripper has closed now (0 open … 1 closed).
    pub fn gripper_closed_fraction(&self) -> f64 {
        self.idx.spec.gripper_closed_fraction(self.data.qpos()[self.idx.gripper_qpos])
    }

    pub fn pinch(&self) -> Pose {
        site_pose(&self.data, self.idx.pinch_site)
    }
}

/// Along a joint-space polyline at fraction `s` of its waypoints.
fn along(path: &[ArmQ], s: f64) -> ArmQ {
    let n = path.len() - 1;
    let x = s.clamp(0.0, 1.0) * n as f64;
    let i = (x.floor() as usize).min(n.saturating_sub(1));
    path[i].lerp(&path[(i + 1).min(n)], x - i as f64)
}

/// Pose of the contact after the object has moved by fraction `s` of the task's motion.
pub fn contact_pose_at(art: &Articulation, grasp0: &Pose, s: f64) -> Pose {
    match art {
        Articulation::Slide { axis, travel_m, .. } => {
            Pose { pos: grasp0.pos + Vector3::from(*axis) * (travel_m * s), rot: grasp0.rot }
        }
        Articulation::Hinge { anchor_m, axis, swing_rad, .. } => {
            let r = Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(Vector3::from(*axis)), swing_rad * s);
            let a = Vector3::from(*anchor_m);
            Pose { pos: a + r * (grasp0.pos - a), rot: r * grasp0.rot }
        }
        Articulation::Free { lift_m, .. } => Pose { pos: grasp0.pos + Vector3::z() * (lift_m * s), rot: grasp0.rot },
    }
}

fn grasp_rotation(approach: Vector3<f64>, closing: Vector3<f64>) -> Rotation3<f64> {
    let z = approach.normalize();
    let y = closing.normalize();
    let x = y.cross(&z);
    Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]))
}

struct Plan {
    q_start: ArmQ,
    q_pre: ArmQ,
    approach: Vec<ArmQ>,
    motion: Vec<ArmQ>,
    planned_path: Vec<[f64; 3]>,
}

fn scale_motion(art: &mut Articulation, scale: f64) {
    match art {
        Articulation::Slide { travel_m, .. } => *travel_m *= scale,
        Articulation::Hinge { swing_rad, .. } => *swing_rad *= scale,
        Articulation::Free { lift_m, .. } => *lift_m *= scale,
    }
}

fn plan(sim: &Sim) -> Result<Plan> {
    let spec = &sim.spec;
    let g = spec.object.grasp;
    let approach = Vector3::from(g.approach);
    let mut ik = Ik::new(sim.model.clone(), sim.idx.spec)?;
    // Aim the home pose's shoulder at the object, then try both finger orientations (the gripper is
    // symmetric) and keep the solution needing less joint motion.
    let home_q = sim.idx.spec.home();
    let home = ik.fk(&home_q);
    let target = Vector3::from(g.point_m);
    let pan = target.y.atan2(target.x) - home.pos.y.atan2(home.pos.x);
    let mut seed = home_q;
    seed[0] += pan;
    let mut best: Option<(f64, Plan)> = None;
    let mut last_err = None;
    for sign in [1.0, -1.0] {
        let rot = grasp_rotation(approach, Vector3::from(g.closing) * sign);
        let grasp = Pose { pos: target, rot };
        let attempt = (|| -> Result<Plan> {
            let pre = Pose { pos: target - approach * PREGRASP_M, rot };
            // The drawn start offset may leave the workspace; fall back towards the pre-grasp itself.
            let mut q_start = Err(SimError::Other("no start".into()));
            for scale in [1.0, 0.5, 0.0] {
                let start = Pose { pos: pre.pos + Vector3::from(spec.start_offset_m) * scale, rot };
                q_start = ik.solve(&seed, &start, "start pose");
                if q_start.is_ok() {
                    break;
                }
            }
            let q_start = q_start?;
            let q_pre = ik.solve(&q_start, &pre, "pre-grasp")?;
            let mut approach_path = vec![q_pre];
            for k in 1..=4 {
                let s = k as f64 / 4.0;
                let p = Pose { pos: pre.pos + (target - pre.pos) * s, rot };
                let q = ik.solve(approach_path.last().expect("non-empty"), &p, "approach")?;
                approach_path.push(q);
            }
            let mut motion = vec![*approach_path.last().expect("non-empty")];
            let mut planned_path = vec![target.into()];
            for k in 1..=MOTION_WAYPOINTS {
                let s = k as f64 / MOTION_WAYPOINTS as f64;
                let p = contact_pose_at(&spec.object.articulation, &grasp, s);
                let q = ik.solve(motion.last().expect("non-empty"), &p, "task motion")?;
                motion.push(q);
                planned_path.push(p.pos.into());
            }
            Ok(Plan { q_start, q_pre, approach: approach_path, motion, planned_path })
        })();
        match attempt {
            Ok(p) => {
                let cost: f64 = p.q_start.iter().zip(seed.iter()).map(|(a, b)| (a - b).abs()).sum::<f64>()
                    + p.motion
                        .windows(2)
                        .map(|w| w[0].iter().zip(w[1].iter()).map(|(a, b)| (a - b).abs()).sum::<f64>())
                        .sum::<f64>();
                if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                    best = Some((cost, p));
                }
            }
            Err(e) => last_err = Some(e),
        }
    }
    best.map(|(_, p)| p).ok_or_else(|| last_err.unwrap_or_else(|| SimError::Other("no plan".into())))
}

/// The held part's coupling to the gripper, captured when the fingers close.
enum Hold {
    Slide { qpos: usize, dof: usize, axis: Vector3<f64>, pinch0: Vector3<f64>, max: f64 },
    Hinge { qpos: usize, dof: usize, anchor: Vector3<f64>, axis: Vector3<f64>, v0: Vector3<f64>, max: f64 },
    Free { qpos: usize, dof: usize, pinch_from_obj: Isometry3<f64>, z0: f64 },
}

fn joint_addr(model: &MjModel, name: &str) -> Result<(usize, usize, [f64; 2])> {
    let j = model
        .name_to_id(MjtObjBase::mjOBJ_JOINT, name)
        .ok_or_else(|| SimError::MissingName { kind: "joint", name: name.into() })?;
    Ok((model.jnt_qposadr()[j] as usize, model.jnt_dofadr()[j] as usize, model.jnt_range()[j]))
}

fn pose_iso(p: &Pose) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(p.pos), UnitQuaternion::from_rotation_matrix(&p.rot))
}

impl Hold {
    fn capture(sim: &Sim) -> Result<Self> {
        let pinch = sim.pinch();
        Ok(match &sim.spec.object.articulation {
            Articulation::Slide { joint, axis, .. } => {
                let (qpos, dof, range) = joint_addr(&sim.model, joint)?;
                Hold::Slide { qpos, dof, axis: Vector3::from(*axis), pinch0: pinch.pos, max: range[1] }
            }
            Articulation::Hinge { joint, anchor_m, axis, .. } => {
                let (qpos, dof, range) = joint_addr(&sim.model, joint)?;
                let axis = Vector3::from(*axis).normalize();
                let anchor = Vector3::from(*anchor_m);
                let d = pinch.pos - anchor;
                Hold::Hinge { qpos, dof, anchor, axis, v0: d - axis * d.dot(&axis), max: range[1] }
            }
            Articulation::Free { joint, .. } => {
                let (qpos, dof, _) = joint_addr(&sim.model, joint)?;
                let q = sim.data.qpos();
                let obj = Isometry3::from_parts(
                    Translation3::new(q[qpos], q[qpos + 1], q[qpos + 2]),
                    UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
                        q[qpos + 3],
                        q[qpos + 4],
                        q[qpos + 5],
                        q[qpos + 6],
                    )),
                );
                Hold::Free { qpos, dof, pinch_from_obj: pose_iso(&pinch).inverse() * obj, z0: q[qpos + 2] }
            }
        })
    }

    /// Moves the held part with the gripper; returns the part's joint value.
    fn apply(&self, sim: &mut Sim) -> f64 {
        let pinch = sim.pinch();
        match *self {
            Hold::Slide { qpos, dof, axis, pinch0, max } => {
                let v = (pinch.pos - pinch0).dot(&axis).clamp(0.0, max);
                sim.data.qpos_mut()[qpos] = v;
                sim.data.qvel_mut()[dof] = 0.0;
                v
            }
            Hold::Hinge { qpos, dof, anchor, axis, v0, max } => {
                let d = pinch.pos - anchor;
                let v = d - axis * d.dot(&axis);
                let ang = axis.dot(&v0.cross(&v)).atan2(v0.dot(&v)).clamp(0.0, max);
                sim.data.qpos_mut()[qpos] = ang;
                sim.data.qvel_mut()[dof] = 0.0;
                ang
            }
            Hold::Free { qpos, dof, pinch_from_obj, z0 } => {
                let obj = pose_iso(&pinch) * pinch_from_obj;
                let t = obj.translation.vector;
                let r = obj.rotation;
                let q = sim.data.qpos_mut();
                q[qpos..qpos + 3].copy_from_slice(&[t.x, t.y, t.z]);
                q[qpos + 3..qpos + 7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
                sim.data.qvel_mut()[dof..dof + 6].fill(0.0);
                t.z - z0
            }
        }
    }
}

/// Simulates and records one demonstration of `task` for `seed`, rendering with `renderer` (made on the
/// first call when `None`; pass it back in to reuse the GL context).
pub fn run_episode(task: Task, seed: u64, robot: &RobotFiles, renderer: &mut Option<Renderer>) -> Result<Episode> {
    run_episode_with(task, seed, robot, renderer, RecordOptions::default())
}

/// [`run_episode`] with recording options.
pub fn run_episode_with(
    task: Task,
    seed: u64,
    robot: &RobotFiles,
    renderer: &mut Option<Renderer>,
    opts: RecordOptions,
) -> Result<Episode> {
    let spec = SceneSpec::generate(task, seed).with_distractors(opts.distractors);
    let mut sim = Sim::new(spec, robot)?;
    // Where the arm cannot follow the whole motion (a wide door swing pulls the hand towards the base),
    // perform a shorter one; the ground truth describes the motion actually demonstrated.
    let mut planned = plan(&sim);
    // Cumulative: 75 %, then 50 % of the drawn motion.
    for scale in [0.75, 2.0 / 3.0] {
        if planned.is_ok() {
            break;
        }
        scale_motion(&mut sim.spec.object.articulation, scale);
        tracing::debug!(task = task.id(), seed, scale, "motion shortened to stay within reach");
        planned = plan(&sim);
    }
    let plan = planned?;
    sim.set_arm(&plan.q_start);
    sim.data.forward();
    let camera = sim.camera();
    let contact = Vector3::from(sim.spec.object.grasp.point_m);
    let tol = sim.spec.object.grasp.width_m / 2.0 + 0.01;
    let contact_visible = crate::raycast::point_visible(&mut sim, &camera, contact, tol);
    let mut labels = Vec::new();
    if renderer.is_none() {
        *renderer = Some(Renderer::new(&sim.model)?);
    }
    let renderer = renderer.as_mut().expect("set above");

    let width = sim.spec.object.grasp.width_m;
    // Closed to 2 mm inside the part's width (the grasp is kinematic here; see the module doc).
    let grip_closed = (1.0 - (width - 0.002) / sim.idx.spec.max_opening_m).clamp(0.0, 1.0);
    let dt = sim.model.opt().timestep;
    let t1 = REACH_S;
    let t2 = t1 + APPROACH_S;
    let t3 = t2 + CLOSE_S;
    let t4 = t3 + MOTION_S;
    let n_frames = ((t4 + HOLD_S) * FPS).round() as usize + 1;
    let mut states = Vec::with_capacity(n_frames);
    let mut frames = Vec::with_capacity(n_frames);
    let mut hold: Option<Hold> = None;
    let mut object_q = 0.0;
    let mut contact_frame = n_frames;
    let mut step = 0usize;
    for k in 0..n_frames {
        let t_frame = k as f64 / FPS;
        // Step physics up to this frame's time.
        loop {
            let t = step as f64 * dt;
            if t >= t_frame - 1e-9 {
                break;
            }
            let (q_des, grip) = target_at(&plan, t, t1, t2, t3, t4, grip_closed);
            sim.command(&q_des, grip);
            sim.data.step();
            step += 1;
            if t + dt >= t3 && hold.is_none() {
                sim.data.forward();
                hold = Some(Hold::capture(&sim)?);
            }
            if let Some(h) = &hold {
                object_q = h.apply(&mut sim);
            }
        }
        sim.data.forward();
        if let Some(h) = &hold {
            object_q = h.apply(&mut sim);
            sim.data.forward();
        }
        let t = step as f64 * dt;
        let (q_des, grip_cmd) = target_at(&plan, t, t1, t2, t3, t4, grip_closed);
        let phase = if t < t1 {
            Phase::Reach
        } else if t < t2 {
            Phase::Approach
        } else if t < t3 {
            Phase::Close
        } else {
            Phase::Motion
        };
        if hold.is_some() && contact_frame == n_frames {
            contact_frame = k;
        }
        let pinch = sim.pinch();
        let quat = UnitQuaternion::from_rotation_matrix(&pinch.rot);
        let (r, p, y) = pinch.rot.euler_angles();
        states.push(FrameState {
            t_s: t,
            phase,
            joint_position_rad: sim.arm_q(),
            joint_velocity_rad_s: sim.arm_qvel(),
            joint_target_rad: q_des,
            gripper_position: sim.gripper_closed_fraction(),
            gripper_command: grip_cmd,
            ee_pos_m: pinch.pos.into(),
            ee_quat_wxyz: [quat.w, quat.i, quat.j, quat.k],
            ee_euler_xyz_rad: [r, p, y],
            object_q,
        });
        frames.push(renderer.render(&mut sim.data)?);
        if k == 0 || opts.labels_every_frame {
            labels.push(crate::raycast::label_image(&mut sim, &camera));
        }
    }
    Ok(Episode {
        spec: sim.spec,
        camera,
        states,
        frames,
        planned_contact_path_m: plan.planned_path,
        contact_frame,
        contact_visible,
        labels,
    })
}

fn target_at(plan: &Plan, t: f64, t1: f64, t2: f64, t3: f64, t4: f64, grip_closed: f64) -> (ArmQ, f64) {
    if t < t1 {
        (plan.q_start.lerp(&plan.q_pre, smoothstep(t / t1)), 0.0)
    } else if t < t2 {
        (along(&plan.approach, smoothstep((t - t1) / (t2 - t1))), 0.0)
    } else if t < t3 {
        let q = *plan.approach.last().expect("non-empty");
        (q, grip_closed * smoothstep((t - t2) / (t3 - t2)))
    } else {
        (along(&plan.motion, smoothstep((t - t3) / (t4 - t3))), grip_closed)
    }
}
