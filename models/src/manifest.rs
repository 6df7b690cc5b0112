//! The artifact manifest (`models/artifacts.toml`, embedded at build time) and checksum verification.

use crate::{ModelError, Result, home};
use serde::Deserialize;
use sha2::{Digest, Sha256};
use std::io::Read;
use std::path::{Path, PathBuf};

const MANIFEST: &str = include_str!("../artifacts.toml");

/// One installed file: a native library, a model or a test photo.
#[derive(Debug, Clone, Deserialize)]
pub struct Artifact {
    pub name: String,
    /// Path relative to the raap home folder.
    pub dest: PathBuf,
    pub sha256: String,
    /// Where set-up gets it from (registry package and member); kept for display.
    pub from: toml::Table,
}

#[derive(Deserialize)]
struct Manifest {
    artifact: Vec<Artifact>,
}

/// All artifacts of the manifest.
pub fn artifacts() -> Vec<Artifact> {
    toml::from_str::<Manifest>(MANIFEST).expect("models/artifacts.toml is valid (checked by a test)").artifact
}

/// The artifact called `name`.
pub fn artifact(name: &str) -> Result<Artifact> {
    artifacts()
        .into_iter()
        .find(|a| a.name == name)
        .ok_or_else(|| ModelError::Input(format!("no artifact {name:?} in models/artifacts.toml")))
}

/// Path of the artifact `name` in the raap home, after checking it exists and has its manifest checksum.
pub fn verified_path(name: &str) -> Result<PathBuf> {
    let art = artifact(name)?;
    let path = home::raap_home()?.join(&art.dest);
    verify_file(&path, &art.sha256, &art.name)?;
    Ok(path)
}

/// Lowercase hex SHA-256 of a file.
pub fn sha256_file(path: &Path) -> Result<String> {
    let io = |source| ModelError::Io { path: path.to_path_buf(), source };
    let mut file = std::fs::File::open(path).map_err(io)?;
    let mut hasher = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = file.read(&mut buf).map_err(io)?;
        if n == 0 {
            break;
        }
        hasher.update(&buf[..n]);
    }
    Ok(hex::encode(hasher.finalize()))
}

/// Checksum of a folder artifact (robot models): SHA-256 of `sha256sum`-style lines
/// `"<sha256>  <relative path>\n"`, sorted by path — the same rule as `scripts/setup.py`.
pub fn sha256_tree(dir: &Path) -> Result<String> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
        for e in std::fs::read_dir(dir)? {
            let p = e?.path();
            if p.is_dir() { walk(&p, out)? } else { out.push(p) }
        }
        Ok(())
    }
    let mut files = Vec::new();
    walk(dir, &mut files).map_err(|source| ModelError::Io { path: dir.to_path_buf(), source })?;
    let mut rows: Vec<(String, PathBuf)> = files
        .into_iter()
        .map(|p| (p.strip_prefix(dir).expect("under dir").to_string_lossy().replace('\\', "/"), p))
        .collect();
    rows.sort();
    let mut hasher = Sha256::new();
    for (rel, p) in rows {
        hasher.update(format!("{}  {rel}\n", sha256_file(&p)?));
    }
    Ok(hex::encode(hasher.finalize()))
}

/// Checks a model file named by a spec: against its SHA-256 when the spec gives one; else only that it exists
/// (a user's own export may come without a checksum — said in a warning).
pub fn verify_model_file(path: &Path, sha256: Option<&str>, id: &str) -> Result<()> {
    match sha256 {
        Some(sum) => verify_file(path, sum, id),
        None if !path.is_file() => Err(ModelError::Missing { what: id.to_string(), path: path.to_path_buf() }),
        None => {
            tracing::warn!(model = %id, path = %path.display(), "no sha256 in the spec: model file not verified");
            Ok(())
        }
    }
}

/// Refuses a missing file (or folder artifact) or one whose SHA-256 is not `expected`.
pub fn verify_file(path: &Path, expected: &str, what: &str) -> Result<()> {
    if !path.exists() {
        return Err(ModelError::Missing { what: what.to_string(), path: path.to_path_buf() });
    }
    let found = if path.is_dir() { sha256_tree(path)? } else { sha256_file(path)? };
    if !found.eq_ignore_ascii_case(expected) {
        return Err(ModelError::ChecksumMismatch { path: path.to_path_buf(), expected: expected.to_string(), found });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manifest_parses_and_names_are_unique() {
        let arts = artifacts();
        assert!(arts.len() >= 7);
        let mut names: Vec<_> = arts.iter().map(|a| a.name.as_str()).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), arts.len());
        for a in &arts {
            assert_eq!(a.sha256.len(), 64, "{}", a.name);
            assert!(a.dest.is_relative(), "{}", a.name);
        }
    }

    #[test]
    fn mismatch_is_refused_with_both_checksums() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("model.onnx");
        std::fs::write(&path, b"not a model").unwrap();
        let good = sha256_file(&path).unwrap();
        verify_file(&path, &good, "m").unwrap();
        let wrong = "0".repeat(64);
        let err = verify_file(&path, &wrong, "m").unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, ModelError::ChecksumMismatch { .. }));
        assert!(msg.contains(&good) && msg.contains(&wrong) && msg.contains("model.onnx"), "{msg}");
    }

    #[test]
    fn tree_checksum_is_order_independent_and_content_sensitive() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::create_dir(dir.path().join("assets")).unwrap();
        std::fs::write(dir.path().join("robot.xml"), b"<mujoco/>").unwrap();
        std::fs::write(dir.path().join("assets/a.obj"), b"v 0 0 0").unwrap();
        let a = sha256_tree(dir.path()).unwrap();
        verify_file(dir.path(), &a, "robot").unwrap();
        std::fs::write(dir.path().join("assets/a.obj"), b"v 0 0 1").unwrap();
        assert!(verify_file(dir.path(), &a, "robot").is_err());
    }

    #[test]
    fn missing_file_names_setup() {
        let err = verify_file(Path::new("/nonexistent/x.onnx"), &"0".repeat(64), "dinov2").unwrap_err();
        assert!(err.to_string().contains("make setup"), "{err}");
    }
}
