//! DROID raw release reader: episode folders `<LAB>/{success,failure}/<YYYY-MM-DD>/<Ddd_Mmm_D_HH:MM:SS_YYYY>/`
//! with `metadata_<id>.json`, `trajectory.h5` (read through `hdf5-metno` on Debian's libhdf5) and
//! `recordings/MP4/<serial>.mp4` (decoded through [`crate::video`], FFmpeg).
//!
//! Per-step extrinsics come from `observation/camera_extrinsics/<serial>_left` (the metadata's
//! `ext{1,2}_cam_extrinsics` when that dataset is missing); the step at contact is used (exterior cameras are
//! static). Intrinsics, in order: `DroidOptions::intrinsics` (a file or flag), then
//! `intrinsics_<serial>.json` in the episode folder (written by raap's writer; not part of the real
//! release), then the ZED 2 fallback — each scaled to the decoded frame size.

use std::path::{Path, PathBuf};

use raap_schemas::Intrinsics;
use serde_json::Value as Json;

use super::extract::{contact_range, extract_error_field, extract_with};
use super::keys::{h5, metadata as mk};
use super::pose::isometry_from_pose6;
use super::{DroidOptions, ExteriorCamera, load_intrinsics_json, scale_intrinsics, zed2_fallback_intrinsics};
use crate::{Candidate, EpisodeError, FormatError};

pub use super::raw_write::write_raw_episode;

/// `intrinsics_<serial>.json`: raap's own addition beside the metadata.
pub fn intrinsics_file_name(serial: &str) -> String {
    format!("intrinsics_{serial}.json")
}

/// Robot state and camera data of one raw episode (what extraction needs).
#[derive(Debug, Clone)]
pub struct RawEpisode {
    pub dir: PathBuf,
    pub metadata_path: PathBuf,
    pub metadata: Json,
    pub task: String,
    pub serial: String,
    pub gripper_position: Vec<f64>,
    pub cartesian_position: Vec<[f64; 6]>,
    /// Per step, `world_from_camera` of the chosen camera's left eye (6 numbers).
    pub extrinsics: Vec<[f64; 6]>,
    pub mp4_path: PathBuf,
}

fn string_field(meta: &Json, key: &str) -> Option<String> {
    match meta.get(key)? {
        Json::String(s) => Some(s.clone()),
        Json::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

fn metadata_file(dir: &Path) -> Result<PathBuf, String> {
    let mut found: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| e.to_string())?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("metadata_") && n.ends_with(".json"))
        })
        .collect();
    match found.len() {
        1 => Ok(found.remove(0)),
        0 => Err("no metadata_<id>.json".into()),
        n => Err(format!("{n} metadata_*.json files, expected one")),
    }
}

/// Most bytes a dataset may claim per byte of the file: deflate, HDF5's usual filter, packs at most ~1032:1.
const MAX_EXPANSION: u64 = 1032;

fn rows<const N: usize>(file: &hdf5_metno::File, file_bytes: u64, path: &str) -> Result<Vec<[f64; N]>, String> {
    let ds = file.dataset(path).map_err(|e| format!("missing dataset: {e}"))?;
    let shape = ds.shape();
    let ok = match shape.as_slice() {
        [_] => N == 1,
        [_, n] => *n == N,
        _ => false,
    };
    if !ok {
        return Err(format!("shape {shape:?}, expected [T, {N}]"));
    }
    // The shape is read from the file, and hdf5 reserves it before reading: a damaged one must be an error,
    // not a petabyte allocation (the fuzzers found one).
    let need = (ds.size() as u64).saturating_mul(8);
    if need > file_bytes.saturating_mul(MAX_EXPANSION) {
        return Err(format!("shape {shape:?} needs {need} bytes, more than the {file_bytes}-byte file can hold"));
    }
    let values: Vec<f64> = ds.read_raw().map_err(|e| format!("read as f64: {e}"))?;
    Ok(values.chunks_exact(N).map(|c| c.try_into().expect("N values")).collect())
}

