//! The command lease: one holder at a time (others are refused and told who holds it), and a motion whose
//! holder stops sending heartbeats stops within two lease periods, the arm holding where it is.

mod common;

use common::*;
use serde_json::json;
use std::time::{Duration, Instant};

#[test]
fn a_second_client_is_refused_with_the_holder_named() {
    let d = Daemon::start(None, 2.0, 2.0);
    let mut a = d.client(Some(&d.command));
    assert_eq!(a.acquire_lease("operator-a").unwrap().status, 200);
    let mut b = d.client(Some(&d.command2));
    let r = b.acquire_lease("planner-b").unwrap();
    assert_eq!(r.status, 409, "{}", r.body);
    assert!(r.body["error"].as_str().unwrap().contains("operator-a"), "{}", r.body);
    assert_eq!(r.body["detail"]["holder"], "operator-a");
    // Without the lease, or with the holder's lease id but another token, commands are refused.
    let calls = d.state()["backend_calls"].as_u64().unwrap();
    let r = b.post("/v1/plans", &drawer_request()).unwrap();
    assert_eq!(r.status, 409);
    assert!(r.body["error"].as_str().unwrap().contains("operator-a"), "{}", r.body);
    b.lease = a.lease.clone();
    assert_eq!(b.post("/v1/plans", &drawer_request()).unwrap().status, 409);
    assert_eq!(b.post("/v1/recover", &json!({})).unwrap().status, 409);
    assert_eq!(d.state()["backend_calls"].as_u64().unwrap(), calls, "refused commands reached the robot");
    // Released, the other client gets it.
    assert_eq!(a.request("DELETE", "/v1/lease", None).unwrap().status, 200);
    b.lease = None;
    assert_eq!(b.acquire_lease("planner-b").unwrap().status, 200);
    assert_eq!(d.state()["lease"]["holder"], "planner-b");
}

#[test]
fn a_lapsed_lease_stops_the_motion_within_two_periods() {
    let period_s = 2.0;
    // Real time: the motion lasts several seconds, longer than the lapse.
    let d = Daemon::start(None, period_s, 1.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("silent").unwrap();
    let p = plan(&c);
    let id = p["id"].as_str().unwrap();
    assert_eq!(dry_run(&c, id).body["passed"], json!(true));
    assert_eq!(execute(&c, id).status, 202);
    // Heartbeats for a while, then silence.
    let t_exec = Instant::now();
    while t_exec.elapsed() < Duration::from_millis(1500) {
        assert_eq!(c.post("/v1/lease/heartbeat", &json!({})).unwrap().status, 200);
        std::thread::sleep(Duration::from_millis(300));
    }
    let r = c.post("/v1/lease/heartbeat", &json!({})).unwrap();
    assert_eq!(r.status, 200);
    let last_beat = Instant::now();
    assert_eq!(d.state()["mode"], "executing", "still moving when the heartbeats stop");
    let s = d.wait_state(Duration::from_secs(10), |s| s["mode"] != "executing");
    let stopped_after = last_beat.elapsed().as_secs_f64();
    eprintln!("stopped {stopped_after:.2} s after the last heartbeat: {}", s["mode_text"]);
    assert_eq!(s["mode"], "stopped", "{s:#}");
    assert!(s["mode_text"].as_str().unwrap().contains("lease lapsed"), "{}", s["mode_text"]);
    assert!(stopped_after <= 2.0 * period_s, "stopped {stopped_after:.2} s after the last heartbeat");
    assert!(stopped_after >= period_s * 0.9, "not before the lease lapsed: {stopped_after:.2} s");
    assert!(s["lease"].is_null());
    // The arm holds: at rest, and it stays where it stopped.
    let qd: Vec<f64> = serde_json::from_value(s["qd_rad_s"].clone()).unwrap();
    assert!(qd.iter().all(|v| v.abs() < 0.05), "joint speeds after the hold: {qd:?}");
    let q0: Vec<f64> = serde_json::from_value(s["q_rad"].clone()).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    let q1: Vec<f64> = serde_json::from_value(d.state()["q_rad"].clone()).unwrap();
    assert_eq!(q0, q1);
    // Recovering needs a lease again; then the robot is idle.
    let mut c = d.client(Some(&d.command));
    assert_eq!(c.acquire_lease("silent").unwrap().status, 200);
    assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    assert_eq!(d.state()["mode"], "idle");
}
