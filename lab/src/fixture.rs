//! A procedurally drawn memory with known directions, for evaluation until the simulation benchmark lands.
//!
//! Each crop is a panel with a handle bar at a random angle θ and a knob at one end. The direction is tied to
//! that visible structure: "open drawer" moves toward the knob (the contact), "close drawer" away from it.
//! So a direction is predictable from the image (up to what the model can read from the tokens), never random.

use image::{Rgb, RgbImage};
use raap_models::ImageEncoder;
use raap_schemas::{CropBox, MemoryDir, MemoryEntry, MemoryMeta, MemoryWriter, Source, entry_id, task_key};

use raap_predictor::Result;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

pub const FIXTURE_TASKS: [&str; 2] = ["open drawer", "close drawer"];
const CROP: u32 = 160;
const FRAME: [u32; 2] = [480, 360];

/// One drawn crop: the image, the knob (contact) in crop px, and the unit handle axis toward the knob.
pub struct Drawn {
    pub image: RgbImage,
    pub knob_px: [f32; 2],
    pub axis: [f32; 2],
}

pub fn draw_handle(rng: &mut ChaCha8Rng) -> Drawn {
    let theta = rng.random::<f32>() * std::f32::consts::TAU;
    let axis = [theta.cos(), theta.sin()];
    let c = [80.0 + 10.0 * (rng.random::<f32>() - 0.5), 80.0 + 10.0 * (rng.random::<f32>() - 0.5)];
    let half = 30.0 + 8.0 * rng.random::<f32>();
    let a = [c[0] - half * axis[0], c[1] - half * axis[1]];
    let b = [c[0] + half * axis[0], c[1] + half * axis[1]];
    let col = |rng: &mut ChaCha8Rng, lo: f32, hi: f32| [0; 3].map(|_: u8| (lo + (hi - lo) * rng.random::<f32>()) as u8);
    let (bg, panel, bar, knob) = (col(rng, 180.0, 250.0), col(rng, 90.0, 170.0), col(rng, 20.0, 70.0), [200, 40, 30]);
    let mut img = RgbImage::new(CROP, CROP);
    for y in 0..CROP {
        for x in 0..CROP {
            let p = [x as f32 + 0.5, y as f32 + 0.5];
            let on_panel = (12.0..148.0).contains(&p[0]) && (12.0..148.0).contains(&p[1]);
            let t = ((p[0] - a[0]) * axis[0] + (p[1] - a[1]) * axis[1]).clamp(0.0, 2.0 * half);
            let d_bar = (p[0] - a[0] - t * axis[0]).hypot(p[1] - a[1] - t * axis[1]);
            let mut px = if (p[0] - b[0]).hypot(p[1] - b[1]) < 11.0 {
                knob
            } else if d_bar < 5.0 {
                bar
            } else if on_panel {
                panel
            } else {
                bg
            };
            let n = (rng.random::<f32>() * 16.0) as i32 - 8;
            px = px.map(|v| (v as i32 + n).clamp(0, 255) as u8);
            img.put_pixel(x, y, Rgb(px));
        }
    }
    Drawn { image: img, knob_px: b, axis }
}

/// Writes `per_task` drawn entries for each of [`FIXTURE_TASKS`] into a new memory at `dir`.
pub fn write_fixture_memory(
    dir: &std::path::Path,
    per_task: usize,
    seed: u64,
    encoder: &dyn ImageEncoder,
) -> Result<MemoryDir> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let meta = MemoryMeta::new(encoder.info(), None);
    let mut w = MemoryWriter::open(dir, &meta)?;
    let mut entries = Vec::new();
    for (ti, task) in FIXTURE_TASKS.iter().enumerate() {
        for i in 0..per_task {
            let d = draw_handle(&mut rng);
            let sign = if ti == 0 { 1.0 } else { -1.0 };
            let dir2 = [sign * d.axis[0], sign * d.axis[1]];
            let (ox, oy) = (
                rng.random_range(0..(FRAME[0] - CROP) as usize) as u32,
                rng.random_range(0..(FRAME[1] - CROP) as usize) as u32,
            );
            let crop_box = CropBox { x0: ox, y0: oy, x1: ox + CROP, y1: oy + CROP };
            let contact_frame = [ox as f32 + d.knob_px[0], oy as f32 + d.knob_px[1]];
            // The contact path: 10 steps of ~5 px along the direction, with ±1 px jitter.
            let trajectory_px = (0..10)
                .map(|s| {
                    let t = 5.0 * s as f32;
                    [
                        contact_frame[0] + t * dir2[0] + rng.random::<f32>() - 0.5,
                        contact_frame[1] + t * dir2[1] + rng.random::<f32>() - 0.5,
                    ]
                })
                .collect();
            let png = raap_geometry::png::encode(&d.image)
                .map_err(|e| raap_predictor::PredictorError::Input(format!("encode png: {e}")))?;
            let embedding = encoder.encode(&[&d.image])?.remove(0).global;
            let episode_id = format!("fixture_{ti}_{i:04}");
            entries.push(MemoryEntry {
                entry_id: entry_id(Source::Sim, &episode_id, 0),
                source: Source::Sim,
                episode_id,
                frame_index: 0,
                task: task.to_string(),
                task_key: task_key(task),
                object_category: Some("drawer".into()),
                crop_png: png,
                crop_box,
                mask_png: None,
                contact_frame_px: contact_frame,
                contact_crop_px: d.knob_px,
                direction: dir2,
                trajectory_px,
                embedding,
                embedding_model: encoder.info().id,
                frame_png: None,
                depth_png: None,
                intrinsics: None,
                world_from_camera: None,
            });
        }
    }
    w.add_part(&entries)?;
    w.add_source_episodes(["raap-predictor fixture".to_string()]);
    Ok(w.commit()?)
}
