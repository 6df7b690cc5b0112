//! Crash-safe file replacement: write a hidden temp file beside the target, fsync, rename.

use std::fs::{self, File, OpenOptions};
use std::io;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Writes `path` via `write`, so readers see either the old file or the complete new one.
///
/// `write` gets a fresh temp file `.{name}.{pid}.{n}.tmp` in the same directory (same filesystem,
/// so the rename is atomic). On success the file is fsynced and renamed onto `path`, and the
/// directory is fsynced so the rename itself survives a crash. If `write` or any step fails,
/// the temp file is removed and `path` is left untouched.
pub fn write_atomic<T, E, F>(path: &Path, write: F) -> Result<T, E>
where
    F: FnOnce(&mut File) -> Result<T, E>,
    E: From<io::Error>,
{
    let tmp = temp_path(path)?;
    let mut file = OpenOptions::new().write(true).create_new(true).open(&tmp)?;
    let result = write(&mut file).and_then(|value| {
        file.sync_all()?;
        drop(file);
        // The crash drills stop here with the temp file complete and the target still old, and just after.
        crate::crash::step(&format!("write_atomic {} (written, not renamed)", tmp.display()));
        fs::rename(&tmp, path)?;
        sync_dir(path)?;
        crate::crash::step(&format!("write_atomic {} (renamed)", path.display()));
        Ok(value)
    });
    if result.is_err() {
        // Best effort: the original error matters more than a failed cleanup.
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// A temp name that is unique per process and call, hidden, and marked `.tmp` for cleanup tools.
fn temp_path(path: &Path) -> io::Result<PathBuf> {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let name = path
        .file_name()
        .ok_or_else(|| io::Error::new(io::ErrorKind::InvalidInput, format!("{}: not a file path", path.display())))?;
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let tmp_name = format!(".{}.{}.{n}.tmp", name.to_string_lossy(), std::process::id());
    Ok(path.with_file_name(tmp_name))
}

#[cfg(unix)]
fn sync_dir(path: &Path) -> io::Result<()> {
    let dir = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    File::open(dir)?.sync_all()
}

#[cfg(not(unix))]
fn sync_dir(_path: &Path) -> io::Result<()> {
    // Directories cannot be opened for syncing here; rename durability is the OS's.
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn leftovers(dir: &Path) -> Vec<String> {
        fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn writes_and_leaves_no_temp() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        let n: usize = write_atomic(&path, |f| -> io::Result<usize> {
            f.write_all(b"hello")?;
            Ok(5)
        })
        .unwrap();
        assert_eq!(n, 5);
        assert_eq!(fs::read(&path).unwrap(), b"hello");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn failed_closure_keeps_old_file_and_cleans_up() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        fs::write(&path, b"old").unwrap();
        let mut saw_tmp = None;
        let err = write_atomic(&path, |f| -> io::Result<()> {
            f.write_all(b"half-written")?;
            saw_tmp = Some(leftovers(dir.path()));
            Err(io::Error::other("boom"))
        })
        .unwrap_err();
        assert_eq!(err.to_string(), "boom");
        // The temp file existed, hidden and beside the target, while writing.
        let tmp = saw_tmp.unwrap();
        assert_eq!(tmp.len(), 1);
        assert!(tmp[0].starts_with(".out.bin.") && tmp[0].ends_with(".tmp"), "{tmp:?}");
        assert_eq!(fs::read(&path).unwrap(), b"old");
        assert!(leftovers(dir.path()).is_empty());
    }

    #[test]
    fn replaces_existing_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.bin");
        fs::write(&path, b"old").unwrap();
        write_atomic(&path, |f| f.write_all(b"new")).unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"new");
    }

    #[test]
    fn missing_directory_is_an_error() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("nope").join("out.bin");
        assert!(write_atomic(&path, |f| f.write_all(b"x")).is_err());
    }
}
