//! The crate's single error type.

use std::path::PathBuf;

/// Everything that can go wrong building, checking, reading or writing memory tables.
#[derive(Debug, thiserror::Error)]
pub enum SchemaError {
    #[error("unknown source {value:?}; allowed: {allowed}")]
    UnknownSource { value: String, allowed: String },

    /// An entry (or task row) breaks a schema invariant.
    #[error("entry {entry_id}: field \"{field}\": {reason}")]
    Invalid { entry_id: String, field: &'static str, reason: String },

    #[error("column \"{column}\" is missing; expected type {expected}")]
    MissingColumn { column: String, expected: String },

    #[error("column \"{column}\": expected type {expected}, found {found}")]
    ColumnType { column: String, expected: String, found: String },

    /// The column has the right type but unusable contents (e.g. nulls where none are allowed).
    #[error("column \"{column}\": {reason}")]
    ColumnData { column: String, reason: String },

    #[error("schema version: found {found}, expected {expected}")]
    SchemaVersion { found: String, expected: u32 },

    #[error("schema metadata \"{key}\": {reason}")]
    Metadata { key: &'static str, reason: String },

    #[error("arrow: {0}")]
    Arrow(#[from] arrow::error::ArrowError),

    #[error("parquet: {0}")]
    Parquet(#[from] parquet::errors::ParquetError),

    #[error("I/O: {0}")]
    Io(#[from] std::io::Error),

    /// The Parquet/Arrow reader panicked on a damaged file (arrow-ipc does on some schema bytes): the file is
    /// refused like any other corrupt one.
    #[error("corrupt file: the Parquet reader failed on it ({0})")]
    ReaderPanic(String),

    /// Wraps any error with the file it concerns; `inner` is kept matchable.
    #[error("{}: {inner}", path.display())]
    InFile { path: PathBuf, inner: Box<SchemaError> },
}

impl SchemaError {
    /// Attaches the file path, so callers always learn which file failed.
    pub fn in_file(self, path: impl Into<PathBuf>) -> Self {
        SchemaError::InFile { path: path.into(), inner: Box::new(self) }
    }

    /// The error without any file context, for matching on the cause.
    pub fn root(&self) -> &SchemaError {
        match self {
            SchemaError::InFile { inner, .. } => inner.root(),
            other => other,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_file_names_path_and_keeps_cause() {
        let e = SchemaError::MissingColumn { column: "direction".into(), expected: "FixedSizeList<Float32,2>".into() }
            .in_file("/tmp/m.parquet");
        let s = e.to_string();
        assert!(s.starts_with("/tmp/m.parquet: column \"direction\""), "{s}");
        assert!(matches!(e.root(), SchemaError::MissingColumn { .. }));
    }
}
