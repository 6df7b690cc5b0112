//! DROID RLDS reader: a TFDS folder (`features.json`, `dataset_info.json`, `*.tfrecord-XXXXX-of-YYYYY`
//! shards); each record is one episode as a flattened `tf.train.Example` (keys in [`super::keys::rlds`]).
//!
//! RLDS has no intrinsics: frames are 320×180, the ZED 2 left image (1280×720) resized by 1/4, so the ZED
//! fallback is scaled by 1/4 unless `DroidOptions::intrinsics` says otherwise.

use std::path::{Path, PathBuf};

use image::RgbImage;

use super::extract::{extract_error_field, extract_with};
use super::keys::rlds as k;
use super::pose::isometry_from_pose6;
use super::{DroidOptions, ExteriorCamera, intrinsics_for};
use crate::example::{Example, FeatureError};
use crate::tfrecord::TfRecordReader;
use crate::{Candidate, EpisodeError, FormatError};

pub use super::rlds_write::{RldsWriter, episode_to_example, write_rlds};

/// One decoded episode: what raap needs, with the chosen camera's images still JPEG.
#[derive(Debug, Clone)]
pub struct RldsEpisode {
    pub file_path: String,
    pub recording_folderpath: String,
    /// `language_instruction`, `_2`, `_3` (any may be empty in DROID).
    pub language_instructions: [String; 3],
    pub images_jpeg: Vec<Vec<u8>>,
    pub gripper_position: Vec<f64>,
    pub cartesian_position: Vec<[f64; 6]>,
    pub is_first: Vec<bool>,
    pub is_last: Vec<bool>,
    pub extrinsics_exterior_1: [f64; 6],
    pub extrinsics_exterior_2: [f64; 6],
}

impl RldsEpisode {
    /// The first non-empty instruction.
    pub fn instruction(&self) -> Option<&str> {
        super::first_instruction(&self.language_instructions)
    }
}

pub fn image_key(camera: ExteriorCamera) -> &'static str {
    match camera {
        ExteriorCamera::One => k::EXTERIOR_IMAGE_1_LEFT,
        ExteriorCamera::Two => k::EXTERIOR_IMAGE_2_LEFT,
    }
}

fn pose6(ex: &Example, key: &str) -> Result<[f64; 6], FeatureError> {
    let row = ex.float_rows(key, 6, 1)?.remove(0);
    Ok(row.try_into().expect("6 values"))
}

fn bools(ex: &Example, key: &str, steps: usize) -> Result<Vec<bool>, FeatureError> {
    let v = ex.int64_list(key)?;
    if v.len() != steps {
        return Err(FeatureError::WrongLength { key: key.into(), expected: format!("{steps} steps"), found: v.len() });
    }
    Ok(v.iter().map(|&b| b != 0).collect())
}

/// Decodes the keys raap uses from one episode record, checking every per-step list has T entries.
pub fn decode_episode(ex: &Example, camera: ExteriorCamera) -> Result<RldsEpisode, FeatureError> {
    let steps = ex.int64_list(k::IS_FIRST)?.len();
    let is_first = bools(ex, k::IS_FIRST, steps)?;
    let is_last = bools(ex, k::IS_LAST, steps)?;
    if steps == 0 {
        return Err(FeatureError::Invalid { key: k::IS_FIRST.into(), reason: "episode has no steps".into() });
    }
    if !is_first[0] || is_first[1..].iter().any(|&b| b) {
        return Err(FeatureError::Invalid { key: k::IS_FIRST.into(), reason: "must be true at step 0 only".into() });
    }
    if !is_last[steps - 1] || is_last[..steps - 1].iter().any(|&b| b) {
        return Err(FeatureError::Invalid {
            key: k::IS_LAST.into(),
            reason: "must be true at the last step only".into(),
        });
    }
    let key = image_key(camera);
    let images_jpeg = ex.bytes_list(key)?.to_vec();
    if images_jpeg.len() != steps {
        return Err(FeatureError::WrongLength {
            key: key.into(),
            expected: format!("{steps} steps"),
            found: images_jpeg.len(),
        });
    }
    let gripper_position = ex.float_rows(k::GRIPPER_POSITION, 1, steps)?.into_iter().map(|r| r[0]).collect();
    let cartesian_position =
        ex.float_rows(k::CARTESIAN_POSITION, 6, steps)?.into_iter().map(|r| r.try_into().expect("6 values")).collect();
    let text = |key: &str| -> Result<String, FeatureError> {
        // Per-step text repeats the episode's instruction; an empty list counts as no instruction.
        match ex.bytes_list(key)?.is_empty() {
            true => Ok(String::new()),
            false => ex.string(key, 0),
        }
    };
    Ok(RldsEpisode {
        file_path: ex.string(k::FILE_PATH, 0)?,
        recording_folderpath: ex.string(k::RECORDING_FOLDERPATH, 0).unwrap_or_default(),
        language_instructions: [
            text(k::LANGUAGE_INSTRUCTION)?,
            text(k::LANGUAGE_INSTRUCTION_2)?,
            text(k::LANGUAGE_INSTRUCTION_3)?,
        ],
        images_jpeg,
        gripper_position,
        cartesian_position,
        is_first,
        is_last,
        extrinsics_exterior_1: pose6(ex, k::EXTRINSICS_EXTERIOR_CAM_1)?,
        extrinsics_exterior_2: pose6(ex, k::EXTRINSICS_EXTERIOR_CAM_2)?,
    })
}

