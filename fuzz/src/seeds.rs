//! `raap-fuzz seeds`: writes the seed corpora and the folder templates with raap's own writers, in the real
//! layouts and small (64×48 frames): what `fuzz/corpus` holds, checked in. Run it again when a format changes;
//! the fuzz tests fail on a stale seed (one its reader refuses).

use std::path::Path;

use anyhow::Context;
use image::{GrayImage, Luma, Rgb, RgbImage};
use raap_formats::droid::rlds::write_rlds;
use raap_formats::hoi4d::{ActionEvent, ActionSchema, Hoi4dSequence, SequenceId};
use raap_formats::pickle::NumpyModule;
use raap_formats::test_support::synthetic;
use raap_formats::{DepthMm, droid, npy, ram_pkl};
use raap_models::TextEncoder as _;
use raap_schemas::fixtures::{sample_entry, sample_meta};
use raap_schemas::{MemoryWriter, TaskRow, task_key};

const W: u32 = 64;
const H: u32 = 48;

/// Writes every target's seeds and the templates under `out` (replacing what was there).
pub fn write_all(out: &Path) -> anyhow::Result<()> {
    if out.exists() {
        std::fs::remove_dir_all(out).with_context(|| format!("removing {}", out.display()))?;
    }
    let put = |target: &str, name: &str, bytes: &[u8]| -> anyhow::Result<()> {
        let dir = out.join(target);
        std::fs::create_dir_all(&dir)?;
        std::fs::write(dir.join(name), bytes).with_context(|| format!("writing {target}/{name}"))
    };
    let tmp = tempfile::tempdir()?;

    // DROID RLDS: one shard of one episode; its record is the Example seed.
    let ep = synthetic::episode(W, H, "open the drawer", None);
    let shards = write_rlds(&tmp.path().join("rlds"), std::slice::from_ref(&ep), 1)?;
    let shard = std::fs::read(&shards[0])?;
    put("tfrecord", "one-episode.tfrecord", &shard)?;
    let record = raap_formats::tfrecord::TfRecordReader::open(&shards[0])?.next().context("no record")??;
    put("rlds_example", "episode.pb", &record)?;

    // DROID raw: the template folder; its metadata and trajectory are the seeds.
    let k = droid::zed2_fallback_intrinsics(W, H);
    let raw = out.join("_templates/droid_raw");
    let ep_dir = droid::raw::write_raw_episode(&raw, &synthetic::episode(W, H, "open the drawer", Some(k)))?;
    for e in std::fs::read_dir(&ep_dir)? {
        let p = e?.path();
        let name = p.file_name().unwrap_or_default().to_string_lossy().into_owned();
        if name.starts_with("metadata_") && name.ends_with(".json") {
            put("droid_raw_metadata", &name, &std::fs::read(&p)?)?;
        } else if name == "trajectory.h5" {
            put("droid_raw_trajectory", &name, &std::fs::read(&p)?)?;
        }
    }

    // HOI4D: a template sequence (events schema); color.json in both schemas, a mask and intrin.npy as seeds.
    let hoi = out.join("_templates/hoi4d");
    let seq_dir = hoi4d_sequence(ActionSchema::Events).write(&hoi)?;
    put("hoi4d_color_json", "events.json", &std::fs::read(seq_dir.join("action/color.json"))?)?;
    let marks_dir = hoi4d_sequence(ActionSchema::Marks).write(&tmp.path().join("hoi4d_marks"))?;
    put("hoi4d_color_json", "marks.json", &std::fs::read(marks_dir.join("action/color.json"))?)?;
    // A frame of the post-contact path, which the reader decodes (frame 0 is before the contact).
    put("hoi4d_mask", "00006.png", &std::fs::read(seq_dir.join("2Dseg/mask/00006.png"))?)?;
    let intrin = find(&hoi, "intrin.npy").context("no intrin.npy written")?;
    put("hoi4d_intrin_npy", "intrin.npy", &std::fs::read(&intrin)?)?;
    put("npy", "intrin.npy", &std::fs::read(&intrin)?)?;
    let grid = tmp.path().join("grid.npy");
    npy::write_npy_f64(&grid, &[2, 3], &[0.5, 1.0, 1.5, 2.0, 2.5, 3.0])?;
    put("npy", "grid-2x3.npy", &std::fs::read(&grid)?)?;

    // RAM's memory pickles: one demonstration per file, and the lists layout.
    let img = RgbImage::from_fn(W, H, |x, y| Rgb([(x * 7 + y * 3) as u8, (x * 5 + y * 11) as u8, (x * 13) as u8]));
    let mask =
        GrayImage::from_fn(W, H, |x, y| Luma([if (20..40).contains(&x) && (10..30).contains(&y) { 255 } else { 0 }]));
    let (entry, _) =
        ram_pkl::make_entry(img, &mask, &[[30.0, 20.0], [34.0, 16.0], [38.0, 12.0]], "ep/a").context("empty mask")?;
    let one = tmp.path().join("one.pkl");
    ram_pkl::write_ram_pkl(&one, &entry, NumpyModule::Core)?;
    put("pickle", "released-one.pkl", &std::fs::read(&one)?)?;
    let lists = tmp.path().join("lists.pkl");
    ram_pkl::write_ram_pkl_lists(&lists, &[entry.clone(), entry], NumpyModule::UnderscoreCore)?;
    put("pickle", "lists-numpy2.pkl", &std::fs::read(&lists)?)?;

    // Config files and request bodies as users write them.
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    put("models_config", "models.example.toml", &std::fs::read(repo.join("docs/models.example.toml"))?)?;
    for robot in ["ur5e", "fr3"] {
        put(
            "envelope",
            &format!("{robot}.toml"),
            &std::fs::read(repo.join(format!("executord/envelopes/{robot}.toml")))?,
        )?;
    }
    for (name, body) in daemon_bodies()? {
        put("daemon_body", name, body.to_string().as_bytes())?;
    }

    // The memory template: a memory of 6 entries over 2 tasks with its task table, and its index.
    let mem = out.join("_templates/memory");
    memory(&mem)?;
    put("memory_manifest", "manifest.json", &std::fs::read(mem.join("manifest.json"))?)?;
    let parts = mem.join("entries");
    let mut names: Vec<_> = std::fs::read_dir(&parts)?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    names.sort();
    for p in names {
        let name = p.file_name().unwrap_or_default().to_string_lossy().into_owned();
        put("memory_part", &name, &std::fs::read(&p)?)?;
    }
    let header = raap_index::read_header(&mem)?;
    put("index_header", "header.json", &std::fs::read(mem.join("index/header.json"))?)?;
    let gen_dir = mem.join("index").join(&header.generation);
    put("index_ids", "ids.txt", &std::fs::read(gen_dir.join("ids.txt"))?)?;
    put("index_vectors", "vectors.f32", &std::fs::read(gen_dir.join("vectors.f32"))?)?;
    Ok(())
}

