//! The MuJoCo backend: raap's benchmark scene (UR5e + 2F-85 and one procedural object) run by `raap-executor`,
//! paced to wall-clock time so that a motion takes as long as it would on the arm.

use super::{Backend, BackendError, CameraView, Cycle, CycleWatch, ExecEnd, Measured};
use crate::plan::{GraspView, Plan, PlanRequest, Waypoint};
use nalgebra::{UnitQuaternion, Vector3};
use raap_executor::execute::{ExecOptions, GraspPlan, Planner, StepMonitor, execute};
use raap_executor::trial::{TrialScene, setup};
use raap_executor::{ExecError, Recorder};
use raap_geometry::smoothstep;
use raap_lift::cloud::{DepthView, ObjectCloud, dominant_normal};
use raap_lift::grasp::{GripperSpec, sample_grasps};
use raap_lift::lift::{LiftOptions, lift};
use raap_sim::ik::{Ik, Pose};
use raap_sim::robot::ArmQ;
use raap_sim::{Renderer, RobotFiles, Sim, Task};
use std::collections::HashMap;
use std::time::Instant;

/// Default motion along the direction (m): past the benchmark's 0.10 m success threshold, short of the UR5e's
/// wrist singularity when a drawer comes towards the base (the dry run flags the joint speeds there).
pub const DEFAULT_MOTION_M: f64 = 0.15;
/// Fastest joint speed a planned retreat commands (rad/s).
const RETREAT_PEAK_RAD_S: f64 = 1.0;

pub struct MujocoBackend {
    scene: TrialScene,
    renderer: Option<Renderer>,
    opts: ExecOptions,
    /// Sim seconds per wall second (1 = real time; larger runs faster).
    pub speed: f64,
    plans: HashMap<String, (GraspPlan, Vector3<f64>, ExecOptions)>,
    /// Whether the scene moved since the camera frame was rendered.
    stale_frame: bool,
}

fn xyzw(r: &nalgebra::Rotation3<f64>) -> [f64; 4] {
    let q = UnitQuaternion::from_rotation_matrix(r);
    [q.i, q.j, q.k, q.w]
}

fn fail(e: impl std::fmt::Display) -> BackendError {
    BackendError::Failed(e.to_string())
}

/// Time τ ∈ [0, 1] at which smoothstep reaches `x`, and the rate dx/dτ there.
fn smoothstep_rate_at(x: f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if smoothstep(mid) < x { lo = mid } else { hi = mid }
    }
    let t = 0.5 * (lo + hi);
    6.0 * t * (1.0 - t)
}

impl MujocoBackend {
    /// The scene of (task, seed), the arm in its observation pose, the camera frame rendered.
    pub fn new(task: Task, seed: u64, speed: f64) -> Result<Self, BackendError> {
        let robot = RobotFiles::locate().map_err(fail)?;
        let mut renderer = None;
        let scene = setup(task, seed, &robot, &mut renderer).map_err(fail)?;
        Ok(MujocoBackend {
            scene,
            renderer,
            // The benchmark's 0.5 s release commands a retreat faster than the envelope's joint-speed cap
            // near the wrist singularity; the daemon backs off at half that speed.
            opts: ExecOptions { release_s: 1.0, ..ExecOptions::default() },
            speed,
            plans: HashMap::new(),
            stale_frame: false,
        })
    }

    pub fn sim(&self) -> &Sim {
        &self.scene.sim
    }

    /// Re-renders the frame and the object mask when the scene moved since the last one.
    fn refresh_frame(&mut self) -> Result<(), BackendError> {
        if !self.stale_frame {
            return Ok(());
        }
        let sim = &mut self.scene.sim;
        sim.data.forward();
        let r = self.renderer.as_mut().ok_or_else(|| fail("no renderer"))?;
        self.scene.frame = r.render(&mut sim.data).map_err(fail)?;
        self.scene.camera = sim.camera();
        let labels = raap_sim::raycast::label_image(sim, &self.scene.camera);
        self.scene.mask = image::GrayImage::from_fn(labels.width(), labels.height(), |x, y| {
            image::Luma([if labels.get_pixel(x, y)[0] == raap_sim::raycast::LABEL_OBJECT { 255 } else { 0 }])
        });
        self.stale_frame = false;
        Ok(())
    }

