//! The Franka backend: an FR3 over the libfranka protocol (FCI v10) through `franka-rs`, tested against
//! franka-sim. Plans are joint-space moves to an end-effector target (IK of `raap-lift`'s FR3 chain); the
//! motion runs in franka-rs's 1 kHz joint-position loop with its rate limiter and low-pass filter, the daemon's
//! watch called every cycle. A stop brakes the commanded motion to rest over `brake_s`; the arm's own reflexes
//! end a motion as `reflex: <names>`, a lost connection as `link_lost`; `recover` clears either.

use super::gripper::{GripperCommand, GripperView};
use super::{Backend, BackendError, CameraView, Cycle, CycleWatch, ExecEnd, Measured};
use crate::plan::{GraspView, Plan, PlanRequest, Waypoint};
use franka::{
    ControllerMode, FrankaError, JointPositions, MoveStatus, RealtimeConfig, Robot, RobotState, motion_finished,
};
use nalgebra::{Isometry3, Matrix3, Matrix4, Rotation3, Translation3, UnitQuaternion, Vector3};
use raap_geometry::smoothstep;
use raap_lift::kinematics::{Chain, IkOptions, solve};
use rand::SeedableRng;
use std::collections::HashMap;

/// Longest hold of the final setpoint for the arm to arrive (s).
const SETTLE_S: f64 = 2.0;

const NAMES: [&str; 7] =
    ["fr3_joint1", "fr3_joint2", "fr3_joint3", "fr3_joint4", "fr3_joint5", "fr3_joint6", "fr3_joint7"];

/// A joint-space move: from `q0` to `q1` in `duration_s` (smoothstep in time).
#[derive(Debug, Clone)]
struct Move {
    q0: [f64; 7],
    q1: [f64; 7],
    duration_s: f64,
    ee_target_m: [f64; 3],
}

pub struct FrankaBackend {
    addr: String,
    robot: Option<Robot>,
    /// The Franka Hand on the arm's host (gripper port 1338), connected at its first command: an arm without
    /// a hand still moves, and the arm's own connection is never held up by it.
    hand: Option<franka::Gripper>,
    chain: Chain,
    plans: HashMap<String, Move>,
    /// Average joint speed of a planned move (rad/s); its smoothstep peaks at 1.5×.
    pub joint_speed_rad_s: f64,
    /// A stop brings the commanded motion to rest over this long (s).
    pub brake_s: f64,
    /// A move succeeded when the hand landed this close to its target (m).
    pub tolerance_m: f64,
}

fn iso(t: &[f64; 16]) -> Isometry3<f64> {
    // Column-major 4×4.
    let m = Matrix4::from_column_slice(t);
    let r = Rotation3::from_matrix(&Matrix3::from(m.fixed_view::<3, 3>(0, 0)));
    Isometry3::from_parts(Translation3::new(t[12], t[13], t[14]), UnitQuaternion::from_rotation_matrix(&r))
}

fn xyzw(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.i, q.j, q.k, q.w]
}

fn net(e: FrankaError) -> BackendError {
    match e {
        FrankaError::Network(m) => BackendError::LinkLost(m),
        FrankaError::Control(c)
            if c.move_status == Some(MoveStatus::ReflexAborted) || !c.last_motion_errors.names().is_empty() =>
        {
            BackendError::Reflex(c.last_motion_errors.names().iter().map(|s| s.to_string()).collect())
        }
        e => BackendError::Failed(e.to_string()),
    }
}

impl FrankaBackend {
    /// Connects to the arm (`host` or `host:port`).
    pub fn connect(addr: &str) -> Result<Self, BackendError> {
        let robot = Robot::new(addr, RealtimeConfig::Ignore).map_err(net)?;
        let mut b = FrankaBackend {
            addr: addr.into(),
            robot: Some(robot),
            hand: None,
            chain: Chain::fr3(),
            plans: HashMap::new(),
            joint_speed_rad_s: 0.3,
            brake_s: 0.3,
            tolerance_m: 0.005,
        };
        b.configure()?;
        Ok(b)
    }

    fn configure(&mut self) -> Result<(), BackendError> {
        let r = self.robot()?;
        let t = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0];
        let f = [20.0, 20.0, 20.0, 25.0, 25.0, 25.0];
        r.set_collision_behavior(t, t, t, t, f, f, f, f).map_err(net)?;
        r.set_joint_impedance([3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0]).map_err(net)
    }

    fn robot(&self) -> Result<&Robot, BackendError> {
        self.robot.as_ref().ok_or_else(|| BackendError::LinkLost(format!("not connected to {}", self.addr)))
    }

    fn read(&self) -> Result<RobotState, BackendError> {
        self.robot()?.read_once().map_err(net)
    }

    /// `base_from_ee` at `q`: the chain's flange and the arm's own flange-to-EE transform.
    fn ee_at(&self, q: &[f64], flange_from_ee: &Isometry3<f64>) -> Isometry3<f64> {
        self.chain.fk(q) * flange_from_ee
    }
}

