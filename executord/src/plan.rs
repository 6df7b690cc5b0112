//! Plans as the API shows them: what was asked, the grasp, timed waypoints with their planned speeds, the
//! predicted motion, and the dry-run's verdict.

use crate::envelope::{Envelope, Sample, Violation};
use serde::{Deserialize, Serialize};

/// What a plan is made from (`source` names the kind).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "source", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlanRequest {
    /// A 3D contact and post-contact direction in the world frame (m; unit vector).
    #[serde(rename = "affordance_3d")]
    Affordance3d {
        #[serde(default)]
        task: String,
        contact_world_m: [f64; 3],
        direction_world: [f64; 3],
        /// How far to move the contact along the direction (m; default 0.15).
        #[serde(default)]
        motion_m: Option<f64>,
    },
    /// A 2D contact pixel and image direction on the backend's own camera frame (`GET /v1/camera`), lifted
    /// with that frame's depth.
    #[serde(rename = "affordance_2d")]
    Affordance2d {
        #[serde(default)]
        task: String,
        contact_px: [f64; 2],
        direction_px: [f64; 2],
        #[serde(default)]
        motion_m: Option<f64>,
    },
    /// An RGB-D frame and a task: the daemon's query engine (`--memory`) finds the contact and direction, lifts
    /// them with this frame's depth, intrinsics and pose, and plans that 3D affordance.
    Rgbd {
        task: String,
        /// The colour image, PNG, base64.
        rgb_png_base64: String,
        /// Depth along the optical axis, 16-bit grey PNG in mm (0 = no reading), frame-sized, base64.
        depth_png_base64: String,
        /// The object's mask (non-zero = object), PNG, base64; default: the engine segments the image.
        #[serde(default)]
        mask_png_base64: Option<String>,
        /// fx, fy, cx, cy (px).
        intrinsics: [f64; 4],
        /// Row-major 4×4, OpenCV camera frame (x right, y down, z forward) → world (m).
        world_from_camera: [[f64; 4]; 4],
        /// References the alignment model attends over (default: the daemon's `--k`).
        #[serde(default)]
        k: Option<usize>,
        #[serde(default)]
        motion_m: Option<f64>,
    },
    /// A small move of the end effector to a position (base frame, m), orientation kept (the Franka backend).
    EeMove {
        #[serde(default)]
        task: String,
        ee_target_m: [f64; 3],
    },
}

impl PlanRequest {
    pub fn task(&self) -> &str {
        match self {
            PlanRequest::Affordance3d { task, .. }
            | PlanRequest::Affordance2d { task, .. }
            | PlanRequest::Rgbd { task, .. }
            | PlanRequest::EeMove { task, .. } => task,
        }
    }

