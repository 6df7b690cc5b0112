//! Executing a grasp and a 3D direction in MuJoCo: plan (IK, collision queries), then approach, close,
//! move along the direction, hold, release — the arm under position control throughout.
//!
//! The grasp is physical (the scene is compiled with `robot_contacts`): the gripper's pads (2F-85 or Franka
//! Hand) touch the part, its own actuator closes them (commanded fully closed, so it squeezes at its force limit), and the part is held
//! only by the pads' friction. `grip::GripMonitor` reads MuJoCo's contacts each step:
//! - **grasped** when, after closing, both pads press on the target part;
//! - **held** while both keep pressing, the friction demand stays inside the cone and the part's point
//!   that was at the pinch stays with the hand (a free part also keeps its orientation in the hand); a pad off
//!   the part or contacts near the cone for longer than the slip window, or a drift or turn beyond the limits,
//!   means the grasp slipped.
//! - **motion** is admittance-like, as the real arm's Cartesian impedance control: each control period the hand
//!   is commanded `lead_m` ahead of the held point along the direction (rate-limited), so a blocked motion
//!   (a wrong direction, a drawer pushed shut) stalls instead of tearing the grasp; after a slip the hand goes
//!   on along the direction, and where the part ends up is physics. On a drawer or door the hand
//!   turns with the part (a compliant wrist), so the handle does not have to twist between the pads.

use mujoco_rs::prelude::*;
use nalgebra::{Rotation3, UnitQuaternion, Vector3};
use raap_geometry::smoothstep;
use raap_lift::grasp::Grasp;
use raap_sim::ik::{Ik, Pose};
use raap_sim::objects::Articulation;
use raap_sim::robot::ArmQ;
use raap_sim::{Renderer, RgbdFrame, Sim};

use crate::grip::{GripCriteria, GripLoad, GripMonitor, Pads, body_pose};
use serde::Serialize;

/// Timing, control and success settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecOptions {
    /// Shortest reach (s); longer reaches keep every joint under `max_joint_speed_rad_s` on average (the
    /// Menagerie servos saturate near 0.3–0.37 rad/s: force limit over damping).
    pub reach_s: f64,
    pub max_joint_speed_rad_s: f64,
    pub approach_s: f64,
    /// Longest wait for the servo to settle on the grasp pose before closing (s).
    pub settle_s: f64,
    pub close_s: f64,
    pub motion_max_s: f64,
    pub hold_s: f64,
    pub release_s: f64,
    /// Pre-grasp stand-off along the approach axis (m).
    pub pregrasp_m: f64,
    /// Progress of the held point along the direction after which the motion ends (m).
    pub budget_m: f64,
    /// How far ahead of the held point the hand is commanded (m); it grows by `lead_step_m` per control period
    /// while the part moves slower than 1 cm/s, up to `lead_max_m` (more push for a heavy or stiff part, as an
    /// impedance controller's integral term), and shrinks back when it moves.
    pub lead_m: f64,
    pub lead_step_m: f64,
    pub lead_max_m: f64,
    pub max_speed_m_s: f64,
    /// When a grasp counts as held or slipped (contact forces).
    pub grip: GripCriteria,
    /// Allowed penetration of robot and scene geoms along the planned path (m): the sampler sees one view.
    pub collision_margin_m: f64,
    /// Frames recorded per second (0 = none).
    pub fps: f64,
    /// Success thresholds: drawer opened (m), door opened (rad), object lifted (m).
    pub drawer_m: f64,
    pub door_rad: f64,
    pub lift_m: f64,
}

impl Default for ExecOptions {
    fn default() -> Self {
        ExecOptions {
            reach_s: 1.2,
            max_joint_speed_rad_s: 0.25,
            approach_s: 0.6,
            settle_s: 1.0,
            close_s: 0.5,
            motion_max_s: 6.0,
            hold_s: 0.3,
            release_s: 0.5,
            pregrasp_m: 0.10,
            budget_m: 0.25,
            lead_m: 0.012,
            lead_step_m: 0.0005,
            lead_max_m: 0.04,
            max_speed_m_s: 0.15,
            grip: GripCriteria::default(),
            collision_margin_m: 0.005,
            fps: 15.0,
            drawer_m: 0.10,
            door_rad: 30f64.to_radians(),
            lift_m: 0.10,
        }
    }
}

