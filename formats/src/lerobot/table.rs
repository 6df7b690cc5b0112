//! One Parquet file read into a single Arrow batch (only the columns asked for), with typed getters that
//! accept the types LeRobot's writers produce: any integer or float width, `list`, `large_list` and
//! `fixed_size_list` vectors (HF `Sequence`), and scalars for one-element features (LeRobot stores shape
//! `[1]` features as plain values).

use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use arrow::array::{Array, ArrayRef, AsArray, RecordBatch, RecordBatchReader};
use arrow::compute::{cast, concat_batches};
use arrow::datatypes::{DataType, Field, Float64Type, Int64Type};
use parquet::arrow::ProjectionMask;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;

/// A read table; getters return `String` reasons for the caller to name the file and column.
#[derive(Debug, Clone)]
pub struct Table {
    batch: RecordBatch,
}

impl Table {
    /// Reads `columns` (those present; absent ones are simply missing from the table) of `path`.
    pub fn read(path: &Path, columns: &[&str]) -> Result<Table, String> {
        let file = std::fs::File::open(path).map_err(|e| e.to_string())?;
        let builder = ParquetRecordBatchReaderBuilder::try_new(file).map_err(|e| format!("not Parquet: {e}"))?;
        let roots: Vec<usize> = builder
            .parquet_schema()
            .root_schema()
            .get_fields()
            .iter()
            .enumerate()
            .filter(|(_, f)| columns.contains(&f.name()))
            .map(|(i, _)| i)
            .collect();
        let mask = ProjectionMask::roots(builder.parquet_schema(), roots);
        let reader = builder.with_projection(mask).build().map_err(|e| format!("Parquet: {e}"))?;
        let schema = reader.schema();
        let batches = reader.collect::<Result<Vec<_>, _>>().map_err(|e| format!("Parquet: {e}"))?;
        let batch = concat_batches(&schema, &batches).map_err(|e| format!("Arrow: {e}"))?;
        Ok(Table { batch })
    }

    pub fn rows(&self) -> usize {
        self.batch.num_rows()
    }

    pub fn has(&self, name: &str) -> bool {
        self.batch.column_by_name(name).is_some()
    }

    fn column(&self, name: &str, rows: &Range<usize>) -> Result<ArrayRef, String> {
        let col = self.batch.column_by_name(name).ok_or_else(|| "column missing".to_string())?;
        if rows.end > col.len() {
            return Err(format!("rows {rows:?} past the table's {} rows", col.len()));
        }
        let col = col.slice(rows.start, rows.len());
        if col.null_count() > 0 {
            let row = (0..col.len()).find(|&i| col.is_null(i)).unwrap_or(0) + rows.start;
            return Err(format!("null at row {row}"));
        }
        Ok(col)
    }

    pub fn i64s(&self, name: &str, rows: Range<usize>) -> Result<Vec<i64>, String> {
        let col = self.column(name, &rows)?;
        let ints = cast(&col, &DataType::Int64).map_err(|e| format!("{} is not an integer: {e}", col.data_type()))?;
        Ok(ints.as_primitive::<Int64Type>().values().to_vec())
    }

    /// `width` numbers per row: a list column, or a plain number column when `width` is 1.
    pub fn f64_rows(&self, name: &str, rows: Range<usize>, width: usize) -> Result<Vec<Vec<f64>>, String> {
        let col = self.column(name, &rows)?;
        let list_of_f64 = DataType::List(Arc::new(Field::new_list_field(DataType::Float64, true)));
        let is_list =
            matches!(col.data_type(), DataType::List(_) | DataType::LargeList(_) | DataType::FixedSizeList(..));
        if !is_list {
            if width != 1 {
                return Err(format!("{} where a list of {width} numbers was expected", col.data_type()));
            }
            let v = cast(&col, &DataType::Float64).map_err(|e| format!("{} is not a number: {e}", col.data_type()))?;
            return Ok(v.as_primitive::<Float64Type>().values().iter().map(|&x| vec![x]).collect());
        }
        let lists =
            cast(&col, &list_of_f64).map_err(|e| format!("{} is not a list of numbers: {e}", col.data_type()))?;
        let lists = lists.as_list::<i32>();
        let values = lists.values().as_primitive::<Float64Type>();
        if values.null_count() > 0 {
            return Err("null inside a list".into());
        }
        let offsets = lists.value_offsets();
        (0..lists.len())
            .map(|i| {
                let (a, b) = (offsets[i] as usize, offsets[i + 1] as usize);
                if b - a != width {
                    return Err(format!("row {} has {} numbers, expected {width}", rows.start + i, b - a));
                }
                Ok(values.values()[a..b].to_vec())
            })
            .collect()
    }

    /// One number per row (shape `[1]`: a scalar column or a one-element list).
    pub fn f64s(&self, name: &str, rows: Range<usize>) -> Result<Vec<f64>, String> {
        Ok(self.f64_rows(name, rows, 1)?.into_iter().map(|r| r[0]).collect())
    }

    /// `N` numbers per row as arrays.
    pub fn f64_arrays<const N: usize>(&self, name: &str, rows: Range<usize>) -> Result<Vec<[f64; N]>, String> {
        Ok(self.f64_rows(name, rows, N)?.into_iter().map(|r| r.try_into().expect("width checked")).collect())
    }

    pub fn strings(&self, name: &str, rows: Range<usize>) -> Result<Vec<String>, String> {
        let col = self.column(name, &rows)?;
        let s = cast(&col, &DataType::Utf8).map_err(|e| format!("{} is not text: {e}", col.data_type()))?;
        Ok(s.as_string::<i32>().iter().map(|v| v.unwrap_or_default().to_string()).collect())
    }

    /// A list of texts per row (the episode table's `tasks`).
    pub fn string_lists(&self, name: &str, rows: Range<usize>) -> Result<Vec<Vec<String>>, String> {
        let col = self.column(name, &rows)?;
        let to = DataType::List(Arc::new(Field::new_list_field(DataType::Utf8, true)));
        let lists = cast(&col, &to).map_err(|e| format!("{} is not a list of text: {e}", col.data_type()))?;
        let lists = lists.as_list::<i32>();
        Ok((0..lists.len())
            .map(|i| {
                let v = lists.value(i);
                v.as_string::<i32>().iter().map(|s| s.unwrap_or_default().to_string()).collect()
            })
            .collect())
    }
}
