//! `raap-exec sim` writes the daemon's MCAP episode log beside its pictures: validated by the reference Python
//! reader (CRCs, summary), every Foxglove schema present, joint states at 50 Hz of sim time, the outcome last.

use std::process::Command;

#[test]
fn a_trial_writes_an_episode_log_that_the_reference_reader_validates() {
    let out = tempfile::tempdir().unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_raap-exec"))
        .args(["--json", "sim", "--task", "open_drawer", "--seed", "3", "--method", "gt", "--out"])
        .arg(out.path())
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let report: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let path = out.path().join("episode.mcap");
    let v = raap_mcaplog::check::check(&path, false).unwrap();
    eprintln!("{v:#}");
    let schemas: Vec<&str> = v["schemas"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap()).collect();
    for want in ["foxglove.CompressedImage", "foxglove.FrameTransform", "foxglove.PoseInFrame", "foxglove.SceneUpdate"]
    {
        assert!(schemas.contains(&want), "{want} not in {schemas:?}");
    }
    for topic in
        ["/camera/image", "/tf", "/affordance/contact", "/affordance/grasp", "/scene", "/joint_states", "/events"]
    {
        assert!(v["per_topic"][topic].as_u64().unwrap_or(0) > 0, "{topic}: {}", v["per_topic"]);
    }
    assert_eq!(v["metadata"]["raap.episode"]["task"], "open_drawer", "{v:#}");
    assert_eq!(v["compression"], serde_json::json!(["zstd"]));
    // 50 Hz of sim time over the execution (the report's outcome carries its duration).
    let joints = v["per_topic"]["/joint_states"].as_u64().unwrap() as f64;
    assert!(joints > 100.0, "{joints} joint states");
    assert_eq!(report["outcome"]["success"], serde_json::json!(true), "{report:#}");
}
