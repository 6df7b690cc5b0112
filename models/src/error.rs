use std::path::PathBuf;

/// Everything that can go wrong loading or running a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{what} not found at {path}: run `make setup` (or `python3 scripts/setup.py`) to install it")]
    Missing { what: String, path: PathBuf },
    #[error(
        "{path}: SHA-256 {found}, expected {expected} — the file is corrupt or not the model it claims to be; delete it and run `make setup`"
    )]
    ChecksumMismatch { path: PathBuf, expected: String, found: String },
    #[error(
        "no raap home folder: set RAAP_HOME or run `make setup` in the repository (looked for .raap/ above {searched})"
    )]
    NoHome { searched: PathBuf },
    #[error("model config {path}: {reason}")]
    Config { path: PathBuf, reason: String },
    #[error("ONNX Runtime: {0}")]
    Ort(String),
    #[error("candle: {0}")]
    Candle(#[from] candle_core::Error),
    #[error("tokenizer {path}: {reason}")]
    Tokenizer { path: PathBuf, reason: String },
    #[error("model {model}: {reason}")]
    Output { model: String, reason: String },
    #[error("bad input: {0}")]
    Input(String),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
}

impl ModelError {
    pub(crate) fn ort(e: impl std::fmt::Display) -> Self {
        ModelError::Ort(e.to_string())
    }
}
