//! Parquet round trips of the memory and task tables, and reading malformed files.

use std::fs::File;
use std::sync::Arc;

use arrow::array::{ArrayRef, StringArray};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::reader::{FileReader, SerializedFileReader};
use raap_schemas::fixtures::{sample_entry, sample_meta};
use raap_schemas::{
    MemoryEntry, ModelInfo, SchemaError, TaskRow, batch_to_entries, col, entries_to_batch, read_memory_parquet,
    read_task_parquet, task_key, write_memory_parquet, write_task_parquet,
};

const DIM: usize = 6;

/// Entries covering every optional field both present and absent.
fn mixed_entries() -> Vec<MemoryEntry> {
    let full = sample_entry(0, DIM);
    let mut bare = sample_entry(1, DIM);
    bare.object_category = None;
    bare.mask_png = None;
    bare.frame_png = None;
    bare.depth_png = None;
    bare.intrinsics = None;
    bare.world_from_camera = None;
    let mut mixed = sample_entry(2, DIM);
    mixed.mask_png = None;
    mixed.intrinsics = None;
    mixed.trajectory_px = vec![[120.0, 70.0]];
    let mut mixed2 = sample_entry(3, DIM);
    mixed2.object_category = None;
    mixed2.world_from_camera = None;
    mixed2.frame_png = None;
    vec![full, bare, mixed, mixed2]
}

/// Writes a raw batch to Parquet without any of the crate's checks, to fake foreign files.
fn write_raw(path: &std::path::Path, batch: &RecordBatch) {
    let mut w = ArrowWriter::try_new(File::create(path).unwrap(), batch.schema(), None).unwrap();
    w.write(batch).unwrap();
    w.close().unwrap();
}

#[test]
fn memory_round_trip_preserves_entries_and_meta() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.parquet");
    let entries = mixed_entries();
    let meta = sample_meta(DIM);
    write_memory_parquet(&path, &entries, &meta).unwrap();
    let (meta_back, entries_back) = read_memory_parquet(&path).unwrap();
    assert_eq!(meta_back, meta);
    assert_eq!(entries_back, entries);
    let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(names, ["memory.parquet"], "no temp files left behind");
}

#[test]
fn sliced_batch_reads_the_right_rows() {
    let entries = mixed_entries();
    let batch = entries_to_batch(&entries, &sample_meta(DIM)).unwrap();
    assert_eq!(batch_to_entries(&batch.slice(1, 2)).unwrap(), entries[1..3]);
}

#[test]
fn empty_table_round_trips_meta() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("empty.parquet");
    let mut meta = sample_meta(DIM);
    meta.text_model = None;
    write_memory_parquet(&path, &[], &meta).unwrap();
    assert_eq!(read_memory_parquet(&path).unwrap(), (meta, vec![]));
}

#[test]
fn written_file_is_zstd_compressed() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.parquet");
    write_memory_parquet(&path, &mixed_entries(), &sample_meta(DIM)).unwrap();
    let reader = SerializedFileReader::new(File::open(&path).unwrap()).unwrap();
    let md = reader.metadata();
    assert!(md.num_row_groups() > 0);
    let mut chunks = 0;
    for rg in md.row_groups() {
        for c in rg.columns() {
            assert!(matches!(c.compression(), Compression::ZSTD(_)), "{}: {:?}", c.column_path(), c.compression());
            chunks += 1;
        }
    }
    assert!(chunks >= 20, "every leaf column checked, got {chunks}");
}

#[test]
fn missing_column_is_named_with_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("no_direction.parquet");
    let batch = entries_to_batch(&mixed_entries(), &sample_meta(DIM)).unwrap();
    let idx = batch.schema().index_of(col::DIRECTION).unwrap();
    let keep: Vec<usize> = (0..batch.num_columns()).filter(|&i| i != idx).collect();
    write_raw(&path, &batch.project(&keep).unwrap());
    let err = read_memory_parquet(&path).unwrap_err();
    assert!(matches!(err.root(), SchemaError::MissingColumn { column, .. } if column == "direction"), "{err}");
    let msg = err.to_string();
    assert!(msg.contains("no_direction.parquet") && msg.contains("column \"direction\" is missing"), "{msg}");
}

