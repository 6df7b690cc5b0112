//! The safety envelope through the API: plans leaving the workspace box, exceeding a joint limit, or a speed
//! cap fail their dry run naming the limit, and execute refuses them; a force above the threshold during the
//! motion stops it.

mod common;

use common::*;
use raap_executord::Envelope;
use serde_json::{Value, json};
use std::time::Duration;

fn default_env() -> Envelope {
    Envelope::default_for("ur5e").unwrap()
}

/// Plans the drawer under `env`, dry-runs it, tries to execute it; returns the dry run's violations.
fn refused_plan(env: Envelope) -> Vec<Value> {
    let d = Daemon::start(Some(env), 2.0, 2.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("envelope").unwrap();
    let p = plan(&c);
    let id = p["id"].as_str().unwrap();
    let dr = dry_run(&c, id);
    assert_eq!(dr.status, 200);
    assert_eq!(dr.body["passed"], json!(false), "{:#}", dr.body);
    let r = execute(&c, id);
    assert_eq!(r.status, 409, "{}", r.body);
    assert!(r.body["error"].as_str().unwrap().contains("failed its dry run"), "{}", r.body);
    let s = d.state();
    assert_eq!(s["mode"], "idle");
    assert!(s["episode"].is_null(), "nothing was executed");
    dr.body["violations"].as_array().unwrap().clone()
}

fn limits(v: &[Value]) -> Vec<String> {
    let mut l: Vec<String> = v.iter().map(|v| v["limit"].as_str().unwrap().to_string()).collect();
    l.dedup();
    l
}

#[test]
fn a_plan_leaving_the_box_fails_dry_run_and_is_not_executed() {
    let mut env = default_env();
    env.workspace.max_m[2] = 0.25;
    let v = refused_plan(env);
    assert!(limits(&v).iter().all(|l| l == "workspace.max_m[z]"), "{:?}", limits(&v));
    assert!(v.iter().all(|v| v["excess"].as_f64().unwrap() > 0.0 && v["ee_m"][2].as_f64().unwrap() > 0.25));
    assert!(v[0]["at"].as_str().unwrap().starts_with("reach waypoint"), "{}", v[0]);
}

#[test]
fn a_plan_past_a_joint_limit_fails_dry_run_naming_the_joint() {
    // The planned shoulder-lift range, found by planning under the default envelope.
    let d = Daemon::start(None, 2.0, 2.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("probe").unwrap();
    let p = plan(&c);
    drop(d);
    let max_q1 =
        p["waypoints"].as_array().unwrap().iter().map(|w| w["q_rad"][1].as_f64().unwrap()).fold(f64::MIN, f64::max);
    let mut env = default_env();
    env.joints.upper_rad[1] = max_q1 - 0.02 + env.joints.margin_rad;
    let v = refused_plan(env);
    assert_eq!(limits(&v), ["joints.upper_rad[shoulder_lift_joint]"]);
    let worst = v.iter().map(|v| v["excess"].as_f64().unwrap()).fold(0.0, f64::max);
    assert!((worst - 0.02).abs() < 1e-6, "exceeded by {worst}");
}

#[test]
fn plans_over_the_speed_caps_fail_dry_run() {
    let mut env = default_env();
    env.cartesian.max_speed_m_s = 0.1; // the motion is planned at 0.15 m/s
    let v = refused_plan(env);
    assert!(limits(&v).contains(&"cartesian.max_speed_m_s".to_string()), "{:?}", limits(&v));
    assert!(v.iter().any(|v| v["at"].as_str().unwrap().starts_with("motion")));
    let mut env = default_env();
    env.joints.max_speed_rad_s = 0.2; // the reach's peak is 1.5 × 0.25 rad/s
    let v = refused_plan(env);
    assert!(limits(&v).iter().all(|l| l.starts_with("joints.max_speed_rad_s[")), "{:?}", limits(&v));
}

#[test]
fn a_force_above_the_threshold_stops_the_motion() {
    let mut env = default_env();
    // The drawer's handle loads the hand with ~3 N as it slides.
    env.force.max_n = 1.0;
    let d = Daemon::start(Some(env), 30.0, 2.0);
    let mut c = d.client(Some(&d.command));
    c.acquire_lease("force").unwrap();
    let p = plan(&c);
    let id = p["id"].as_str().unwrap();
    assert_eq!(dry_run(&c, id).body["passed"], json!(true), "force is not planned: only measured");
    assert_eq!(execute(&c, id).status, 202);
    let s = d.wait_state(Duration::from_secs(60), |s| s["mode"] != "executing");
    assert_eq!(s["mode"], "stopped", "{s:#}");
    let v = &s["last_violation"];
    assert_eq!(v["limit"], "force.max_n", "{s:#}");
    assert!(v["value"].as_f64().unwrap() > 1.0 && v["at"].as_str().unwrap().contains(" t="), "{v}");
    assert!(s["mode_text"].as_str().unwrap().contains("force.max_n"), "{}", s["mode_text"]);
    assert_eq!(s["episode"]["outcome"]["success"], json!(false));
    // Stopped means stopped: no plan, no execute until recover.
    let r = c.post("/v1/plans", &drawer_request()).unwrap();
    assert_eq!(r.status, 422, "{}", r.body);
    assert!(r.body["error"].as_str().unwrap().contains("not idle"), "{}", r.body);
    assert_eq!(execute(&c, id).status, 422);
    assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    assert_eq!(d.state()["mode"], "idle");
}
