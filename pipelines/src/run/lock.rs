//! One run per pipeline at a time: an advisory lock (`flock`) on `<memory>.lock`, whose content names the
//! holder (pid, host, start time) for the run that finds it taken. The kernel drops the lock when the holder
//! dies, even by `kill -9`, so a crashed run never blocks the next one.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq, Eq)]
pub struct Holder {
    pub pid: u32,
    pub host: String,
    /// RFC 3339, UTC.
    pub started: String,
    pub run_id: String,
}

impl std::fmt::Display for Holder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "pid {} on {} since {} (run {})", self.pid, self.host, self.started, self.run_id)
    }
}

/// Held while alive; the lock goes with the file handle.
#[derive(Debug)]
pub struct PipelineLock {
    _file: File,
    pub path: PathBuf,
}

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{}: another run holds the pipeline's lock: {holder}", path.display())]
    Held { path: PathBuf, holder: String },
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
}

fn host() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown-host".into())
}

impl PipelineLock {
    /// The lock file beside the memory folder.
    pub fn path_for(memory: &Path) -> PathBuf {
        let name = memory.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "memory".into());
        memory.with_file_name(format!("{name}.lock"))
    }

    /// Takes the lock without waiting, or says who holds it.
    pub fn try_acquire(memory: &Path, run_id: &str) -> Result<Self, LockError> {
        let path = Self::path_for(memory);
        let io = |source| LockError::Io { path: path.clone(), source };
        if let Some(parent) = path.parent() {
            std::fs::create_dir_all(parent).map_err(io)?;
        }
        let mut file =
            OpenOptions::new().read(true).write(true).create(true).truncate(false).open(&path).map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                let holder = serde_json::from_str::<Holder>(&text)
                    .map(|h| h.to_string())
                    .unwrap_or_else(|_| "a process that has not written its name yet".into());
                return Err(LockError::Held { path, holder });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        let me = Holder {
            pid: std::process::id(),
            host: host(),
            started: chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true),
            run_id: run_id.to_string(),
        };
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        file.write_all(serde_json::to_string(&me).expect("holder serialises").as_bytes()).map_err(io)?;
        file.flush().map_err(io)?;
        Ok(Self { _file: file, path })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_taker_is_refused_with_the_holder_named_and_the_lock_frees_on_drop() {
        let tmp = tempfile::tempdir().unwrap();
        let memory = tmp.path().join("memory");
        let first = PipelineLock::try_acquire(&memory, "run-a").unwrap();
        let err = PipelineLock::try_acquire(&memory, "run-b").unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains(&format!("pid {}", std::process::id())) && msg.contains("run-a"), "{msg}");
        drop(first);
        PipelineLock::try_acquire(&memory, "run-b").unwrap();
    }
}
