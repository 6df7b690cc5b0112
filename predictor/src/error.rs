//! Errors of the predictor library.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PredictorError {
    #[error("tensor op: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error("{path}: {reason}")]
    Format { path: PathBuf, reason: String },
    #[error("input: {0}")]
    Input(String),
    #[error(transparent)]
    Model(#[from] raap_models::ModelError),
    #[error(transparent)]
    Schema(#[from] raap_schemas::SchemaError),
}

impl PredictorError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| PredictorError::Io { path, source }
    }
}

pub type Result<T, E = PredictorError> = std::result::Result<T, E>;
