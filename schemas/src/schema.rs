//! Arrow schema v1 of the memory table, plus the type helpers both tables share.

use std::sync::Arc;

use arrow::datatypes::{DataType, Field, FieldRef, Fields, Schema};

/// Column names of the memory table; equal to the [`crate::MemoryEntry`] field names.
pub mod col {
    pub const ENTRY_ID: &str = "entry_id";
    pub const SOURCE: &str = "source";
    pub const EPISODE_ID: &str = "episode_id";
    pub const FRAME_INDEX: &str = "frame_index";
    pub const TASK: &str = "task";
    pub const TASK_KEY: &str = "task_key";
    pub const OBJECT_CATEGORY: &str = "object_category";
    pub const CROP_PNG: &str = "crop_png";
    pub const CROP_BOX: &str = "crop_box";
    pub const MASK_PNG: &str = "mask_png";
    pub const CONTACT_FRAME_PX: &str = "contact_frame_px";
    pub const CONTACT_CROP_PX: &str = "contact_crop_px";
    pub const DIRECTION: &str = "direction";
    pub const TRAJECTORY_PX: &str = "trajectory_px";
    pub const EMBEDDING: &str = "embedding";
    pub const EMBEDDING_MODEL: &str = "embedding_model";
    pub const FRAME_PNG: &str = "frame_png";
    pub const DEPTH_PNG: &str = "depth_png";
    pub const INTRINSICS: &str = "intrinsics";
    pub const WORLD_FROM_CAMERA: &str = "world_from_camera";
}

/// Child field of every list column. Arrays and schema must build it the same way,
/// since `RecordBatch` compares child fields exactly.
pub(crate) fn item_field(data_type: DataType) -> FieldRef {
    Arc::new(Field::new("item", data_type, false))
}

/// `FixedSizeList<inner, size>` with non-null items.
pub(crate) fn fsl_type(inner: DataType, size: i32) -> DataType {
    DataType::FixedSizeList(item_field(inner), size)
}

/// `List<inner>` with non-null items.
pub(crate) fn list_type(inner: DataType) -> DataType {
    DataType::List(item_field(inner))
}

/// Fields of the `intrinsics` struct column.
pub(crate) fn intrinsics_fields() -> Fields {
    Fields::from(vec![
        Field::new("fx", DataType::Float64, false),
        Field::new("fy", DataType::Float64, false),
        Field::new("cx", DataType::Float64, false),
        Field::new("cy", DataType::Float64, false),
        Field::new("width", DataType::UInt32, false),
        Field::new("height", DataType::UInt32, false),
    ])
}

/// Embedding dimensions as Arrow's `i32` list size; dims beyond `i32` are not representable.
pub(crate) fn dim_i32(dim: usize) -> i32 {
    i32::try_from(dim).expect("embedding dim fits in i32")
}

/// Arrow schema v1 of the memory table, without metadata (see [`crate::MemoryMeta`]).
pub fn memory_schema(dim: usize) -> Schema {
    use DataType::{Binary, Float32, Float64, UInt32, Utf8};
    let point = fsl_type(Float32, 2);
    Schema::new(vec![
        Field::new(col::ENTRY_ID, Utf8, false),
        Field::new(col::SOURCE, Utf8, false),
        Field::new(col::EPISODE_ID, Utf8, false),
        Field::new(col::FRAME_INDEX, UInt32, false),
        Field::new(col::TASK, Utf8, false),
        Field::new(col::TASK_KEY, Utf8, false),
        Field::new(col::OBJECT_CATEGORY, Utf8, true),
        Field::new(col::CROP_PNG, Binary, false),
        Field::new(col::CROP_BOX, fsl_type(UInt32, 4), false),
        Field::new(col::MASK_PNG, Binary, true),
        Field::new(col::CONTACT_FRAME_PX, point.clone(), false),
        Field::new(col::CONTACT_CROP_PX, point.clone(), false),
        Field::new(col::DIRECTION, point.clone(), false),
        Field::new(col::TRAJECTORY_PX, list_type(point), false),
        Field::new(col::EMBEDDING, fsl_type(Float32, dim_i32(dim)), false),
        Field::new(col::EMBEDDING_MODEL, Utf8, false),
        Field::new(col::FRAME_PNG, Binary, true),
        Field::new(col::DEPTH_PNG, Binary, true),
        Field::new(col::INTRINSICS, DataType::Struct(intrinsics_fields()), true),
        Field::new(col::WORLD_FROM_CAMERA, fsl_type(Float64, 16), true),
    ])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn memory_schema_shape() {
        let s = memory_schema(512);
        assert_eq!(s.fields().len(), 20);
        let emb = s.field_with_name(col::EMBEDDING).unwrap();
        assert_eq!(emb.data_type(), &fsl_type(DataType::Float32, 512));
        let nullable: Vec<&str> = s.fields().iter().filter(|f| f.is_nullable()).map(|f| f.name().as_str()).collect();
        assert_eq!(
            nullable,
            [
                col::OBJECT_CATEGORY,
                col::MASK_PNG,
                col::FRAME_PNG,
                col::DEPTH_PNG,
                col::INTRINSICS,
                col::WORLD_FROM_CAMERA
            ]
        );
        assert_eq!(
            s.field_with_name(col::TRAJECTORY_PX).unwrap().data_type().to_string(),
            "List(non-null FixedSizeList(2 x non-null Float32))"
        );
    }
}
