//! The task table: one text embedding per task, for matching a query task to memory tasks.

use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray};
use arrow::datatypes::{DataType, Field, Float32Type, Schema};
use arrow::record_batch::RecordBatch;
use serde::{Deserialize, Serialize};

use crate::arrays::fsl_array;
use crate::columns::{Columns, embedding_dim};
use crate::meta::{META_KEY_TEXT_MODEL, META_KEY_VERSION, check_version, parse_json};
use crate::schema::{dim_i32, fsl_type};
use crate::{ModelInfo, SCHEMA_VERSION, SchemaError, task_key};

/// Column names of the task table; equal to the [`TaskRow`] field names.
pub mod task_col {
    pub const TASK: &str = "task";
    pub const TASK_KEY: &str = "task_key";
    pub const TEXT_EMBEDDING: &str = "text_embedding";
    pub const TEXT_MODEL: &str = "text_model";
}

/// One row of the task table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskRow {
    pub task: String,
    /// `task_key(task)`.
    pub task_key: String,
    pub text_embedding: Vec<f32>,
    /// Id of the model that produced `text_embedding`.
    pub text_model: String,
}

impl TaskRow {
    /// Checks the key matches the text and the embedding has `expected_dim` finite values.
    pub fn validate(&self, expected_dim: usize) -> Result<(), SchemaError> {
        let bad = |field, reason| SchemaError::Invalid { entry_id: format!("task {:?}", self.task), field, reason };
        let want = task_key(&self.task);
        if self.task_key != want {
            return Err(bad("task_key", format!("{:?}, expected {want:?}", self.task_key)));
        }
        let n = self.text_embedding.len();
        if n != expected_dim {
            return Err(bad("text_embedding", format!("length {n}, expected {expected_dim}")));
        }
        if let Some(i) = self.text_embedding.iter().position(|v| !v.is_finite()) {
            return Err(bad("text_embedding", format!("non-finite value at index {i}")));
        }
        Ok(())
    }
}

/// Arrow schema of the task table, without metadata.
pub fn task_schema(dim: usize) -> Schema {
    Schema::new(vec![
        Field::new(task_col::TASK, DataType::Utf8, false),
        Field::new(task_col::TASK_KEY, DataType::Utf8, false),
        Field::new(task_col::TEXT_EMBEDDING, fsl_type(DataType::Float32, dim_i32(dim)), false),
        Field::new(task_col::TEXT_MODEL, DataType::Utf8, false),
    ])
}

/// Validates rows against `model` and builds a batch whose schema records `model`.
pub fn tasks_to_batch(rows: &[TaskRow], model: &ModelInfo) -> Result<RecordBatch, SchemaError> {
    for r in rows {
        r.validate(model.dim)?;
        if r.text_model != model.id {
            return Err(SchemaError::Invalid {
                entry_id: format!("task {:?}", r.task),
                field: "text_model",
                reason: format!("{:?}, but the table's model is {:?}", r.text_model, model.id),
            });
        }
    }
    let metadata = [
        (META_KEY_VERSION.to_string(), SCHEMA_VERSION.to_string()),
        (META_KEY_TEXT_MODEL.to_string(), serde_json::to_string(model).expect("ModelInfo serialises")),
    ];
    let schema = task_schema(model.dim).with_metadata(metadata.into());
    let strs =
        |get: fn(&TaskRow) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(get))) };
    let emb = rows.iter().flat_map(|r| r.text_embedding.iter().copied()).collect();
    let columns = vec![
        strs(|r| &r.task),
        strs(|r| &r.task_key),
        fsl_array::<Float32Type>(dim_i32(model.dim), emb, None)?,
        strs(|r| &r.text_model),
    ];
    Ok(RecordBatch::try_new(Arc::new(schema), columns)?)
}

/// Reads rows back, checking column presence, types and nulls (not row validity).
pub fn batch_to_tasks(batch: &RecordBatch) -> Result<Vec<TaskRow>, SchemaError> {
    let expected = task_schema(embedding_dim(batch, task_col::TEXT_EMBEDDING)?);
    let c = Columns::check(batch, &expected)?;
    let task = c.strings(task_col::TASK)?;
    let key = c.strings(task_col::TASK_KEY)?;
    let emb = c.fixed::<Float32Type>(task_col::TEXT_EMBEDDING)?;
    let model = c.strings(task_col::TEXT_MODEL)?;
    Ok((0..batch.num_rows())
        .map(|i| TaskRow {
            task: task.value(i).to_string(),
            task_key: key.value(i).to_string(),
            text_embedding: emb.row(i).to_vec(),
            text_model: model.value(i).to_string(),
        })
        .collect())
}

/// The text model recorded in a task table's schema metadata.
pub fn task_model_from_schema(schema: &Schema) -> Result<ModelInfo, SchemaError> {
    check_version(schema)?;
    parse_json(schema, META_KEY_TEXT_MODEL)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ModelInfo {
        ModelInfo { id: "text-m".into(), dim: 3, preprocessing: serde_json::json!({"lower": true}) }
    }

    fn row(task: &str) -> TaskRow {
        TaskRow {
            task: task.into(),
            task_key: task_key(task),
            text_embedding: vec![0.1, -0.2, 0.3],
            text_model: "text-m".into(),
        }
    }

    #[test]
    fn batch_round_trip() {
        let rows = vec![row("Open the drawer"), row("Close the microwave")];
        let batch = tasks_to_batch(&rows, &model()).unwrap();
        assert_eq!(batch_to_tasks(&batch).unwrap(), rows);
        assert_eq!(task_model_from_schema(&batch.schema()).unwrap(), model());
    }

    #[test]
    fn rejects_bad_rows() {
        let mut r = row("Open the drawer");
        r.text_embedding.push(1.0);
        let err = tasks_to_batch(&[r], &model()).unwrap_err();
        assert!(matches!(err, SchemaError::Invalid { field: "text_embedding", .. }), "{err}");
        let mut r = row("Open the drawer");
        r.text_model = "other".into();
        let err = tasks_to_batch(&[r], &model()).unwrap_err();
        assert!(matches!(err, SchemaError::Invalid { field: "text_model", .. }), "{err}");
        let mut r = row("Open the drawer");
        r.task_key = "open the drawer".into();
        assert!(r.validate(3).unwrap_err().to_string().contains("\"task_key\""));
    }

    #[test]
    fn missing_column_is_named() {
        let batch = tasks_to_batch(&[row("Open the drawer")], &model()).unwrap();
        let batch = batch.project(&[0, 2, 3]).unwrap();
        let err = batch_to_tasks(&batch).unwrap_err();
        assert!(err.to_string().contains("column \"task_key\" is missing"), "{err}");
    }
}