/// Decodes one JPEG step to RGB.
pub fn decode_jpeg(bytes: &[u8]) -> Result<RgbImage, String> {
    image::load_from_memory_with_format(bytes, image::ImageFormat::Jpeg)
        .map(|img| img.to_rgb8())
        .map_err(|e| format!("JPEG decode: {e}"))
}

/// Contact, path and contact frame of a decoded episode. `episode_path` names it in errors.
pub fn candidate_from_episode(
    ep: &RldsEpisode,
    opts: &DroidOptions,
    episode_path: &str,
) -> Result<Candidate, EpisodeError> {
    let fail = |field: &str, reason: String| EpisodeError::new(episode_path, field, reason);
    let task =
        ep.instruction().ok_or_else(|| fail(k::LANGUAGE_INSTRUCTION, "empty in all three instructions".into()))?;
    let (extrinsics, ext_key) = match opts.camera {
        ExteriorCamera::One => (&ep.extrinsics_exterior_1, k::EXTRINSICS_EXTERIOR_CAM_1),
        ExteriorCamera::Two => (&ep.extrinsics_exterior_2, k::EXTRINSICS_EXTERIOR_CAM_2),
    };
    if extrinsics.iter().any(|v| !v.is_finite()) {
        return Err(fail(ext_key, format!("not finite: {extrinsics:?}")));
    }
    let world_from_camera = isometry_from_pose6(extrinsics, opts.rotation);
    // Step 0 and the crop's frame are decoded; step 0's size (all steps share it) sets the intrinsics' scale.
    let image_field = image_key(opts.camera);
    let first = decode_jpeg(&ep.images_jpeg[0]).map_err(|e| fail(image_field, format!("step 0: {e}")))?;
    let intrinsics = intrinsics_for(opts, first.width(), first.height());
    let found = extract_with(opts, &ep.gripper_position, &ep.cartesian_position, &world_from_camera, &intrinsics)
        .map_err(|e| fail(extract_error_field(&e, k::GRIPPER_POSITION, k::CARTESIAN_POSITION), e.reason))?;
    let crop_step = opts.crop_frame.step(found.contact_step);
    let frame = match crop_step {
        0 => first,
        step => decode_jpeg(&ep.images_jpeg[step]).map_err(|e| fail(image_field, format!("step {step}: {e}")))?,
    };
    if frame.dimensions() != (intrinsics.width, intrinsics.height) {
        return Err(fail(
            image_field,
            format!(
                "crop frame {crop_step} is {:?}, step 0 is {:?}",
                frame.dimensions(),
                (intrinsics.width, intrinsics.height)
            ),
        ));
    }
    Ok(super::Found {
        source: raap_schemas::Source::DroidRlds,
        episode_id: ep.file_path.clone(),
        episode_path,
        task: task.to_string(),
        frame,
        crop_step,
        intrinsics,
        world_from_camera: &world_from_camera,
        extracted: found,
    }
    .candidate())
}

/// `true` for TFDS shard names `<anything>.tfrecord-NNNNN-of-NNNNN`.
pub fn is_shard_name(name: &str) -> bool {
    let Some((_, tail)) = name.rsplit_once(".tfrecord-") else { return false };
    let Some((a, b)) = tail.split_once("-of-") else { return false };
    !name.starts_with('.') && a.len() == 5 && b.len() == 5 && (a.bytes().chain(b.bytes())).all(|c| c.is_ascii_digit())
}

