//! A memory folder: the unit that ingest writes and the index, predictor and query read.
//!
//! ```text
//! <memory>/manifest.json              written last, atomically: what the memory holds
//! <memory>/entries/part-NNNNN.parquet memory tables (schema v1), each written atomically
//! <memory>/tasks.parquet              task table (text embeddings), optional
//! ```
//! Readers trust only files the manifest names, so a crash mid-ingest leaves the previous memory intact.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::{
    MemoryEntry, MemoryMeta, ModelInfo, SCHEMA_VERSION, SchemaError, TaskRow, read_memory_parquet, read_task_parquet,
    write_atomic, write_memory_parquet, write_task_parquet,
};

pub const MANIFEST_FILE: &str = "manifest.json";
pub const ENTRIES_DIR: &str = "entries";
pub const TASKS_FILE: &str = "tasks.parquet";

/// One data file of a memory, path relative to the memory folder.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ManifestFile {
    pub path: String,
    pub rows: usize,
    pub bytes: u64,
    pub sha256: String,
}

/// `manifest.json`: the files, row counts, source episodes and models of a memory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MemoryManifest {
    pub schema_version: u32,
    pub embedding_model: ModelInfo,
    pub text_model: Option<ModelInfo>,
    pub files: Vec<ManifestFile>,
    pub tasks: Option<ManifestFile>,
    /// Source episodes (paths or ids) that produced entries, sorted.
    pub source_episodes: BTreeSet<String>,
    pub rows: usize,
    /// Input units (`kind:id`: an episode folder, sequence, pickle file, RLDS shard, LeRobot episode) that a
    /// committed pipeline run finished, whether they gave entries or were rejected: the next run skips them
    /// unread. Absent from memories no pipeline run wrote.
    #[serde(default, skip_serializing_if = "BTreeSet::is_empty")]
    pub ingested_inputs: BTreeSet<String>,
    /// The pipeline run that last committed this memory.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_run_id: Option<String>,
}

impl MemoryManifest {
    pub fn meta(&self) -> MemoryMeta {
        MemoryMeta::new(self.embedding_model.clone(), self.text_model.clone())
    }
}

/// An opened memory folder.
#[derive(Debug, Clone)]
pub struct MemoryDir {
    root: PathBuf,
    manifest: MemoryManifest,
    manifest_sha256: String,
}

fn sha256_file(path: &Path) -> Result<(String, u64), SchemaError> {
    let bytes = std::fs::read(path).map_err(|e| SchemaError::Io(e).in_file(path))?;
    Ok((hex::encode(Sha256::digest(&bytes)), bytes.len() as u64))
}

