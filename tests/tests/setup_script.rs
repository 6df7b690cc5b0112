//! `scripts/setup.py`: a second run only verifies, and a checksum mismatch is refused without installing.

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn setup(envs: &[(&str, &Path)]) -> std::process::Output {
    let mut cmd = Command::new("python3");
    cmd.arg(repo().join("scripts/setup.py"));
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.output().expect("python3 runs")
}

fn home() -> PathBuf {
    raap_models::home::raap_home().expect("run `make setup` first")
}

#[test]
fn second_run_only_verifies() {
    let out = setup(&[("RAAP_HOME", &home())]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("present and verified") && !err.contains("installed "), "{err}");
}

#[test]
fn checksum_mismatch_is_refused_and_nothing_installed() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = dir.path().join("artifacts.toml");
    std::fs::write(
        &manifest,
        r#"[[artifact]]
name = "photo-coffee"
dest = "data/photos/coffee.png"
sha256 = "0000000000000000000000000000000000000000000000000000000000000000"
from = { pypi = "scikit-image==0.26.0", member = "skimage/data/coffee.png" }
"#,
    )
    .unwrap();
    let new_home = dir.path().join("home");
    let cache = home().join("cache");
    let out = setup(&[
        ("RAAP_HOME", &new_home),
        ("RAAP_MANIFEST", &manifest),
        ("RAAP_SETUP_CACHE", &cache),
        ("RAAP_SETUP_SKIP_APT", Path::new("1")),
    ]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("photo-coffee") && err.contains("cc02f8ca188b167c"), "{err}");
    assert!(!new_home.join("data/photos/coffee.png").exists(), "a file failing its checksum was installed");
}