#[test]
fn wrong_column_type_is_named() {
    let batch = entries_to_batch(&mixed_entries(), &sample_meta(DIM)).unwrap();
    let idx = batch.schema().index_of(col::FRAME_INDEX).unwrap();
    let mut cols = batch.columns().to_vec();
    cols[idx] = Arc::new(StringArray::from(vec!["0"; batch.num_rows()])) as ArrayRef;
    let mut fields: Vec<_> = batch.schema().fields().iter().cloned().collect();
    fields[idx] = Arc::new(arrow::datatypes::Field::new(col::FRAME_INDEX, arrow::datatypes::DataType::Utf8, false));
    let bad = RecordBatch::try_new(Arc::new(arrow::datatypes::Schema::new(fields)), cols).unwrap();
    let err = batch_to_entries(&bad).unwrap_err();
    assert_eq!(err.to_string(), "column \"frame_index\": expected type UInt32, found Utf8");
}

#[test]
fn bad_source_string_is_rejected_on_read() {
    let batch = entries_to_batch(&mixed_entries(), &sample_meta(DIM)).unwrap();
    let idx = batch.schema().index_of(col::SOURCE).unwrap();
    let mut cols = batch.columns().to_vec();
    cols[idx] = Arc::new(StringArray::from(vec!["droid"; batch.num_rows()])) as ArrayRef;
    let bad = RecordBatch::try_new(batch.schema(), cols).unwrap();
    let err = batch_to_entries(&bad).unwrap_err();
    assert!(matches!(&err, SchemaError::UnknownSource { value, .. } if value == "droid"), "{err}");
}

#[test]
fn invalid_entry_is_not_written() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.parquet");
    let mut entries = mixed_entries();
    entries[2].direction = [1.0, 1.0];
    let err = write_memory_parquet(&path, &entries, &sample_meta(DIM)).unwrap_err();
    assert!(matches!(err.root(), SchemaError::Invalid { field: "direction", .. }), "{err}");
    assert!(!path.exists());
    // The table's dim is the meta's: entries of another length are refused.
    let err = write_memory_parquet(&path, &mixed_entries(), &sample_meta(DIM + 1)).unwrap_err();
    assert!(matches!(err.root(), SchemaError::Invalid { field: "embedding", .. }), "{err}");
}

#[test]
fn entry_of_other_embedding_model_is_refused() {
    let mut entries = mixed_entries();
    entries[1].embedding_model = "other-model".into();
    let err = entries_to_batch(&entries, &sample_meta(DIM)).unwrap_err();
    assert!(matches!(err, SchemaError::Invalid { field: "embedding_model", .. }), "{err}");
}

#[test]
fn task_round_trip() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("tasks.parquet");
    let model = ModelInfo { id: "text-m".into(), dim: 3, preprocessing: serde_json::json!({"max_len": 77}) };
    let rows: Vec<TaskRow> = ["Open the drawer.", "Pick up a mug"]
        .iter()
        .enumerate()
        .map(|(i, t)| TaskRow {
            task: t.to_string(),
            task_key: task_key(t),
            text_embedding: vec![i as f32, 0.5, -1.0],
            text_model: "text-m".into(),
        })
        .collect();
    write_task_parquet(&path, &rows, &model).unwrap();
    assert_eq!(read_task_parquet(&path).unwrap(), (model, rows));
}

#[test]
fn memory_file_is_not_a_task_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.parquet");
    write_memory_parquet(&path, &mixed_entries(), &sample_meta(DIM)).unwrap();
    let err = read_task_parquet(&path).unwrap_err();
    assert!(err.to_string().contains("raap.text_model"), "{err}");
}

#[test]
fn missing_file_error_names_it() {
    let err = read_memory_parquet("/nonexistent/dir/m.parquet").unwrap_err();
    assert!(err.to_string().starts_with("/nonexistent/dir/m.parquet: "), "{err}");
}
