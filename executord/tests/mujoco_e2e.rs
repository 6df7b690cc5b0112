//! The MuJoCo backend end to end through the API: the drawer opened with the benchmark's ground-truth
//! affordance (plan, dry-run, execute, the state stream), and its episode log validated by the reference
//! Python MCAP reader — whole, and cut mid-episode.

mod common;

use common::*;
use serde_json::json;
use std::time::Duration;

#[test]
fn drawer_opens_through_the_api_and_its_episode_log_validates() {
    let d = Daemon::start(None, 2.0, 2.0);
    let mut c = d.client(Some(&d.command));
    assert_eq!(c.acquire_lease("e2e").unwrap().status, 200);
    let plan = plan(&c);
    let id = plan["id"].as_str().unwrap().to_string();
    assert!(plan["waypoints"].as_array().unwrap().len() > 15, "{plan:#}");
    // Not dry-run yet: execute refuses.
    assert_eq!(execute(&c, &id).status, 409);
    let dr = dry_run(&c, &id);
    assert_eq!(dr.status, 200);
    assert_eq!(dr.body["passed"], json!(true), "{:#}", dr.body);
    let r = execute(&c, &id);
    assert_eq!(r.status, 202, "{}", r.body);
    assert_eq!(r.header("x-request-id").unwrap(), r.body["request_id"].as_str().unwrap());
    // The state stream shows the motion and its end; heartbeats keep the lease.
    let hb = c.clone();
    let beating = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(true));
    let b2 = beating.clone();
    let beat = std::thread::spawn(move || {
        while b2.load(std::sync::atomic::Ordering::Relaxed) {
            assert_eq!(hb.post("/v1/lease/heartbeat", &json!({})).unwrap().status, 200);
            std::thread::sleep(Duration::from_millis(400));
        }
    });
    let states = d
        .client(Some(&d.read))
        .stream_states(Duration::from_secs(60), |s| s["mode"] != "executing" && s["episode"]["outcome"].is_object())
        .unwrap();
    beating.store(false, std::sync::atomic::Ordering::Relaxed);
    beat.join().unwrap();
    assert!(states.iter().any(|s| s["mode"] == "executing"), "the stream showed the motion");
    let end = states.last().unwrap();
    eprintln!("{:#}", end["episode"]);
    let outcome = &end["episode"]["outcome"];
    assert_eq!(end["mode"], "idle", "{end:#}");
    assert_eq!(outcome["success"], json!(true), "{end:#}");
    assert!(outcome["object_motion"].as_f64().unwrap() >= 0.1, "{outcome}");
    assert!(end["last_violation"].is_null());
    // The episode log: valid, every Foxglove schema, every topic written, zstd chunks.
    let path = std::path::PathBuf::from(end["episode"]["mcap"].as_str().unwrap());
    let v = mcap_check(&path, false);
    let bytes_total = std::fs::metadata(&path).unwrap().len();
    let joint_states = v["per_topic"]["/joint_states"].as_u64().unwrap();
    // Joint states are logged at 50 Hz of robot time.
    eprintln!("{v}\nMCAP: {bytes_total} B for {:.1} s of robot time", joint_states as f64 / 50.0);
    let schemas: Vec<String> = v["schemas"].as_array().unwrap().iter().map(|s| s[0].as_str().unwrap().into()).collect();
    for want in ["foxglove.CompressedImage", "foxglove.FrameTransform", "foxglove.PoseInFrame", "foxglove.SceneUpdate"]
    {
        assert!(schemas.iter().any(|s| s == want), "{want} not in {schemas:?}");
    }
    for topic in [
        "/camera/image",
        "/tf",
        "/affordance/contact",
        "/affordance/grasp",
        "/scene",
        "/joint_states",
        "/commands",
        "/envelope_checks",
        "/events",
    ] {
        assert!(v["per_topic"][topic].as_u64().unwrap_or(0) > 0, "{topic}: {}", v["per_topic"]);
    }
    assert_eq!(v["compression"], json!(["zstd"]));
    assert!(v["chunks"].as_u64().unwrap() >= 3, "flushed as it went: {}", v["chunks"]);
    assert_eq!(v["metadata"]["raap.episode"]["plan_id"], json!(id));
    // Cut mid-episode: still readable up to the last whole chunk.
    let bytes = std::fs::read(&path).unwrap();
    let cut = d.log_dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 6 / 10]).unwrap();
    let p = mcap_check(&cut, true);
    eprintln!("cut: {p}");
    let total = v["messages"].as_u64().unwrap();
    let read = p["messages"].as_u64().unwrap();
    assert!(read > 0 && read < total, "read {read} of {total}");
    assert!(p["chunks"].as_u64().unwrap() >= 1 && p["stopped_by"].is_string(), "{p}");
    assert!(p["schemas"].as_array().unwrap().len() >= 4, "{p}");
}

/// A 2D contact pixel and direction on the daemon's own camera frame are lifted with its depth and planned.
#[test]
fn a_2d_affordance_on_the_camera_frame_is_lifted_and_planned() {
    let d = Daemon::start(None, 2.0, 2.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("pixels").unwrap();
    let cam = d.client(Some(&d.read)).get("/v1/camera").unwrap();
    assert_eq!(cam.status, 200);
    let k = &cam.body["intrinsics"];
    let m: Vec<Vec<f64>> = serde_json::from_value(cam.body["world_from_camera"].clone()).unwrap();
    let project = |p: [f64; 3]| -> [f64; 2] {
        // camera_from_world = transpose of the rotation, minus the centre.
        let t = [p[0] - m[0][3], p[1] - m[1][3], p[2] - m[2][3]];
        let x: Vec<f64> = (0..3).map(|j| (0..3).map(|i| m[i][j] * t[i]).sum()).collect();
        [
            k["fx"].as_f64().unwrap() * x[0] / x[2] + k["cx"].as_f64().unwrap(),
            k["fy"].as_f64().unwrap() * x[1] / x[2] + k["cy"].as_f64().unwrap(),
        ]
    };
    let (c3, d3) = raap_executord::backend::mujoco::ground_truth_3d(TASK, SEED);
    let a = project(c3);
    let b = project([c3[0] + d3[0] * 0.1, c3[1] + d3[1] * 0.1, c3[2] + d3[2] * 0.1]);
    let n = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
    let req =
        json!({"source": "affordance_2d", "contact_px": a, "direction_px": [(b[0] - a[0]) / n, (b[1] - a[1]) / n]});
    let r = c.post("/v1/plans", &req).unwrap();
    assert_eq!(r.status, 200, "{}", r.body);
    let p = &r.body["plan"];
    let got: Vec<f64> = serde_json::from_value(p["direction_world"].clone()).unwrap();
    let dot: f64 = got.iter().zip(d3).map(|(x, y)| x * y).sum();
    assert!(dot > 0.9, "lifted direction {got:?} vs ground truth {d3:?}");
    let dr = dry_run(&c, p["id"].as_str().unwrap());
    assert_eq!(dr.body["passed"], json!(true), "{:#}", dr.body);
}