/// How a trial ended.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Outcome {
    pub success: bool,
    /// `success`, `no_grasp_plan`, `grasp_missed`, `slipped`, `not_far_enough`.
    pub reason: String,
    /// The part's motion: m for a drawer or a lift, rad for a door.
    pub object_motion: f64,
    pub threshold: f64,
    pub unit: &'static str,
    pub grasped: bool,
    /// Distance of the pinch point from the planned grasp when the fingers closed (m): servo tracking.
    pub pinch_error_m: f64,
    pub held_at_end: bool,
    /// Progress of the held point along the commanded direction (m); after a slip, of the hand.
    pub progress_m: f64,
    pub motion_s: f64,
    pub ik_failures: usize,
    /// The pads' contacts with the part when the fingers had closed.
    pub grip_at_close: GripLoad,
    /// While the part was held: deepest pad penetration (m), largest friction-cone use, largest drift of the
    /// held point in the hand (m), of a free part's turn in the hand (rad), time near the cone (s); and a free
    /// part's largest kinetic energy (J) over the hold phase.
    pub max_penetration_m: f64,
    pub max_cone_use: f64,
    pub max_drift_m: f64,
    pub max_twist_rad: f64,
    pub sliding_s: f64,
    pub hold_max_kinetic_j: f64,
}

impl Outcome {
    /// A trial that ended before execution (no affordance, no grasp, no plan).
    pub fn not_run(reason: &str, threshold: f64, unit: &'static str) -> Self {
        Outcome {
            success: false,
            reason: reason.into(),
            object_motion: 0.0,
            threshold,
            unit,
            grasped: false,
            pinch_error_m: f64::NAN,
            held_at_end: false,
            progress_m: 0.0,
            motion_s: 0.0,
            ik_failures: 0,
            grip_at_close: GripLoad::default(),
            max_penetration_m: 0.0,
            max_cone_use: 0.0,
            max_drift_m: 0.0,
            max_twist_rad: 0.0,
            sliding_s: 0.0,
            hold_max_kinetic_j: 0.0,
        }
    }
}

/// A collision-checked joint plan to a grasp.
#[derive(Debug, Clone)]
pub struct GraspPlan {
    pub grasp: Grasp,
    pub rot: Rotation3<f64>,
    pub q_start: ArmQ,
    pub q_pre: ArmQ,
    pub approach: Vec<ArmQ>,
}

/// The geoms the path check compares: the robot's colliding geoms, and the table's and the object's.
struct CollisionSets {
    robot: Vec<usize>,
    scene: Vec<usize>,
}

fn collision_sets(sim: &Sim) -> CollisionSets {
    let m = &sim.model;
    let root = m.name_to_id(MjtObjBase::mjOBJ_BODY, sim.idx.spec.base_body).map(|b| m.body_rootid()[b]);
    let prefix = &sim.spec.object.geom_prefix;
    let mut sets = CollisionSets { robot: Vec::new(), scene: Vec::new() };
    for g in 0..m.ffi().ngeom as usize {
        let body = m.geom_bodyid()[g] as usize;
        let name = m.id_to_name(MjtObjBase::mjOBJ_GEOM, g).unwrap_or("");
        let colliding = m.geom_contype()[g] != 0 || m.geom_conaffinity()[g] != 0;
        if root.is_some_and(|r| body != 0 && m.body_rootid()[body] == r) {
            if colliding {
                sets.robot.push(g);
            }
        } else if name.starts_with(prefix.as_str()) || name == "table" {
            sets.scene.push(g);
        }
    }
    sets
}

/// Signed distances (m, capped at 5 cm) between every robot and scene geom at arm configuration `q`, gripper open.
fn distances(check: &mut MjData<std::sync::Arc<MjModel>>, sim: &Sim, sets: &CollisionSets, q: &[f64]) -> Vec<f64> {
    for (i, &qi) in q.iter().enumerate() {
        check.qpos_mut()[sim.idx.qpos[i]] = qi;
    }
    check.kinematics();
    let mut out = Vec::with_capacity(sets.robot.len() * sets.scene.len());
    for &r in &sets.robot {
        for &s in &sets.scene {
            out.push(check.geom_distance(r, s, 0.05, None));
        }
    }
    out
}

