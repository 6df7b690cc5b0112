//! The memory folder side of ingest: which entry ids it already holds (so a re-run adds no duplicates),
//! buffered entries written as Parquet parts and committed through [`MemoryWriter`] (manifest last), the task
//! table, and `rejects.jsonl` (one JSON object per rejected candidate, rewritten atomically).

use std::collections::{BTreeSet, HashSet};
use std::io::Write;
use std::path::{Path, PathBuf};

use raap_schemas::memory_dir::MANIFEST_FILE;
use raap_schemas::{MemoryDir, MemoryEntry, MemoryMeta, MemoryWriter, ModelInfo, SchemaError, write_atomic};
use serde::{Deserialize, Serialize};

use crate::embed::TaskTable;

/// Rejects of every run, beside the manifest (not named by it: it is a log for people, not memory data).
pub const REJECTS_FILE: &str = "rejects.jsonl";

/// One rejected candidate or unreadable episode.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Serialize, Deserialize)]
pub struct RejectRecord {
    /// The episode's file or folder.
    pub path: String,
    /// The episode id when the reader got that far.
    pub episode_id: Option<String>,
    pub frame_index: Option<u32>,
    /// The counted reason, e.g. `direction: too_short`, `read: steps/observation/exterior_image_1_left`.
    pub kind: String,
    /// The field (input key, or entry field) at fault.
    pub field: String,
    pub reason: String,
}

impl RejectRecord {
    /// What identifies "the same candidate" across runs.
    fn key(&self) -> (String, String) {
        (self.path.clone(), self.episode_id.clone().unwrap_or_default())
    }
}

/// Reads `rejects.jsonl`; lines that are not records are dropped with a warning (the file is a log).
pub fn read_rejects(root: &Path) -> std::io::Result<Vec<RejectRecord>> {
    let path = root.join(REJECTS_FILE);
    let text = match std::fs::read_to_string(&path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(e),
    };
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .filter_map(|l| match serde_json::from_str(l) {
            Ok(r) => Some(r),
            Err(e) => {
                tracing::warn!(file = %path.display(), error = %e, "dropping an unreadable rejects line");
                None
            }
        })
        .collect())
}

/// Merges a run's rejects into the previous ones: old records of candidates this run processed again are
/// replaced by what this run found (nothing, if they now went in), the rest are kept. Sorted, deduplicated.
pub fn merge_rejects(
    old: Vec<RejectRecord>,
    touched: &HashSet<(String, String)>,
    new: &[RejectRecord],
) -> Vec<RejectRecord> {
    let set: BTreeSet<RejectRecord> =
        old.into_iter().filter(|r| !touched.contains(&r.key())).chain(new.iter().cloned()).collect();
    set.into_iter().collect()
}

/// Adds `new` to the rejects file of the memory at `root` (a scale-out shard's rejects, at its commit): old
/// records of the same candidates are replaced.
pub fn append_rejects(root: &Path, new: &[RejectRecord]) -> std::io::Result<()> {
    if new.is_empty() {
        return Ok(());
    }
    let touched: HashSet<(String, String)> = new.iter().map(RejectRecord::key).collect();
    write_rejects(root, &merge_rejects(read_rejects(root)?, &touched, new))
}

fn write_rejects(root: &Path, records: &[RejectRecord]) -> std::io::Result<()> {
    write_atomic(&root.join(REJECTS_FILE), |f| {
        let mut w = std::io::BufWriter::new(f);
        for r in records {
            serde_json::to_writer(&mut w, r)?;
            w.write_all(b"\n")?;
        }
        w.flush()
    })
}

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error(transparent)]
    Schema(#[from] SchemaError),
    #[error("{}: {error}", path.display())]
    Io { path: PathBuf, error: std::io::Error },
}

/// A memory folder open for adding entries.
pub struct MemoryOut {
    root: PathBuf,
    meta: MemoryMeta,
    text_model: ModelInfo,
    known: HashSet<String>,
    pub tasks: TaskTable,
    old_rejects: Vec<RejectRecord>,
    touched: HashSet<(String, String)>,
    rejects: Vec<RejectRecord>,
    pending: Vec<MemoryEntry>,
    episodes: BTreeSet<String>,
    part_rows: usize,
    written: usize,
    /// `tasks.generation()` when last committed.
    tasks_committed: u64,
    /// Task texts of the memory embedded by another text model: to embed again.
    pub stale_tasks: Vec<String>,
    rows_before: usize,
}

