//! Table-level metadata: which models made the embeddings, stored in the Arrow schema metadata.

use std::collections::HashMap;

use arrow::datatypes::Schema;
use serde::{Deserialize, Serialize};

use crate::SchemaError;

/// Version of the memory/task table layout written by this crate.
pub const SCHEMA_VERSION: u32 = 1;
/// Schema metadata key holding [`SCHEMA_VERSION`] as decimal text.
pub const META_KEY_VERSION: &str = "raap.schema_version";
/// Schema metadata key holding [`MemoryMeta`] as JSON.
pub const META_KEY_META: &str = "raap.meta";
/// Schema metadata key holding the task table's text [`ModelInfo`] as JSON.
pub const META_KEY_TEXT_MODEL: &str = "raap.text_model";

/// An embedding model and how its inputs were preprocessed, so queries are embedded the same way.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelInfo {
    pub id: String,
    pub dim: usize,
    pub preprocessing: serde_json::Value,
}

/// Metadata of a memory table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemoryMeta {
    pub schema_version: u32,
    pub embedding_model: ModelInfo,
    pub text_model: Option<ModelInfo>,
}

impl MemoryMeta {
    /// Metadata for the current schema version.
    pub fn new(embedding_model: ModelInfo, text_model: Option<ModelInfo>) -> Self {
        MemoryMeta { schema_version: SCHEMA_VERSION, embedding_model, text_model }
    }

    /// Schema metadata entries encoding `self`.
    pub fn to_schema_metadata(&self) -> HashMap<String, String> {
        let json = serde_json::to_string(self).expect("MemoryMeta serialises");
        HashMap::from([
            (META_KEY_VERSION.to_string(), self.schema_version.to_string()),
            (META_KEY_META.to_string(), json),
        ])
    }

    /// Reads the metadata written by [`MemoryMeta::to_schema_metadata`].
    pub fn from_schema(schema: &Schema) -> Result<Self, SchemaError> {
        check_version(schema)?;
        let meta: MemoryMeta = parse_json(schema, META_KEY_META)?;
        if meta.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::SchemaVersion {
                found: meta.schema_version.to_string(),
                expected: SCHEMA_VERSION,
            });
        }
        Ok(meta)
    }
}

/// Errors unless `raap.schema_version` is present and equals [`SCHEMA_VERSION`].
pub fn check_version(schema: &Schema) -> Result<(), SchemaError> {
    match schema.metadata().get(META_KEY_VERSION) {
        Some(v) if v.trim() == SCHEMA_VERSION.to_string() => Ok(()),
        found => Err(SchemaError::SchemaVersion {
            found: found.map_or_else(|| "none".to_string(), |v| format!("{v:?}")),
            expected: SCHEMA_VERSION,
        }),
    }
}

/// Deserialises the JSON under `key` in the schema metadata.
pub(crate) fn parse_json<T: for<'de> Deserialize<'de>>(schema: &Schema, key: &'static str) -> Result<T, SchemaError> {
    let raw = schema.metadata().get(key).ok_or(SchemaError::Metadata { key, reason: "missing".into() })?;
    serde_json::from_str(raw).map_err(|e| SchemaError::Metadata { key, reason: e.to_string() })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meta() -> MemoryMeta {
        MemoryMeta::new(
            ModelInfo { id: "clip-vit-b32".into(), dim: 512, preprocessing: serde_json::json!({"size": 224}) },
            None,
        )
    }

    #[test]
    fn round_trips_through_schema_metadata() {
        let m = meta();
        let schema = Schema::empty().with_metadata(m.to_schema_metadata());
        assert_eq!(schema.metadata()[META_KEY_VERSION], "1");
        assert_eq!(MemoryMeta::from_schema(&schema).unwrap(), m);
    }

    #[test]
    fn missing_version_says_found_and_expected() {
        let mut md = meta().to_schema_metadata();
        md.remove(META_KEY_VERSION);
        let err = MemoryMeta::from_schema(&Schema::empty().with_metadata(md)).unwrap_err();
        assert_eq!(err.to_string(), "schema version: found none, expected 1");
    }

    #[test]
    fn wrong_version_says_found_and_expected() {
        let mut md = meta().to_schema_metadata();
        md.insert(META_KEY_VERSION.into(), "2".into());
        let err = MemoryMeta::from_schema(&Schema::empty().with_metadata(md)).unwrap_err();
        assert_eq!(err.to_string(), "schema version: found \"2\", expected 1");
    }

    #[test]
    fn missing_meta_json_is_an_error() {
        let mut md = meta().to_schema_metadata();
        md.remove(META_KEY_META);
        let err = MemoryMeta::from_schema(&Schema::empty().with_metadata(md)).unwrap_err();
        assert!(err.to_string().contains("raap.meta"), "{err}");
    }
}
