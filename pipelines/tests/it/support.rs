//! Test memories with real embeddings: crops of the set-up's test photos embedded by DINOv2, tasks by MiniLM,
//! written as real memory folders (Parquet parts + manifest), plus the analysts' Python.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

use raap_models::{BertTextEncoder, ImageEncoder, OnnxImageEncoder, TextEncoder};
use raap_schemas::{CropBox, MemoryEntry, MemoryMeta, MemoryWriter, Source, TaskRow, entry_id, task_key};

pub const TASKS: [&str; 3] = ["open the drawer", "pick up the mug", "open the microwave"];
const PHOTOS: [&str; 9] = [
    "astronaut.png",
    "chelsea.png",
    "coffee.png",
    "hubble_deep_field.jpg",
    "ihc.png",
    "motorcycle_left.png",
    "motorcycle_right.png",
    "retina.jpg",
    "rocket.jpg",
];

pub struct Models {
    pub image: OnnxImageEncoder,
    pub text: BertTextEncoder,
}

impl Models {
    pub fn load() -> Self {
        Self {
            image: OnnxImageEncoder::default_dinov2().expect("DINOv2 (run `make setup`)"),
            text: BertTextEncoder::default_minilm().expect("MiniLM (run `make setup`)"),
        }
    }

    pub fn meta(&self) -> MemoryMeta {
        MemoryMeta::new(self.image.info(), Some(self.text.info()))
    }
}

fn photo(name: &str) -> image::RgbImage {
    let path = raap_models::home::raap_home().unwrap().join("data/photos").join(name);
    image::open(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).to_rgb8()
}

/// Entries of photos `photos` (indices into the set-up's photos): six views each (whole, four quadrants, mirrored).
pub fn photo_entries(models: &Models, photos: std::ops::Range<usize>) -> Vec<MemoryEntry> {
    let mut crops = Vec::new();
    for p in photos {
        let img = photo(PHOTOS[p]);
        let (w, h) = img.dimensions();
        let boxes =
            [(0, 0, w, h), (0, 0, w / 2, h / 2), (w / 2, 0, w, h / 2), (0, h / 2, w / 2, h), (w / 2, h / 2, w, h)];
        for (v, &(x0, y0, x1, y1)) in boxes.iter().enumerate() {
            let crop = image::imageops::crop_imm(&img, x0, y0, x1 - x0, y1 - y0).to_image();
            crops.push((p, v as u32, crop, CropBox { x0, y0, x1, y1 }));
        }
        crops.push((p, 5, image::imageops::flip_horizontal(&img), CropBox { x0: 0, y0: 0, x1: w, y1: h }));
    }
    let images: Vec<&image::RgbImage> = crops.iter().map(|c| &c.2).collect();
    let feats = models.image.encode(&images).unwrap();
    crops
        .iter()
        .zip(feats)
        .map(|((p, v, crop, crop_box), f)| {
            let task = TASKS[(p + *v as usize) % TASKS.len()];
            let episode = format!("photos/{}", PHOTOS[*p]);
            let (w, h) = crop.dimensions();
            let c = [w as f32 / 2.0, h as f32 / 2.0];
            let source = if p % 2 == 0 { Source::Sim } else { Source::DroidRaw };
            MemoryEntry {
                entry_id: entry_id(source, &episode, *v),
                source,
                episode_id: episode,
                frame_index: *v,
                task: task.to_string(),
                task_key: task_key(task),
                object_category: Some(PHOTOS[*p].split(['.', '_']).next().unwrap().to_string()),
                crop_png: raap_geometry::png::encode(crop).unwrap(),
                crop_box: *crop_box,
                mask_png: None,
                contact_frame_px: [crop_box.x0 as f32 + c[0], crop_box.y0 as f32 + c[1]],
                contact_crop_px: c,
                direction: [0.6, -0.8],
                trajectory_px: vec![c, [c[0] + 6.0, c[1] - 8.0]],
                embedding: f.global,
                embedding_model: models.image.info().id,
                frame_png: None,
                depth_png: None,
                intrinsics: None,
                world_from_camera: None,
            }
        })
        .collect()
}