/// Checks the TFDS folder and lists its shards in name order.
pub fn list_shards(dir: &Path) -> Result<Vec<PathBuf>, FormatError> {
    for name in [k::FEATURES_JSON, k::DATASET_INFO_JSON] {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path).map_err(|e| FormatError::io(&path, e))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).map_err(|e| FormatError::layout(&path, format!("not JSON: {e}")))?;
        if name == k::DATASET_INFO_JSON
            && json.get("name").and_then(|n| n.as_str()).is_none_or(|n| !n.starts_with("droid"))
        {
            tracing::warn!(path = %path.display(), "dataset_info.json does not name a droid builder");
        }
    }
    let entries = std::fs::read_dir(dir).map_err(|e| FormatError::io(dir, e))?;
    let mut shards = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|e| FormatError::io(dir, e))?;
        if entry.file_name().to_str().is_some_and(is_shard_name) {
            shards.push(entry.path());
        }
    }
    shards.sort();
    if shards.is_empty() {
        return Err(FormatError::layout(dir, "no `*.tfrecord-NNNNN-of-NNNNN` shards"));
    }
    Ok(shards)
}

/// Every record of every shard, in order, as `(episode_path, bytes)` where episode_path is
/// `<shard>#<record index>`. A broken shard yields one error and the next shard goes on.
pub struct ShardRecords {
    shards: std::vec::IntoIter<PathBuf>,
    current: Option<(PathBuf, TfRecordReader<std::io::BufReader<std::fs::File>>)>,
}

impl ShardRecords {
    pub fn new(shards: Vec<PathBuf>) -> Self {
        Self { shards: shards.into_iter(), current: None }
    }
}

impl Iterator for ShardRecords {
    type Item = Result<(String, Vec<u8>), EpisodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some((path, reader)) = &mut self.current {
                let index = reader.index();
                match reader.next() {
                    Some(Ok(bytes)) => return Some(Ok((format!("{}#{index}", path.display()), bytes))),
                    Some(Err(e)) => {
                        return Some(Err(EpisodeError::new(
                            format!("{}#{index}", path.display()),
                            "tfrecord",
                            e.to_string(),
                        )));
                    }
                    None => self.current = None,
                }
            }
            let path = self.shards.next()?;
            match TfRecordReader::open(&path) {
                Ok(reader) => self.current = Some((path, reader)),
                Err(e) => return Some(Err(EpisodeError::new(path.display().to_string(), "tfrecord", e.to_string()))),
            }
        }
    }
}

fn feature_error(episode_path: &str, e: FeatureError) -> EpisodeError {
    let field = if e.key().is_empty() { "tf.train.Example" } else { e.key() };
    EpisodeError::new(episode_path, field, e.to_string())
}

/// Every episode of a TFDS folder, decoded (images left as JPEG).
pub fn read_episodes(
    dir: &Path,
    camera: ExteriorCamera,
) -> Result<impl Iterator<Item = Result<(String, RldsEpisode), EpisodeError>> + use<>, FormatError> {
    Ok(ShardRecords::new(list_shards(dir)?).map(move |record| {
        let (path, bytes) = record?;
        let ex = Example::decode_bytes(&bytes).map_err(|e| feature_error(&path, e))?;
        let ep = decode_episode(&ex, camera).map_err(|e| feature_error(&path, e))?;
        Ok((path, ep))
    }))
}

/// One [`Candidate`] (or the reason it failed) per episode record of a TFDS folder.
pub fn read_candidates(
    dir: &Path,
    opts: &DroidOptions,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    Ok(read_shard_candidates(list_shards(dir)?, opts))
}

/// One [`Candidate`] per episode record of these shards (from [`list_shards`]; a pipeline's new ones).
pub fn read_shard_candidates(
    shards: Vec<PathBuf>,
    opts: &DroidOptions,
) -> impl Iterator<Item = Result<Candidate, EpisodeError>> + use<> {
    let opts = opts.clone();
    ShardRecords::new(shards).map(move |record| {
        let (path, bytes) = record?;
        let ex = Example::decode_bytes(&bytes).map_err(|e| feature_error(&path, e))?;
        let ep = decode_episode(&ex, opts.camera).map_err(|e| feature_error(&path, e))?;
        candidate_from_episode(&ep, &opts, &path)
    })
}