impl MemoryDir {
    /// Opens `root/manifest.json`, checking the schema version.
    pub fn open(root: impl AsRef<Path>) -> Result<Self, SchemaError> {
        let root = root.as_ref().to_path_buf();
        let path = root.join(MANIFEST_FILE);
        let text = std::fs::read(&path).map_err(|e| SchemaError::Io(e).in_file(&path))?;
        let manifest: MemoryManifest = serde_json::from_slice(&text)
            .map_err(|e| SchemaError::Metadata { key: "manifest.json", reason: e.to_string() }.in_file(&path))?;
        if manifest.schema_version != SCHEMA_VERSION {
            return Err(SchemaError::SchemaVersion {
                found: manifest.schema_version.to_string(),
                expected: SCHEMA_VERSION,
            }
            .in_file(&path));
        }
        let manifest_sha256 = hex::encode(Sha256::digest(&text));
        Ok(Self { root, manifest, manifest_sha256 })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    pub fn manifest(&self) -> &MemoryManifest {
        &self.manifest
    }

    /// SHA-256 of `manifest.json`: changes whenever the memory's contents change (indexes key on it).
    pub fn manifest_sha256(&self) -> &str {
        &self.manifest_sha256
    }

    /// Reads every entry of the memory, in manifest order, checking each file's checksum and row count.
    pub fn entries(&self) -> Result<Vec<MemoryEntry>, SchemaError> {
        // No capacity from the manifest's row count: it is read from a file, and a damaged one must not reserve
        // terabytes. The count is checked against what the parts hold instead.
        let mut all = Vec::new();
        for f in &self.manifest.files {
            all.extend(self.read_part(f)?);
        }
        if all.len() != self.manifest.rows {
            return Err(SchemaError::Metadata {
                key: "manifest.json",
                reason: format!("says {} rows, its files hold {}", self.manifest.rows, all.len()),
            }
            .in_file(self.root.join("manifest.json")));
        }
        Ok(all)
    }

    /// Reads one data file named by the manifest.
    pub fn read_part(&self, f: &ManifestFile) -> Result<Vec<MemoryEntry>, SchemaError> {
        let path = self.root.join(&f.path);
        let (sum, _) = sha256_file(&path)?;
        if sum != f.sha256 {
            return Err(SchemaError::Metadata {
                key: "manifest.json",
                reason: format!("checksum {sum} differs from the manifest's {}: file changed", f.sha256),
            }
            .in_file(&path));
        }
        let (meta, entries) = read_memory_parquet(&path)?;
        if meta.embedding_model.id != self.manifest.embedding_model.id || entries.len() != f.rows {
            return Err(SchemaError::Metadata {
                key: "manifest.json",
                reason: format!(
                    "file has {} rows of model {:?}, manifest says {} rows of {:?}",
                    entries.len(),
                    meta.embedding_model.id,
                    f.rows,
                    self.manifest.embedding_model.id
                ),
            }
            .in_file(&path));
        }
        Ok(entries)
    }

    /// The task table, if the memory has one.
    pub fn tasks(&self) -> Result<Option<(ModelInfo, Vec<TaskRow>)>, SchemaError> {
        match &self.manifest.tasks {
            None => Ok(None),
            Some(f) => read_task_parquet(self.root.join(&f.path)).map(Some),
        }
    }
}

/// Adds data files to a memory folder (new or existing) and publishes them with [`MemoryWriter::commit`].
pub struct MemoryWriter {
    root: PathBuf,
    manifest: MemoryManifest,
}

impl MemoryWriter {
    /// Opens `root` for adding entries made with `meta`'s models, creating it when it has no manifest.
    /// An existing memory of other models is refused.
    pub fn open(root: impl AsRef<Path>, meta: &MemoryMeta) -> Result<Self, SchemaError> {
        let root = root.as_ref().to_path_buf();
        std::fs::create_dir_all(root.join(ENTRIES_DIR)).map_err(|e| SchemaError::Io(e).in_file(&root))?;
        let manifest = if root.join(MANIFEST_FILE).exists() {
            let m = MemoryDir::open(&root)?.manifest;
            if m.embedding_model.id != meta.embedding_model.id {
                return Err(SchemaError::Metadata {
                    key: "manifest.json",
                    reason: format!(
                        "memory was built with image model {:?}, not {:?}",
                        m.embedding_model.id, meta.embedding_model.id
                    ),
                }
                .in_file(root.join(MANIFEST_FILE)));
            }
            m
        } else {
            MemoryManifest {
                schema_version: SCHEMA_VERSION,
                embedding_model: meta.embedding_model.clone(),
                text_model: meta.text_model.clone(),
                files: Vec::new(),
                tasks: None,
                source_episodes: BTreeSet::new(),
                rows: 0,
                ingested_inputs: BTreeSet::new(),
                last_run_id: None,
            }
        };
        Ok(Self { root, manifest })
    }

    /// The manifest as it will be committed (already-committed files included).
    pub fn manifest(&self) -> &MemoryManifest {
        &self.manifest
    }

    /// Writes `entries` as a new data file (atomically) and stages it for the next commit.
    pub fn add_part(&mut self, entries: &[MemoryEntry]) -> Result<ManifestFile, SchemaError> {
        let rel = format!("{ENTRIES_DIR}/part-{:05}.parquet", self.next_part());
        let path = self.root.join(&rel);
        write_memory_parquet(&path, entries, &self.manifest.meta())?;
        let (sha256, bytes) = sha256_file(&path)?;
        let file = ManifestFile { path: rel, rows: entries.len(), bytes, sha256 };
        self.manifest.rows += entries.len();
        self.manifest.files.push(file.clone());
        Ok(file)
    }

