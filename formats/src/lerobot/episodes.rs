//! `meta/episodes/chunk-XXX/file-XXX.parquet` (one row per episode: where its frames and video lie) and
//! `meta/tasks.parquet` (task index → text).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use super::keys::{EPISODES_DIR, TASKS_PARQUET, episodes as ek, tasks as tk};
use super::table::Table;
use crate::FormatError;

/// Where one camera's frames of an episode lie: a shared video file and the seconds inside it.
#[derive(Debug, Clone, PartialEq)]
pub struct VideoSpan {
    pub chunk_index: u64,
    pub file_index: u64,
    pub from_timestamp: f64,
    pub to_timestamp: f64,
}

/// One row of the episode tables. A camera whose columns are missing or unreadable is kept as the reason,
/// so only episodes read with that camera are rejected.
#[derive(Debug, Clone)]
pub struct EpisodeRow {
    pub episode_index: u64,
    pub length: u64,
    pub tasks: Vec<String>,
    pub data_chunk_index: u64,
    pub data_file_index: u64,
    pub dataset_from_index: u64,
    pub dataset_to_index: u64,
    pub videos: BTreeMap<String, Result<VideoSpan, String>>,
    /// The episode table file and its row, for error messages.
    pub table: PathBuf,
    pub row: usize,
}

/// Every `chunk-*/file-*.parquet` under `meta/episodes`, in name order.
fn episode_tables(root: &Path) -> Result<Vec<PathBuf>, FormatError> {
    let dir = root.join(EPISODES_DIR);
    let mut out = Vec::new();
    let mut chunks: Vec<PathBuf> = std::fs::read_dir(&dir)
        .map_err(|e| FormatError::io(&dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("chunk-")))
        .collect();
    chunks.sort();
    for chunk in chunks {
        let mut files: Vec<PathBuf> = std::fs::read_dir(&chunk)
            .map_err(|e| FormatError::io(&chunk, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| {
                p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("file-") && n.ends_with(".parquet"))
            })
            .collect();
        files.sort();
        out.extend(files);
    }
    if out.is_empty() {
        return Err(FormatError::layout(&dir, "no chunk-XXX/file-XXX.parquet episode tables"));
    }
    Ok(out)
}

/// Every episode row, sorted by `episode_index`. `video_keys` are the cameras whose spans are read.
pub fn read_episode_rows(root: &Path, video_keys: &[&str]) -> Result<Vec<EpisodeRow>, FormatError> {
    const NEEDED: [&str; 7] = [
        ek::EPISODE_INDEX,
        ek::LENGTH,
        ek::DATA_CHUNK_INDEX,
        ek::DATA_FILE_INDEX,
        ek::DATASET_FROM_INDEX,
        ek::DATASET_TO_INDEX,
        ek::TASKS,
    ];
    let video_cols: Vec<[String; 4]> = video_keys
        .iter()
        .map(|k| ["chunk_index", "file_index", "from_timestamp", "to_timestamp"].map(|f| ek::video(k, f)))
        .collect();
    let mut columns: Vec<&str> = NEEDED.to_vec();
    columns.extend(video_cols.iter().flatten().map(String::as_str));
    let mut rows = Vec::new();
    for path in episode_tables(root)? {
        let t = Table::read(&path, &columns).map_err(|e| FormatError::layout(&path, e))?;
        let n = t.rows();
        let ints = |col: &str| -> Result<Vec<u64>, FormatError> {
            let v = t.i64s(col, 0..n).map_err(|e| FormatError::layout(&path, format!("{col}: {e}")))?;
            v.into_iter()
                .map(|x| u64::try_from(x).map_err(|_| FormatError::layout(&path, format!("{col}: negative value {x}"))))
                .collect()
        };
        let (index, length) = (ints(ek::EPISODE_INDEX)?, ints(ek::LENGTH)?);
        let (chunk, file) = (ints(ek::DATA_CHUNK_INDEX)?, ints(ek::DATA_FILE_INDEX)?);
        let (from, to) = (ints(ek::DATASET_FROM_INDEX)?, ints(ek::DATASET_TO_INDEX)?);
        // `tasks` is informative (the frames' task_index is authoritative): a table without it still reads.
        let tasks = t.string_lists(ek::TASKS, 0..n).unwrap_or_else(|_| vec![Vec::new(); n]);
        let spans: Vec<(&str, Result<Vec<VideoSpan>, String>)> =
            video_keys.iter().zip(&video_cols).map(|(key, cols)| (*key, read_spans(&t, cols, n))).collect();
        for i in 0..n {
            let videos = spans
                .iter()
                .map(|(key, s)| (key.to_string(), s.as_ref().map(|v| v[i].clone()).map_err(Clone::clone)))
                .collect();
            rows.push(EpisodeRow {
                episode_index: index[i],
                length: length[i],
                tasks: tasks[i].clone(),
                data_chunk_index: chunk[i],
                data_file_index: file[i],
                dataset_from_index: from[i],
                dataset_to_index: to[i],
                videos,
                table: path.clone(),
                row: i,
            });
        }
    }
    rows.sort_by_key(|r| r.episode_index);
    if let Some(w) = rows.windows(2).find(|w| w[0].episode_index == w[1].episode_index) {
        return Err(FormatError::layout(
            &w[1].table,
            format!("{}: episode {} appears twice", ek::EPISODE_INDEX, w[1].episode_index),
        ));
    }
    Ok(rows)
}

fn read_spans(t: &Table, cols: &[String; 4], n: usize) -> Result<Vec<VideoSpan>, String> {
    let named = |col: &str, e: String| format!("{col}: {e}");
    let chunk = t.i64s(&cols[0], 0..n).map_err(|e| named(&cols[0], e))?;
    let file = t.i64s(&cols[1], 0..n).map_err(|e| named(&cols[1], e))?;
    let from = t.f64s(&cols[2], 0..n).map_err(|e| named(&cols[2], e))?;
    let to = t.f64s(&cols[3], 0..n).map_err(|e| named(&cols[3], e))?;
    Ok((0..n)
        .map(|i| VideoSpan {
            chunk_index: chunk[i].max(0) as u64,
            file_index: file[i].max(0) as u64,
            from_timestamp: from[i],
            to_timestamp: to[i],
        })
        .collect())
}

/// `meta/tasks.parquet` as task index → text.
pub fn read_tasks(root: &Path) -> Result<BTreeMap<i64, String>, FormatError> {
    let path = root.join(TASKS_PARQUET);
    let t =
        Table::read(&path, &[tk::TASK_INDEX, tk::TASK, tk::PANDAS_INDEX]).map_err(|e| FormatError::layout(&path, e))?;
    let n = t.rows();
    let text_col = [tk::TASK, tk::PANDAS_INDEX].into_iter().find(|c| t.has(c)).ok_or_else(|| {
        FormatError::layout(&path, format!("no task text column (`{}` or `{}`)", tk::TASK, tk::PANDAS_INDEX))
    })?;
    let index =
        t.i64s(tk::TASK_INDEX, 0..n).map_err(|e| FormatError::layout(&path, format!("{}: {e}", tk::TASK_INDEX)))?;
    let text = t.strings(text_col, 0..n).map_err(|e| FormatError::layout(&path, format!("{text_col}: {e}")))?;
    Ok(index.into_iter().zip(text).collect())
}