/// Adds `entries` as one new part of the memory at `root` (created on first use), with the task table.
pub fn add_part(models: &Models, root: &Path, entries: &[MemoryEntry]) {
    let meta = models.meta();
    let mut w = MemoryWriter::open(root, &meta).unwrap();
    w.add_part(entries).unwrap();
    w.add_source_episodes(entries.iter().map(|e| e.episode_id.clone()));
    let texts: Vec<&str> = TASKS.to_vec();
    let emb = models.text.encode(&texts).unwrap();
    let rows: Vec<TaskRow> = texts
        .iter()
        .zip(emb)
        .map(|(t, e)| TaskRow {
            task: t.to_string(),
            task_key: task_key(t),
            text_embedding: e,
            text_model: models.text.info().id,
        })
        .collect();
    w.set_tasks(&rows, &models.text.info()).unwrap();
    w.commit().unwrap();
}

pub fn pipeline_bin() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_raap-pipeline"))
}

/// The analysts' venv python (`RAAP_ANALYST_PYTHON`, set by the Makefile; `make setup` installs it).
pub fn analyst_python() -> PathBuf {
    let py = std::env::var_os("RAAP_ANALYST_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| raap_models::home::raap_home().unwrap().join("cache/venv-analysts/bin/python"));
    assert!(py.exists(), "{}: the analysts' venv is missing (run `make setup`)", py.display());
    py
}

/// Runs `check_dataset.py` on a request and parses its JSON report.
pub fn analyst_check(request: &serde_json::Value, dir: &Path) -> serde_json::Value {
    let req = dir.join("request.json");
    std::fs::write(&req, serde_json::to_vec(request).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("analysts/check_dataset.py");
    let out = Command::new(analyst_python()).arg(script).arg(&req).output().unwrap();
    assert!(out.status.success(), "check_dataset.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}

pub const EPISODES_PER_TASK: usize = 4;

/// `raap-sim generate` output for open_drawer and pickup_mug (4 episodes each, DROID raw), made once per
/// build (under a lock: nextest runs tests in parallel processes) and copied into each farm.
pub fn sim_episodes() -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("sim-droid-raw-seed700-{EPISODES_PER_TASK}"));
    let lock = std::fs::File::create(dir.with_extension("lock")).unwrap();
    lock.lock().unwrap();
    if !dir.join("done").exists() {
        let _ = std::fs::remove_dir_all(&dir);
        let robot = raap_sim::RobotFiles::locate().expect("robot models (run `make setup`)");
        let cfg = raap_sim::generate::GenerateConfig {
            tasks: vec![raap_sim::Task::OpenDrawer, raap_sim::Task::PickupMug],
            episodes: EPISODES_PER_TASK,
            seed: 700,
            out: dir.clone(),
            layouts: vec![raap_sim::generate::Layout::DroidRaw],
            sheet: false,
            distractors: 0,
        };
        let report = raap_sim::generate::generate(&cfg, &robot, |_| {}).unwrap();
        assert!(report.failures.is_empty(), "{:?}", report.failures);
        std::fs::write(dir.join("done"), b"").unwrap();
    }
    dir.join("droid_raw/1.0.1")
}

pub fn copy_tree(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_dir() {
            copy_tree(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}

/// The simulated episodes' folders, in a fixed order (open_drawer's, then pickup_mug's).
pub fn sim_episode_dirs() -> Vec<PathBuf> {
    fn walk(d: &Path, out: &mut Vec<PathBuf>) {
        if d.join("trajectory.h5").exists() {
            out.push(d.to_path_buf());
            return;
        }
        for e in std::fs::read_dir(d).unwrap().flatten() {
            if e.file_type().unwrap().is_dir() {
                walk(&e.path(), out);
            }
        }
    }
    let mut out = Vec::new();
    walk(&sim_episodes(), &mut out);
    out.sort();
    out
}
