//! Small valid entries for tests here and in other crates (no real images: PNG signature + bytes).

use crate::{CropBox, Intrinsics, MemoryEntry, MemoryMeta, ModelInfo, PNG_SIGNATURE, Source, entry_id, task_key};

/// Fake PNG bytes: the signature followed by `payload`; enough for a crate that never decodes.
pub fn fake_png(payload: &[u8]) -> Vec<u8> {
    [&PNG_SIGNATURE[..], payload].concat()
}

/// A valid entry, distinct per `i`, with every optional field present.
pub fn sample_entry(i: u32, dim: usize) -> MemoryEntry {
    let source = Source::Sim;
    let episode_id = format!("ep_{i:04}");
    let frame_index = i * 10;
    let task = "Open the drawer.".to_string();
    let crop_box = CropBox { x0: 100 + i, y0: 50, x1: 164 + i, y1: 114 };
    let mut pose = [0.0; 16];
    for d in 0..4 {
        pose[d * 5] = 1.0;
    }
    pose[3] = 0.25 * f64::from(i);
    MemoryEntry {
        entry_id: entry_id(source, &episode_id, frame_index),
        source,
        episode_id,
        frame_index,
        task_key: task_key(&task),
        task,
        object_category: Some("drawer".into()),
        crop_png: fake_png(&[i as u8, 1, 2, 3]),
        crop_box,
        mask_png: Some(fake_png(b"mask")),
        contact_frame_px: [crop_box.x0 as f32 + 10.5, 60.25],
        contact_crop_px: [10.5, 10.25],
        direction: [0.6, 0.8],
        trajectory_px: vec![[110.5, 60.25], [113.5, 64.25], [116.5, 68.25 + i as f32]],
        embedding: (0..dim).map(|j| (i as f32 + j as f32) / dim as f32).collect(),
        embedding_model: "test-image-model".into(),
        frame_png: Some(fake_png(b"frame")),
        depth_png: Some(fake_png(b"depth16")),
        intrinsics: Some(Intrinsics { fx: 520.0, fy: 521.5, cx: 319.5, cy: 239.5, width: 640, height: 480 }),
        world_from_camera: Some(pose),
    }
}

/// Metadata matching [`sample_entry`]'s embedding model.
pub fn sample_meta(dim: usize) -> MemoryMeta {
    MemoryMeta::new(
        ModelInfo {
            id: "test-image-model".into(),
            dim,
            preprocessing: serde_json::json!({"resize": 224, "mean": [0.5, 0.5, 0.5]}),
        },
        Some(ModelInfo { id: "test-text-model".into(), dim: 8, preprocessing: serde_json::json!(null) }),
    )
}
