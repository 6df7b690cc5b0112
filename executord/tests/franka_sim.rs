//! The Franka backend against franka-sim (a MuJoCo simulator of the libfranka protocol, FCI v10), started from
//! Python on 127.0.0.1 with the set-up's offline FR3 model. These tests share the machine's cores with a 1 kHz
//! simulator each: nextest runs them one at a time (test group `franka-sim`, .config/nextest.toml).

use raap_executord::backend::franka::FrankaBackend;
use raap_executord::backend::{Backend, BackendError, Cycle, CycleWatch};
use raap_executord::client::Client;
use raap_executord::plan::PlanRequest;
use serde_json::{Value, json};
use std::net::{SocketAddr, TcpListener};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn env_path(var: &str, default_rel: &str) -> String {
    let p = std::env::var(var).unwrap_or_else(|_| {
        let home = std::env::var("RAAP_HOME").unwrap_or_else(|_| format!("{}/../.raap", env!("CARGO_MANIFEST_DIR")));
        format!("{home}/{default_rel}")
    });
    assert!(std::path::Path::new(&p).exists(), "{p} missing: run `make setup` (or set {var})");
    p
}

const TOLERANCE_M: f64 = 0.01;

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// franka-sim on a free loopback port; killed on drop.
struct Sim {
    child: Child,
    port: u16,
}

impl Sim {
    fn start() -> Sim {
        Self::start_with(None)
    }

    /// With the Franka Hand's gripper server holding a virtual object `object_width_m` wide.
    fn start_with(object_width_m: Option<f64>) -> Sim {
        let py = env_path("RAAP_FRANKA_SIM_PYTHON", "cache/venv-franka-sim/bin/python");
        let model = env_path("RAAP_FR3_MJCF", "cache/venv-franka-sim/fr3/fr3.xml");
        let port = free_port();
        let child = Command::new(&py)
            .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/franka_sim_server.py"))
            .arg(port.to_string())
            .args(object_width_m.map(|w| w.to_string()))
            .env("FR3_MJCF", &model)
            .stdout(Stdio::null())
            .spawn()
            .unwrap();
        let sim = Sim { child, port };
        let check = std::path::Path::new(&py).with_file_name("franka-sim-check");
        let ok = Command::new(check).args(["--port", &port.to_string(), "--timeout", "90"]).status().unwrap();
        assert!(ok.success(), "franka-sim did not come up on port {port}");
        sim
    }

    fn addr(&self) -> String {
        format!("127.0.0.1:{}", self.port)
    }
}

