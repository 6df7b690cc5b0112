//! A LeRobot v3 dataset opened once (info, episode tables, tasks), then read episode by episode into
//! [`Candidate`]s with the same contact and path rules as the RLDS reader ([`crate::droid::extract`]).

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use super::episodes::{EpisodeRow, read_episode_rows, read_tasks};
use super::info::Info;
use super::keys::{INFO_JSON, episodes as ek, frames as fk, images};
use super::table::Table;
use crate::droid::extract::{contact_range, extract_error_field};
use crate::droid::pose::isometry_from_pose6;
use crate::droid::{DroidOptions, ExteriorCamera, first_instruction, intrinsics_for};
use crate::{Candidate, EpisodeError, FormatError};

/// The camera's video feature and extrinsics column.
pub fn camera_keys(camera: ExteriorCamera) -> (&'static str, &'static str) {
    match camera {
        ExteriorCamera::One => (images::EXTERIOR_1_LEFT, fk::EXTRINSICS_EXTERIOR_1_LEFT),
        ExteriorCamera::Two => (images::EXTERIOR_2_LEFT, fk::EXTRINSICS_EXTERIOR_2_LEFT),
    }
}

/// `episode_000042`: the candidate's `episode_id` (stable: LeRobot never renumbers a dataset's episodes).
pub fn episode_id(index: u64) -> String {
    format!("episode_{index:06}")
}

/// An opened dataset: what `meta/` says, before any frame is read.
#[derive(Debug, Clone)]
pub struct LerobotDataset {
    pub root: PathBuf,
    pub info: Info,
    /// Sorted by episode index.
    pub episodes: Vec<EpisodeRow>,
    pub tasks: BTreeMap<i64, String>,
}

impl LerobotDataset {
    /// Reads `meta/info.json`, `meta/tasks.parquet` and every episode table; a problem there is the whole
    /// dataset's ([`FormatError`]). Per-episode problems come later, from [`Self::into_candidates`].
    pub fn open(root: &Path) -> Result<Self, FormatError> {
        let info = Info::load(root)?;
        let keys: Vec<&str> =
            info.features.iter().filter(|(_, f)| f.dtype == "video").map(|(k, _)| k.as_str()).collect();
        let episodes = read_episode_rows(root, &keys)?;
        let tasks = read_tasks(root)?;
        Ok(Self { root: root.to_path_buf(), info, episodes, tasks })
    }

    /// Every episode index, ascending: what an incremental run picks its next batch from.
    pub fn episode_indices(&self) -> Vec<u64> {
        self.episodes.iter().map(|e| e.episode_index).collect()
    }

    /// The dataset's episode indices that fall in any of `ranges` (half-open), ascending.
    pub fn indices_in(&self, ranges: &[Range<u64>]) -> Vec<u64> {
        self.episode_indices().into_iter().filter(|i| ranges.iter().any(|r| r.contains(i))).collect()
    }

    /// Candidates of the chosen episodes (every one when `selection` is `None`), in the selection's order.
    pub fn into_candidates(self, selection: Option<Vec<u64>>, opts: &DroidOptions) -> LerobotCandidates {
        let selection = selection.unwrap_or_else(|| self.episode_indices());
        LerobotCandidates {
            dataset: self,
            opts: opts.clone(),
            selection: selection.into_iter(),
            cache: None,
            timings: ReadTimings::default(),
        }
    }
}

/// Time spent so far, by kind (the reader benchmark's decode share).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ReadTimings {
    pub episodes: usize,
    /// Data-file Parquet reads and column extraction.
    pub parquet: Duration,
    /// Probing and decoding video.
    pub video: Duration,
    pub total: Duration,
}

/// One data file's frames, kept while consecutive episodes come from it.
struct DataFile {
    table: Table,
    episode_index: Vec<i64>,
}

/// Iterator of one [`Candidate`] (or its [`EpisodeError`]) per selected episode.
pub struct LerobotCandidates {
    dataset: LerobotDataset,
    opts: DroidOptions,
    selection: std::vec::IntoIter<u64>,
    cache: Option<(PathBuf, Result<DataFile, EpisodeError>)>,
    timings: ReadTimings,
}

impl LerobotCandidates {
    pub fn timings(&self) -> ReadTimings {
        self.timings
    }
}