fn find(root: &Path, name: &str) -> Option<std::path::PathBuf> {
    for e in std::fs::read_dir(root).ok()? {
        let p = e.ok()?.path();
        if p.is_dir() {
            if let Some(f) = find(&p, name) {
                return Some(f);
            }
        } else if p.file_name().is_some_and(|n| n == name) {
            return Some(p);
        }
    }
    None
}

/// 12 frames at 12 fps: a bottle (label 1) still, a hand (label 2) comes down on it, both move up-right from
/// frame 5 ("Pickup").
fn hoi4d_sequence(schema: ActionSchema) -> Hoi4dSequence {
    const FRAMES: usize = 12;
    let boxes = |f: usize| {
        let k = f.saturating_sub(5) as i32;
        let gap = (4usize.saturating_sub(f) as i32) * 4;
        ([20 + 2 * k, 24 - k, 32 + 2 * k, 34 - k], [23 + 2 * k, 18 - k - gap, 29 + 2 * k, 24 - k - gap])
    };
    let inside = |b: [i32; 4], x: u32, y: u32| (b[0]..b[2]).contains(&(x as i32)) && (b[1]..b[3]).contains(&(y as i32));
    let rgb = (0..FRAMES)
        .map(|f| {
            let (o, h) = boxes(f);
            RgbImage::from_fn(W, H, |x, y| {
                if inside(o, x, y) {
                    Rgb([200, 30, 30])
                } else if inside(h, x, y) {
                    Rgb([230, 180, 150])
                } else {
                    Rgb([40 + 8 * f as u8; 3])
                }
            })
        })
        .collect();
    let id = SequenceId::new(1, 1, 5, 10, 100, 2, 1);
    let mut s = Hoi4dSequence::new(id, &["Bottle", "Right Hand"], "Pick and place", 12.0, rgb);
    s.masks = (0..FRAMES)
        .map(|f| {
            let (o, h) = boxes(f);
            GrayImage::from_fn(W, H, |x, y| {
                Luma([if inside(o, x, y) {
                    1
                } else if inside(h, x, y) {
                    2
                } else {
                    0
                }])
            })
        })
        .collect();
    s.depth_mm = (0..FRAMES).map(|_| DepthMm::from_fn(W, H, |x, y| Luma([(700 + x + 3 * y) as u16]))).collect();
    let e = |name: &str, a: f64, b: f64| ActionEvent { event: name.into(), start_s: a, end_s: b };
    s.events = vec![e("Reachout", 0.0, 0.25), e("Grasp", 0.25, 0.4), e("Pickup", 0.4, 1.0)];
    s.action_schema = schema;
    s.camera_matrix = Some([[50.0, 0.0, 32.0], [0.0, 52.0, 24.0], [0.0, 0.0, 1.0]]);
    s
}