    /// Waypoints of a grasp plan and the predicted motion, timed as `execute` will run them.
    /// Sets `o.release_s` for the retreat it plans.
    fn waypoints(
        &self,
        ik: &mut Ik,
        gp: &GraspPlan,
        d: Vector3<f64>,
        o: &mut ExecOptions,
    ) -> (Vec<Waypoint>, Vec<[f64; 3]>, f64) {
        let mut out = Vec::new();
        let mut push = |ik: &mut Ik, phase: &str, t: f64, q: ArmQ, qd: Vec<f64>, v: f64| {
            let ee = ik.fk(&q).pos;
            out.push(Waypoint {
                phase: phase.into(),
                t_s: t,
                q_rad: q.to_vec(),
                ee_m: ee.into(),
                joint_speed_rad_s: qd,
                ee_speed_m_s: v,
            });
        };
        // Reach: one smoothstep from start to pre-grasp (execute's timing: no joint above its average cap).
        let dq: Vec<f64> = gp.q_start.iter().zip(&gp.q_pre).map(|(a, b)| b - a).collect();
        let max_dq = dq.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let reach_s = o.reach_s.max(max_dq / o.max_joint_speed_rad_s);
        let (p0, p1) = (ik.fk(&gp.q_start).pos, ik.fk(&gp.q_pre).pos);
        for k in 0..=10 {
            let x = k as f64 / 10.0;
            let rate = smoothstep_rate_at(x) / reach_s;
            let q = gp.q_start.lerp(&gp.q_pre, x);
            // The hand's speed, bounded by the chord's (joint interpolation bends the path; the sampled
            // neighbours bound the local arc).
            let chord = (p1 - p0).norm();
            push(ik, "reach", reach_s * x, q, dq.iter().map(|v| v.abs() * rate).collect(), chord * rate * 1.3);
        }
        // Approach: the polyline through the IK samples, one smoothstep over it.
        let m = gp.approach.len() - 1;
        for (i, q) in gp.approach.iter().enumerate().skip(1) {
            let x = i as f64 / m as f64;
            // One smoothstep over the whole polyline: its peak rate bounds every segment.
            let rate = 1.5 * m as f64 / o.approach_s;
            let prev = gp.approach[i - 1];
            let seg = (ik.fk(q).pos - ik.fk(&prev).pos).norm();
            let qd = q.iter().zip(&prev).map(|(a, b)| (a - b).abs() * rate).collect();
            push(ik, "approach", reach_s + o.approach_s * x, *q, qd, seg * rate);
        }
        // Motion: the hand along the direction at the speed cap for the budget's length.
        let t0 = reach_s + o.approach_s + o.close_s;
        let mut q = *gp.approach.last().expect("non-empty");
        let start = Vector3::from(gp.grasp.pinch_m);
        let steps = 10;
        let ds = o.budget_m / steps as f64;
        let mut predicted = vec![<[f64; 3]>::from(start)];
        for k in 1..=steps {
            let p = start + d * (ds * k as f64);
            predicted.push(p.into());
            let Ok(q1) = ik.solve(&q, &Pose { pos: p, rot: gp.rot }, "predicted motion") else { break };
            let dt = ds / o.max_speed_m_s;
            let qd = q1.iter().zip(&q).map(|(a, b)| (a - b).abs() / dt).collect();
            push(ik, "motion", t0 + dt * k as f64, q1, qd, o.max_speed_m_s);
            q = q1;
        }
        // Retreat: 6 cm back along the approach axis, in the middle half of the release time (execute's
        // smoothstep over 2k/n − 0.5), so its peak rate is 1.5 / (release_s / 2).
        let t1 = t0 + o.budget_m / o.max_speed_m_s + o.hold_s;
        let end = Vector3::from(*predicted.last().expect("non-empty"));
        let a = gp.rot * Vector3::z();
        if let Ok(q_back) = ik.solve(&q, &Pose { pos: end - a * 0.06, rot: gp.rot }, "predicted retreat") {
            // Near the wrist singularity 6 cm can take a large joint turn: the release is slowed so that no
            // joint is commanded faster than RETREAT_PEAK_RAD_S.
            let max_dq = q_back.iter().zip(&q).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
            o.release_s = o.release_s.max(3.0 * max_dq / RETREAT_PEAK_RAD_S);
            let rate = 1.5 / (o.release_s / 2.0);
            let qd = q_back.iter().zip(&q).map(|(a, b)| (a - b).abs() * rate).collect();
            push(ik, "retreat", t1 + o.release_s * 0.75, q_back, qd, 0.06 * rate);
        }
        let duration = t1 + o.release_s;
        (out, predicted, duration)
    }
}

