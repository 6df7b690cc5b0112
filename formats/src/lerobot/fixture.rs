//! LeRobot v3 fixtures in the real layout, for tests and benchmarks: video chunks encoded here by FFmpeg
//! (AV1 as LeRobot's encoder, or H.264 as older ports), each holding several episodes back to back; the
//! Parquet tables and `meta/info.json` written by real pyarrow ([`WRITER_PY`], run in a Python that has
//! it), so the reader is checked against files it did not write itself.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use image::RgbImage;
use serde_json::{Map, Value, json};

use super::keys::{episodes as ek, frames as fk, images};
use crate::FormatError;
use crate::droid::{DROID_FPS, DroidEpisode};
use crate::video::{Mp4Options, VideoCodec, write_rgb_mp4_with};

/// The pyarrow writer (`python -c WRITER_PY < spec.json`).
pub const WRITER_PY: &str = include_str!("write_lerobot.py");

/// How a fixture is cut into files.
#[derive(Debug, Clone)]
pub struct FixtureLayout {
    pub codec: VideoCodec,
    pub episodes_per_data_file: usize,
    pub episodes_per_video_file: usize,
    pub episodes_per_meta_file: usize,
    /// `chunks_size`: files per chunk folder before the chunk index moves on.
    pub files_per_chunk: u64,
    /// Per-episode overrides of episode-table columns `(episode index, column, value)`, for bad inputs.
    pub overrides: Vec<(usize, String, Value)>,
}

impl Default for FixtureLayout {
    fn default() -> Self {
        Self {
            codec: VideoCodec::Av1,
            episodes_per_data_file: 2,
            episodes_per_video_file: 2,
            episodes_per_meta_file: 2,
            files_per_chunk: 1000,
            overrides: Vec::new(),
        }
    }
}

/// A Python that imports pyarrow: `RAAP_PYARROW_PYTHON`, else set-up's `<raap home>/cache/venv-fixtures`
/// (`RAAP_HOME`, else the nearest `.raap/` above the working directory or this executable).
pub fn pyarrow_python() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("RAAP_PYARROW_PYTHON") {
        return Ok(PathBuf::from(p));
    }
    let rel = Path::new("cache/venv-fixtures/bin/python");
    let mut homes: Vec<PathBuf> = std::env::var_os("RAAP_HOME").map(PathBuf::from).into_iter().collect();
    let starts = [std::env::current_dir().ok(), std::env::current_exe().ok()];
    for start in starts.into_iter().flatten() {
        homes.extend(start.ancestors().map(|a| a.join(".raap")));
    }
    homes.into_iter().map(|h| h.join(rel)).find(|p| p.is_file()).ok_or_else(|| {
        "no Python with pyarrow: run `python3 scripts/setup.py` (it installs .raap/cache/venv-fixtures) or set \
         RAAP_PYARROW_PYTHON"
            .to_string()
    })
}

/// The features DROID's port declares (all written by [`write_fixture`]).
pub fn droid_info_features(width: u32, height: u32, codec: VideoCodec) -> Map<String, Value> {
    let mut f = Map::new();
    let num = |dtype: &str, n: usize| json!({"dtype": dtype, "shape": [n], "names": null});
    for (k, n) in [
        (fk::CARTESIAN_POSITION, 6),
        (fk::GRIPPER_POSITION, 1),
        (fk::JOINT_POSITION, 7),
        (fk::STATE, 8),
        (fk::ACTION_CARTESIAN_POSITION, 6),
        (fk::ACTION_GRIPPER_POSITION, 1),
        (fk::ACTION_JOINT_POSITION, 7),
        (fk::ACTION_JOINT_VELOCITY, 7),
        (fk::ACTION, 8),
        (fk::EXTRINSICS_WRIST_LEFT, 6),
        (fk::EXTRINSICS_EXTERIOR_1_LEFT, 6),
        (fk::EXTRINSICS_EXTERIOR_2_LEFT, 6),
        (fk::TIMESTAMP, 1),
    ] {
        f.insert(k.into(), num("float32", n));
    }
    for k in [fk::IS_FIRST, fk::IS_LAST, fk::IS_TERMINAL, fk::IS_EPISODE_SUCCESSFUL] {
        f.insert(k.into(), num("bool", 1));
    }
    for k in fk::LANGUAGE_INSTRUCTIONS {
        f.insert(k.into(), num("string", 1));
    }
    for k in [fk::FRAME_INDEX, fk::EPISODE_INDEX, fk::INDEX, fk::TASK_INDEX] {
        f.insert(k.into(), num("int64", 1));
    }
    let codec = match codec {
        VideoCodec::Av1 => "av1",
        VideoCodec::H264 => "h264",
    };
    for k in [images::WRIST_LEFT, images::EXTERIOR_1_LEFT, images::EXTERIOR_2_LEFT] {
        f.insert(
            k.into(),
            json!({"dtype": "video", "shape": [height, width, 3], "names": ["height", "width", "channels"],
                   "info": {"video.height": height, "video.width": width, "video.codec": codec,
                            "video.pix_fmt": "yuv420p", "video.fps": DROID_FPS, "video.channels": 3}}),
        );
    }
    f
}

