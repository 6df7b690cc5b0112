//! Errors of the pipelines library; every message names the dataset URI or memory folder it is about.

use std::path::PathBuf;

use raap_schemas::SchemaError;

#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    #[error("memory {}: {source}", memory.display())]
    Memory { memory: PathBuf, source: SchemaError },
    #[error("dataset {uri}: {source}")]
    Lance { uri: String, source: Box<lance::Error> },
    #[error("dataset {uri}: {what}")]
    Arrow { uri: String, what: String },
    /// The dataset and the memory disagree (schema, models): publishing would mix incompatible rows.
    #[error("dataset {uri} does not match memory {}: {field}: the dataset has {dataset}, the memory has {memory_value}", memory.display())]
    Mismatch { uri: String, memory: PathBuf, field: String, dataset: String, memory_value: String },
    #[error("dataset {uri}: version {version} not found (see `raap-pipeline versions --dataset {uri}`)")]
    NoSuchVersion { uri: String, version: String },
    /// A pipeline file that cannot be used: the file, the key, and what was expected.
    #[error("pipeline file {}: {key}: {reason}", path.display())]
    Config { path: PathBuf, key: String, reason: String },
    #[error("{0}")]
    Usage(String),
}

impl PipelineError {
    pub(crate) fn lance(uri: &str) -> impl FnOnce(lance::Error) -> Self + '_ {
        move |source| Self::Lance { uri: uri.to_string(), source: Box::new(source) }
    }

    pub(crate) fn memory(memory: &std::path::Path) -> impl FnOnce(SchemaError) -> Self + '_ {
        move |source| Self::Memory { memory: memory.to_path_buf(), source }
    }
}

pub type Result<T, E = PipelineError> = std::result::Result<T, E>;
