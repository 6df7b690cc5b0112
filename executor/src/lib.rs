//! Execution of RAAP affordances: lift the 2D contact and direction to 3D with depth, sample an antipodal
//! grasp on the object's point cloud, solve IK, and execute in MuJoCo (the benchmark's UR5e + 2F-85), judged
//! by the paper's success criteria. Lifting, grasping and kinematics are `raap-lift` (no MuJoCo); this crate
//! runs them in the simulator.

pub mod error;
pub mod eval;
pub mod execute;
pub mod grip;
pub mod trial;
pub mod trial_log;
pub mod viz;

pub use error::{ExecError, Result};
pub use execute::{ExecOptions, Outcome, Recorder, StepMonitor};
pub use raap_lift::{Affordance3d, LiftOptions};
pub use trial::{
    Affordance2d, TrialOptions, TrialReport, TrialScene, ground_truth, run_grasp, run_trial, scene_grasp, setup,
};
