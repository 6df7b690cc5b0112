//! Parquet files of the memory and task tables: zstd-compressed, written atomically.

use std::fs::File;
use std::path::Path;

use arrow::datatypes::Schema;
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;

use crate::atomic::write_atomic;
use crate::{
    MemoryEntry, MemoryMeta, ModelInfo, SchemaError, TaskRow, batch_to_entries, batch_to_tasks, entries_to_batch,
    task_model_from_schema, tasks_to_batch,
};

/// zstd level 3: the library default, a good speed/size balance for PNG-heavy rows.
const ZSTD_LEVEL: i32 = 3;
/// Rows carry images, so bound row groups by bytes too, keeping reader memory modest.
const MAX_ROW_GROUP_BYTES: usize = 128 << 20;

fn writer_properties() -> Result<WriterProperties, SchemaError> {
    Ok(WriterProperties::builder()
        .set_compression(Compression::ZSTD(ZstdLevel::try_new(ZSTD_LEVEL)?))
        .set_max_row_group_bytes(Some(MAX_ROW_GROUP_BYTES))
        .build())
}

/// Writes one batch (its schema metadata included) to `path`, atomically.
fn write_batch(path: &Path, batch: &RecordBatch) -> Result<(), SchemaError> {
    write_atomic(path, |file| -> Result<(), SchemaError> {
        let mut w = ArrowWriter::try_new(file, batch.schema(), Some(writer_properties()?))?;
        w.write(batch)?;
        w.close()?;
        Ok(())
    })
}

/// Reads all batches of `path` and the file's Arrow schema (which carries our metadata).
///
/// arrow-rs panics on some damaged files instead of erring (the fuzzers found `unimplemented!` in arrow-ipc's
/// schema decoding): a panic is caught here and becomes this file's error, so one corrupt part never takes
/// down a reader serving many.
fn read_batches(path: &Path) -> Result<(Schema, Vec<RecordBatch>), SchemaError> {
    let file = File::open(path)?;
    let read = move || -> Result<(Schema, Vec<RecordBatch>), SchemaError> {
        let builder = ParquetRecordBatchReaderBuilder::try_new(file)?;
        let schema = builder.schema().as_ref().clone();
        let batches = builder.build()?.collect::<Result<Vec<_>, _>>()?;
        Ok((schema, batches))
    };
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(read)).unwrap_or_else(|payload| {
        let msg = payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "panic".into());
        Err(SchemaError::ReaderPanic(msg))
    })
}

/// Validates `entries` and writes them with `meta` to a zstd Parquet file, replacing `path` atomically.
pub fn write_memory_parquet(
    path: impl AsRef<Path>,
    entries: &[MemoryEntry],
    meta: &MemoryMeta,
) -> Result<(), SchemaError> {
    let path = path.as_ref();
    entries_to_batch(entries, meta).and_then(|batch| write_batch(path, &batch)).map_err(|e| e.in_file(path))
}

/// Reads a memory table, checking its schema version, columns and every entry's validity.
pub fn read_memory_parquet(path: impl AsRef<Path>) -> Result<(MemoryMeta, Vec<MemoryEntry>), SchemaError> {
    let path = path.as_ref();
    let read = || {
        let (schema, batches) = read_batches(path)?;
        let meta = MemoryMeta::from_schema(&schema)?;
        let mut entries = Vec::new();
        for batch in &batches {
            entries.extend(batch_to_entries(batch)?);
        }
        // A hand-made or corrupted file must not slip past the invariants the writer enforces.
        for e in &entries {
            e.validate(meta.embedding_model.dim)?;
        }
        Ok((meta, entries))
    };
    read().map_err(|e: SchemaError| e.in_file(path))
}

/// Validates `rows` and writes the task table for text model `model`, atomically.
pub fn write_task_parquet(path: impl AsRef<Path>, rows: &[TaskRow], model: &ModelInfo) -> Result<(), SchemaError> {
    let path = path.as_ref();
    tasks_to_batch(rows, model).and_then(|batch| write_batch(path, &batch)).map_err(|e| e.in_file(path))
}

/// Reads a task table and the text model recorded in it.
pub fn read_task_parquet(path: impl AsRef<Path>) -> Result<(ModelInfo, Vec<TaskRow>), SchemaError> {
    let path = path.as_ref();
    let read = || {
        let (schema, batches) = read_batches(path)?;
        let model = task_model_from_schema(&schema)?;
        let mut rows = Vec::new();
        for batch in &batches {
            rows.extend(batch_to_tasks(batch)?);
        }
        for r in &rows {
            r.validate(model.dim)?;
        }
        Ok((model, rows))
    };
    read().map_err(|e: SchemaError| e.in_file(path))
}
