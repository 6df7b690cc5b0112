//! Errors of the executor, each naming what is wrong.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error("{0}")]
    Input(String),
    /// A `StepMonitor` ended the execution (why).
    #[error("stopped: {0}")]
    Stopped(String),
    #[error("no grasp: {0}")]
    NoGrasp(String),
    #[error("{path}: {what}")]
    File { path: PathBuf, what: String },
    #[error(transparent)]
    Lift(#[from] raap_lift::LiftError),
    #[error(transparent)]
    Sim(#[from] raap_sim::SimError),
    #[error(transparent)]
    Query(#[from] raap_query::QueryError),
}

pub type Result<T, E = ExecError> = std::result::Result<T, E>;
