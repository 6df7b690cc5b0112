//! Where set-up installed the native libraries and models: `$RAAP_HOME`, else the nearest `.raap/`
//! folder above the current directory or above the running executable (so tests, `cargo run` and
//! installed binaries in `target/` all find the repository's `.raap/`).

use crate::{ModelError, Result};
use std::path::{Path, PathBuf};

/// The raap home folder.
pub fn raap_home() -> Result<PathBuf> {
    if let Some(dir) = std::env::var_os("RAAP_HOME") {
        return Ok(PathBuf::from(dir));
    }
    let cwd = std::env::current_dir().unwrap_or_default();
    let exe = std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf));
    for start in std::iter::once(cwd.clone()).chain(exe) {
        if let Some(found) = start.ancestors().map(|d| d.join(".raap")).find(|d| d.is_dir()) {
            return Ok(found);
        }
    }
    Err(ModelError::NoHome { searched: cwd })
}