/// Plans reaches from one start configuration to many candidate grasps; the IK solver, the collision sets
/// and the start's distances are made once.
pub struct Planner {
    ik: Ik,
    sets: CollisionSets,
    check: MjData<std::sync::Arc<MjModel>>,
    q_start: ArmQ,
    /// Robot–scene distances at the start: pairs already touching (the base on the table) are not the path's doing.
    baseline: Vec<f64>,
}

impl Planner {
    pub fn new(sim: &Sim, q_start: ArmQ) -> crate::error::Result<Self> {
        let ik = Ik::new(sim.model.clone(), sim.idx.spec)?;
        let sets = collision_sets(sim);
        let mut check = MjData::new(sim.model.clone());
        check.qpos_mut().copy_from_slice(sim.data.qpos());
        let baseline = distances(&mut check, sim, &sets, &q_start);
        Ok(Planner { ik, sets, check, q_start, baseline })
    }

    /// The reach and approach to `grasp`: IK for both finger orientations (the gripper is symmetric), joint
    /// paths sampled and checked against the table and the object; the cheaper plan wins.
    pub fn plan(&mut self, sim: &Sim, grasp: &Grasp, o: &ExecOptions) -> Option<GraspPlan> {
        let q_start = self.q_start;
        let a = Vector3::from(grasp.approach);
        let pinch = Vector3::from(grasp.pinch_m);
        let mut best: Option<(f64, GraspPlan)> = None;
        for sign in [1.0, -1.0] {
            let mut g = *grasp;
            g.closing = (Vector3::from(grasp.closing) * sign).into();
            let rot = g.rotation();
            let Ok(q_pre) = self.ik.solve(&q_start, &Pose { pos: pinch - a * o.pregrasp_m, rot }, "pre-grasp") else {
                continue;
            };
            let mut path = vec![q_pre];
            let mut ok = true;
            for k in 1..=5 {
                let p = Pose { pos: pinch - a * (o.pregrasp_m * (1.0 - k as f64 / 5.0)), rot };
                match self.ik.solve(path.last().expect("non-empty"), &p, "approach") {
                    Ok(q) => path.push(q),
                    Err(_) => {
                        ok = false;
                        break;
                    }
                }
            }
            if !ok {
                continue;
            }
            let reach: Vec<ArmQ> = (0..=10).map(|k| q_start.lerp(&q_pre, k as f64 / 10.0)).collect();
            let clear = reach.iter().chain(path.iter()).all(|q| {
                distances(&mut self.check, sim, &self.sets, q)
                    .iter()
                    .zip(&self.baseline)
                    .all(|(d, d0)| *d0 < -o.collision_margin_m || *d >= -o.collision_margin_m)
            });
            if !clear {
                continue;
            }
            let cost: f64 = q_start.iter().zip(&q_pre).map(|(x, y)| (x - y).abs()).sum();
            if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                best = Some((cost, GraspPlan { grasp: g, rot, q_start, q_pre, approach: path }));
            }
        }
        best.map(|(_, p)| p)
    }
}

/// The success threshold of the scene's task and its unit: drawer opening (m), door angle (rad), lift (m).
pub fn success_threshold(art: &Articulation, o: &ExecOptions) -> (f64, &'static str) {
    match art {
        Articulation::Slide { .. } => (o.drawer_m, "m"),
        Articulation::Hinge { .. } => (o.door_rad, "rad"),
        Articulation::Free { .. } => (o.lift_m, "m"),
    }
}

/// The part's joint: its qpos address and how its motion is measured.
fn object_motion(sim: &Sim, z0: f64) -> f64 {
    let m = &sim.model;
    let (name, free) = match &sim.spec.object.articulation {
        Articulation::Slide { joint, .. } | Articulation::Hinge { joint, .. } => (joint, false),
        Articulation::Free { joint, .. } => (joint, true),
    };
    let Some(j) = m.name_to_id(MjtObjBase::mjOBJ_JOINT, name) else { return 0.0 };
    let adr = m.jnt_qposadr()[j] as usize;
    if free { sim.data.qpos()[adr + 2] - z0 } else { sim.data.qpos()[adr] }
}

