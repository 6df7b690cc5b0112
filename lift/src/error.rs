//! Errors of lifting and grasping, each naming what is wrong.

#[derive(Debug, thiserror::Error)]
pub enum LiftError {
    #[error("no valid depth within {window_px} px of the contact pixel {px:?}")]
    NoDepth { px: [f64; 2], window_px: i64 },
    #[error("{0}")]
    Input(String),
}

pub type Result<T, E = LiftError> = std::result::Result<T, E>;