/// Adapts the daemon's cycle watch to `raap-executor`'s step monitor, and paces the simulation.
struct Pace<'a> {
    watch: &'a mut dyn CycleWatch,
    t0: Instant,
    t_offset: f64,
    speed: f64,
    hand: usize,
    prev_ee: Option<Vector3<f64>>,
    dt: f64,
    steps: u64,
}

/// What a wrist force/torque sensor reads (N, world frame): the net contact force on the hand and every body
/// under it from everything else. A pinch on a held part cancels out; the part's resistance (a drawer's slide, a
/// collision) does not.
fn wrist_force(sim: &Sim, hand: usize) -> Vector3<f64> {
    let bodies = sim.model.geom_bodyid();
    let parents = sim.model.body_parentid();
    let in_hand = |mut b: usize| loop {
        if b == hand {
            return true;
        }
        if b == 0 {
            return false;
        }
        b = parents[b] as usize;
    };
    let mut total = Vector3::zeros();
    for (i, c) in sim.data.contact().iter().enumerate() {
        let (h1, h2) = (in_hand(bodies[c.geom1 as usize] as usize), in_hand(bodies[c.geom2 as usize] as usize));
        if h1 == h2 {
            continue;
        }
        let f = sim.data.contact_force(i);
        // The contact frame's rows are the normal (from geom1 to geom2) and two tangents; the force is what
        // geom1 exerts on geom2.
        let fr = &c.frame;
        let world = Vector3::new(
            fr[0] * f[0] + fr[3] * f[1] + fr[6] * f[2],
            fr[1] * f[0] + fr[4] * f[1] + fr[7] * f[2],
            fr[2] * f[0] + fr[5] * f[1] + fr[8] * f[2],
        );
        total += if h2 { world } else { -world };
    }
    total
}

impl StepMonitor for Pace<'_> {
    fn on_step(&mut self, sim: &mut Sim, t_s: f64, q_cmd: &[f64], _grip: f64) -> raap_executor::Result<()> {
        let pinch = sim.pinch();
        let q = sim.arm_q();
        let qd = sim.arm_qvel();
        let speed = self.prev_ee.map_or(0.0, |p| (pinch.pos - p).norm() / self.dt);
        self.prev_ee = Some(pinch.pos);
        let f = wrist_force(sim, self.hand);
        let c = Cycle {
            t_s: t_s + self.t_offset,
            q_rad: &q,
            qd_rad_s: &qd,
            q_cmd_rad: q_cmd,
            ee_m: pinch.pos.into(),
            ee_xyzw: xyzw(&pinch.rot),
            ee_speed_m_s: speed,
            force_n: f.norm(),
        };
        self.watch.on_cycle(&c).map_err(ExecError::Stopped)?;
        // Pace: sleep while the simulation is ahead of the wall clock (checked every 5 steps, 10 ms).
        self.steps += 1;
        if self.speed > 0.0 && self.steps.is_multiple_of(5) {
            let ahead = t_s / self.speed - self.t0.elapsed().as_secs_f64();
            if ahead > 0.0 {
                std::thread::sleep(std::time::Duration::from_secs_f64(ahead));
            }
        }
        Ok(())
    }
}

