//! Errors of the simulation crate; messages name the file or element and what was expected.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("robot model file {path}: {what}")]
    RobotModel { path: PathBuf, what: String },
    #[error("cannot find the raap home (.raap/) holding robots/: {0}")]
    NoHome(String),
    #[error("MuJoCo could not compile the scene for task {task} seed {seed}: {message}")]
    Compile { task: String, seed: u64, message: String },
    #[error("scene has no {kind} named {name:?}")]
    MissingName { kind: &'static str, name: String },
    #[error("renderer: {0}")]
    Render(String),
    #[error("inverse kinematics did not converge for {what}: residual {residual_m:.4} m / {residual_rad:.3} rad")]
    Ik { what: String, residual_m: f64, residual_rad: f64 },
    #[error("unknown task {0:?} (known: {1})")]
    UnknownTask(String, String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{0}")]
    Other(String),
}

pub type Result<T, E = SimError> = std::result::Result<T, E>;