fn pose_from_json(meta: &Json, key: &str) -> Option<[f64; 6]> {
    let v: Vec<f64> = meta.get(key)?.as_array()?.iter().filter_map(Json::as_f64).collect();
    v.try_into().ok()
}

/// Reads metadata and `trajectory.h5` of one episode folder (not the video).
pub fn read_raw_episode(dir: &Path, camera: ExteriorCamera) -> Result<RawEpisode, EpisodeError> {
    let at = dir.display().to_string();
    let fail = |field: &str, reason: String| EpisodeError::new(&at, field, reason);
    let metadata_path = metadata_file(dir).map_err(|e| fail("metadata", e))?;
    let text = std::fs::read_to_string(&metadata_path).map_err(|e| fail("metadata", e.to_string()))?;
    let metadata: Json = serde_json::from_str(&text).map_err(|e| fail("metadata", format!("not JSON: {e}")))?;
    let (serial_key, extr_key) = match camera {
        ExteriorCamera::One => (mk::EXT1_CAM_SERIAL, mk::EXT1_CAM_EXTRINSICS),
        ExteriorCamera::Two => (mk::EXT2_CAM_SERIAL, mk::EXT2_CAM_EXTRINSICS),
    };
    let serial = string_field(&metadata, serial_key).ok_or_else(|| fail(serial_key, "missing in metadata".into()))?;
    let task = string_field(&metadata, mk::CURRENT_TASK).unwrap_or_default().trim().to_string();
    if task.is_empty() {
        return Err(fail(mk::CURRENT_TASK, "empty or missing instruction".into()));
    }
    let h5_path = dir.join(h5::TRAJECTORY_FILE);
    let file = hdf5_metno::File::open(&h5_path).map_err(|e| fail(h5::TRAJECTORY_FILE, format!("cannot open: {e}")))?;
    let file_bytes = std::fs::metadata(&h5_path).map(|m| m.len()).unwrap_or(0);
    let gripper_position: Vec<f64> = rows::<1>(&file, file_bytes, h5::GRIPPER_POSITION)
        .map_err(|e| fail(h5::GRIPPER_POSITION, e))?
        .into_iter()
        .map(|r| r[0])
        .collect();
    let cartesian_position =
        rows::<6>(&file, file_bytes, h5::CARTESIAN_POSITION).map_err(|e| fail(h5::CARTESIAN_POSITION, e))?;
    let extr_path = h5::camera_extrinsics_left(&serial);
    let extrinsics = match rows::<6>(&file, file_bytes, &extr_path) {
        Ok(r) => r,
        Err(e) if !file.link_exists(&extr_path) => match pose_from_json(&metadata, extr_key) {
            Some(p) => {
                tracing::warn!(episode = %at, "{extr_path} missing, using metadata {extr_key}");
                vec![p; gripper_position.len()]
            }
            None => return Err(fail(&extr_path, format!("{e}; metadata {extr_key} missing too"))),
        },
        Err(e) => return Err(fail(&extr_path, e)),
    };
    for (name, len) in [(h5::CARTESIAN_POSITION, cartesian_position.len()), (extr_path.as_str(), extrinsics.len())] {
        if len != gripper_position.len() {
            return Err(fail(name, format!("{len} steps, gripper_position has {}", gripper_position.len())));
        }
    }
    let mp4_path = dir.join(h5::mp4_path(&serial));
    Ok(RawEpisode {
        dir: dir.to_path_buf(),
        metadata_path,
        metadata,
        task,
        serial,
        gripper_position,
        cartesian_position,
        extrinsics,
        mp4_path,
    })
}

fn intrinsics_source(ep: &RawEpisode, opts: &DroidOptions) -> Result<Option<Intrinsics>, EpisodeError> {
    if let Some(k) = opts.intrinsics {
        return Ok(Some(k));
    }
    let path = ep.dir.join(intrinsics_file_name(&ep.serial));
    if !path.exists() {
        return Ok(None);
    }
    load_intrinsics_json(&path)
        .map(Some)
        .map_err(|e| EpisodeError::new(ep.dir.display().to_string(), "intrinsics", e.to_string()))
}