    fn next_part(&self) -> usize {
        // Past any file on disk too, so an uncommitted part from a crash is never overwritten in place.
        let on_disk = std::fs::read_dir(self.root.join(ENTRIES_DIR))
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let name = e.file_name().into_string().ok()?;
                name.strip_prefix("part-")?.strip_suffix(".parquet")?.parse::<usize>().ok()
            })
            .max()
            .map_or(0, |n| n + 1);
        on_disk.max(self.manifest.files.len())
    }

    /// Replaces the task table (atomically) and stages it.
    pub fn set_tasks(&mut self, rows: &[TaskRow], model: &ModelInfo) -> Result<(), SchemaError> {
        let path = self.root.join(TASKS_FILE);
        write_task_parquet(&path, rows, model)?;
        let (sha256, bytes) = sha256_file(&path)?;
        self.manifest.tasks = Some(ManifestFile { path: TASKS_FILE.into(), rows: rows.len(), bytes, sha256 });
        self.manifest.text_model = Some(model.clone());
        Ok(())
    }

    /// Records source episodes that produced the staged entries.
    pub fn add_source_episodes(&mut self, episodes: impl IntoIterator<Item = String>) {
        self.manifest.source_episodes.extend(episodes);
    }

    /// Records a pipeline run's finished input units and its id (the run's watermark, committed with the
    /// memory itself).
    pub fn record_run(&mut self, run_id: &str, inputs: impl IntoIterator<Item = String>) {
        self.manifest.ingested_inputs.extend(inputs);
        self.manifest.last_run_id = Some(run_id.to_string());
    }

    /// Publishes everything staged by writing `manifest.json` last, atomically.
    pub fn commit(self) -> Result<MemoryDir, SchemaError> {
        let path = self.root.join(MANIFEST_FILE);
        let json = serde_json::to_vec_pretty(&self.manifest).expect("manifest serialises");
        write_atomic(&path, |f| std::io::Write::write_all(f, &json)).map_err(|e| SchemaError::Io(e).in_file(&path))?;
        MemoryDir::open(&self.root)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::{sample_entry, sample_meta};

    #[test]
    fn write_commit_open_and_append() {
        let dir = tempfile::tempdir().unwrap();
        let meta = sample_meta(8);
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.add_part(&[sample_entry(0, 8), sample_entry(1, 8)]).unwrap();
        w.add_source_episodes(["ep0".to_string()]);
        let m = w.commit().unwrap();
        assert_eq!(m.manifest().rows, 2);
        assert_eq!(m.entries().unwrap().len(), 2);
        let first_hash = m.manifest_sha256().to_string();

        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.add_part(&[sample_entry(2, 8)]).unwrap();
        let m = w.commit().unwrap();
        assert_eq!(m.manifest().files.len(), 2);
        assert_eq!(m.entries().unwrap().len(), 3);
        assert_ne!(m.manifest_sha256(), first_hash);
    }

    #[test]
    fn a_run_record_round_trips_and_plain_memories_keep_their_manifest_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let meta = sample_meta(8);
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.add_part(&[sample_entry(0, 8)]).unwrap();
        let plain = w.commit().unwrap();
        // No pipeline run: the manifest has no run keys (its bytes, hence its SHA-256, are as before).
        let text = std::fs::read_to_string(dir.path().join(MANIFEST_FILE)).unwrap();
        assert!(!text.contains("ingested_inputs") && !text.contains("last_run_id"), "{text}");
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.record_run("run-7", ["droid-raw:a/b".to_string(), "droid-raw:c".to_string()]);
        let m = w.commit().unwrap();
        assert_eq!(m.manifest().last_run_id.as_deref(), Some("run-7"));
        assert_eq!(m.manifest().ingested_inputs.len(), 2);
        assert_ne!(m.manifest_sha256(), plain.manifest_sha256());
        assert_eq!(MemoryDir::open(dir.path()).unwrap().manifest(), m.manifest());
    }

    #[test]
    fn uncommitted_parts_are_invisible() {
        let dir = tempfile::tempdir().unwrap();
        let meta = sample_meta(8);
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.add_part(&[sample_entry(0, 8)]).unwrap();
        w.commit().unwrap();
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        w.add_part(&[sample_entry(1, 8)]).unwrap();
        drop(w); // a crash before commit
        let m = MemoryDir::open(dir.path()).unwrap();
        assert_eq!(m.entries().unwrap().len(), 1);
        // The next writer does not reuse the orphan's name.
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        let f = w.add_part(&[sample_entry(2, 8)]).unwrap();
        assert_eq!(f.path, "entries/part-00002.parquet");
    }

    #[test]
    fn changed_file_and_other_model_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let meta = sample_meta(8);
        let mut w = MemoryWriter::open(dir.path(), &meta).unwrap();
        let f = w.add_part(&[sample_entry(0, 8)]).unwrap();
        w.commit().unwrap();
        let mut other = meta.clone();
        other.embedding_model.id = "clip".into();
        let err = MemoryWriter::open(dir.path(), &other).err().unwrap().to_string();
        assert!(err.contains("clip"), "{err}");
        std::fs::write(dir.path().join(&f.path), b"tampered").unwrap();
        let err = MemoryDir::open(dir.path()).unwrap().entries().unwrap_err().to_string();
        assert!(err.contains("checksum") && err.contains("part-00000"), "{err}");
    }

    #[test]
    fn missing_manifest_names_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let err = MemoryDir::open(dir.path()).unwrap_err().to_string();
        assert!(err.contains("manifest.json"), "{err}");
    }
}
