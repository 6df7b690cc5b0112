//! Conversion between [`MemoryEntry`] slices and Arrow record batches of schema v1.

use std::sync::Arc;

use arrow::array::{Array, ArrayRef, BinaryArray, StringArray, UInt32Array};
use arrow::datatypes::{Float32Type, Float64Type, UInt32Type};
use arrow::record_batch::RecordBatch;

use crate::arrays::{fsl_array, intrinsics_array, point_list_array, read_intrinsics, read_point_lists};
use crate::columns::{Columns, embedding_dim};
use crate::schema::{col, dim_i32, memory_schema};
use crate::{CropBox, MemoryEntry, MemoryMeta, SchemaError};

/// Validates every entry against `meta` and builds one batch whose schema carries `meta`.
pub fn entries_to_batch(entries: &[MemoryEntry], meta: &MemoryMeta) -> Result<RecordBatch, SchemaError> {
    let dim = meta.embedding_model.dim;
    for e in entries {
        e.validate(dim)?;
        if e.embedding_model != meta.embedding_model.id {
            return Err(SchemaError::Invalid {
                entry_id: e.entry_id.clone(),
                field: "embedding_model",
                reason: format!("{:?}, but the table's model is {:?}", e.embedding_model, meta.embedding_model.id),
            });
        }
    }
    let schema = memory_schema(dim).with_metadata(meta.to_schema_metadata());

    let strs = |get: fn(&MemoryEntry) -> &str| -> ArrayRef {
        Arc::new(StringArray::from_iter_values(entries.iter().map(get)))
    };
    let bins = |get: fn(&MemoryEntry) -> Option<&[u8]>| -> ArrayRef {
        Arc::new(BinaryArray::from_iter(entries.iter().map(get)))
    };
    let points =
        |get: fn(&MemoryEntry) -> [f32; 2]| fsl_array::<Float32Type>(2, entries.iter().flat_map(get).collect(), None);
    let poses: Vec<f64> = entries.iter().flat_map(|e| e.world_from_camera.unwrap_or([0.0; 16])).collect();
    let pose_valid = entries.iter().map(|e| e.world_from_camera.is_some()).collect();

    let columns: Vec<ArrayRef> = vec![
        strs(|e| &e.entry_id),
        strs(|e| e.source.as_str()),
        strs(|e| &e.episode_id),
        Arc::new(UInt32Array::from_iter_values(entries.iter().map(|e| e.frame_index))),
        strs(|e| &e.task),
        strs(|e| &e.task_key),
        Arc::new(StringArray::from_iter(entries.iter().map(|e| e.object_category.as_deref()))),
        bins(|e| Some(&e.crop_png)),
        fsl_array::<UInt32Type>(4, entries.iter().flat_map(|e| e.crop_box.to_array()).collect(), None)?,
        bins(|e| e.mask_png.as_deref()),
        points(|e| e.contact_frame_px)?,
        points(|e| e.contact_crop_px)?,
        points(|e| e.direction)?,
        point_list_array(entries.iter().map(|e| e.trajectory_px.as_slice()))?,
        fsl_array::<Float32Type>(
            dim_i32(dim),
            entries.iter().flat_map(|e| e.embedding.iter().copied()).collect(),
            None,
        )?,
        strs(|e| &e.embedding_model),
        bins(|e| e.frame_png.as_deref()),
        bins(|e| e.depth_png.as_deref()),
        intrinsics_array(entries.iter().map(|e| e.intrinsics.as_ref()))?,
        fsl_array::<Float64Type>(16, poses, Some(pose_valid))?,
    ];
    Ok(RecordBatch::try_new(Arc::new(schema), columns)?)
}

/// Reads entries back, checking each column's presence, type and nulls. Does not validate
/// entries (see [`MemoryEntry::validate`]) nor read metadata (see [`MemoryMeta::from_schema`]).
pub fn batch_to_entries(batch: &RecordBatch) -> Result<Vec<MemoryEntry>, SchemaError> {
    // The embedding size is per table; take it from the batch, then demand the rest of v1.
    let dim = embedding_dim(batch, col::EMBEDDING)?;
    let expected = memory_schema(dim);
    let c = Columns::check(batch, &expected)?;

    let entry_id = c.strings(col::ENTRY_ID)?;
    let source = c.strings(col::SOURCE)?;
    let episode_id = c.strings(col::EPISODE_ID)?;
    let frame_index = c.u32s(col::FRAME_INDEX)?;
    let task = c.strings(col::TASK)?;
    let task_key = c.strings(col::TASK_KEY)?;
    let category = c.strings(col::OBJECT_CATEGORY)?;
    let crop_png = c.binaries(col::CROP_PNG)?;
    let crop_box = c.fixed::<UInt32Type>(col::CROP_BOX)?;
    let mask_png = c.binaries(col::MASK_PNG)?;
    let contact_frame = c.fixed::<Float32Type>(col::CONTACT_FRAME_PX)?;
    let contact_crop = c.fixed::<Float32Type>(col::CONTACT_CROP_PX)?;
    let direction = c.fixed::<Float32Type>(col::DIRECTION)?;
    let trajectory = c.lists(col::TRAJECTORY_PX)?;
    let embedding = c.fixed::<Float32Type>(col::EMBEDDING)?;
    let embedding_model = c.strings(col::EMBEDDING_MODEL)?;
    let frame_png = c.binaries(col::FRAME_PNG)?;
    let depth_png = c.binaries(col::DEPTH_PNG)?;
    let intrinsics = c.structs(col::INTRINSICS)?;
    let pose = c.fixed::<Float64Type>(col::WORLD_FROM_CAMERA)?;

    let mut trajectory = read_point_lists(trajectory).ok_or_else(|| c.wrong_type(col::TRAJECTORY_PX))?;
    let intrinsics = read_intrinsics(intrinsics).ok_or_else(|| c.wrong_type(col::INTRINSICS))?;

    let opt_bytes = |a: &BinaryArray, i: usize| a.is_valid(i).then(|| a.value(i).to_vec());
    (0..batch.num_rows())
        .map(|i| {
            Ok(MemoryEntry {
                entry_id: entry_id.value(i).to_string(),
                source: source.value(i).parse()?,
                episode_id: episode_id.value(i).to_string(),
                frame_index: frame_index.value(i),
                task: task.value(i).to_string(),
                task_key: task_key.value(i).to_string(),
                object_category: category.is_valid(i).then(|| category.value(i).to_string()),
                crop_png: crop_png.value(i).to_vec(),
                crop_box: CropBox::from_array(crop_box.array(i)),
                mask_png: opt_bytes(mask_png, i),
                contact_frame_px: contact_frame.array(i),
                contact_crop_px: contact_crop.array(i),
                direction: direction.array(i),
                trajectory_px: std::mem::take(&mut trajectory[i]),
                embedding: embedding.row(i).to_vec(),
                embedding_model: embedding_model.value(i).to_string(),
                frame_png: opt_bytes(frame_png, i),
                depth_png: opt_bytes(depth_png, i),
                intrinsics: intrinsics[i],
                world_from_camera: (!pose.is_null(i)).then(|| pose.array(i)),
            })
        })
        .collect()
}
