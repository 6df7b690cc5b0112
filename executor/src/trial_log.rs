//! A trial's episode log: the same MCAP as the executor daemon's (`raap-mcaplog`, Foxglove's schemas), so a
//! `raap-exec` trial opens in Foxglove like a robot episode. Time is the simulation's, from the trial's start.
//! Written as the trial runs (zstd chunks flushed each second of sim time), so a killed trial leaves a log
//! readable up to its last chunk.

use std::collections::BTreeMap;
use std::path::Path;

use raap_mcaplog::foxglove::{arrow_rotation, scene_update, transform_parts};
use raap_mcaplog::{EpisodeLog, LogError, LogStats, Topic};
use raap_sim::Sim;
use serde_json::json;

use crate::execute::StepMonitor;
use crate::trial::{TrialReport, TrialScene};

/// Joint states and the hand's transform are logged at this rate (the daemon's, 50 Hz).
const LOG_HZ: f64 = 50.0;
/// The box drawn around the contact (the daemon draws its envelope's workspace; a trial has none).
const SCENE_BOX_HALF_M: f64 = 0.3;

pub struct TrialLog {
    log: EpisodeLog,
    names: Vec<String>,
    next_t: f64,
    /// Sim time of the execution's first step: steps count from zero, the log from the trial's start.
    t_exec_s: f64,
    planned: bool,
}

fn ns(t_s: f64) -> u64 {
    (t_s.max(0.0) * 1e9) as u64
}

impl TrialLog {
    /// Opens `path` and logs the scene before anything moves: the camera frame and pose.
    pub fn create(path: &Path, scene: &TrialScene, method: &str) -> Result<Self, LogError> {
        let meta = BTreeMap::from([
            ("task".to_string(), scene.sim.spec.task.id().to_string()),
            ("seed".to_string(), scene.sim.spec.seed.to_string()),
            ("method".to_string(), method.to_string()),
            ("backend".to_string(), "raap-exec (mujoco)".to_string()),
            ("robot".to_string(), scene.sim.idx.spec.id.to_string()),
        ]);
        let mut log = EpisodeLog::create(path, meta, 1.0)?;
        let mut png = Vec::new();
        image::DynamicImage::ImageRgb8(scene.frame.rgb.clone())
            .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
            .map_err(|e| LogError::Io { path: path.into(), what: format!("encoding the camera frame: {e}") })?;
        log.image(0, "camera", "png", &png)?;
        let (p, q) = transform_parts(&scene.camera.world_from_camera());
        log.transform(0, "world", "camera", p, q)?;
        let names = scene.sim.idx.spec.joints.iter().map(|s| s.to_string()).collect();
        Ok(Self { log, names, next_t: 0.0, t_exec_s: 0.0, planned: false })
    }

    /// The lifted contact and direction and the chosen grasp (once planned), at sim time `t_s`.
    pub fn plan(&mut self, t_s: f64, report: &TrialReport) -> Result<(), LogError> {
        self.t_exec_s = t_s;
        self.planned = true;
        let t = ns(t_s);
        if let Some(a) = &report.affordance_3d {
            let q = arrow_rotation(a.direction_world);
            self.log.pose(Topic::Contact, t, "world", a.contact_world_m, q)?;
            let c = a.contact_world_m;
            let lo = c.map(|v| v - SCENE_BOX_HALF_M);
            let hi = c.map(|v| v + SCENE_BOX_HALF_M);
            self.log.write(Topic::Scene, t, &scene_update(t, "world", lo, hi, &[], Some((c, q, 0.15))))?;
        }
        if let Some(g) = &report.grasp {
            // The hand's frame: x along the approach, y along the closing direction.
            let x = nalgebra::Vector3::from(g.approach).normalize();
            let y = nalgebra::Vector3::from(g.closing).normalize();
            let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, y, x.cross(&y)]);
            let q = nalgebra::UnitQuaternion::from_rotation_matrix(&rot);
            self.log.pose(Topic::Grasp, t, "world", g.pinch_m, [q.i, q.j, q.k, q.w])?;
        }
        self.log.write(Topic::Commands, t, &json!({"command": "execute", "method": report.method}))?;
        self.log.flush()
    }

    /// The outcome as the last event; closes the file.
    pub fn finish(mut self, t_s: f64, report: &TrialReport) -> Result<LogStats, LogError> {
        if !self.planned {
            // No grasp plan: the contact still shows where the affordance was.
            self.plan(t_s, report)?;
        }
        self.log.write(Topic::Events, ns(t_s), &json!({"event": "outcome", "detail": report.outcome}))?;
        self.log.finish()
    }
}

impl StepMonitor for TrialLog {
    fn on_plan(&mut self, sim: &Sim, report: &TrialReport) {
        if let Err(e) = self.plan(sim.data.time(), report) {
            tracing::error!(error = %e, "trial log");
        }
    }

    fn on_step(&mut self, sim: &mut Sim, t_s: f64, q_cmd_rad: &[f64], _gripper_close: f64) -> crate::Result<()> {
        if t_s + 1e-9 < self.next_t {
            return Ok(());
        }
        self.next_t = t_s + 1.0 / LOG_HZ;
        let t = ns(self.t_exec_s + t_s);
        let q = sim.arm_q();
        let qd = sim.arm_qvel();
        let pinch = sim.pinch();
        let r = nalgebra::UnitQuaternion::from_rotation_matrix(&pinch.rot);
        let written = self
            .log
            .joints(t, &self.names, &q, &qd, q_cmd_rad)
            .and_then(|_| self.log.transform(t, "world", "ee", pinch.pos.into(), [r.i, r.j, r.k, r.w]));
        if let Err(e) = written {
            // A full disk must not fail the trial: the log says where it stopped.
            tracing::error!(error = %e, "trial log");
        }
        Ok(())
    }
}
