//! One trial: build the scene for (task, seed), render what the robot sees, get a 2D affordance, lift it,
//! sample grasps, plan, execute, judge.

use crate::error::{ExecError, Result};
use crate::execute::{ExecOptions, Outcome, Planner, Recorder, execute, success_threshold};
use image::GrayImage;
use nalgebra::Vector3;
use raap_geometry::dominant_direction;
use raap_lift::cloud::{DepthView, ObjectCloud};
use raap_lift::grasp::{Grasp, GripperSpec, sample_grasps};
use raap_lift::lift::{Affordance3d, LiftOptions, lift};
use raap_sim::demo::contact_pose_at;
use raap_sim::ik::{Ik, Pose};
use raap_sim::{PinholeCamera, Renderer, RgbdFrame, RobotFiles, SceneSpec, Sim, Task};
use serde::Serialize;

/// A 2D affordance: contact pixel (x right, y down, full frame) and unit image direction.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Affordance2d {
    pub contact_px: [f64; 2],
    pub direction_px: [f64; 2],
}

/// The scene as the robot finds it, and what its camera sees.
pub struct TrialScene {
    pub sim: Sim,
    pub q_home: raap_sim::robot::ArmQ,
    pub camera: PinholeCamera,
    pub frame: RgbdFrame,
    /// Object pixels (255) of the frame, from a ray cast per pixel (the benchmark's segmentation).
    pub mask: GrayImage,
}

/// Builds the scene with the arm in an observation pose — the hand high above the base, pointing down, the
/// shoulder turned towards the object (so the arm keeps out of the camera's view, as a robot clears the view
/// before it looks, and the reach that follows is short: the servos move ≤ ~0.3 rad/s) — lets it settle, and
/// renders the exterior camera.
pub fn setup(task: Task, seed: u64, robot: &RobotFiles, renderer: &mut Option<Renderer>) -> Result<TrialScene> {
    let t0 = std::time::Instant::now();
    let mut spec = SceneSpec::generate(task, seed);
    spec.robot_contacts = true;
    let mut sim = Sim::new(spec, robot)?;
    let mut ik = Ik::new(sim.model.clone(), sim.idx.spec)?;
    let home_q = sim.idx.spec.home();
    let home = ik.fk(&home_q);
    let target = Vector3::from(sim.spec.object.grasp.point_m);
    let mut seed_q = home_q;
    seed_q[0] += target.y.atan2(target.x) - home.pos.y.atan2(home.pos.x);
    let toward = Vector3::new(target.x, target.y, 0.0).normalize();
    let down = nalgebra::Rotation3::from_matrix_unchecked(nalgebra::Matrix3::from_columns(&[
        toward.cross(&-Vector3::z()),
        toward,
        -Vector3::z(),
    ]));
    let observe = Pose { pos: toward * 0.3 + Vector3::z() * 0.55, rot: down };
    let q_home = ik.solve(&seed_q, &observe, "observation pose").unwrap_or(seed_q);
    sim.set_arm(&q_home);
    sim.data.forward();
    for _ in 0..150 {
        sim.command(&q_home, 0.0);
        sim.data.step();
    }
    sim.data.forward();
    let q_home = sim.arm_q();
    if renderer.is_none() {
        *renderer = Some(Renderer::new(&sim.model)?);
    }
    let t_render = std::time::Instant::now();
    let frame = renderer.as_mut().expect("set above").render(&mut sim.data)?;
    let render_s = t_render.elapsed().as_secs_f64();
    let camera = sim.camera();
    let t_mask = std::time::Instant::now();
    let labels = raap_sim::raycast::label_image(&mut sim, &camera);
    tracing::debug!(
        setup_s = t0.elapsed().as_secs_f64(),
        render_s,
        mask_s = t_mask.elapsed().as_secs_f64(),
        "scene ready (build + settle + render + ray-cast mask)"
    );
    let mask = GrayImage::from_fn(labels.width(), labels.height(), |x, y| {
        image::Luma([if labels.get_pixel(x, y)[0] == raap_sim::raycast::LABEL_OBJECT { 255 } else { 0 }])
    });
    Ok(TrialScene { sim, q_home, camera, frame, mask })
}

/// The ground-truth affordance of the scene, as `raap-sim` defines it: the grasp point's pixel and the
/// dominant image direction of the planned contact path.
pub fn ground_truth(scene: &TrialScene) -> Result<Affordance2d> {
    let obj = &scene.sim.spec.object;
    let g = obj.grasp;
    let p0 = Pose { pos: Vector3::from(g.point_m), rot: nalgebra::Rotation3::identity() };
    let path: Vec<[f64; 2]> = (0..=12)
        .filter_map(|k| scene.camera.project(contact_pose_at(&obj.articulation, &p0, k as f64 / 12.0).pos))
        .map(|p| [p.x, p.y])
        .collect();
    let c = scene.camera.project(p0.pos).ok_or_else(|| ExecError::Input("the contact is behind the camera".into()))?;
    let d = dominant_direction(&path, 1.0).ok_or_else(|| ExecError::Input("the planned path spans < 1 px".into()))?;
    Ok(Affordance2d { contact_px: [c.x, c.y], direction_px: d })
}

/// Everything one trial did.
#[derive(Debug, Clone, Serialize)]
pub struct TrialReport {
    pub task: String,
    pub seed: u64,
    pub method: String,
    pub affordance_2d: Affordance2d,
    pub affordance_3d: Option<Affordance3d>,
    pub grasp: Option<Grasp>,
    pub grasps_sampled: usize,
    pub grasps_tried: usize,
    pub outcome: Outcome,
}

