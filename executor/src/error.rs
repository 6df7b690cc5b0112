//! Errors of the executor, each naming what is wrong.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    #[error("no valid depth within {window_px} px of the contact pixel {px:?}")]
    NoDepth { px: [f64; 2], window_px: i64 },
    #[error("{0}")]
    Input(String),
    #[error("no grasp: {0}")]
    NoGrasp(String),
    #[error("{path}: {what}")]
    File { path: PathBuf, what: String },
    #[error(transparent)]
    Sim(#[from] raap_sim::SimError),
    #[error(transparent)]
    Query(#[from] raap_query::QueryError),
}

pub type Result<T, E = ExecError> = std::result::Result<T, E>;
