//! Across crates: real photos embedded by the default image encoder become validated memory entries in a
//! Parquet file, which reads back and answers a nearest-neighbour query by the right entry.

use raap_models::{ImageEncoder, OnnxImageEncoder, similarity::cosine};
use raap_schemas::{
    CropBox, MemoryEntry, MemoryMeta, SchemaError, Source, entry_id, read_memory_parquet, task_key,
    write_memory_parquet,
};

const PHOTOS: &[(&str, &str)] =
    &[("coffee.png", "pick up the mug"), ("chelsea.png", "pet the cat"), ("rocket.jpg", "open the hatch")];

fn photo(name: &str) -> image::RgbImage {
    let path = raap_models::home::raap_home().unwrap().join("data/photos").join(name);
    image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8()
}

fn png(img: &image::RgbImage) -> Vec<u8> {
    raap_geometry::png::encode(img).unwrap()
}

#[test]
fn embedded_photos_round_trip_through_parquet_and_retrieve() {
    let enc = OnnxImageEncoder::default_dinov2().expect("run `make setup`");
    let images: Vec<_> = PHOTOS.iter().map(|(p, _)| photo(p)).collect();
    let feats = enc.encode(&images.iter().collect::<Vec<_>>()).unwrap();
    let entries: Vec<MemoryEntry> = PHOTOS
        .iter()
        .zip(&images)
        .zip(feats)
        .enumerate()
        .map(|(i, (((name, task), img), f))| {
            let (w, h) = img.dimensions();
            let episode = format!("photos/{name}");
            MemoryEntry {
                entry_id: entry_id(Source::Sim, &episode, i as u32),
                source: Source::Sim,
                episode_id: episode,
                frame_index: i as u32,
                task: task.to_string(),
                task_key: task_key(task),
                object_category: None,
                crop_png: png(img),
                crop_box: CropBox { x0: 0, y0: 0, x1: w, y1: h },
                mask_png: None,
                contact_frame_px: [w as f32 / 2.0, h as f32 / 2.0],
                contact_crop_px: [w as f32 / 2.0, h as f32 / 2.0],
                direction: [0.6, -0.8],
                trajectory_px: vec![[w as f32 / 2.0, h as f32 / 2.0], [w as f32 / 2.0 + 6.0, h as f32 / 2.0 - 8.0]],
                embedding: f.global,
                embedding_model: enc.info().id,
                frame_png: None,
                depth_png: None,
                intrinsics: None,
                world_from_camera: None,
            }
        })
        .collect();
    let meta = MemoryMeta::new(enc.info(), None);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("memory.parquet");
    write_memory_parquet(&path, &entries, &meta).unwrap();
    let (meta_back, back) = read_memory_parquet(&path).unwrap();
    assert_eq!(meta_back, meta);
    assert_eq!(back, entries);

    // A flipped view of the cat finds the cat entry.
    let query = enc.encode(&[&image::imageops::flip_horizontal(&images[1])]).unwrap().remove(0);
    let best =
        back.iter().max_by(|a, b| cosine(&query.global, &a.embedding).total_cmp(&cosine(&query.global, &b.embedding)));
    assert_eq!(best.unwrap().task, "pet the cat");

    // An embedding of another length than the memory's model is refused before anything is written.
    let mut wrong = entries.clone();
    wrong[0].embedding.truncate(100);
    let bad = dir.path().join("bad.parquet");
    let err = write_memory_parquet(&bad, &wrong, &meta).unwrap_err();
    assert!(matches!(err.root(), SchemaError::Invalid { field: "embedding", .. }), "{err}");
    assert!(!bad.exists());
}
