//! A dataset accepts a memory's rows only when both have the same columns and the same models: otherwise a
//! publish would mix embeddings of two models in one vector column, which no query could tell apart.

use std::path::Path;

use arrow::datatypes::Schema;
use lance::Dataset;
use raap_schemas::{MemoryMeta, memory_schema};

use crate::error::{PipelineError, Result};

/// Checks the dataset's columns and its `raap.meta` (schema version, image and text models) against `meta`.
pub fn check_compatible(ds: &Dataset, memory: &Path, meta: &MemoryMeta) -> Result<()> {
    let uri = ds.uri().to_string();
    let mismatch = |field: &str, dataset: String, memory_value: String| PipelineError::Mismatch {
        uri: uri.clone(),
        memory: memory.to_path_buf(),
        field: field.to_string(),
        dataset,
        memory_value,
    };
    let schema = Schema::from(ds.schema());
    check_columns(&schema, &memory_schema(meta.embedding_model.dim), &mismatch)?;
    let theirs = MemoryMeta::from_schema(&schema).map_err(|e| {
        mismatch("schema metadata raap.meta", format!("unreadable ({e})"), format!("{:?}", meta.embedding_model.id))
    })?;
    if theirs.embedding_model.id != meta.embedding_model.id || theirs.embedding_model.dim != meta.embedding_model.dim {
        return Err(mismatch(
            "image model",
            format!("{:?} ({}-d)", theirs.embedding_model.id, theirs.embedding_model.dim),
            format!("{:?} ({}-d)", meta.embedding_model.id, meta.embedding_model.dim),
        ));
    }
    let text = |m: &MemoryMeta| m.text_model.as_ref().map(|t| t.id.clone());
    if let (Some(a), Some(b)) = (text(&theirs), text(meta))
        && a != b
    {
        return Err(mismatch("text model", format!("{a:?}"), format!("{b:?}")));
    }
    Ok(())
}

/// Same names, types and nullability, in order (metadata aside).
fn check_columns(
    dataset: &Schema,
    expected: &Schema,
    mismatch: &dyn Fn(&str, String, String) -> PipelineError,
) -> Result<()> {
    let describe = |s: &Schema| s.fields().iter().map(|f| f.name().as_str()).collect::<Vec<_>>().join(", ");
    if dataset.fields().len() != expected.fields().len() {
        return Err(mismatch("columns", describe(dataset), describe(expected)));
    }
    for (d, e) in dataset.fields().iter().zip(expected.fields()) {
        if d.name() != e.name() || !types_match(d.data_type(), e.data_type()) || d.is_nullable() != e.is_nullable() {
            return Err(mismatch(
                &format!("column {}", e.name()),
                format!("{} {:?} (nullable {})", d.name(), d.data_type(), d.is_nullable()),
                format!("{} {:?} (nullable {})", e.name(), e.data_type(), e.is_nullable()),
            ));
        }
    }
    Ok(())
}

/// Lance does not keep list children's names; compare the shapes.
fn types_match(a: &arrow::datatypes::DataType, b: &arrow::datatypes::DataType) -> bool {
    use arrow::datatypes::DataType::*;
    match (a, b) {
        (FixedSizeList(x, n), FixedSizeList(y, m)) => n == m && types_match(x.data_type(), y.data_type()),
        (List(x), List(y)) | (LargeList(x), LargeList(y)) => types_match(x.data_type(), y.data_type()),
        (Struct(x), Struct(y)) => {
            x.len() == y.len()
                && x.iter()
                    .zip(y.iter())
                    .all(|(f, g)| f.name() == g.name() && types_match(f.data_type(), g.data_type()))
        }
        _ => a == b,
    }
}
