//! DROID RLDS writer: episodes → `tf.train.Example` records in TFDS shards, then `features.json` and
//! `dataset_info.json` last, so a half-written dataset has no `dataset_info.json` and is refused by the
//! reader. Shards are written under hidden temporary names and renamed once the shard count is known.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use image::RgbImage;
use image::codecs::jpeg::JpegEncoder;

use super::DROID_FPS;
use super::episode::DroidEpisode;
use super::keys::rlds as k;
use super::rlds_features::{dataset_info_json, features_json};
use crate::FormatError;
use crate::example::Example;
use crate::tfrecord::TfRecordWriter;

pub const DEFAULT_JPEG_QUALITY: u8 = 95;

pub fn encode_jpeg(img: &RgbImage, quality: u8) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    JpegEncoder::new_with_quality(&mut out, quality).encode_image(img).map_err(|e| e.to_string())?;
    Ok(out)
}

/// Per-step commands the builder stores, derived from the next observation (DROID logs commanded targets;
/// a recorded episode's next state is the closest honest stand-in). Velocities are finite differences at 15 Hz.
fn next_rows<const N: usize>(rows: &[[f64; N]]) -> (Vec<[f64; N]>, Vec<[f64; N]>) {
    let mut target = Vec::with_capacity(rows.len());
    let mut velocity = Vec::with_capacity(rows.len());
    for (i, row) in rows.iter().enumerate() {
        let next = rows.get(i + 1).unwrap_or(row);
        target.push(*next);
        velocity.push(std::array::from_fn(|j| (next[j] - row[j]) * DROID_FPS));
    }
    (target, velocity)
}

fn flat<const N: usize>(rows: &[[f64; N]]) -> impl Iterator<Item = f64> + '_ {
    rows.iter().flat_map(|r| r.iter().copied())
}