fn png_b64(img: &image::DynamicImage) -> anyhow::Result<String> {
    use base64::Engine as _;
    let mut bytes = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut bytes), image::ImageFormat::Png)?;
    Ok(base64::engine::general_purpose::STANDARD.encode(bytes))
}

fn daemon_bodies() -> anyhow::Result<Vec<(&'static str, serde_json::Value)>> {
    use serde_json::json;
    let rgb = image::DynamicImage::ImageRgb8(RgbImage::from_pixel(8, 6, Rgb([120, 80, 40])));
    let depth = image::DynamicImage::ImageLuma16(image::ImageBuffer::from_pixel(8, 6, Luma([800u16])));
    let mask = image::DynamicImage::ImageLuma8(GrayImage::from_fn(8, 6, |x, _| Luma([if x > 3 { 255 } else { 0 }])));
    let eye = [[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 1.0]];
    Ok(vec![
        (
            "plan-affordance-3d.json",
            json!({"source": "affordance_3d", "task": "open the drawer",
            "contact_world_m": [0.55, 0.1, 0.3], "direction_world": [-1.0, 0.0, 0.0], "motion_m": 0.15}),
        ),
        (
            "plan-affordance-2d.json",
            json!({"source": "affordance_2d", "task": "open the drawer",
            "contact_px": [160.0, 120.0], "direction_px": [0.0, 1.0]}),
        ),
        ("plan-ee-move.json", json!({"source": "ee_move", "ee_target_m": [0.4, 0.0, 0.4]})),
        (
            "plan-rgbd.json",
            json!({"source": "rgbd", "task": "open the drawer", "rgb_png_base64": png_b64(&rgb)?,
            "depth_png_base64": png_b64(&depth)?, "mask_png_base64": png_b64(&mask)?,
            "intrinsics": [50.0, 50.0, 4.0, 3.0], "world_from_camera": eye, "k": 3}),
        ),
        ("gripper-grasp.json", json!({"action": "grasp", "width_m": 0.03, "force_n": 20.0})),
        ("gripper-move.json", json!({"action": "move", "width_m": 0.08, "speed_m_s": 0.1})),
    ])
}

fn memory(root: &Path) -> anyhow::Result<()> {
    let dim = 384;
    let tasks = ["open the drawer", "pick up the mug"];
    let entries: Vec<_> = (0..6u32)
        .map(|i| {
            let mut e = sample_entry(i, dim);
            e.task = tasks[i as usize % 2].to_string();
            e.task_key = task_key(&e.task);
            e.embedding = (0..dim).map(|j| ((i as usize * 31 + j * 7) % 17) as f32 / 17.0 - 0.5).collect();
            e
        })
        .collect();
    let mut w = MemoryWriter::open(root, &sample_meta(dim))?;
    w.add_part(&entries[..3])?;
    w.add_part(&entries[3..])?;
    let text = raap_models::BertTextEncoder::default_minilm().context("the MiniLM model (make setup)")?;
    let info = text.info();
    let vecs = text.encode(&tasks)?;
    let rows: Vec<TaskRow> = tasks
        .iter()
        .zip(vecs)
        .map(|(t, v)| TaskRow {
            task: t.to_string(),
            task_key: task_key(t),
            text_embedding: v,
            text_model: info.id.clone(),
        })
        .collect();
    w.set_tasks(&rows, &info)?;
    w.commit()?;
    raap_index::build_index(root, &text, &raap_index::BuildOptions::default())?;
    Ok(())
}
