#![allow(dead_code)] // each test binary uses a different part
//! A small real memory for the CLI tests: photo crops with known contacts and directions, embedded with the
//! real DINOv2, indexed with the real MiniLM task filter, and an (untrained) predictor checkpoint.

use std::path::{Path, PathBuf};

use raap_index::{BuildOptions, build_index};
use raap_models::{BertTextEncoder, ImageEncoder, OnnxImageEncoder, TextEncoder};
use raap_predictor::{AlignmentModel, CheckpointConfig, ModelConfig, save_checkpoint};
use raap_schemas::{CropBox, MemoryEntry, MemoryMeta, MemoryWriter, Source, TaskRow, entry_id, task_key};

pub const PHOTOS: &[(&str, &str)] = &[
    ("coffee.png", "pick up the mug"),
    ("chelsea.png", "pick up the mug"),
    ("astronaut.png", "open the drawer"),
    ("rocket.jpg", "open the drawer"),
    ("motorcycle_left.png", "open the drawer"),
];

pub fn photo_path(name: &str) -> PathBuf {
    raap_models::home::raap_home().expect("run `make setup`").join("data/photos").join(name)
}

pub fn photo(name: &str) -> image::RgbImage {
    let img = image::open(photo_path(name)).unwrap().to_rgb8();
    image::imageops::resize(&img, 240, 180, image::imageops::FilterType::Triangle)
}

fn png(img: &image::RgbImage) -> Vec<u8> {
    raap_geometry::png::encode(img).unwrap()
}

/// Builds memory + index + checkpoint in `dir`; returns the memory folder (checkpoint at memory/checkpoint).
pub fn build(dir: &Path) -> PathBuf {
    let memory = dir.join("memory");
    let enc = OnnxImageEncoder::default_dinov2().unwrap();
    let text = BertTextEncoder::default_minilm().unwrap();
    let imgs: Vec<_> = PHOTOS.iter().map(|(p, _)| photo(p)).collect();
    let feats = enc.encode(&imgs.iter().collect::<Vec<_>>()).unwrap();
    let entries: Vec<MemoryEntry> = PHOTOS
        .iter()
        .zip(&imgs)
        .zip(feats)
        .enumerate()
        .map(|(i, (((name, task), img), f))| {
            let (w, h) = img.dimensions();
            let episode = format!("photos/{name}");
            let c = [w as f32 * 0.4, h as f32 * 0.6];
            MemoryEntry {
                entry_id: entry_id(Source::Sim, &episode, 0),
                source: Source::Sim,
                episode_id: episode,
                frame_index: 0,
                task: task.to_string(),
                task_key: task_key(task),
                object_category: None,
                crop_png: png(img),
                crop_box: CropBox { x0: 0, y0: 0, x1: w, y1: h },
                mask_png: None,
                contact_frame_px: c,
                contact_crop_px: c,
                direction: if i % 2 == 0 { [1.0, 0.0] } else { [0.0, -1.0] },
                trajectory_px: vec![c, [c[0] + 10.0, c[1]]],
                embedding: f.global,
                embedding_model: enc.info().id,
                frame_png: None,
                depth_png: None,
                intrinsics: None,
                world_from_camera: None,
            }
        })
        .collect();
    let meta = MemoryMeta::new(enc.info(), Some(text.info()));
    let mut w = MemoryWriter::open(&memory, &meta).unwrap();
    w.add_part(&entries).unwrap();
    let tasks: Vec<&str> = vec!["pick up the mug", "open the drawer"];
    let rows: Vec<TaskRow> = tasks
        .iter()
        .zip(text.encode(&tasks).unwrap())
        .map(|(t, e)| TaskRow {
            task: t.to_string(),
            task_key: task_key(t),
            text_embedding: e,
            text_model: text.info().id,
        })
        .collect();
    w.set_tasks(&rows, &text.info()).unwrap();
    w.commit().unwrap();
    build_index(&memory, &text, &BuildOptions::default()).unwrap();
    let cfg = ModelConfig { n_layers: 1, d_model: 32, n_heads: 2, ..ModelConfig::cpu_default() };
    let model = AlignmentModel::new(cfg.clone(), 7).unwrap();
    let ckpt = CheckpointConfig {
        model: cfg.clone(),
        backbone_id: enc.info().id,
        // The 16×16 DINOv2 grid pooled down to the model's token count.
        token_pool: (256.0 / cfg.n_tokens as f64).sqrt().round() as usize,
        training: serde_json::json!({"note": "untrained: CLI plumbing tests only"}),
        text_model_id: None,
    };
    save_checkpoint(&memory.join("checkpoint"), &model, &ckpt).unwrap();
    memory
}

/// A built memory in a temp folder and a query image: the coffee photo flipped, so its own entry is the
/// nearest but not identical.
pub struct Fixture {
    pub _dir: tempfile::TempDir,
    pub memory: String,
    pub query: String,
    pub root: PathBuf,
}

pub fn fixture() -> Fixture {
    let dir = tempfile::tempdir().unwrap();
    let memory = build(dir.path());
    let q = image::imageops::flip_horizontal(&photo("coffee.png"));
    let query = dir.path().join("query.png");
    q.save(&query).unwrap();
    Fixture {
        root: dir.path().to_path_buf(),
        memory: memory.display().to_string(),
        query: query.display().to_string(),
        _dir: dir,
    }
}
