//! Stop and emergency stop through the API: any command token stops a motion (lease or not) and the arm holds;
//! an estop while idle blocks planning until the lease holder recovers.

mod common;

use common::*;
use serde_json::json;
use std::time::Duration;

#[test]
fn stop_from_another_client_ends_the_motion_and_estop_needs_recover() {
    let d = Daemon::start(None, 30.0, 1.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("holder").unwrap();
    let p = plan(&c);
    let id = p["id"].as_str().unwrap();
    assert_eq!(dry_run(&c, id).body["passed"], json!(true));
    assert_eq!(execute(&c, id).status, 202);
    std::thread::sleep(Duration::from_millis(1500));
    assert_eq!(d.state()["mode"], "executing");
    // Another operator, without the lease, presses stop.
    let other = d.client(Some(&d.command2));
    let r = other.post("/v1/stop", &json!({})).unwrap();
    assert_eq!(r.status, 200, "{}", r.body);
    let s = d.wait_state(Duration::from_secs(5), |s| s["mode"] != "executing");
    assert_eq!(s["mode"], "stopped", "{s:#}");
    assert!(s["mode_text"].as_str().unwrap().contains("stop by token"), "{}", s["mode_text"]);
    let qd: Vec<f64> = serde_json::from_value(s["qd_rad_s"].clone()).unwrap();
    assert!(qd.iter().all(|v| v.abs() < 0.05), "the arm holds: {qd:?}");
    // Only the lease holder recovers.
    assert_eq!(other.post("/v1/recover", &json!({})).unwrap().status, 409);
    assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    assert_eq!(d.state()["mode"], "idle");
    // An estop while idle: nothing plans until recovered.
    assert_eq!(other.post("/v1/estop", &json!({})).unwrap().status, 200);
    assert_eq!(d.state()["mode"], "estopped");
    let r = c.post("/v1/plans", &drawer_request()).unwrap();
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    assert_eq!(d.state()["mode"], "idle");
}