    /// The requested motion along the direction (m), if the request has one.
    pub fn motion_m(&self) -> Option<f64> {
        match self {
            PlanRequest::Affordance3d { motion_m, .. }
            | PlanRequest::Affordance2d { motion_m, .. }
            | PlanRequest::Rgbd { motion_m, .. } => *motion_m,
            PlanRequest::EeMove { .. } => None,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspView {
    pub pinch_m: [f64; 3],
    /// Orientation of the pinch frame (x, y, z, w): z the approach, y the closing axis.
    pub rotation_xyzw: [f64; 4],
    pub width_m: f64,
}

/// A planned sample: the arm's configuration, the hand there and the planned speeds on arriving.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Waypoint {
    /// `reach`, `approach`, `motion`, `retreat`.
    pub phase: String,
    pub t_s: f64,
    pub q_rad: Vec<f64>,
    pub ee_m: [f64; 3],
    /// Peak planned joint speeds on the segment ending here (rad/s).
    pub joint_speed_rad_s: Vec<f64>,
    /// Peak planned hand speed on that segment (m/s).
    pub ee_speed_m_s: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DryRun {
    pub passed: bool,
    pub checked: usize,
    pub violations: Vec<Violation>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Plan {
    pub id: String,
    pub request_id: String,
    pub task: String,
    pub request: PlanRequest,
    pub contact_world_m: [f64; 3],
    pub direction_world: [f64; 3],
    pub grasp: GraspView,
    pub waypoints: Vec<Waypoint>,
    /// Where the contact is predicted to go (world, m).
    pub predicted_motion_m: Vec<[f64; 3]>,
    pub duration_s: f64,
    pub grasps_sampled: usize,
    pub dry_run: Option<DryRun>,
}

impl Plan {
    /// Checks every waypoint against `env`; every violation is reported, not only the first.
    pub fn dry_run(&self, env: &Envelope) -> DryRun {
        let mut violations = Vec::new();
        let mut counts = std::collections::BTreeMap::<&str, usize>::new();
        for w in &self.waypoints {
            let k = counts.entry(w.phase.as_str()).or_default();
            let s = Sample {
                q_rad: &w.q_rad,
                qd_rad_s: Some(&w.joint_speed_rad_s),
                ee_m: w.ee_m,
                ee_speed_m_s: Some(w.ee_speed_m_s),
                force_n: None,
                q_cmd_rad: None,
            };
            env.check_into(&s, &|| format!("{} waypoint {} (t={:.2} s)", w.phase, *k, w.t_s), &mut violations);
            *k += 1;
        }
        DryRun { passed: violations.is_empty(), checked: self.waypoints.len(), violations }
    }
}

/// How many plans the daemon keeps: a client plans, dry-runs and executes one plan at a time, and a
/// long-lived daemon must not keep every plan it ever made (the load drill's RSS grew by its plans).
pub const KEPT_PLANS: usize = 64;

/// Drops the oldest entries of a map keyed by plan id (`plan-<n>-<hex>`, `n` counting up) beyond
/// [`KEPT_PLANS`]; an id dropped is then unknown (404), as any other.
pub fn keep_recent<V>(plans: &mut std::collections::HashMap<String, V>) {
    if plans.len() <= KEPT_PLANS {
        return;
    }
    let seq = |id: &str| id.split('-').nth(1).and_then(|n| n.parse::<u64>().ok()).unwrap_or(0);
    let mut ids: Vec<(u64, String)> = plans.keys().map(|k| (seq(k), k.clone())).collect();
    ids.sort();
    for (_, id) in ids.iter().take(plans.len() - KEPT_PLANS) {
        plans.remove(id);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_the_newest_plans_are_kept() {
        let mut plans: std::collections::HashMap<String, usize> = Default::default();
        for n in 1..=200usize {
            plans.insert(format!("plan-{n:04}-{:08x}", n * 7919), n);
            keep_recent(&mut plans);
        }
        assert_eq!(plans.len(), KEPT_PLANS);
        assert!(plans.values().all(|&n| n > 200 - KEPT_PLANS), "the oldest went first");
    }

    fn plan(ee_z: f64, qd: f64) -> Plan {
        let w = |phase: &str, t| Waypoint {
            phase: phase.into(),
            t_s: t,
            q_rad: vec![0.0, -1.0, 1.0, -1.0, -1.5, 0.0],
            ee_m: [0.5, 0.0, ee_z],
            joint_speed_rad_s: vec![qd; 6],
            ee_speed_m_s: 0.1,
        };
        Plan {
            id: "p".into(),
            request_id: "r".into(),
            task: String::new(),
            request: PlanRequest::Affordance3d {
                task: String::new(),
                contact_world_m: [0.0; 3],
                direction_world: [1.0, 0.0, 0.0],
                motion_m: None,
            },
            contact_world_m: [0.0; 3],
            direction_world: [1.0, 0.0, 0.0],
            grasp: GraspView { pinch_m: [0.0; 3], rotation_xyzw: [0.0, 0.0, 0.0, 1.0], width_m: 0.02 },
            waypoints: vec![w("reach", 0.0), w("reach", 1.0), w("motion", 2.0)],
            predicted_motion_m: vec![],
            duration_s: 2.0,
            grasps_sampled: 1,
            dry_run: None,
        }
    }

    #[test]
    fn dry_run_reports_every_violation_with_where() {
        let env = Envelope::default_for("ur5e").unwrap();
        assert!(plan(0.3, 0.2).dry_run(&env).passed);
        let d = plan(1.3, 2.0).dry_run(&env);
        assert!(!d.passed);
        // Three waypoints × (box + six joint speeds).
        assert_eq!(d.violations.len(), 21, "{:#?}", d.violations);
        assert_eq!(d.violations[0].at, "reach waypoint 0 (t=0.00 s)");
        assert_eq!(d.violations.last().unwrap().at, "motion waypoint 0 (t=2.00 s)");
        let req = r#"{"source": "affordance_3d", "contact_world_m": [0.5, 0, 0.2], "direction_world": [-1, 0, 0]}"#;
        let r: PlanRequest = serde_json::from_str(req).unwrap();
        assert!(matches!(r, PlanRequest::Affordance3d { .. }));
        assert!(serde_json::from_str::<PlanRequest>(r#"{"source": "telepathy"}"#).is_err());
    }
}
