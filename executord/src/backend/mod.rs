//! Robot backends behind one trait: the daemon plans, executes and stops through it, and sees every control
//! cycle of a motion (the envelope, the lease and the stop button act there).

pub mod franka;
pub mod gripper;
pub mod mujoco;

use crate::plan::{Plan, PlanRequest};

#[derive(Debug, thiserror::Error)]
pub enum BackendError {
    /// The request cannot be planned (no grasp, bad input): the client's to fix.
    #[error("{0}")]
    Unplannable(String),
    /// A cycle check ended the motion.
    #[error("stopped: {0}")]
    Stopped(String),
    /// The arm's own reflex ended the motion (`last_motion_errors` names).
    #[error("reflex: {}", .0.join(", "))]
    Reflex(Vec<String>),
    /// The connection to the arm is gone.
    #[error("link_lost: {0}")]
    LinkLost(String),
    #[error("{0}")]
    Failed(String),
}

/// What one control cycle measured and commanded.
#[derive(Debug, Clone)]
pub struct Cycle<'a> {
    pub t_s: f64,
    pub q_rad: &'a [f64],
    pub qd_rad_s: &'a [f64],
    pub q_cmd_rad: &'a [f64],
    pub ee_m: [f64; 3],
    pub ee_xyzw: [f64; 4],
    pub ee_speed_m_s: f64,
    /// External force on the hand (N).
    pub force_n: f64,
}

/// The daemon's side of a motion: called every control cycle; an `Err(reason)` stops the motion there.
pub trait CycleWatch {
    fn on_cycle(&mut self, c: &Cycle) -> Result<(), String>;
}

/// The arm as it is now.
#[derive(Debug, Clone, Default, serde::Serialize)]
pub struct Measured {
    pub q_rad: Vec<f64>,
    pub qd_rad_s: Vec<f64>,
    pub ee_m: [f64; 3],
    pub ee_xyzw: [f64; 4],
}

/// The camera's current picture and where it is, for planning from pixels and for the log.
pub struct CameraView {
    pub png: Vec<u8>,
    /// Depth along the optical axis, 16-bit grey PNG in mm (0 = no reading).
    pub depth_png: Vec<u8>,
    /// The object's mask (non-zero = object), PNG, where the backend knows it (the simulator's segmentation:
    /// what a perception stack's segmenter would give).
    pub mask_png: Option<Vec<u8>>,
    pub width: u32,
    pub height: u32,
    /// fx, fy, cx, cy (px).
    pub intrinsics: [f64; 4],
    pub world_from_camera: [[f64; 4]; 4],
}

/// How an execution ended when no cycle check stopped it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExecEnd {
    pub success: bool,
    pub reason: String,
    pub object_motion: f64,
    pub unit: String,
    pub motion_s: f64,
}

pub trait Backend {
    /// A command for the hand alone (`POST /v1/gripper`).
    fn gripper(&mut self, _cmd: &gripper::GripperCommand) -> Result<gripper::GripperView, BackendError> {
        Err(BackendError::Unplannable(format!(
            "the {} backend's gripper closes only as part of a plan's grasp",
            self.kind()
        )))
    }
    /// `mujoco`, `franka`.
    fn kind(&self) -> &'static str;
    /// The robot's envelope name (`ur5e`, `fr3`).
    fn robot(&self) -> &'static str;
    fn joint_names(&self) -> Vec<String>;
    fn measure(&mut self) -> Result<Measured, BackendError>;
    fn camera(&mut self) -> Result<CameraView, BackendError>;
    fn plan(&mut self, id: &str, request_id: &str, req: &PlanRequest) -> Result<Plan, BackendError>;
    /// Runs `plan` from the arm's current configuration, calling `watch` every control cycle.
    fn execute(&mut self, plan: &Plan, watch: &mut dyn CycleWatch) -> Result<ExecEnd, BackendError>;
    /// Brings the arm to rest where it is and holds (after a stop); `watch` still sees the cycles.
    fn hold(&mut self, seconds: f64, watch: &mut dyn CycleWatch) -> Result<(), BackendError>;
    /// A fault the arm is in now (a reflex left by an earlier client, a lost link), reported at start.
    fn fault(&mut self) -> Option<BackendError> {
        None
    }
    /// Clears a fault so the arm can be commanded again.
    fn recover(&mut self) -> Result<(), BackendError>;
}