/// Sees every physics step of an execution (after the step, positions current); an error ends the execution
/// there — how a supervisor (the daemon's envelope, lease and stop button) interrupts a motion.
pub trait StepMonitor {
    /// `t_s`: time since the execution began; `q_cmd_rad`: the arm's position command of this step.
    /// `gripper_close`: the gripper's closing command (0 open … 1 fully closed).
    fn on_step(&mut self, sim: &mut Sim, t_s: f64, q_cmd_rad: &[f64], gripper_close: f64) -> crate::error::Result<()>;

    /// A trial's affordance in 3D and its chosen grasp, just before the execution starts.
    fn on_plan(&mut self, _sim: &Sim, _report: &crate::trial::TrialReport) {}
}

/// Records frames at a fixed rate.
pub struct Recorder<'a> {
    pub renderer: Option<&'a mut Renderer>,
    pub frames: Vec<RgbdFrame>,
    next_t: f64,
    pub monitor: Option<&'a mut dyn StepMonitor>,
}

impl<'a> Recorder<'a> {
    pub fn new(renderer: Option<&'a mut Renderer>) -> Self {
        Recorder { renderer, frames: Vec::new(), next_t: 0.0, monitor: None }
    }

    fn due(&self, t: f64, fps: f64) -> bool {
        self.renderer.is_some() && fps > 0.0 && t + 1e-9 >= self.next_t
    }

    fn tick(&mut self, sim: &mut Sim, t: f64, fps: f64) -> crate::error::Result<()> {
        if !self.due(t, fps) {
            return Ok(());
        }
        let Some(r) = self.renderer.as_deref_mut() else { return Ok(()) };
        self.frames.push(r.render(&mut sim.data)?);
        self.next_t += 1.0 / fps;
        Ok(())
    }
}

/// One physics step under position control, recording a frame when one is due. What the step leaves in
/// `data` (positions, contacts, contact forces) is the state at the step's start, 2 ms old, which is what the
/// grasp monitor reads; a frame gets a `forward` first (it does not change what the next step computes: the
/// solver's warm start is saved by the integrator, not by `forward`), so a trial is the same with or without
/// frames.
fn advance(
    sim: &mut Sim,
    q: &[f64],
    grip: f64,
    t: &mut f64,
    dt: f64,
    rec: &mut Recorder,
    fps: f64,
) -> crate::error::Result<()> {
    sim.command(q, grip);
    sim.data.step();
    *t += dt;
    if rec.due(*t, fps) || rec.monitor.is_some() {
        sim.data.forward();
    }
    if let Some(m) = rec.monitor.as_deref_mut() {
        m.on_step(sim, *t, q, grip)?;
    }
    rec.tick(sim, *t, fps)
}

/// Kinetic energy (J) of a free body from its free joint's velocity (linear at the body origin in world,
/// angular in the body frame).
fn free_kinetic_j(sim: &Sim, body: usize, dof: usize) -> f64 {
    let m = &sim.model;
    let v = sim.data.qvel();
    let w = Vector3::new(v[dof + 3], v[dof + 4], v[dof + 5]);
    let (p, r) = body_pose(&sim.data, body);
    let com = Vector3::from(sim.data.xipos()[body]);
    let v_com = Vector3::new(v[dof], v[dof + 1], v[dof + 2]) + (r * w).cross(&(com - p));
    // Angular part about the centre of mass, in the principal (inertial) frame.
    let iq = m.body_iquat()[body];
    let w_i = UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(iq[0], iq[1], iq[2], iq[3])).inverse() * w;
    let inertia = Vector3::from(m.body_inertia()[body]);
    0.5 * m.body_mass()[body] * v_com.norm_squared() + 0.5 * w_i.component_mul(&w_i).dot(&inertia)
}

/// The gripper's command when closing: fully closed, so its servo presses at its force limit.
pub const GRIP_CLOSED: f64 = 1.0;