impl Backend for MujocoBackend {
    fn kind(&self) -> &'static str {
        "mujoco"
    }

    fn robot(&self) -> &'static str {
        self.scene.sim.idx.spec.id
    }

    fn joint_names(&self) -> Vec<String> {
        self.scene.sim.idx.spec.joints.iter().map(|s| s.to_string()).collect()
    }

    fn measure(&mut self) -> Result<Measured, BackendError> {
        let sim = &mut self.scene.sim;
        sim.data.forward();
        let p = sim.pinch();
        Ok(Measured {
            q_rad: sim.arm_q().to_vec(),
            qd_rad_s: (0..6).map(|i| sim.data.qvel()[sim.idx.dof[i]]).collect(),
            ee_m: p.pos.into(),
            ee_xyzw: xyzw(&p.rot),
        })
    }

    fn camera(&mut self) -> Result<CameraView, BackendError> {
        self.refresh_frame()?;
        let f = &self.scene.frame;
        let mut png = Vec::new();
        image::DynamicImage::ImageRgb8(f.rgb.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(fail)?;
        let mut depth_png = Vec::new();
        image::DynamicImage::ImageLuma16(f.depth_mm_u16())
            .write_to(&mut std::io::Cursor::new(&mut depth_png), image::ImageFormat::Png)
            .map_err(fail)?;
        let mut mask_png = Vec::new();
        image::DynamicImage::ImageLuma8(self.scene.mask.clone())
            .write_to(&mut std::io::Cursor::new(&mut mask_png), image::ImageFormat::Png)
            .map_err(fail)?;
        let k = &self.scene.camera.intrinsics;
        Ok(CameraView {
            png,
            depth_png,
            mask_png: Some(mask_png),
            width: f.width,
            height: f.height,
            intrinsics: [k.fx, k.fy, k.cx, k.cy],
            world_from_camera: self.scene.camera.world_from_camera(),
        })
    }

    fn plan(&mut self, id: &str, request_id: &str, req: &PlanRequest) -> Result<Plan, BackendError> {
        self.refresh_frame()?;
        let scene = &self.scene;
        let depth = DepthView { depth_m: &scene.frame.depth_m, width: scene.frame.width, height: scene.frame.height };
        let cloud = ObjectCloud::from_depth(&depth, &scene.mask, &scene.camera, 0.012, 3)
            .map_err(|e| BackendError::Unplannable(format!("no object cloud: {e}")))?;
        let (contact, normal, direction) = match req {
            PlanRequest::Affordance3d { contact_world_m, direction_world, .. } => {
                let c = Vector3::from(*contact_world_m);
                let d = Vector3::from(*direction_world);
                if d.norm().is_nan() || d.norm() <= 1e-6 {
                    return Err(BackendError::Unplannable(format!("direction {direction_world:?} is not a direction")));
                }
                let n = dominant_normal(&cloud, c, 0.02).ok_or_else(|| {
                    BackendError::Unplannable(format!(
                        "no object surface within 2 cm of the contact {contact_world_m:?}"
                    ))
                })?;
                (c, n, d.normalize())
            }
            PlanRequest::Affordance2d { contact_px, direction_px, .. } => {
                let l = lift(
                    &depth,
                    &scene.mask,
                    &scene.camera,
                    &cloud,
                    *contact_px,
                    *direction_px,
                    &LiftOptions::default(),
                )
                .map_err(|e| BackendError::Unplannable(format!("lifting: {e}")))?;
                (Vector3::from(l.contact_world_m), Vector3::from(l.normal_world), Vector3::from(l.direction_world))
            }
            PlanRequest::EeMove { .. } | PlanRequest::Rgbd { .. } => {
                // `rgbd` requests reach a backend as the affordance_3d the query engine answered.
                return Err(BackendError::Unplannable(
                    "the mujoco backend plans affordance_3d and affordance_2d requests".into(),
                ));
            }
        };
        let towards_robot = Vector3::new(-contact.x, -contact.y, 0.0).normalize();
        let grasps = sample_grasps(&cloud, contact, normal, towards_robot, &GripperSpec::default());
        let mut opts = self.opts;
        let motion_m = req.motion_m().unwrap_or(DEFAULT_MOTION_M);
        if motion_m.is_nan() || motion_m <= 0.0 || motion_m > 0.5 {
            return Err(BackendError::Unplannable(format!("motion_m {motion_m}: must be in (0, 0.5] m")));
        }
        opts.budget_m = motion_m;
        let q_now = scene.sim.arm_q();
        let mut planner = Planner::new(&scene.sim, q_now).map_err(fail)?;
        let gp = grasps.iter().take(60).find_map(|g| planner.plan(&scene.sim, g, &opts)).ok_or_else(|| {
            BackendError::Unplannable(format!(
                "{}: no collision-free reach to any of {} sampled grasps",
                if grasps.is_empty() { "no grasp" } else { "no grasp plan" },
                grasps.len()
            ))
        })?;
        let mut ik = Ik::new(scene.sim.model.clone(), scene.sim.idx.spec).map_err(fail)?;
        let (waypoints, predicted, duration_s) = self.waypoints(&mut ik, &gp, direction, &mut opts);
        let plan = Plan {
            id: id.into(),
            request_id: request_id.into(),
            task: req.task().into(),
            request: req.clone(),
            contact_world_m: contact.into(),
            direction_world: direction.into(),
            grasp: GraspView { pinch_m: gp.grasp.pinch_m, rotation_xyzw: xyzw(&gp.rot), width_m: gp.grasp.width_m },
            waypoints,
            predicted_motion_m: predicted,
            duration_s,
            grasps_sampled: grasps.len(),
            dry_run: None,
        };
        self.plans.insert(id.into(), (gp, direction, opts));
        crate::plan::keep_recent(&mut self.plans);
        Ok(plan)
    }

    fn execute(&mut self, plan: &Plan, watch: &mut dyn CycleWatch) -> Result<ExecEnd, BackendError> {
        let (gp, d, opts) =
            self.plans.get(&plan.id).cloned().ok_or_else(|| fail(format!("plan {} unknown", plan.id)))?;
        let sim = &mut self.scene.sim;
        let q = sim.arm_q();
        let off = q.iter().zip(&gp.q_start).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
        if off > 0.02 {
            return Err(BackendError::Unplannable(format!(
                "plan {} starts {off:.3} rad from where the arm is: plan again",
                plan.id
            )));
        }
        self.stale_frame = true;
        let hand = sim.model.site_bodyid()[sim.idx.pinch_site] as usize;
        let dt = sim.model.opt().timestep;
        let mut pace =
            Pace { watch, t0: Instant::now(), t_offset: 0.0, speed: self.speed, hand, prev_ee: None, dt, steps: 0 };
        let mut rec = Recorder::new(None);
        rec.monitor = Some(&mut pace);
        let r = execute(sim, &gp, d, &opts, &mut rec);
        drop(rec);
        match r {
            Ok(o) => Ok(ExecEnd {
                success: o.success,
                reason: o.reason,
                object_motion: o.object_motion,
                unit: o.unit.into(),
                motion_s: o.motion_s,
            }),
            Err(ExecError::Stopped(reason)) => Err(BackendError::Stopped(reason)),
            Err(e) => Err(fail(e)),
        }
    }

    fn hold(&mut self, seconds: f64, watch: &mut dyn CycleWatch) -> Result<(), BackendError> {
        let sim = &mut self.scene.sim;
        // No applied force may outlive an interrupted motion (the grasp is physical, through the pads'
        // contacts; this keeps a scene that applies forces from pulling a stopped arm).
        sim.data.xfrc_applied_mut().iter_mut().for_each(|x| *x = [0.0; 6]);
        sim.data.forward();
        let q_hold = sim.arm_q();
        let grip = sim.gripper_close_command();
        let hand = sim.model.site_bodyid()[sim.idx.pinch_site] as usize;
        let dt = sim.model.opt().timestep;
        let mut pace =
            Pace { watch, t0: Instant::now(), t_offset: 0.0, speed: self.speed, hand, prev_ee: None, dt, steps: 0 };
        let n = (seconds / dt).round() as usize;
        for k in 0..n {
            sim.command(&q_hold, grip);
            sim.data.step();
            sim.data.forward();
            // A hold is itself the safe state: a watch that objects cannot stop it further.
            let _ = pace.on_step(sim, (k + 1) as f64 * dt, &q_hold, grip);
        }
        self.stale_frame = true;
        Ok(())
    }

    fn recover(&mut self) -> Result<(), BackendError> {
        Ok(())
    }
}

/// The benchmark's ground-truth 3D affordance of (task, seed), as `raap-sim` defines it: the grasp point and
/// the unit direction in which it moves at the start of the task's motion (world frame).
pub fn ground_truth_3d(task: Task, seed: u64) -> ([f64; 3], [f64; 3]) {
    let spec = raap_sim::SceneSpec::generate(task, seed);
    let g = spec.object.grasp;
    let p0 = Pose { pos: Vector3::from(g.point_m), rot: nalgebra::Rotation3::identity() };
    let p1 = raap_sim::demo::contact_pose_at(&spec.object.articulation, &p0, 0.05).pos;
    (g.point_m, (p1 - p0.pos).normalize().into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smoothstep_rate_peaks_mid_way() {
        assert!((smoothstep_rate_at(0.5) - 1.5).abs() < 1e-6);
        assert!(smoothstep_rate_at(0.0) < 1e-6);
    }
}