/// One episode as the `droid` builder's flattened Example.
pub fn episode_to_example(ep: &DroidEpisode, jpeg_quality: u8) -> Result<Example, String> {
    let t = ep.steps.len();
    if t == 0 {
        return Err("episode has no steps".into());
    }
    let (w, h) = ep.steps[0].exterior_image_1.dimensions();
    // features.json declares one image size for every camera and step.
    for (i, s) in ep.steps.iter().enumerate() {
        let sizes = [Some(&s.exterior_image_1), s.exterior_image_2.as_ref(), s.wrist_image.as_ref()];
        if let Some(img) = sizes.into_iter().flatten().find(|img| img.dimensions() != (w, h)) {
            return Err(format!(
                "step {i}: image is {:?}, step 0's exterior image 1 is {:?}",
                img.dimensions(),
                (w, h)
            ));
        }
    }
    let black = RgbImage::new(w, h);
    let mut ex = Example::default();
    let jpegs = |images: Vec<&RgbImage>| -> Result<Vec<Vec<u8>>, String> {
        images.into_iter().map(|img| encode_jpeg(img, jpeg_quality)).collect()
    };
    let ext1 = jpegs(ep.steps.iter().map(|s| &s.exterior_image_1).collect())?;
    let ext2 = jpegs(ep.steps.iter().map(|s| s.exterior_image_2.as_ref().unwrap_or(&black)).collect())?;
    let wrist = jpegs(ep.steps.iter().map(|s| s.wrist_image.as_ref().unwrap_or(&black)).collect())?;
    ex.put_bytes(k::EXTERIOR_IMAGE_1_LEFT, ext1);
    ex.put_bytes(k::EXTERIOR_IMAGE_2_LEFT, ext2);
    ex.put_bytes(k::WRIST_IMAGE_LEFT, wrist);

    let cart: Vec<[f64; 6]> = ep.steps.iter().map(|s| s.cartesian_position).collect();
    let grip: Vec<[f64; 1]> = ep.steps.iter().map(|s| [s.gripper_position]).collect();
    let joints: Vec<[f64; 7]> = ep.steps.iter().map(|s| s.joint_position).collect();
    ex.put_floats(k::CARTESIAN_POSITION, flat(&cart));
    ex.put_floats(k::GRIPPER_POSITION, flat(&grip));
    ex.put_floats(k::JOINT_POSITION, flat(&joints));
    let (cart_t, cart_v) = next_rows(&cart);
    let (grip_t, grip_v) = next_rows(&grip);
    let (joint_t, joint_v) = next_rows(&joints);
    ex.put_floats(k::ACTION_CARTESIAN_POSITION, flat(&cart_t));
    ex.put_floats(k::ACTION_CARTESIAN_VELOCITY, flat(&cart_v));
    ex.put_floats(k::ACTION_GRIPPER_POSITION, flat(&grip_t));
    ex.put_floats(k::ACTION_GRIPPER_VELOCITY, flat(&grip_v));
    ex.put_floats(k::ACTION_JOINT_POSITION, flat(&joint_t));
    ex.put_floats(k::ACTION_JOINT_VELOCITY, flat(&joint_v));
    ex.put_floats(
        k::ACTION,
        cart_t.iter().zip(&grip_t).flat_map(|(c, g)| c.iter().chain(g).copied().collect::<Vec<_>>()),
    );

    let last = |i: usize| i64::from(i + 1 == t);
    ex.put_int64s(k::IS_FIRST, (0..t).map(|i| i64::from(i == 0)).collect());
    ex.put_int64s(k::IS_LAST, (0..t).map(last).collect());
    ex.put_int64s(k::IS_TERMINAL, (0..t).map(last).collect());
    ex.put_floats(k::DISCOUNT, std::iter::repeat_n(1.0, t));
    // The builder rewards the last step of successful demos.
    ex.put_floats(k::REWARD, (0..t).map(|i| if i + 1 == t && ep.success { 1.0 } else { 0.0 }));
    for (key, text) in [
        (k::LANGUAGE_INSTRUCTION, &ep.language_instruction),
        (k::LANGUAGE_INSTRUCTION_2, &ep.language_instruction_2),
        (k::LANGUAGE_INSTRUCTION_3, &ep.language_instruction_3),
    ] {
        ex.put_bytes(key, vec![text.as_bytes().to_vec(); t]);
    }

    let folder = format!("droid_raw/{}/{}", k::VERSION, ep.relative_folder());
    let text = |s: &str| vec![s.as_bytes().to_vec()];
    ex.put_bytes(k::FILE_PATH, text(&format!("{folder}/trajectory.h5")));
    ex.put_bytes(k::RECORDING_FOLDERPATH, text(&format!("{folder}/recordings/MP4")));
    ex.put_bytes(k::BUILDING, text(&ep.building));
    ex.put_bytes(k::COLLECTOR_ID, text(&ep.collector_id));
    ex.put_bytes(k::DATE, text(&ep.recorded_at.date()));
    ex.put_floats(k::EXTRINSICS_WRIST_CAM, ep.extrinsics_wrist);
    ex.put_floats(k::EXTRINSICS_EXTERIOR_CAM_1, ep.extrinsics_exterior_1);
    ex.put_floats(k::EXTRINSICS_EXTERIOR_CAM_2, ep.extrinsics_exterior_2);
    Ok(ex)
}

/// Streams episodes into shards of `episodes_per_shard`; [`RldsWriter::finish`] names them and writes the
/// JSON files. Dropping the writer without `finish` leaves only hidden temporary files.
pub struct RldsWriter {
    dir: PathBuf,
    episodes_per_shard: usize,
    jpeg_quality: u8,
    image_size: Option<(u32, u32)>,
    done: Vec<(PathBuf, u64)>,
    current: Option<(PathBuf, TfRecordWriter<BufWriter<File>>, u64)>,
    num_bytes: u64,
}