/// The hand's speed (m/s) from the measured joint velocities: the chain's Jacobian at the flange, carried to
/// the end effector at `ee_m` (finite differences of the reported pose jitter with the sim's step timing).
fn ee_speed(chain: &Chain, q: &[f64; 7], dq: &[f64; 7], ee_m: &Vector3<f64>) -> f64 {
    let j = chain.jacobian(q);
    let twist = j * nalgebra::DVector::from_column_slice(dq);
    let v = Vector3::new(twist[0], twist[1], twist[2]);
    let w = Vector3::new(twist[3], twist[4], twist[5]);
    let flange = chain.fk(q).translation.vector;
    (v + w.cross(&(ee_m - flange))).norm()
}

fn lerp7(a: &[f64; 7], b: &[f64; 7], s: f64) -> [f64; 7] {
    std::array::from_fn(|i| a[i] + (b[i] - a[i]) * s)
}

impl Backend for FrankaBackend {
    fn kind(&self) -> &'static str {
        "franka"
    }

    fn robot(&self) -> &'static str {
        "fr3"
    }

    fn joint_names(&self) -> Vec<String> {
        NAMES.iter().map(|s| s.to_string()).collect()
    }

    fn measure(&mut self) -> Result<Measured, BackendError> {
        let s = self.read().inspect_err(|e| {
            if matches!(e, BackendError::LinkLost(_)) {
                self.robot = None;
            }
        })?;
        let ee = iso(&s.O_T_EE);
        Ok(Measured {
            q_rad: s.q.to_vec(),
            qd_rad_s: s.dq.to_vec(),
            ee_m: ee.translation.vector.into(),
            ee_xyzw: xyzw(&ee.rotation),
        })
    }

    fn gripper(&mut self, cmd: &GripperCommand) -> Result<GripperView, BackendError> {
        cmd.check().map_err(BackendError::Unplannable)?;
        if self.hand.is_none() {
            let host = self.addr.rsplit_once(':').map_or(self.addr.as_str(), |(h, _)| h);
            let g = franka::Gripper::new(host).map_err(|e| {
                BackendError::Unplannable(format!("no Franka Hand answered on {host} (gripper port 1338): {e}"))
            })?;
            self.hand = Some(g);
        }
        let hand = self.hand.as_ref().expect("connected above");
        let succeeded = match *cmd {
            GripperCommand::Homing => hand.homing(),
            GripperCommand::Move { width_m, speed_m_s } => hand.move_gripper(width_m, speed_m_s),
            GripperCommand::Grasp { width_m, force_n, speed_m_s, epsilon_inner_m, epsilon_outer_m } => {
                hand.grasp(width_m, speed_m_s, force_n, epsilon_inner_m, epsilon_outer_m)
            }
            GripperCommand::Stop => hand.stop(),
        };
        let succeeded = match succeeded {
            Ok(ok) => ok,
            // The hand's own "command failed" (e.g. a grasp that closed on nothing) is an answer, not a fault.
            Err(FrankaError::Command(m)) => {
                tracing::info!(command = ?cmd, reason = %m, "gripper command unsuccessful");
                false
            }
            Err(e) => return Err(net(e)),
        };
        let s = hand.read_once().map_err(net)?;
        Ok(GripperView { succeeded, width_m: s.width, max_width_m: s.max_width, is_grasped: s.is_grasped })
    }

    fn camera(&mut self) -> Result<CameraView, BackendError> {
        Err(BackendError::Unplannable("the franka backend has no camera: plan with an ee_move".into()))
    }

    fn plan(&mut self, id: &str, request_id: &str, req: &PlanRequest) -> Result<Plan, BackendError> {
        let PlanRequest::EeMove { ee_target_m, .. } = req else {
            return Err(BackendError::Unplannable(
                "the franka backend plans ee_move requests (an end-effector target in the base frame)".into(),
            ));
        };
        let s = self.read()?;
        let base_from_ee = iso(&s.O_T_EE);
        // The arm's end effector in the chain's flange frame, measured here: F_T_EE on an FR3 with its hand; on
        // franka-sim, whose O_T_EE is the joint-7 frame, 0.107 m back along z. Constant for a rigid tool.
        let flange_from_ee = self.chain.fk(&s.q).inverse() * base_from_ee;
        if flange_from_ee.translation.vector.norm() > 0.3 {
            return Err(BackendError::Failed(format!(
                "the arm's end effector is {:.3} m from raap's FR3 flange: not the same arm model",
                flange_from_ee.translation.vector.norm()
            )));
        }
        let target = Isometry3::from_parts(Translation3::from(Vector3::from(*ee_target_m)), base_from_ee.rotation);
        let flange = target * flange_from_ee.inverse();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let sol = solve(&self.chain, &s.q, &flange, &IkOptions { restarts: 0, ..Default::default() }, &mut rng)
            .ok_or_else(|| {
                BackendError::Unplannable(format!("no IK solution near the current pose for {ee_target_m:?}"))
            })?;
        let q1: [f64; 7] = std::array::from_fn(|i| sol.q[i]);
        let max_dq = s.q.iter().zip(&q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let duration_s = (max_dq / self.joint_speed_rad_s).max(1.0);
        let mut waypoints = Vec::new();
        let p0 = base_from_ee.translation.vector;
        let chord = (target.translation.vector - p0).norm();
        for k in 0..=10 {
            let x = k as f64 / 10.0;
            // Smoothstep's rate at the time it reaches x: 6τ(1−τ) with τ solved by bisection.
            let (mut lo, mut hi) = (0.0f64, 1.0f64);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if smoothstep(mid) < x { lo = mid } else { hi = mid }
            }
            let tau = 0.5 * (lo + hi);
            let rate = 6.0 * tau * (1.0 - tau) / duration_s;
            let q = lerp7(&s.q, &q1, x);
            waypoints.push(Waypoint {
                phase: "move".into(),
                t_s: tau * duration_s,
                q_rad: q.to_vec(),
                ee_m: self.ee_at(&q, &flange_from_ee).translation.vector.into(),
                joint_speed_rad_s: s.q.iter().zip(&q1).map(|(a, b)| (b - a).abs() * rate).collect(),
                ee_speed_m_s: chord * rate * 1.3,
            });
        }
        self.plans.insert(id.into(), Move { q0: s.q, q1, duration_s, ee_target_m: *ee_target_m });
        crate::plan::keep_recent(&mut self.plans);
        Ok(Plan {
            id: id.into(),
            request_id: request_id.into(),
            task: req.task().into(),
            request: req.clone(),
            contact_world_m: *ee_target_m,
            direction_world: (target.translation.vector - p0).try_normalize(1e-9).unwrap_or_else(Vector3::z).into(),
            grasp: GraspView { pinch_m: *ee_target_m, rotation_xyzw: xyzw(&base_from_ee.rotation), width_m: 0.0 },
            waypoints,
            predicted_motion_m: vec![p0.into(), *ee_target_m],
            duration_s,
            grasps_sampled: 0,
            dry_run: None,
        })
    }

    fn execute(&mut self, plan: &Plan, watch: &mut dyn CycleWatch) -> Result<ExecEnd, BackendError> {
        let mv = self
            .plans
            .get(&plan.id)
            .cloned()
            .ok_or_else(|| BackendError::Failed(format!("plan {} unknown", plan.id)))?;
        let s = self.read()?;
        let off = s.q.iter().zip(&mv.q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        if off > 0.02 {
            return Err(BackendError::Unplannable(format!(
                "plan {} starts {off:.3} rad from the arm: plan again",
                plan.id
            )));
        }
        // From where the arm is (within 0.02 rad of the plan's start): no step in the first command.
        let mut mv = mv;
        mv.q0 = s.q;
        let brake_s = self.brake_s;
        let (mut t, mut prev_cmd) = (0.0f64, mv.q0);
        let chain = &self.chain;
        // Braking after a stop: the commanded velocity at the stop, and the time braking began.
        let mut stop: Option<(String, [f64; 7], f64)> = None;
        let mut cmd = mv.q0;
        let robot = self.robot()?;
        let t_end = mv.duration_s;
        let r = robot.control_joint_positions(
            |state: &RobotState, period: franka::Duration| {
                let dt = period.as_secs_f64();
                t += dt;
                let ee = iso(&state.O_T_EE);
                let p = ee.translation.vector;
                let speed = ee_speed(chain, &state.q, &state.dq, &p);
                if let Some((_, v, t_stop)) = &stop {
                    // Decelerate linearly to rest, then end the motion where the arm is commanded.
                    let left = (1.0 - (t - t_stop) / brake_s).max(0.0);
                    cmd = std::array::from_fn(|i| cmd[i] + v[i] * left * dt);
                    let out = JointPositions::new(cmd);
                    return if left <= 0.0 { motion_finished(out) } else { out };
                }
                let s_t = smoothstep((t / t_end).min(1.0));
                cmd = lerp7(&mv.q0, &mv.q1, s_t);
                let f = &state.O_F_ext_hat_K;
                let c = Cycle {
                    t_s: t,
                    q_rad: &state.q,
                    qd_rad_s: &state.dq,
                    q_cmd_rad: &cmd,
                    ee_m: p.into(),
                    ee_xyzw: xyzw(&ee.rotation),
                    ee_speed_m_s: speed,
                    force_n: Vector3::new(f[0], f[1], f[2]).norm(),
                };
                if let Err(reason) = watch.on_cycle(&c) {
                    let v: [f64; 7] =
                        if dt > 0.0 { std::array::from_fn(|i| (cmd[i] - prev_cmd[i]) / dt) } else { [0.0; 7] };
                    cmd = prev_cmd;
                    stop = Some((reason, v, t));
                    return JointPositions::new(cmd);
                }
                prev_cmd = cmd;
                let out = JointPositions::new(cmd);
                // The setpoint is held until the arm has arrived (the idle robot holds wherever it is when a
                // motion ends), at most SETTLE_S.
                let arrived = state.q.iter().zip(&mv.q1).all(|(a, b)| (a - b).abs() < 0.001)
                    && state.dq.iter().all(|v| v.abs() < 0.01);
                if t >= t_end && (arrived || t >= t_end + SETTLE_S) { motion_finished(out) } else { out }
            },
            ControllerMode::JointImpedance,
            true,
            franka::DEFAULT_CUTOFF_FREQUENCY,
        );
        r.map_err(|e| {
            let e = net(e);
            if matches!(e, BackendError::LinkLost(_)) {
                self.robot = None;
            }
            e
        })?;
        if let Some((reason, _, _)) = stop {
            return Err(BackendError::Stopped(reason));
        }
        // Where it landed, once the joint impedance controller has settled (at most 2 s).
        let t_settle = std::time::Instant::now();
        let mut s = self.read()?;
        while s.dq.iter().any(|v| v.abs() > 0.002) && t_settle.elapsed().as_secs_f64() < 2.0 {
            s = self.read()?;
        }
        let err = (iso(&s.O_T_EE).translation.vector - Vector3::from(mv.ee_target_m)).norm();
        let q_err = s.q.iter().zip(&mv.q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        let q_d_err = s.q_d.iter().zip(&mv.q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        tracing::info!(
            err_m = err,
            q_err_rad = q_err,
            q_d_err_rad = q_d_err,
            settle_s = t_settle.elapsed().as_secs_f64(),
            "landed"
        );
        Ok(ExecEnd {
            success: err < self.tolerance_m,
            reason: if err < self.tolerance_m { "reached".into() } else { format!("off target by {err:.4} m") },
            object_motion: err,
            unit: "m".into(),
            motion_s: t,
        })
    }

    fn hold(&mut self, seconds: f64, watch: &mut dyn CycleWatch) -> Result<(), BackendError> {
        // With no motion running the arm holds on its own controller; read it so the log and state follow.
        let t0 = std::time::Instant::now();
        while t0.elapsed().as_secs_f64() < seconds {
            let s = self.read()?;
            let ee = iso(&s.O_T_EE);
            let c = Cycle {
                t_s: t0.elapsed().as_secs_f64(),
                q_rad: &s.q,
                qd_rad_s: &s.dq,
                q_cmd_rad: &s.q_d,
                ee_m: ee.translation.vector.into(),
                ee_xyzw: xyzw(&ee.rotation),
                ee_speed_m_s: 0.0,
                force_n: 0.0,
            };
            let _ = watch.on_cycle(&c);
        }
        Ok(())
    }

    fn fault(&mut self) -> Option<BackendError> {
        match self.read() {
            Ok(s) if s.robot_mode == franka::RobotMode::Reflex => {
                let names = if s.current_errors.names().is_empty() {
                    s.last_motion_errors.names()
                } else {
                    s.current_errors.names()
                };
                Some(BackendError::Reflex(names.iter().map(|n| n.to_string()).collect()))
            }
            Ok(_) => None,
            Err(e) => Some(e),
        }
    }

    fn recover(&mut self) -> Result<(), BackendError> {
        if self.robot.is_none() {
            self.robot = Some(Robot::new(&self.addr, RealtimeConfig::Ignore).map_err(net)?);
            self.configure()?;
        }
        self.robot()?.automatic_error_recovery().map_err(net)
    }
}
