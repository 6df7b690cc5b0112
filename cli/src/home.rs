//! Where set-up installed the native libraries and models: `$RAAP_HOME`, else the nearest `.raap/`
//! folder above the current directory or above the running executable (so tests, `cargo run` and
//! installed binaries in `target/` all find the repository's `.raap/`).

use std::path::{Path, PathBuf};

/// The raap home folder, or `Err(the folder the search started from)` when there is none.
pub fn find_raap_home() -> Result<PathBuf, PathBuf> {
    if let Some(dir) = std::env::var_os("RAAP_HOME") {
        return Ok(PathBuf::from(dir));
    }
    let cwd = std::env::current_dir().unwrap_or_default();
    let exe = std::env::current_exe().ok().and_then(|p| p.parent().map(Path::to_path_buf));
    std::iter::once(cwd.clone())
        .chain(exe)
        .find_map(|start| start.ancestors().map(|d| d.join(".raap")).find(|d| d.is_dir()))
        .ok_or(cwd)
}
