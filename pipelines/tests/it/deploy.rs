//! The scheduling recipes in `deploy/`, executed where their tool runs here: the cron line's command with
//! `flock` (run, and refused while its lock is held), the systemd units through `systemd-analyze verify`.
//! Airflow is not installed here; its DAG is only parsed as Python (see docs/pipelines.md).

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// A one-episode DROID raw pipeline in `dir`; returns the pipeline file.
fn pipeline(dir: &Path) -> PathBuf {
    let raw = dir.join("droid_raw");
    raap_formats::droid::raw::write_raw_episode(&raw, &raap_ingest::synth::droid_episode(0, 18).episode).unwrap();
    let file = dir.join("nightly.toml");
    std::fs::write(
        &file,
        "memory = \"memory\"\ndataset = \"raap.lance\"\nsegmenter = \"saliency\"\n[[sources]]\nkind = \"droid-raw\"\npath = \"droid_raw\"\n",
    )
    .unwrap();
    file
}

#[test]
fn the_cron_line_runs_the_pipeline_under_flock_and_refuses_to_stack() {
    let tmp = tempfile::tempdir().unwrap();
    let file = pipeline(tmp.path());
    let text = std::fs::read_to_string(repo().join("deploy/cron/raap-pipeline.cron")).unwrap();
    let line = text.lines().find(|l| !l.trim().is_empty() && !l.starts_with('#')).expect("a cron line");
    // Five time fields and the user, then the command, as /etc/cron.d has it.
    let command = line.split_whitespace().skip(6).collect::<Vec<_>>().join(" ");
    let lock = tmp.path().join("nightly.cron.lock");
    let log = tmp.path().join("nightly.log");
    let command = command
        .replace("/var/lib/raap/nightly.cron.lock", lock.to_str().unwrap())
        .replace("/usr/local/bin/raap-pipeline", crate::support::pipeline_bin().to_str().unwrap())
        .replace("/etc/raap/nightly.toml", file.to_str().unwrap())
        .replace("/var/log/raap/nightly.log", log.to_str().unwrap());
    let st = Command::new("sh").arg("-c").arg(&command).status().unwrap();
    assert!(st.success(), "{command}\n{}", std::fs::read_to_string(&log).unwrap_or_default());
    let logged = std::fs::read_to_string(&log).unwrap();
    let summary: serde_json::Value = serde_json::from_str(logged.lines().last().unwrap()).unwrap();
    assert_eq!(summary["outcome"].as_str(), Some("committed"), "{logged}");

    // While another holder has the cron lock (flock(2), as flock(1) takes it), the line exits at once.
    let held = std::fs::OpenOptions::new().write(true).open(&lock).unwrap();
    held.try_lock().unwrap();
    let st = Command::new("sh").arg("-c").arg(&command).status().unwrap();
    drop(held);
    assert_eq!(st.code(), Some(1), "flock -n should refuse");
    assert_eq!(std::fs::read_to_string(&log).unwrap().lines().filter(|l| l.starts_with('{')).count(), 1);
}

#[test]
fn the_systemd_units_verify() {
    let tmp = tempfile::tempdir().unwrap();
    // The instance names as `systemctl enable raap-pipeline@nightly.timer` makes them; ExecStart must exist.
    for (src, dst) in [
        ("raap-pipeline@.service", "raap-pipeline@nightly.service"),
        ("raap-pipeline@.timer", "raap-pipeline@nightly.timer"),
    ] {
        let text = std::fs::read_to_string(repo().join("deploy/systemd").join(src)).unwrap();
        let text = text.replace("/usr/local/bin/raap-pipeline", crate::support::pipeline_bin().to_str().unwrap());
        std::fs::write(tmp.path().join(dst), text).unwrap();
    }
    let o = Command::new("systemd-analyze")
        .arg("verify")
        .arg(tmp.path().join("raap-pipeline@nightly.service"))
        .arg(tmp.path().join("raap-pipeline@nightly.timer"))
        .output()
        .expect("systemd-analyze (Debian's systemd)");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success() && err.trim().is_empty(), "systemd-analyze verify:\n{err}");
    let cal = Command::new("systemd-analyze").args(["calendar", "*-*-* 02:15:00"]).output().unwrap();
    assert!(cal.status.success());
}

#[test]
fn the_airflow_dag_is_python_with_the_skip_code_the_run_uses() {
    // Airflow itself is not installed (docs/pipelines.md): this checks the file parses and passes the same
    // code to the run and to BashOperator.
    let dag = repo().join("deploy/airflow/raap_nightly.py");
    let st = Command::new("python3")
        .args(["-c", "import ast, sys; ast.parse(open(sys.argv[1]).read())"])
        .arg(&dag)
        .status()
        .unwrap();
    assert!(st.success());
    let text = std::fs::read_to_string(&dag).unwrap();
    assert!(text.contains("--nothing-new-exit-code 99") && text.contains("skip_on_exit_code=99"));
}