fn chunk_file(n: usize, per_chunk: u64) -> (u64, u64) {
    (n as u64 / per_chunk, n as u64 % per_chunk)
}

/// The camera's frames of one episode (black where the episode has none for that camera).
fn camera_frames(ep: &DroidEpisode, key: &str) -> Vec<RgbImage> {
    let (w, h) = ep.steps[0].exterior_image_1.dimensions();
    ep.steps
        .iter()
        .map(|s| match key {
            images::EXTERIOR_1_LEFT => s.exterior_image_1.clone(),
            images::EXTERIOR_2_LEFT => s.exterior_image_2.clone().unwrap_or_else(|| RgbImage::new(w, h)),
            _ => s.wrist_image.clone().unwrap_or_else(|| RgbImage::new(w, h)),
        })
        .collect()
}

/// Writes `episodes` (indices 0..n) as a LeRobot v3 dataset under `root` with `python` (pyarrow).
pub fn write_fixture(
    root: &Path,
    episodes: &[DroidEpisode],
    layout: &FixtureLayout,
    python: &Path,
) -> Result<(), FormatError> {
    let first = episodes.first().ok_or_else(|| FormatError::layout(root, "no episodes to write"))?;
    let (w, h) = first.steps[0].exterior_image_1.dimensions();
    let fps = DROID_FPS;
    let per = |n: usize| n.max(1);
    let opts = match layout.codec {
        VideoCodec::Av1 => Mp4Options::lerobot_av1(),
        VideoCodec::H264 => Mp4Options { gop: Some(2), ..Mp4Options::default() },
    };
    let info = json!({
        "codebase_version": "v3.0",
        "robot_type": "franka",
        "total_episodes": episodes.len(),
        "total_frames": episodes.iter().map(|e| e.steps.len()).sum::<usize>(),
        "total_tasks": 0,
        "chunks_size": layout.files_per_chunk,
        "data_files_size_in_mb": 100,
        "video_files_size_in_mb": 500,
        "fps": fps,
        "splits": {"train": format!("0:{}", episodes.len())},
        "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
        "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4",
        "features": droid_info_features(w, h, layout.codec),
    });
    let mut tasks: Vec<String> = Vec::new();
    let mut rows: Vec<Map<String, Value>> = Vec::new();
    let mut global = 0usize;
    for (i, ep) in episodes.iter().enumerate() {
        let task = crate::droid::first_instruction(&[
            &ep.language_instruction,
            &ep.language_instruction_2,
            &ep.language_instruction_3,
        ])
        .unwrap_or_default()
        .to_string();
        if !tasks.contains(&task) {
            tasks.push(task.clone());
        }
        let (dc, df) = chunk_file(i / per(layout.episodes_per_data_file), layout.files_per_chunk);
        let (mc, mf) = chunk_file(i / per(layout.episodes_per_meta_file), layout.files_per_chunk);
        let mut row = Map::new();
        row.insert(ek::EPISODE_INDEX.into(), json!(i));
        row.insert(ek::TASKS.into(), json!([task]));
        row.insert(ek::LENGTH.into(), json!(ep.steps.len()));
        row.insert(ek::DATA_CHUNK_INDEX.into(), json!(dc));
        row.insert(ek::DATA_FILE_INDEX.into(), json!(df));
        row.insert(ek::DATASET_FROM_INDEX.into(), json!(global));
        row.insert(ek::DATASET_TO_INDEX.into(), json!(global + ep.steps.len()));
        row.insert("meta/episodes/chunk_index".into(), json!(mc));
        row.insert("meta/episodes/file_index".into(), json!(mf));
        global += ep.steps.len();
        rows.push(row);
    }
    // Videos: each file holds its episodes back to back; an episode's span is its frames' seconds in it.
    for key in [images::EXTERIOR_1_LEFT, images::EXTERIOR_2_LEFT, images::WRIST_LEFT] {
        for (n, group) in episodes.chunks(per(layout.episodes_per_video_file)).enumerate() {
            let (chunk, file) = chunk_file(n, layout.files_per_chunk);
            let mut frames = Vec::new();
            for (j, ep) in group.iter().enumerate() {
                let row = &mut rows[n * per(layout.episodes_per_video_file) + j];
                let from = frames.len() as f64 / fps;
                frames.extend(camera_frames(ep, key));
                row.insert(ek::video(key, "chunk_index"), json!(chunk));
                row.insert(ek::video(key, "file_index"), json!(file));
                row.insert(ek::video(key, "from_timestamp"), json!(from));
                row.insert(ek::video(key, "to_timestamp"), json!(frames.len() as f64 / fps));
            }
            let path = root.join(format!("videos/{key}/chunk-{chunk:03}/file-{file:03}.mp4"));
            std::fs::create_dir_all(path.parent().expect("has a parent")).map_err(|e| FormatError::io(&path, e))?;
            write_rgb_mp4_with(&path, &frames, fps, &opts)
                .map_err(|e| FormatError::Video { path: path.clone(), reason: e.to_string() })?;
        }
    }
    for (i, column, value) in &layout.overrides {
        rows[*i].insert(column.clone(), value.clone());
    }
    let data_files = data_columns(episodes, &tasks, layout);
    let meta_files: Vec<Value> = (0..episodes.len())
        .collect::<Vec<_>>()
        .chunks(per(layout.episodes_per_meta_file))
        .enumerate()
        .map(|(n, members)| {
            let (c, f) = chunk_file(n, layout.files_per_chunk);
            json!([c, f, members])
        })
        .collect();
    let mut info = info;
    info["total_tasks"] = json!(tasks.len());
    let spec = json!({"root": root, "info": info, "tasks": tasks, "episodes": rows, "meta_files": meta_files,
                      "data_files": data_files});
    run_writer(python, &spec, root)
}