/// Settings of a trial.
#[derive(Debug, Clone, Copy, Default)]
pub struct TrialOptions {
    pub lift: LiftOptions,
    pub gripper: GripperSpec,
    pub exec: ExecOptions,
    /// Per-point normal radius of the grasp cloud (m); 0 = 12 mm.
    pub cloud_normal_radius_m: f64,
}

impl TrialOptions {
    /// The defaults, with the grasp sampler sized for `arm`'s gripper.
    pub fn for_arm(arm: raap_sim::robot::Arm) -> Self {
        let gripper = match arm {
            raap_sim::robot::Arm::Ur5e => GripperSpec::robotiq_2f85(),
            raap_sim::robot::Arm::Fr3 => GripperSpec::franka_hand(),
        };
        TrialOptions { gripper, ..Self::default() }
    }
}

fn no_plan(reason: &str, scene: &TrialScene, o: &ExecOptions) -> Outcome {
    let (threshold, unit) = success_threshold(&scene.sim.spec.object.articulation, o);
    Outcome::not_run(reason, threshold, unit)
}

/// Lifts `aff`, grasps and executes it in `scene`.
pub fn run_trial(
    scene: &mut TrialScene,
    method: &str,
    aff: Affordance2d,
    o: &TrialOptions,
    rec: &mut Recorder,
) -> Result<TrialReport> {
    let depth = DepthView { depth_m: &scene.frame.depth_m, width: scene.frame.width, height: scene.frame.height };
    let radius = if o.cloud_normal_radius_m > 0.0 { o.cloud_normal_radius_m } else { 0.012 };
    let t0 = std::time::Instant::now();
    let cloud = ObjectCloud::from_depth(&depth, &scene.mask, &scene.camera, radius, 3)?;
    let mut report = TrialReport {
        task: scene.sim.spec.task.id().into(),
        seed: scene.sim.spec.seed,
        method: method.into(),
        affordance_2d: aff,
        affordance_3d: None,
        grasp: None,
        grasps_sampled: 0,
        grasps_tried: 0,
        outcome: no_plan("no_affordance", scene, &o.exec),
    };
    let lifted = match lift(&depth, &scene.mask, &scene.camera, &cloud, aff.contact_px, aff.direction_px, &o.lift) {
        Ok(l) => l,
        Err(e) => {
            tracing::warn!(error = %e, "lifting failed");
            return Ok(report);
        }
    };
    let contact = Vector3::from(lifted.contact_world_m);
    let towards_robot = Vector3::new(-contact.x, -contact.y, 0.0).normalize();
    let grasps = sample_grasps(&cloud, contact, Vector3::from(lifted.normal_world), towards_robot, &o.gripper);
    report.grasps_sampled = grasps.len();
    let direction = Vector3::from(lifted.direction_world);
    report.affordance_3d = Some(lifted);
    let mut plan = None;
    let t_plan = std::time::Instant::now();
    let lift_sample_s = (t_plan - t0).as_secs_f64();
    let mut planner = Planner::new(&scene.sim, scene.q_home)?;
    for g in grasps.iter().take(60) {
        report.grasps_tried += 1;
        if let Some(p) = planner.plan(&scene.sim, g, &o.exec) {
            plan = Some(p);
            break;
        }
    }
    let Some(plan) = plan else {
        report.outcome = no_plan(if grasps.is_empty() { "no_grasp" } else { "no_grasp_plan" }, scene, &o.exec);
        return Ok(report);
    };
    report.grasp = Some(plan.grasp);
    if let Some(m) = rec.monitor.as_deref_mut() {
        m.on_plan(&scene.sim, &report);
    }
    let t_exec = std::time::Instant::now();
    report.outcome = execute(&mut scene.sim, &plan, direction, &o.exec, rec)?;
    tracing::debug!(
        lift_sample_s,
        plan_s = (t_exec - t_plan).as_secs_f64(),
        execute_s = t_exec.elapsed().as_secs_f64(),
        grasps_tried = report.grasps_tried,
        "trial phases"
    );
    Ok(report)
}

/// Plans and executes one given grasp with the motion `direction` (unit, world) in `scene`, without lifting
/// an affordance or sampling: for checks of the physics itself (held, slipping, loads). `None` when no
/// collision-free plan reaches the grasp.
pub fn run_grasp(
    scene: &mut TrialScene,
    grasp: &Grasp,
    direction: Vector3<f64>,
    o: &ExecOptions,
    rec: &mut Recorder,
) -> Result<Option<Outcome>> {
    let mut planner = Planner::new(&scene.sim, scene.q_home)?;
    let Some(plan) = planner.plan(&scene.sim, grasp, o) else { return Ok(None) };
    Ok(Some(execute(&mut scene.sim, &plan, direction, o, rec)?))
}

/// The scene's own ground-truth grasp (the demonstration's: contact point, approach and closing axes, width)
/// as a grasp to execute.
pub fn scene_grasp(scene: &TrialScene) -> Grasp {
    let g = scene.sim.spec.object.grasp;
    Grasp {
        pinch_m: g.point_m,
        approach: g.approach,
        closing: g.closing,
        width_m: g.width_m,
        distance_to_contact_m: 0.0,
        antipodal_cos: 1.0,
    }
}
