//! The memory's checkpoint registry (`<memory>/checkpoints.json`): which trained alignment model serves
//! which tasks. `raap-train` registers each checkpoint under the task it trained (and the tasks merged with
//! it); the query engine answers a query with the checkpoint of the task retrieval matched, so one memory
//! serves "open the drawer" and "pick up the mug" with the model each was trained for.

use crate::{PredictorError, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

pub const REGISTRY_FILE: &str = "checkpoints.json";
const VERSION: u32 = 1;

/// One registered checkpoint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegistryEntry {
    /// Task key it was trained on (`raap_schemas::task_key`).
    pub task_key: String,
    /// Task keys merged with it for retrieval during training; it serves them when no entry of their own does.
    #[serde(default)]
    pub merged: Vec<String>,
    /// The checkpoint folder, relative to the memory when inside it.
    pub path: PathBuf,
}

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct Registry {
    pub version: u32,
    pub checkpoints: Vec<RegistryEntry>,
}

impl Registry {
    /// The registry of the memory at `memory`, or `None` when it has none.
    pub fn load(memory: &Path) -> Result<Option<Self>> {
        let path = memory.join(REGISTRY_FILE);
        let raw = match std::fs::read(&path) {
            Ok(r) => r,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(PredictorError::Io { path, source: e }),
        };
        let reg: Registry = serde_json::from_slice(&raw)
            .map_err(|e| PredictorError::Format { path: path.clone(), reason: format!("checkpoint registry: {e}") })?;
        if reg.version != VERSION {
            return Err(PredictorError::Format {
                path,
                reason: format!("checkpoint registry version {} (this build reads {VERSION})", reg.version),
            });
        }
        Ok(Some(reg))
    }

    /// Where an entry's checkpoint folder is.
    pub fn resolve(memory: &Path, entry: &RegistryEntry) -> PathBuf {
        if entry.path.is_absolute() { entry.path.clone() } else { memory.join(&entry.path) }
    }

    /// The entry serving `task_keys` (best match first): the first key with an entry trained on it, else the
    /// first key some entry merged.
    pub fn pick<'a>(&'a self, task_keys: &[&str]) -> Option<&'a RegistryEntry> {
        let own = task_keys.iter().find_map(|k| self.checkpoints.iter().find(|e| e.task_key == *k));
        own.or_else(|| task_keys.iter().find_map(|k| self.checkpoints.iter().find(|e| e.merged.iter().any(|m| m == k))))
    }

    /// Records `checkpoint` as the model of `task_key` in the memory at `memory` (replacing that task's
    /// earlier entry), under a lock so concurrent trainings do not lose each other's entries; written
    /// atomically.
    pub fn register(memory: &Path, task_key: &str, merged: &[String], checkpoint: &Path) -> Result<Self> {
        let lock_path = memory.join(format!(".{REGISTRY_FILE}.lock"));
        let lock = std::fs::File::create(&lock_path).map_err(PredictorError::io(&lock_path))?;
        lock.lock().map_err(PredictorError::io(&lock_path))?;
        let mut reg = Self::load(memory)?.unwrap_or(Registry { version: VERSION, checkpoints: Vec::new() });
        let abs = |p: &Path| std::fs::canonicalize(p).unwrap_or_else(|_| p.to_path_buf());
        let (mem, ck) = (abs(memory), abs(checkpoint));
        let path = ck.strip_prefix(&mem).map(Path::to_path_buf).unwrap_or(ck);
        reg.checkpoints.retain(|e| e.task_key != task_key);
        reg.checkpoints.push(RegistryEntry { task_key: task_key.into(), merged: merged.to_vec(), path });
        reg.checkpoints.sort_by(|a, b| a.task_key.cmp(&b.task_key));
        let file = memory.join(REGISTRY_FILE);
        let json = serde_json::to_vec_pretty(&reg).expect("registry serialises");
        raap_schemas::write_atomic(&file, |f| std::io::Write::write_all(f, &json))
            .map_err(PredictorError::io(&file))?;
        Ok(reg)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn registers_replaces_and_picks_by_task() {
        let dir = tempfile::tempdir().unwrap();
        let mem = dir.path();
        assert_eq!(Registry::load(mem).unwrap(), None);
        std::fs::create_dir_all(mem.join("ckpt_open")).unwrap();
        Registry::register(mem, "open drawer", &["open microwave".into()], &mem.join("ckpt_open")).unwrap();
        Registry::register(mem, "pick up mug", &[], Path::new("/elsewhere/ckpt")).unwrap();
        let reg = Registry::register(mem, "open drawer", &[], &mem.join("ckpt_open")).unwrap();
        assert_eq!(reg.checkpoints.len(), 2, "the drawer's entry was replaced: {reg:?}");
        assert_eq!(reg.checkpoints[0].path, Path::new("ckpt_open"), "relative inside the memory");
        assert_eq!(Registry::load(mem).unwrap().unwrap(), reg);
        assert_eq!(reg.pick(&["pick up mug", "open drawer"]).unwrap().task_key, "pick up mug");
        assert_eq!(Registry::resolve(mem, reg.pick(&["open drawer"]).unwrap()), mem.join("ckpt_open"));
        assert!(reg.pick(&["open microwave"]).is_none(), "the merge was dropped with the old entry");
        let reg = Registry::register(mem, "open drawer", &["open microwave".into()], &mem.join("ckpt_open")).unwrap();
        assert_eq!(reg.pick(&["open microwave"]).unwrap().task_key, "open drawer", "served through the merge");
        std::fs::write(mem.join(REGISTRY_FILE), b"{\"version\": 9, \"checkpoints\": []}").unwrap();
        let e = Registry::load(mem).unwrap_err().to_string();
        assert!(e.contains("checkpoints.json") && e.contains("version 9"), "{e}");
    }
}
