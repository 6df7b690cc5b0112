//! Builders and readers for the list and struct columns of schema v1.
//! Builders keep child fields identical to the schema; readers assume `Columns::check` passed.

use std::sync::Arc;

use arrow::array::{
    Array, ArrayRef, AsArray, FixedSizeListArray, Float64Array, ListArray, PrimitiveArray, StructArray, UInt32Array,
};
use arrow::buffer::{NullBuffer, OffsetBuffer, ScalarBuffer};
use arrow::datatypes::{ArrowPrimitiveType, Float32Type, Float64Type, UInt32Type};

use crate::columns::FixedRows;
use crate::schema::{fsl_type, intrinsics_fields, item_field};
use crate::{Intrinsics, SchemaError};

/// `FixedSizeList<T, size>` from row-major `values`; `valid` marks non-null rows (all when `None`).
pub(crate) fn fsl_array<T: ArrowPrimitiveType>(
    size: i32,
    values: Vec<T::Native>,
    valid: Option<Vec<bool>>,
) -> Result<ArrayRef, SchemaError> {
    let values = PrimitiveArray::<T>::new(ScalarBuffer::from(values), None);
    let field = item_field(T::DATA_TYPE);
    let nulls = valid.map(NullBuffer::from);
    Ok(Arc::new(FixedSizeListArray::try_new(field, size, Arc::new(values), nulls)?))
}

/// `List<FixedSizeList<Float32, 2>>` from one point list per row.
pub(crate) fn point_list_array<'a>(rows: impl Iterator<Item = &'a [[f32; 2]]>) -> Result<ArrayRef, SchemaError> {
    let mut lengths = Vec::new();
    let mut flat = Vec::new();
    for pts in rows {
        lengths.push(pts.len());
        flat.extend_from_slice(pts.as_flattened());
    }
    let points = fsl_array::<Float32Type>(2, flat, None)?;
    let field = item_field(fsl_type(arrow::datatypes::DataType::Float32, 2));
    let offsets = OffsetBuffer::from_lengths(lengths);
    Ok(Arc::new(ListArray::try_new(field, offsets, points, None)?))
}

/// Nullable `intrinsics` struct column; null rows get zero placeholders.
pub(crate) fn intrinsics_array<'a>(
    rows: impl Iterator<Item = Option<&'a Intrinsics>>,
) -> Result<ArrayRef, SchemaError> {
    let rows: Vec<Option<&Intrinsics>> = rows.collect();
    let f64_col = |get: fn(&Intrinsics) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|k| k.map_or(0.0, get))))
    };
    let u32_col = |get: fn(&Intrinsics) -> u32| -> ArrayRef {
        Arc::new(UInt32Array::from_iter_values(rows.iter().map(|k| k.map_or(0, get))))
    };
    let children = vec![
        f64_col(|k| k.fx),
        f64_col(|k| k.fy),
        f64_col(|k| k.cx),
        f64_col(|k| k.cy),
        u32_col(|k| k.width),
        u32_col(|k| k.height),
    ];
    let nulls = NullBuffer::from(rows.iter().map(Option::is_some).collect::<Vec<_>>());
    Ok(Arc::new(StructArray::try_new(intrinsics_fields(), children, Some(nulls))?))
}

/// Reads a `List<FixedSizeList<Float32, 2>>` column; `None` if the item types differ.
pub(crate) fn read_point_lists(list: &ListArray) -> Option<Vec<Vec<[f32; 2]>>> {
    let points = FixedRows::new::<Float32Type>(list.values().as_fixed_size_list_opt()?)?;
    let offsets = list.value_offsets();
    Some(offsets.windows(2).map(|w| (w[0] as usize..w[1] as usize).map(|j| points.array(j)).collect()).collect())
}

/// Reads the `intrinsics` struct column; `None` if the child types differ.
pub(crate) fn read_intrinsics(s: &StructArray) -> Option<Vec<Option<Intrinsics>>> {
    let f = |i: usize| Some(s.column(i).as_primitive_opt::<Float64Type>()?.values());
    let u = |i: usize| Some(s.column(i).as_primitive_opt::<UInt32Type>()?.values());
    let (fx, fy, cx, cy) = (f(0)?, f(1)?, f(2)?, f(3)?);
    let (width, height) = (u(4)?, u(5)?);
    Some(
        (0..s.len())
            .map(|i| {
                s.is_valid(i).then(|| Intrinsics {
                    fx: fx[i],
                    fy: fy[i],
                    cx: cx[i],
                    cy: cy[i],
                    width: width[i],
                    height: height[i],
                })
            })
            .collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn point_list_offsets() {
        let a: Vec<[f32; 2]> = vec![[1.0, 2.0]];
        let b: Vec<[f32; 2]> = vec![[3.0, 4.0], [5.0, 6.0]];
        let arr = point_list_array([a.as_slice(), b.as_slice()].into_iter()).unwrap();
        let list = arr.as_list::<i32>();
        assert_eq!(list.value_offsets(), &[0, 1, 3]);
        assert_eq!(read_point_lists(list).unwrap(), vec![a, b.clone()]);
        // Slicing must respect offsets.
        assert_eq!(read_point_lists(&list.slice(1, 1)).unwrap(), vec![b]);
    }

    #[test]
    fn intrinsics_nulls() {
        let k = Intrinsics { fx: 1.0, fy: 2.0, cx: 3.0, cy: 4.0, width: 5, height: 6 };
        let arr = intrinsics_array([Some(&k), None].into_iter()).unwrap();
        assert!(arr.is_valid(0) && arr.is_null(1));
        assert_eq!(read_intrinsics(arr.as_struct()).unwrap(), vec![Some(k), None]);
    }
}