impl Drop for Sim {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A watch that stalls once (the client frozen), else passes.
struct Stall {
    at_s: f64,
    for_s: f64,
    done: bool,
}

impl CycleWatch for Stall {
    fn on_cycle(&mut self, c: &Cycle) -> Result<(), String> {
        if !self.done && c.t_s >= self.at_s {
            self.done = true;
            std::thread::sleep(Duration::from_secs_f64(self.for_s));
        }
        Ok(())
    }
}

fn ee_move(b: &mut FrankaBackend, id: &str, dz: f64) -> (raap_executord::plan::Plan, [f64; 3]) {
    let m = b.measure().unwrap();
    let target = [m.ee_m[0], m.ee_m[1], m.ee_m[2] + dz];
    let p = b.plan(id, "test", &PlanRequest::EeMove { task: String::new(), ee_target_m: target }).unwrap();
    (p, target)
}

#[test]
fn handshake_small_move_stall_reflex_and_recovery() {
    raap_cli::init_tracing();
    let sim = Sim::start();
    let mut b = FrankaBackend::connect(&sim.addr()).expect("handshake with franka-sim (FCI v10)");
    // franka-sim runs at 0.5–0.7× real time on this machine's shared cores and loses command cycles; its
    // extrapolation leaves the hand a few mm off (0.03–7 mm measured) where a real FR3 lands sub-mm.
    b.tolerance_m = TOLERANCE_M;
    assert_eq!(b.measure().unwrap().q_rad.len(), 7);
    // A small Cartesian move (3 cm down) lands within the tolerance, and passes the FR3 envelope.
    let (p, target) = ee_move(&mut b, "p1", -0.03);
    let env = raap_executord::Envelope::default_for("fr3").unwrap();
    let dr = p.dry_run(&env);
    assert!(dr.passed, "{:#?}", dr.violations);
    let end = b.execute(&p, &mut Stall { at_s: f64::INFINITY, for_s: 0.0, done: true }).unwrap();
    let m = b.measure().unwrap();
    let err: f64 = m.ee_m.iter().zip(target).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    eprintln!("{end:?}; landed {err:.4} m from the target");
    assert!(end.success && err < TOLERANCE_M, "{end:?} err {err}");
    // The client frozen 0.3 s mid-motion: the arm's communication-constraints reflex ends the motion.
    let (p, _) = ee_move(&mut b, "p2", 0.03);
    let r = b.execute(&p, &mut Stall { at_s: 0.3, for_s: 0.3, done: false });
    match r {
        Err(BackendError::Reflex(names)) => {
            assert!(names.iter().any(|n| n == "communication_constraints_violation"), "{names:?}")
        }
        other => panic!("expected the communication-constraints reflex, got {other:?}"),
    }
    // Recovered, it moves again.
    b.recover().expect("automatic error recovery");
    let (p, _) = ee_move(&mut b, "p3", 0.02);
    assert!(b.execute(&p, &mut Stall { at_s: f64::INFINITY, for_s: 0.0, done: true }).unwrap().success);
}

/// The daemon binary on the Franka backend, with a token file of its own.
struct DaemonProc {
    child: Child,
    addr: SocketAddr,
    token: String,
}

fn start_daemon(sim: &Sim, dir: &std::path::Path, token: Option<String>) -> DaemonProc {
    let bin = env!("CARGO_BIN_EXE_raap-executord");
    let tokens = dir.join("tokens.json");
    let token = token.unwrap_or_else(|| {
        let out = Command::new(bin)
            .args(["token", "add", "--tokens", tokens.to_str().unwrap(), "--scope", "command"])
            .output()
            .unwrap();
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    });
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let child = Command::new(bin)
        .args(["--bind", &addr.to_string(), "--tokens", tokens.to_str().unwrap(), "--backend", "franka"])
        .args(["--franka-addr", &sim.addr(), "--log-dir", dir.join("episodes").to_str().unwrap()])
        // The lease is tests/lease.rs's subject; here no heartbeats are sent.
        .args(["--lease-s", "60"])
        .spawn()
        .unwrap();
    let d = DaemonProc { child, addr, token };
    let c = Client::new(addr, Some(&d.token));
    let t0 = Instant::now();
    while c.get("/v1/state").map(|r| r.status != 200).unwrap_or(true) {
        assert!(t0.elapsed() < Duration::from_secs(60), "the daemon did not come up");
        std::thread::sleep(Duration::from_millis(200));
    }
    d
}

impl Drop for DaemonProc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn state(c: &Client) -> Value {
    c.get("/v1/state").unwrap().body
}

fn wait(c: &Client, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
    let t0 = Instant::now();
    loop {
        let s = state(c);
        if done(&s) {
            return s;
        }
        assert!(t0.elapsed() < timeout, "{s:#}");
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Plans a vertical move of `dz` m from where the hand is, dry-runs and starts it.
fn start_move(c: &Client, dz: f64) {
    let ee: Vec<f64> = serde_json::from_value(state(c)["ee_m"].clone()).unwrap();
    let r = c.post("/v1/plans", &json!({"source": "ee_move", "ee_target_m": [ee[0], ee[1], ee[2] + dz]})).unwrap();
    assert_eq!(r.status, 200, "{}", r.body);
    let id = r.body["plan"]["id"].as_str().unwrap().to_string();
    let dr = c.post(&format!("/v1/plans/{id}/dry-run"), &json!({})).unwrap();
    assert_eq!(dr.body["passed"], json!(true), "{}", dr.body);
    let r = c.post(&format!("/v1/plans/{id}/execute"), &json!({})).unwrap();
    assert_eq!(r.status, 202, "{}", r.body);
}

fn signal(pid: u32, sig: &str) {
    assert!(Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success());
}

#[test]
fn stalled_and_killed_daemons_on_franka_sim() {
    let sim = Sim::start();
    let dir = tempfile::tempdir().unwrap();
    let d = start_daemon(&sim, dir.path(), None);
    let mut c = Client::new(d.addr, Some(&d.token));
    assert_eq!(state(&c)["backend"], "franka");
    assert_eq!(c.acquire_lease("franka-test").unwrap().status, 200);
    // The whole daemon frozen 0.3 s mid-motion (SIGSTOP): the reflex is reported by name; recover → idle.
    start_move(&c, 0.05);
    std::thread::sleep(Duration::from_millis(400));
    signal(d.child.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(300));
    signal(d.child.id(), "-CONT");
    let s = wait(&c, Duration::from_secs(30), |s| s["mode"] != "executing");
    eprintln!("after the stall: {}", s["mode_text"]);
    assert_eq!(s["mode"], "reflex", "{s:#}");
    assert!(s["mode_text"].as_str().unwrap().contains("communication_constraints_violation"), "{}", s["mode_text"]);
    assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    assert_eq!(state(&c)["mode"], "idle");
    // Killed mid-motion: the arm holds where it was, and a restarted daemon reconnects and moves it.
    start_move(&c, -0.08);
    std::thread::sleep(Duration::from_millis(700));
    let mut d = d;
    let _ = d.child.kill();
    let _ = d.child.wait();
    let token = d.token.clone();
    drop(d);
    std::thread::sleep(Duration::from_millis(1500));
    let d = start_daemon(&sim, dir.path(), Some(token));
    let mut c = Client::new(d.addr, Some(&d.token));
    let s0 = state(&c);
    std::thread::sleep(Duration::from_millis(500));
    let s1 = state(&c);
    let q0: Vec<f64> = serde_json::from_value(s0["q_rad"].clone()).unwrap();
    let q1: Vec<f64> = serde_json::from_value(s1["q_rad"].clone()).unwrap();
    let drift = q0.iter().zip(&q1).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    eprintln!("restarted: {} ; drift over 0.5 s {drift:.5} rad", s1["mode_text"]);
    assert!(drift < 0.002, "the arm did not hold: {drift} rad in 0.5 s");
    assert_eq!(c.acquire_lease("franka-test").unwrap().status, 200);
    if s1["mode"] != "idle" {
        assert_eq!(c.post("/v1/recover", &json!({})).unwrap().status, 200);
    }
    let z0 = s1["ee_m"][2].as_f64().unwrap();
    start_move(&c, 0.05);
    let s = wait(&c, Duration::from_secs(30), |s| s["mode"] != "executing" && s["episode"]["outcome"].is_object());
    assert_eq!(s["mode"], "idle", "{s:#}");
    // It moved the hand up. After a killed client franka-sim's commanded reference stays ~0.015 rad off ours
    // and the hand lands 13–17 mm short (measured; open, see docs/daemon.md), so the landing precision is the
    // first test's subject, not this one's.
    let rise = s["ee_m"][2].as_f64().unwrap() - z0;
    eprintln!("moved {rise:.4} m of 0.05 m: {}", s["episode"]["outcome"]);
    assert!(rise > 0.025, "moved {rise} m of 0.05 m: {s:#}");
}

#[test]
fn the_franka_hand_homes_moves_and_grasps_through_the_api() {
    // franka-sim's kinematic hand with a 3 cm object between the fingers (its gripper port is fixed: 1338).
    let sim = Sim::start_with(Some(0.03));
    let dir = tempfile::tempdir().unwrap();
    let d = start_daemon(&sim, dir.path(), None);
    let mut c = Client::new(d.addr, Some(&d.token));
    // Without the lease: refused, the hand untouched.
    let r = c.post("/v1/gripper", &json!({"action": "homing"})).unwrap();
    assert_eq!(r.status, 409, "{}", r.body);
    assert_eq!(c.acquire_lease("hand").unwrap().status, 200);
    let hand = |c: &Client, body: Value| {
        let r = c.post("/v1/gripper", &body).unwrap();
        assert_eq!(r.status, 200, "{body}: {}", r.body);
        r.body["gripper"].clone()
    };
    let g = hand(&c, json!({"action": "homing"}));
    assert_eq!(g["succeeded"], json!(true), "{g}");
    assert!(g["max_width_m"].as_f64().unwrap() > 0.07, "{g}");
    let g = hand(&c, json!({"action": "move", "width_m": 0.06}));
    assert!((g["width_m"].as_f64().unwrap() - 0.06).abs() < 0.005, "{g}");
    assert_eq!(g["is_grasped"], json!(false), "{g}");
    // The object is 3 cm: a grasp for 3 cm holds it; one for 1 cm (fingers stop at 3 cm) is unsuccessful.
    let g = hand(&c, json!({"action": "grasp", "width_m": 0.03, "force_n": 20}));
    assert_eq!((g["succeeded"].as_bool(), g["is_grasped"].as_bool()), (Some(true), Some(true)), "{g}");
    hand(&c, json!({"action": "move", "width_m": 0.08}));
    let g = hand(&c, json!({"action": "grasp", "width_m": 0.01, "force_n": 20}));
    assert_eq!(g["succeeded"], json!(false), "{g}");
    // Out of the hand's range: 400 naming the field, nothing sent.
    let r = c.post("/v1/gripper", &json!({"action": "grasp", "width_m": 0.03, "force_n": 500})).unwrap();
    assert_eq!(r.status, 400, "{}", r.body);
    assert!(r.body["error"].as_str().unwrap().contains("force_n"), "{}", r.body);
}
