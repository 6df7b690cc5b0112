use std::path::PathBuf;

/// Errors of the index. Messages name the file or field and what was expected; a stale or damaged index
/// names the command that rebuilds it.
#[derive(Debug, thiserror::Error)]
pub enum IndexError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Schema(#[from] raap_schemas::SchemaError),
    #[error(transparent)]
    Model(#[from] raap_models::ModelError),
    /// The index on disk cannot be used for this memory (missing, damaged, built from other data or models).
    #[error("index {dir}: {reason}; rebuild it with `raap-index build --memory {memory}`")]
    Stale { dir: PathBuf, memory: PathBuf, reason: String },
    /// No memory task passed the task filter.
    #[error(
        "no memory task matches {query:?} (cosine threshold {threshold}, no merge group); nearest tasks: {nearest}"
    )]
    NoTask { query: String, threshold: f32, nearest: String },
    #[error("{what}: has {found} values, expected {expected}")]
    Dimension { what: String, found: usize, expected: usize },
    #[error("{what}: {reason}")]
    Invalid { what: String, reason: String },
    #[error("merge-group config {path}: {reason}")]
    Config { path: String, reason: String },
    #[error("HNSW graph {path}: {reason}")]
    Graph { path: PathBuf, reason: String },
}

impl IndexError {
    pub(crate) fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> Self {
        let path = path.into();
        move |source| IndexError::Io { path, source }
    }

    pub(crate) fn invalid(what: impl Into<String>, reason: impl Into<String>) -> Self {
        IndexError::Invalid { what: what.into(), reason: reason.into() }
    }
}

/// Result alias of this crate.
pub type Result<T, E = IndexError> = std::result::Result<T, E>;