/// Contact, projected path and contact frame of one raw episode folder; `episode_id` is its path relative
/// to the release root.
pub fn read_episode_candidate(dir: &Path, episode_id: &str, opts: &DroidOptions) -> Result<Candidate, EpisodeError> {
    let ep = read_raw_episode(dir, opts.camera)?;
    let at = dir.display().to_string();
    let fail = |field: &str, reason: String| EpisodeError::new(&at, field, reason);
    let range = contact_range(&ep.gripper_position, opts.contact_fraction, opts.stop_when_gripper_opens)
        .map_err(|e| fail(h5::GRIPPER_POSITION, e.reason))?;
    let extr_field = h5::camera_extrinsics_left(&ep.serial);
    let pose = ep.extrinsics[range.start];
    if pose.iter().any(|v| !v.is_finite()) {
        return Err(fail(&extr_field, format!("step {} not finite: {pose:?}", range.start)));
    }
    let world_from_camera = isometry_from_pose6(&pose, opts.rotation);
    let mp4_field = h5::mp4_path(&ep.serial);
    let crop_step = opts.crop_frame.step(range.start);
    let frame = crate::video::read_rgb_frame(&ep.mp4_path, crop_step).map_err(|e| fail(&mp4_field, e.to_string()))?;
    let (w, h) = frame.dimensions();
    let intrinsics = match intrinsics_source(&ep, opts)? {
        Some(k) if (k.width, k.height) == (w, h) => k,
        Some(k) => scale_intrinsics(&k, w, h),
        None => zed2_fallback_intrinsics(w, h),
    };
    let found = extract_with(opts, &ep.gripper_position, &ep.cartesian_position, &world_from_camera, &intrinsics)
        .map_err(|e| fail(extract_error_field(&e, h5::GRIPPER_POSITION, h5::CARTESIAN_POSITION), e.reason))?;
    Ok(super::Found {
        source: raap_schemas::Source::DroidRaw,
        episode_id: episode_id.to_string(),
        episode_path: &at,
        task: ep.task,
        frame,
        crop_step,
        intrinsics,
        world_from_camera: &world_from_camera,
        extracted: found,
    }
    .candidate())
}

fn is_episode_dir(dir: &Path) -> bool {
    dir.join(h5::TRAJECTORY_FILE).is_file() || metadata_file(dir).is_ok()
}

/// Every episode folder under `root` (or `root` itself), sorted by path.
pub fn find_episode_dirs(root: &Path) -> Result<Vec<PathBuf>, FormatError> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<(), FormatError> {
        if is_episode_dir(dir) {
            out.push(dir.to_path_buf());
            return Ok(());
        }
        let mut subdirs: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| FormatError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        subdirs.sort();
        for d in subdirs {
            walk(&d, out)?;
        }
        Ok(())
    }
    if !root.is_dir() {
        return Err(FormatError::layout(root, "not a folder"));
    }
    let mut out = Vec::new();
    walk(root, &mut out)?;
    if out.is_empty() {
        return Err(FormatError::layout(root, "no DROID raw episode folders (with trajectory.h5 / metadata_*.json)"));
    }
    Ok(out)
}

/// One [`Candidate`] (or the reason it failed) per raw episode folder under `root`.
pub fn read_candidates(
    root: &Path,
    opts: &DroidOptions,
) -> Result<impl Iterator<Item = Result<Candidate, EpisodeError>> + use<>, FormatError> {
    let dirs = find_episode_dirs(root)?;
    let (root, opts) = (root.to_path_buf(), opts.clone());
    Ok(dirs.into_iter().map(move |dir| {
        let id = dir.strip_prefix(&root).unwrap_or(&dir).display().to_string();
        let id = if id.is_empty() {
            dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
        } else {
            id
        };
        read_episode_candidate(&dir, &id, &opts)
    }))
}
