//! The `raap-models` binary: output formats and exit codes (0 ok, 1 failure, 2 usage).

use std::process::Command;

fn raap_models(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_raap-models")).args(args).output().expect("binary runs")
}

fn photo(name: &str) -> String {
    raap_models::home::raap_home().unwrap().join("data/photos").join(name).display().to_string()
}

#[test]
fn check_json_lists_verified_artifacts_and_models() {
    let out = raap_models(&["check", "--json"]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("stdout is one JSON document");
    assert!(v["artifacts"].as_array().unwrap().iter().all(|a| a["ok"] == true));
    let roles: Vec<_> = v["models"].as_array().unwrap().iter().map(|m| m["role"].as_str().unwrap()).collect();
    assert_eq!(roles, ["image", "text", "segmenter"]);
    assert_eq!(v["models"][0]["dim"], 384);
}

#[test]
fn embed_text_json_gives_a_symmetric_matrix() {
    let out = raap_models(&["embed-text", "--json", "open the drawer", "pull the drawer open", "pick up the mug"]);
    assert_eq!(out.status.code(), Some(0));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let m = &v["cosine"];
    assert!((m[0][0].as_f64().unwrap() - 1.0).abs() < 1e-4);
    assert_eq!(m[0][1], m[1][0]);
    assert!(m[0][1].as_f64().unwrap() > m[0][2].as_f64().unwrap());
}

#[test]
fn unreadable_image_fails_with_its_name() {
    let out = raap_models(&["embed-image", "/nonexistent/query.png"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/query.png"), "{err}");
    assert!(out.stdout.is_empty(), "nothing on stdout on failure");
}

#[test]
fn usage_errors_exit_2() {
    assert_eq!(raap_models(&["no-such-command"]).status.code(), Some(2));
    let bad = raap_models(&["segment", &photo("coffee.png"), "--out", "/tmp/x.png", "--threshold", "3"]);
    assert_eq!(bad.status.code(), Some(2), "{}", String::from_utf8_lossy(&bad.stderr));
    assert_eq!(raap_models(&["embed-text"]).status.code(), Some(2));
}

#[test]
fn bad_models_config_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("models.toml");
    std::fs::write(&cfg, "not = [valid").unwrap();
    let out = raap_models(&["--models", cfg.to_str().unwrap(), "check"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("models.toml"));
}
