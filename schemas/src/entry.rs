//! One affordance-memory entry: an object crop, its embedding, the task and the observed contact/motion.

use serde::{Deserialize, Serialize};

use crate::{CropBox, Intrinsics, Source};

/// One row of the memory table (schema v1). Pixel coordinates use image axes: x right, y down.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemoryEntry {
    /// `entry_id(source, episode_id, frame_index)`.
    pub entry_id: String,
    pub source: Source,
    pub episode_id: String,
    pub frame_index: u32,
    /// Task text as given by the dataset.
    pub task: String,
    /// `task_key(task)`.
    pub task_key: String,
    pub object_category: Option<String>,
    /// PNG bytes of the object crop.
    pub crop_png: Vec<u8>,
    /// Where the crop lies in the full frame.
    pub crop_box: CropBox,
    /// PNG bytes of the object mask, crop-sized.
    pub mask_png: Option<Vec<u8>>,
    /// Contact point in full-frame pixels.
    pub contact_frame_px: [f32; 2],
    /// Contact point in crop pixels.
    pub contact_crop_px: [f32; 2],
    /// Unit vector of the post-contact motion's dominant direction.
    pub direction: [f32; 2],
    /// Post-contact contact path in full-frame pixels, in time order.
    pub trajectory_px: Vec<[f32; 2]>,
    /// Image embedding of the crop.
    pub embedding: Vec<f32>,
    /// Id of the model that produced `embedding`.
    pub embedding_model: String,
    /// PNG bytes of the full frame.
    pub frame_png: Option<Vec<u8>>,
    /// 16-bit PNG depth in millimetres, frame-sized.
    pub depth_png: Option<Vec<u8>>,
    pub intrinsics: Option<Intrinsics>,
    /// Row-major 4×4 camera-to-world pose, metres.
    pub world_from_camera: Option<[f64; 16]>,
}

/// The 8-byte signature every PNG file starts with.
pub const PNG_SIGNATURE: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
