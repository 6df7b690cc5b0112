//! Errors about a whole input (a dataset folder, a pickle file) rather than one episode.

use std::io;
use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    /// The input is not laid out as the format requires (missing file, bad JSON, no shards, …).
    #[error("{path}: {reason}")]
    Layout { path: PathBuf, reason: String },
    #[error("{path}: HDF5: {reason}")]
    Hdf5 { path: PathBuf, reason: String },
    #[error("{path}: video: {reason}")]
    Video { path: PathBuf, reason: String },
    #[error("{path}: image: {reason}")]
    Image { path: PathBuf, reason: String },
}

impl FormatError {
    pub fn io(path: impl Into<PathBuf>, source: io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }

    pub fn layout(path: impl Into<PathBuf>, reason: impl Into<String>) -> Self {
        Self::Layout { path: path.into(), reason: reason.into() }
    }
}

impl From<io::Error> for FormatError {
    /// Only for `write_atomic`'s closure, whose file is named by the caller's map_err.
    fn from(source: io::Error) -> Self {
        Self::Io { path: PathBuf::new(), source }
    }
}