/// Runs a planned grasp and the motion along `direction` (unit, world), from the arm at `plan.q_start`.
pub fn execute(
    sim: &mut Sim,
    plan: &GraspPlan,
    direction: Vector3<f64>,
    o: &ExecOptions,
    rec: &mut Recorder,
) -> crate::error::Result<Outcome> {
    let dt = sim.model.opt().timestep;
    let d = direction.normalize();
    let part_name = sim.spec.object.moving_body.clone();
    let part = sim
        .model
        .name_to_id(MjtObjBase::mjOBJ_BODY, &part_name)
        .ok_or_else(|| raap_sim::SimError::MissingName { kind: "body", name: part_name.clone() })?;
    let pad_names = sim.idx.spec.pads;
    let pads = Pads::find(&sim.model, pad_names)
        .ok_or_else(|| raap_sim::SimError::MissingName { kind: "body", name: pad_names.join("/") })?;
    let free = matches!(sim.spec.object.articulation, Articulation::Free { .. });
    let free_dof = free_joint_dof(sim);
    let (threshold, unit) = success_threshold(&sim.spec.object.articulation, o);
    let z0 = if free { object_motion(sim, 0.0) } else { 0.0 };
    let mut t = 0.0;
    let step = |sim: &mut Sim, q: &[f64], grip: f64, t: &mut f64, rec: &mut Recorder| -> crate::error::Result<()> {
        advance(sim, q, grip, t, dt, rec, o.fps)
    };
    rec.tick(sim, 0.0, o.fps)?;
    // Reach, approach, close.
    let max_dq = plan.q_start.iter().zip(&plan.q_pre).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    let reach_s = o.reach_s.max(max_dq / o.max_joint_speed_rad_s);
    let n = (reach_s / dt).round() as usize;
    for k in 0..n {
        step(sim, &plan.q_start.lerp(&plan.q_pre, smoothstep(k as f64 / n as f64)), 0.0, &mut t, rec)?;
    }
    let n = (o.approach_s / dt).round() as usize;
    let m = plan.approach.len() - 1;
    for k in 0..n {
        let x = smoothstep(k as f64 / n as f64) * m as f64;
        let i = (x.floor() as usize).min(m - 1);
        step(sim, &plan.approach[i].lerp(&plan.approach[i + 1], x - i as f64), 0.0, &mut t, rec)?;
    }
    let q_grasp = *plan.approach.last().expect("non-empty");
    // Let the servo catch up with the grasp pose before the fingers close.
    let want = Vector3::from(plan.grasp.pinch_m);
    let t_settle = t;
    while t - t_settle < o.settle_s {
        if (sim.pinch().pos - want).norm() < 0.002 {
            break;
        }
        step(sim, &q_grasp, 0.0, &mut t, rec)?;
    }
    let n = (o.close_s / dt).round() as usize;
    for k in 0..n {
        step(sim, &q_grasp, GRIP_CLOSED * smoothstep(k as f64 / n as f64 * 1.5), &mut t, rec)?;
    }
    sim.data.forward();
    let pinch_error_m = (sim.pinch().pos - Vector3::from(plan.grasp.pinch_m)).norm();
    let mut monitor = GripMonitor::start(sim, pads, part, o.grip, free);
    let grip_at_close = monitor.last;
    let grasped = grip_at_close.pinched(o.grip.min_pad_n);
    monitor.settle(sim);
    tracing::debug!(?grip_at_close, grasped, "fingers closed");
    // Motion along the direction.
    let mut ik = Ik::new(sim.model.clone(), sim.idx.spec)?;
    let start = monitor.held_point(sim);
    let mut target = sim.pinch().pos;
    let mut q_cmd = q_grasp;
    let mut ik_failures = 0usize;
    let control_every = ((0.01 / dt).round() as usize).max(1);
    let t_motion0 = t;
    let mut progress = 0.0;
    let mut last_progress = (t, 0.0);
    let (mut lead, mut last_control_progress) = (o.lead_m, 0.0);
    let mut k = 0usize;
    while grasped && t - t_motion0 < o.motion_max_s {
        // Once slipped, the hand carries on as the robot would (it only feels the lighter load): what the part
        // does then is physics; success is judged on where it ends up and whether it is still held.
        let held = if monitor.slipped { sim.pinch().pos } else { monitor.held_point(sim) };
        progress = (held - start).dot(&d);
        if progress >= o.budget_m {
            break;
        }
        if t - last_progress.0 >= 1.5 {
            if progress - last_progress.1 < 0.002 {
                break; // stalled: blocked by a joint limit, or out of reach
            }
            last_progress = (t, progress);
        }
        if k.is_multiple_of(control_every) {
            let slow = progress - last_control_progress < 0.01 * dt * control_every as f64;
            lead = if slow { (lead + o.lead_step_m).min(o.lead_max_m) } else { (lead - o.lead_step_m).max(o.lead_m) };
            last_control_progress = progress;
            let want = held + d * lead;
            let delta = want - target;
            let max_step = o.max_speed_m_s * dt * control_every as f64;
            target += if delta.norm() > max_step { delta * (max_step / delta.norm()) } else { delta };
            // A drawer's or door's handle turns the hand with it; a free part is carried at the grasp's pose.
            let rot = if free { plan.rot } else { monitor.part_turn(sim).to_rotation_matrix() * plan.rot };
            match ik.solve(&q_cmd, &Pose { pos: target, rot }, "motion") {
                Ok(q) => q_cmd = q,
                Err(_) => ik_failures += 1,
            }
        }
        k += 1;
        step(sim, &q_cmd, GRIP_CLOSED, &mut t, rec)?;
        monitor.update(sim, dt);
    }
    let motion_s = t - t_motion0;
    let q_now = sim.arm_q();
    tracing::debug!(?q_cmd, ?q_now, lead, progress, "motion ended");
    let n = (o.hold_s / dt).round() as usize;
    let mut hold_max_kinetic_j: f64 = 0.0;
    for _ in 0..n {
        step(sim, &q_cmd, GRIP_CLOSED, &mut t, rec)?;
        if grasped {
            monitor.update(sim, dt);
        }
        if let Some(dof) = free_dof {
            hold_max_kinetic_j = hold_max_kinetic_j.max(free_kinetic_j(sim, part, dof));
        }
    }
    sim.data.forward();
    let motion = object_motion(sim, z0);
    let held_at_end = grasped && monitor.held();
    // Release and back off along the approach axis.
    let a = plan.rot * Vector3::z();
    let back = Pose { pos: sim.pinch().pos - a * 0.06, rot: plan.rot };
    let q_back = ik.solve(&q_cmd, &back, "retreat").unwrap_or(q_cmd);
    let n = (o.release_s / dt).round() as usize;
    for k in 0..n {
        let s = smoothstep(k as f64 / n as f64 * 2.0 - 0.5);
        step(sim, &q_cmd.lerp(&q_back, s), 0.0, &mut t, rec)?;
    }
    let lifted_ok = !free || held_at_end;
    let success = grasped && motion >= threshold && lifted_ok;
    let reason = if success {
        "success"
    } else if !grasped {
        "grasp_missed"
    } else if monitor.slipped {
        "slipped"
    } else {
        "not_far_enough"
    };
    Ok(Outcome {
        success,
        reason: reason.into(),
        object_motion: motion,
        threshold,
        unit,
        grasped,
        pinch_error_m,
        held_at_end,
        progress_m: progress,
        motion_s,
        ik_failures,
        grip_at_close,
        max_penetration_m: monitor.max_penetration_m,
        max_cone_use: monitor.max_cone_use,
        max_drift_m: monitor.max_drift_m,
        max_twist_rad: monitor.max_twist_rad,
        sliding_s: monitor.sliding_s,
        hold_max_kinetic_j,
    })
}

/// The first dof of the moving part's free joint, if it is a free object.
fn free_joint_dof(sim: &Sim) -> Option<usize> {
    let Articulation::Free { joint, .. } = &sim.spec.object.articulation else { return None };
    let j = sim.model.name_to_id(MjtObjBase::mjOBJ_JOINT, joint)?;
    Some(sim.model.jnt_dofadr()[j] as usize)
}