impl Iterator for LerobotCandidates {
    type Item = Result<Candidate, EpisodeError>;

    fn next(&mut self) -> Option<Self::Item> {
        let index = self.selection.next()?;
        let t = Instant::now();
        let out = self.read(index);
        self.timings.episodes += 1;
        self.timings.total += t.elapsed();
        Some(out)
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        self.selection.size_hint()
    }
}

/// The features every episode needs with this camera: `(key, width)`; 0 = a video.
fn required_features(camera: ExteriorCamera) -> [(&'static str, usize); 4] {
    let (video, extrinsics) = camera_keys(camera);
    [(fk::CARTESIAN_POSITION, 6), (fk::GRIPPER_POSITION, 1), (extrinsics, 6), (video, 0)]
}

/// The frames raap uses of one episode.
struct Frames {
    timestamp: Vec<f64>,
    task_index: Vec<i64>,
    gripper: Vec<f64>,
    cartesian: Vec<[f64; 6]>,
    extrinsics: Vec<[f64; 6]>,
    /// Frame 0's `language_instruction{,_2,_3}` (empty where the feature is absent).
    instructions: [String; 3],
}

impl LerobotCandidates {
    fn info_path(&self) -> String {
        self.dataset.root.join(INFO_JSON).display().to_string()
    }

    fn read(&mut self, index: u64) -> Result<Candidate, EpisodeError> {
        let ds = &self.dataset;
        // Sorted by index (open sorts them): a binary search, as DROID has ~92k episodes.
        let found = ds.episodes.binary_search_by_key(&index, |e| e.episode_index).ok();
        let Some(row) = found.map(|i| ds.episodes[i].clone()) else {
            let at = ds.root.join(super::keys::EPISODES_DIR).display().to_string();
            return Err(EpisodeError::new(at, ek::EPISODE_INDEX, format!("no episode {index} in the episode tables")));
        };
        for (key, width) in required_features(self.opts.camera) {
            let feature = ds.info.feature(key).map_err(|e| EpisodeError::new(self.info_path(), key, e))?;
            let ok = match width {
                0 => feature.dtype == "video",
                w => feature.shape.iter().product::<usize>() == w,
            };
            if !ok {
                let want = if width == 0 { "dtype video".to_string() } else { format!("shape [{width}]") };
                let reason = format!("features.{key} is {} {:?}, expected {want}", feature.dtype, feature.shape);
                return Err(EpisodeError::new(self.info_path(), key, reason));
            }
        }
        let t = Instant::now();
        let frames = self.frames(&row);
        self.timings.parquet += t.elapsed();
        let (frames, data_path) = frames?;
        let at = format!("{}#episode_index={index}", data_path.display());
        let fail = |field: &str, reason: String| EpisodeError::new(&at, field, reason);
        let task = first_instruction(&frames.instructions)
            .map(str::to_string)
            .or_else(|| frames.task_index.first().and_then(|i| self.dataset.tasks.get(i)).cloned())
            .or_else(|| row.tasks.first().cloned())
            .filter(|t| !t.trim().is_empty())
            .ok_or_else(|| fail(fk::LANGUAGE_INSTRUCTION, "empty in all three instructions and no task".into()))?;
        let opts = &self.opts;
        let range = contact_range(&frames.gripper, opts.contact_fraction, opts.stop_when_gripper_opens)
            .map_err(|e| fail(fk::GRIPPER_POSITION, e.reason))?;
        let (video_key, extr_key) = camera_keys(opts.camera);
        let pose = frames.extrinsics[range.start];
        if pose.iter().any(|v| !v.is_finite()) {
            return Err(fail(extr_key, format!("frame {} not finite: {pose:?}", range.start)));
        }
        let world_from_camera = isometry_from_pose6(&pose, opts.rotation);
        let t = Instant::now();
        let crop_step = opts.crop_frame.step(range.start);
        let frame = self.video_frame(&row, video_key, frames.timestamp[crop_step]);
        self.timings.video += t.elapsed();
        let frame = frame?;
        let intrinsics = intrinsics_for(opts, frame.width(), frame.height());
        let found = crate::droid::extract::extract_with(
            opts,
            &frames.gripper,
            &frames.cartesian,
            &world_from_camera,
            &intrinsics,
        )
        .map_err(|e| fail(extract_error_field(&e, fk::GRIPPER_POSITION, fk::CARTESIAN_POSITION), e.reason))?;
        Ok(crate::droid::Found {
            source: raap_schemas::Source::DroidLerobot,
            episode_id: episode_id(index),
            episode_path: &at,
            task: task.trim().to_string(),
            frame,
            crop_step,
            intrinsics,
            world_from_camera: &world_from_camera,
            extracted: found,
        }
        .candidate())
    }

    /// The episode's rows of its data file (read once for consecutive episodes of the same file).
    fn frames(&mut self, row: &EpisodeRow) -> Result<(Frames, PathBuf), EpisodeError> {
        let ds = &self.dataset;
        let path = ds.info.data_file(&ds.root, row.data_chunk_index, row.data_file_index);
        // A missing or broken file is remembered too: its other episodes fail at once with the same error.
        if self.cache.as_ref().is_none_or(|(p, _)| *p != path) {
            self.cache = Some((path.clone(), load_data_file(&path, &ds.info)));
        }
        let file = match &self.cache.as_ref().expect("set above").1 {
            Ok(f) => f,
            Err(e) => return Err(e.clone()),
        };
        let at = format!("{}#episode_index={}", path.display(), row.episode_index);
        let fail = |field: &str, reason: String| EpisodeError::new(&at, field, reason);
        let rows =
            episode_rows(&file.episode_index, row.episode_index as i64).map_err(|e| fail(fk::EPISODE_INDEX, e))?;
        if rows.len() as u64 != row.length {
            return Err(fail(
                ek::LENGTH,
                format!(
                    "{} frames in the data file, the episode table ({}) says {}",
                    rows.len(),
                    row.table.display(),
                    row.length
                ),
            ));
        }
        let t = &file.table;
        let col = |key: &str| -> Result<(), EpisodeError> {
            if t.has(key) { Ok(()) } else { Err(fail(key, "column missing from the data file".into())) }
        };
        let (_, extr_key) = camera_keys(self.opts.camera);
        for key in [fk::FRAME_INDEX, fk::TIMESTAMP, fk::CARTESIAN_POSITION, fk::GRIPPER_POSITION, extr_key] {
            col(key)?;
        }
        let frame_index = t.i64s(fk::FRAME_INDEX, rows.clone()).map_err(|e| fail(fk::FRAME_INDEX, e))?;
        if let Some(i) = frame_index.iter().enumerate().position(|(i, &f)| f != i as i64) {
            return Err(fail(fk::FRAME_INDEX, format!("row {i} of the episode has frame_index {}", frame_index[i])));
        }
        let task_index = if t.has(fk::TASK_INDEX) {
            t.i64s(fk::TASK_INDEX, rows.clone()).map_err(|e| fail(fk::TASK_INDEX, e))?
        } else {
            Vec::new()
        };
        let mut instructions: [String; 3] = Default::default();
        for (slot, key) in instructions.iter_mut().zip(fk::LANGUAGE_INSTRUCTIONS) {
            if t.has(key) && !rows.is_empty() {
                *slot = t.strings(key, rows.start..rows.start + 1).map_err(|e| fail(key, e))?.remove(0);
            }
        }
        let frames = Frames {
            timestamp: t.f64s(fk::TIMESTAMP, rows.clone()).map_err(|e| fail(fk::TIMESTAMP, e))?,
            task_index,
            gripper: t.f64s(fk::GRIPPER_POSITION, rows.clone()).map_err(|e| fail(fk::GRIPPER_POSITION, e))?,
            cartesian: t
                .f64_arrays(fk::CARTESIAN_POSITION, rows.clone())
                .map_err(|e| fail(fk::CARTESIAN_POSITION, e))?,
            extrinsics: t.f64_arrays(extr_key, rows).map_err(|e| fail(extr_key, e))?,
            instructions,
        };
        Ok((frames, path))
    }

    /// The camera's frame at `timestamp` (seconds into the episode) from the shared video file.
    fn video_frame(&self, row: &EpisodeRow, key: &str, timestamp: f64) -> Result<image::RgbImage, EpisodeError> {
        let ds = &self.dataset;
        let table = row.table.display().to_string();
        let span = match row.videos.get(key) {
            Some(Ok(span)) => span.clone(),
            Some(Err(e)) => return Err(EpisodeError::new(&table, ek::video(key, "chunk_index"), e.clone())),
            None => {
                return Err(EpisodeError::new(&table, ek::video(key, "chunk_index"), "no such columns".to_string()));
            }
        };
        let path = ds.info.video_file(&ds.root, key, span.chunk_index, span.file_index).ok_or_else(|| {
            EpisodeError::new(self.info_path(), "video_path", "info.json has no video_path template".to_string())
        })?;
        let at = path.display().to_string();
        if !path.is_file() {
            return Err(EpisodeError::new(
                &at,
                ek::video(key, "file_index"),
                format!(
                    "episode {}: video chunk file missing (chunk {}, file {})",
                    row.episode_index, span.chunk_index, span.file_index
                ),
            ));
        }
        let info = crate::video::probe(&path).map_err(|e| EpisodeError::new(&at, key, e.to_string()))?;
        // Half a frame period: the nearest frame, never its neighbour.
        let tolerance = 0.49 / ds.info.fps;
        let duration = info.duration_s.unwrap_or(f64::INFINITY);
        let (from, to) = (span.from_timestamp, span.to_timestamp);
        if !(from.is_finite() && to.is_finite() && from >= 0.0 && from <= to) {
            return Err(EpisodeError::new(
                &at,
                ek::video(key, "from_timestamp"),
                format!("episode {}: span {from}..{to} s is not a time range", row.episode_index),
            ));
        }
        if to > duration + tolerance {
            return Err(EpisodeError::new(
                &at,
                ek::video(key, "to_timestamp"),
                format!("episode {} ends at {to:.3} s, the video is {duration:.3} s long", row.episode_index),
            ));
        }
        let time = from + timestamp;
        if time > to + tolerance {
            return Err(EpisodeError::new(
                &at,
                fk::TIMESTAMP,
                format!(
                    "episode {}: frame at {timestamp:.3} s lies past the episode's video span {from:.3}..{to:.3} s",
                    row.episode_index
                ),
            ));
        }
        crate::video::read_rgb_frame_at(&path, time, tolerance).map_err(|e| EpisodeError::new(&at, key, e.to_string()))
    }
}

fn load_data_file(path: &Path, info: &Info) -> Result<DataFile, EpisodeError> {
    let at = path.display().to_string();
    if !path.is_file() {
        return Err(EpisodeError::new(&at, ek::DATA_FILE_INDEX, "data chunk file missing".to_string()));
    }
    let mut columns = vec![fk::EPISODE_INDEX, fk::FRAME_INDEX, fk::TIMESTAMP, fk::TASK_INDEX];
    columns.extend([fk::CARTESIAN_POSITION, fk::GRIPPER_POSITION]);
    columns.extend([fk::EXTRINSICS_EXTERIOR_1_LEFT, fk::EXTRINSICS_EXTERIOR_2_LEFT]);
    // Instructions only where info.json declares them (a port may drop them for `task_index`).
    columns.extend(fk::LANGUAGE_INSTRUCTIONS.into_iter().filter(|k| info.features.contains_key(*k)));
    let table = Table::read(path, &columns).map_err(|e| EpisodeError::new(&at, "parquet", e))?;
    let episode_index =
        table.i64s(fk::EPISODE_INDEX, 0..table.rows()).map_err(|e| EpisodeError::new(&at, fk::EPISODE_INDEX, e))?;
    Ok(DataFile { table, episode_index })
}

/// The contiguous rows of `episode` (LeRobot writes an episode's frames together).
fn episode_rows(column: &[i64], episode: i64) -> Result<Range<usize>, String> {
    let start = column.iter().position(|&e| e == episode).ok_or_else(|| format!("no frames of episode {episode}"))?;
    let end = column[start..].iter().position(|&e| e != episode).map_or(column.len(), |k| start + k);
    if column[end..].contains(&episode) {
        return Err(format!("episode {episode}'s frames are not contiguous"));
    }
    Ok(start..end)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episode_rows_are_contiguous() {
        assert_eq!(episode_rows(&[0, 0, 1, 1, 1, 2], 1).unwrap(), 2..5);
        assert_eq!(episode_rows(&[0, 0, 1], 1).unwrap(), 2..3);
        assert!(episode_rows(&[0, 1, 0], 0).unwrap_err().contains("contiguous"));
        assert!(episode_rows(&[0, 1], 7).unwrap_err().contains("no frames"));
    }
}
