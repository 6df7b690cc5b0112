//! Validation of a log with the reference Python reader (PyPI `mcap` with CRC checks, in set-up's venv
//! `RAAP_MCAP_PYTHON`): no mcap CLI ships in the registries. `mcap_check.py` prints one JSON report.

use std::path::{Path, PathBuf};

/// The Python with the reference reader: `RAAP_MCAP_PYTHON`, else set-up's venv under `RAAP_HOME` (or the
/// repository's `.raap/`).
pub fn mcap_python() -> PathBuf {
    if let Some(p) = std::env::var_os("RAAP_MCAP_PYTHON") {
        return p.into();
    }
    let home = std::env::var_os("RAAP_HOME")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../.raap"));
    home.join("cache/venv-mcap/bin/python")
}

/// Runs `mcap_check.py` on `path` (`partial`: a file cut mid-episode, read up to its last whole chunk) and
/// returns its report: message counts per topic, schemas, chunks, compression, metadata.
pub fn check(path: &Path, partial: bool) -> Result<serde_json::Value, String> {
    let py = mcap_python();
    if !py.exists() {
        return Err(format!("{}: no MCAP venv (run `make setup`, or set RAAP_MCAP_PYTHON)", py.display()));
    }
    let mut cmd = std::process::Command::new(py);
    cmd.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("mcap_check.py"));
    if partial {
        cmd.arg("--partial");
    }
    let out = cmd.arg(path).output().map_err(|e| e.to_string())?;
    if !out.status.success() {
        return Err(format!("mcap_check {}: {}", path.display(), String::from_utf8_lossy(&out.stderr)));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("{e}: {}", String::from_utf8_lossy(&out.stdout)))
}