/// Per data file, every frame column as LeRobot's DROID port has it.
fn data_columns(episodes: &[DroidEpisode], tasks: &[String], layout: &FixtureLayout) -> Vec<Value> {
    let per = layout.episodes_per_data_file.max(1);
    let mut out = Vec::new();
    let mut global = 0usize;
    for (n, group) in episodes.chunks(per).enumerate() {
        let mut cols: Map<String, Value> = Map::new();
        let mut push = |k: &str, v: Value| {
            cols.entry(k.to_string())
                .or_insert_with(|| Value::Array(Vec::new()))
                .as_array_mut()
                .expect("array")
                .push(v);
        };
        for (j, ep) in group.iter().enumerate() {
            let instr = [&ep.language_instruction, &ep.language_instruction_2, &ep.language_instruction_3];
            let task = crate::droid::first_instruction(&instr).unwrap_or_default();
            let task_index = tasks.iter().position(|t| t == task).unwrap_or(0);
            let t_len = ep.steps.len();
            for (s, step) in ep.steps.iter().enumerate() {
                // Actions: the next step's state (the last step holds), velocities by finite difference.
                let next = &ep.steps[(s + 1).min(t_len - 1)];
                let joint_velocity: Vec<f64> =
                    next.joint_position.iter().zip(&step.joint_position).map(|(a, b)| (a - b) * DROID_FPS).collect();
                let state: Vec<f64> = step.joint_position.iter().copied().chain([step.gripper_position]).collect();
                let action: Vec<f64> = next.joint_position.iter().copied().chain([next.gripper_position]).collect();
                push(fk::INDEX, json!(global));
                push(fk::EPISODE_INDEX, json!(n * per + j));
                push(fk::FRAME_INDEX, json!(s));
                push(fk::TIMESTAMP, json!(s as f64 / DROID_FPS));
                push(fk::TASK_INDEX, json!(task_index));
                push(fk::CARTESIAN_POSITION, json!(step.cartesian_position));
                push(fk::GRIPPER_POSITION, json!(step.gripper_position));
                push(fk::JOINT_POSITION, json!(step.joint_position));
                push(fk::STATE, json!(state));
                push(fk::ACTION_CARTESIAN_POSITION, json!(next.cartesian_position));
                push(fk::ACTION_GRIPPER_POSITION, json!(next.gripper_position));
                push(fk::ACTION_JOINT_POSITION, json!(next.joint_position));
                push(fk::ACTION_JOINT_VELOCITY, json!(joint_velocity));
                push(fk::ACTION, json!(action));
                push(fk::EXTRINSICS_WRIST_LEFT, json!(ep.extrinsics_wrist));
                push(fk::EXTRINSICS_EXTERIOR_1_LEFT, json!(ep.extrinsics_exterior_1));
                push(fk::EXTRINSICS_EXTERIOR_2_LEFT, json!(ep.extrinsics_exterior_2));
                for (k, text) in fk::LANGUAGE_INSTRUCTIONS.into_iter().zip(instr) {
                    push(k, json!(text));
                }
                push(fk::IS_FIRST, json!(s == 0));
                push(fk::IS_LAST, json!(s + 1 == t_len));
                push(fk::IS_TERMINAL, json!(s + 1 == t_len));
                push(fk::IS_EPISODE_SUCCESSFUL, json!(ep.success));
                global += 1;
            }
        }
        let (chunk, file) = chunk_file(n, layout.files_per_chunk);
        out.push(json!({"chunk": chunk, "file": file, "columns": cols}));
    }
    out
}

fn run_writer(python: &Path, spec: &Value, root: &Path) -> Result<(), FormatError> {
    let fail = |reason: String| FormatError::layout(root, format!("pyarrow writer ({}): {reason}", python.display()));
    let mut child = Command::new(python)
        .args(["-c", WRITER_PY])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| fail(format!("cannot start: {e}")))?;
    let body = serde_json::to_vec(spec).expect("JSON values serialise");
    child.stdin.take().expect("piped").write_all(&body).map_err(|e| fail(e.to_string()))?;
    let out = child.wait_with_output().map_err(|e| fail(e.to_string()))?;
    if !out.status.success() {
        return Err(fail(String::from_utf8_lossy(&out.stderr).into_owned()));
    }
    Ok(())
}