impl RldsWriter {
    pub fn create(dir: &Path, episodes_per_shard: usize) -> Result<Self, FormatError> {
        std::fs::create_dir_all(dir).map_err(|e| FormatError::io(dir, e))?;
        Ok(Self {
            dir: dir.to_path_buf(),
            episodes_per_shard: episodes_per_shard.max(1),
            jpeg_quality: DEFAULT_JPEG_QUALITY,
            image_size: None,
            done: Vec::new(),
            current: None,
            num_bytes: 0,
        })
    }

    pub fn with_jpeg_quality(mut self, quality: u8) -> Self {
        self.jpeg_quality = quality.clamp(1, 100);
        self
    }

    pub fn write_episode(&mut self, ep: &DroidEpisode) -> Result<(), FormatError> {
        let ex = episode_to_example(ep, self.jpeg_quality).map_err(|e| FormatError::layout(&self.dir, e))?;
        self.image_size.get_or_insert(ep.steps[0].exterior_image_1.dimensions());
        self.write_example(&ex)
    }

    /// Writes an already-built Example (tests use it for deliberately broken records).
    pub fn write_example(&mut self, ex: &Example) -> Result<(), FormatError> {
        if self.current.is_none() {
            let path = self.dir.join(format!(".{}-tmp-{:05}", k::SHARD_PREFIX, self.done.len()));
            let file = File::create(&path).map_err(|e| FormatError::io(&path, e))?;
            self.current = Some((path, TfRecordWriter::new(BufWriter::new(file)), 0));
        }
        let (path, writer, count) = self.current.as_mut().expect("just set");
        let bytes = ex.to_bytes();
        writer.write_record(&bytes).map_err(|e| FormatError::io(path.as_path(), e))?;
        self.num_bytes += bytes.len() as u64 + 16;
        *count += 1;
        if *count as usize >= self.episodes_per_shard {
            self.close_shard()?;
        }
        Ok(())
    }

    fn close_shard(&mut self) -> Result<(), FormatError> {
        if let Some((path, writer, count)) = self.current.take() {
            let mut file = writer.into_inner().into_inner().map_err(|e| FormatError::io(&path, e.into_error()))?;
            file.flush().and_then(|()| file.sync_all()).map_err(|e| FormatError::io(&path, e))?;
            self.done.push((path, count));
        }
        Ok(())
    }

    /// Renames the shards to `droid_101-train.tfrecord-XXXXX-of-YYYYY`, then writes `features.json` and,
    /// last, `dataset_info.json`. Returns the shard paths.
    pub fn finish(mut self) -> Result<Vec<PathBuf>, FormatError> {
        self.close_shard()?;
        let n = self.done.len();
        let mut shards = Vec::with_capacity(n);
        for (i, (tmp, _)) in self.done.iter().enumerate() {
            let path = self.dir.join(format!("{}-{i:05}-of-{n:05}", k::SHARD_PREFIX));
            std::fs::rename(tmp, &path).map_err(|e| FormatError::io(&path, e))?;
            shards.push(path);
        }
        let (w, h) = self.image_size.unwrap_or((k::IMAGE_WIDTH, k::IMAGE_HEIGHT));
        let lengths: Vec<u64> = self.done.iter().map(|(_, c)| *c).collect();
        write_json(&self.dir.join(k::FEATURES_JSON), &features_json(h, w))?;
        write_json(&self.dir.join(k::DATASET_INFO_JSON), &dataset_info_json(&lengths, self.num_bytes))?;
        Ok(shards)
    }
}

pub(crate) fn write_json(path: &Path, value: &serde_json::Value) -> Result<(), FormatError> {
    let text = serde_json::to_string_pretty(value).expect("JSON values serialise");
    raap_schemas::write_atomic(path, |f| f.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
}

/// Writes a whole TFDS folder from episodes in memory.
pub fn write_rlds(
    dir: &Path,
    episodes: &[DroidEpisode],
    episodes_per_shard: usize,
) -> Result<Vec<PathBuf>, FormatError> {
    let mut writer = RldsWriter::create(dir, episodes_per_shard)?;
    for ep in episodes {
        writer.write_episode(ep)?;
    }
    writer.finish()
}
