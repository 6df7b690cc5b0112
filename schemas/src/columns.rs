//! Checked access to a record batch's columns: presence, type and nulls, with errors naming the column.

use arrow::array::{
    Array, ArrayRef, AsArray, BinaryArray, FixedSizeListArray, ListArray, StringArray, StructArray, UInt32Array,
};
use arrow::datatypes::{ArrowPrimitiveType, DataType, Schema};
use arrow::record_batch::RecordBatch;

use crate::SchemaError;

/// A batch whose columns have been checked against an expected schema.
pub(crate) struct Columns<'a> {
    batch: &'a RecordBatch,
    expected: &'a Schema,
}

impl<'a> Columns<'a> {
    /// Checks every expected column exists with a matching type (child field names aside)
    /// and, where the schema says non-null, holds no nulls.
    pub(crate) fn check(batch: &'a RecordBatch, expected: &'a Schema) -> Result<Self, SchemaError> {
        for field in expected.fields() {
            let name = field.name();
            let Some(array) = batch.column_by_name(name) else {
                return Err(SchemaError::MissingColumn {
                    column: name.clone(),
                    expected: field.data_type().to_string(),
                });
            };
            if !array.data_type().equals_datatype(field.data_type()) {
                return Err(SchemaError::ColumnType {
                    column: name.clone(),
                    expected: field.data_type().to_string(),
                    found: array.data_type().to_string(),
                });
            }
            if !field.is_nullable() && array.null_count() > 0 {
                return Err(SchemaError::ColumnData {
                    column: name.clone(),
                    reason: format!("{} nulls in a non-nullable column", array.null_count()),
                });
            }
        }
        Ok(Columns { batch, expected })
    }

    fn array(&self, name: &str) -> &'a ArrayRef {
        self.batch.column_by_name(name).expect("checked in Columns::check")
    }

    /// Error for a downcast that `check` should have made impossible.
    pub(crate) fn wrong_type(&self, name: &str) -> SchemaError {
        let expected = self.expected.field_with_name(name).map(|f| f.data_type().to_string());
        SchemaError::ColumnType {
            column: name.to_string(),
            expected: expected.unwrap_or_else(|_| "unknown".into()),
            found: self.array(name).data_type().to_string(),
        }
    }

    pub(crate) fn strings(&self, name: &str) -> Result<&'a StringArray, SchemaError> {
        self.array(name).as_string_opt::<i32>().ok_or_else(|| self.wrong_type(name))
    }

    pub(crate) fn binaries(&self, name: &str) -> Result<&'a BinaryArray, SchemaError> {
        self.array(name).as_binary_opt::<i32>().ok_or_else(|| self.wrong_type(name))
    }

    pub(crate) fn u32s(&self, name: &str) -> Result<&'a UInt32Array, SchemaError> {
        self.array(name).as_primitive_opt::<arrow::datatypes::UInt32Type>().ok_or_else(|| self.wrong_type(name))
    }

    pub(crate) fn structs(&self, name: &str) -> Result<&'a StructArray, SchemaError> {
        self.array(name).as_struct_opt().ok_or_else(|| self.wrong_type(name))
    }

    pub(crate) fn lists(&self, name: &str) -> Result<&'a ListArray, SchemaError> {
        self.array(name).as_list_opt::<i32>().ok_or_else(|| self.wrong_type(name))
    }

    /// A fixed-size list column of primitives, for row-wise slicing with [`FixedRows::row`].
    pub(crate) fn fixed<T: ArrowPrimitiveType>(&self, name: &str) -> Result<FixedRows<'a, T::Native>, SchemaError> {
        let list = self.array(name).as_fixed_size_list_opt().ok_or_else(|| self.wrong_type(name))?;
        FixedRows::new::<T>(list).ok_or_else(|| self.wrong_type(name))
    }
}

/// Row view over a `FixedSizeList<primitive>` array.
pub(crate) struct FixedRows<'a, N> {
    list: &'a FixedSizeListArray,
    values: &'a [N],
}

impl<'a, N: arrow::datatypes::ArrowNativeType> FixedRows<'a, N> {
    pub(crate) fn new<T: ArrowPrimitiveType<Native = N>>(list: &'a FixedSizeListArray) -> Option<Self> {
        let values: &[N] = list.values().as_primitive_opt::<T>()?.values();
        Some(FixedRows { list, values })
    }

    pub(crate) fn is_null(&self, row: usize) -> bool {
        self.list.is_null(row)
    }

    /// The `size` values of `row` (placeholders when the row is null).
    pub(crate) fn row(&self, row: usize) -> &'a [N] {
        let start = self.list.value_offset(row) as usize;
        &self.values[start..start + self.list.value_length() as usize]
    }

    /// `row` as an array of exactly `K` values; `check` guarantees the list size.
    pub(crate) fn array<const K: usize>(&self, row: usize) -> [N; K] {
        self.row(row).try_into().expect("list size checked against schema")
    }
}

/// The list size of the `FixedSizeList<Float32, dim>` column `name`, which sets a table's dim;
/// an error naming the column if it is absent or of another type.
pub(crate) fn embedding_dim(batch: &RecordBatch, name: &str) -> Result<usize, SchemaError> {
    let expected = "FixedSizeList(dim x non-null Float32)".to_string();
    let schema = batch.schema();
    let field = schema
        .field_with_name(name)
        .map_err(|_| SchemaError::MissingColumn { column: name.to_string(), expected: expected.clone() })?;
    match field.data_type() {
        DataType::FixedSizeList(_, n) if *n >= 0 => Ok(*n as usize),
        other => Err(SchemaError::ColumnType { column: name.to_string(), expected, found: other.to_string() }),
    }
}