impl MemoryOut {
    /// Opens (or prepares to create) the memory at `root`; entries will be committed `part_rows` at a time.
    pub fn open(root: &Path, meta: &MemoryMeta, part_rows: usize) -> Result<Self, OutputError> {
        let text_model = meta.text_model.clone().expect("ingest always records its text model");
        let (mut known, mut tasks, mut rows_before) = (HashSet::new(), TaskTable::default(), 0);
        let mut stale_tasks = Vec::new();
        if root.join(MANIFEST_FILE).exists() {
            // Fails early (before any model work) on a memory of another image model.
            drop(MemoryWriter::open(root, meta)?);
            let dir = MemoryDir::open(root)?;
            rows_before = dir.manifest().rows;
            known = dir.entries()?.into_iter().map(|e| e.entry_id).collect();
            if let Some((_, rows)) = dir.tasks()? {
                (tasks, stale_tasks) = TaskTable::from_rows(rows, &text_model.id);
            }
        }
        let old_rejects =
            read_rejects(root).map_err(|source| OutputError::Io { path: root.join(REJECTS_FILE), error: source })?;
        Ok(Self {
            root: root.to_path_buf(),
            meta: meta.clone(),
            text_model,
            known,
            tasks,
            old_rejects,
            touched: HashSet::new(),
            rejects: Vec::new(),
            pending: Vec::new(),
            episodes: BTreeSet::new(),
            part_rows: part_rows.max(1),
            written: 0,
            tasks_committed: 0,
            stale_tasks,
            rows_before,
        })
    }

    /// Whether an entry with this id is already in the memory (or staged by this run).
    pub fn is_known(&self, entry_id: &str) -> bool {
        self.known.contains(entry_id)
    }

    /// Marks a candidate as processed by this run, so its old rejects are replaced.
    pub fn touch(&mut self, path: &str, episode_id: Option<&str>) {
        self.touched.insert((path.to_string(), episode_id.unwrap_or_default().to_string()));
    }

    pub fn reject(&mut self, r: RejectRecord) {
        self.touch(&r.path, r.episode_id.as_deref());
        self.rejects.push(r);
    }

    pub fn rejects(&self) -> &[RejectRecord] {
        &self.rejects
    }

    /// Stages a validated entry; returns whether a part should be flushed now.
    pub fn push(&mut self, entry: MemoryEntry) -> bool {
        self.known.insert(entry.entry_id.clone());
        self.episodes.insert(format!("{}:{}", entry.source, entry.episode_id));
        self.pending.push(entry);
        self.pending.len() >= self.part_rows
    }

    pub fn written(&self) -> usize {
        self.written
    }

    pub fn rows_before(&self) -> usize {
        self.rows_before
    }

    /// Writes staged entries as one part, the task table and the manifest (last), then the rejects file.
    /// A crash before the manifest rename leaves the previous memory as it was.
    pub fn commit(&mut self) -> Result<(), OutputError> {
        let tasks_changed = self.tasks.generation() != self.tasks_committed;
        if !self.pending.is_empty() || tasks_changed || !self.root.join(MANIFEST_FILE).exists() {
            self.commit_memory()?;
        }
        let merged = merge_rejects(self.old_rejects.clone(), &self.touched, &self.rejects);
        write_rejects(&self.root, &merged)
            .map_err(|source| OutputError::Io { path: self.root.join(REJECTS_FILE), error: source })
    }

    fn commit_memory(&mut self) -> Result<(), OutputError> {
        let mut w = MemoryWriter::open(&self.root, &self.meta)?;
        if !self.pending.is_empty() {
            w.add_part(&self.pending)?;
            w.add_source_episodes(std::mem::take(&mut self.episodes));
        }
        if !self.tasks.is_empty() {
            w.set_tasks(&self.tasks.rows(), &self.text_model)?;
        }
        w.commit()?;
        self.written += self.pending.len();
        self.pending.clear();
        self.tasks_committed = self.tasks.generation();
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rec(path: &str, ep: Option<&str>, kind: &str) -> RejectRecord {
        RejectRecord {
            path: path.into(),
            episode_id: ep.map(Into::into),
            frame_index: None,
            kind: kind.into(),
            field: "f".into(),
            reason: "r".into(),
        }
    }

    #[test]
    fn merge_replaces_touched_and_keeps_the_rest() {
        let old = vec![rec("a", Some("1"), "x"), rec("a", Some("2"), "x"), rec("b", None, "read: f")];
        let touched: HashSet<_> = [("a".to_string(), "1".to_string()), ("b".to_string(), String::new())].into();
        let new = vec![rec("b", None, "read: f")];
        let merged = merge_rejects(old, &touched, &new);
        assert_eq!(merged, vec![rec("a", Some("2"), "x"), rec("b", None, "read: f")]);
    }

    #[test]
    fn rejects_file_round_trips_and_skips_junk() {
        let dir = tempfile::tempdir().unwrap();
        let rs = vec![rec("a", Some("1"), "x"), rec("b", None, "y")];
        write_rejects(dir.path(), &rs).unwrap();
        let mut text = std::fs::read_to_string(dir.path().join(REJECTS_FILE)).unwrap();
        assert_eq!(text.lines().count(), 2);
        text.push_str("not json\n");
        std::fs::write(dir.path().join(REJECTS_FILE), text).unwrap();
        assert_eq!(read_rejects(dir.path()).unwrap(), rs);
    }
}
