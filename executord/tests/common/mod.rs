//! A daemon on the MuJoCo backend, in this test process, on a free loopback port, with its tokens.
#![allow(dead_code)]

use raap_executord::auth::{Scope, TokenFile};
use raap_executord::backend::Backend;
use raap_executord::backend::mujoco::{MujocoBackend, ground_truth_3d};
use raap_executord::client::{Client, Reply};
use raap_executord::perceive::Perception;
use raap_executord::robot::RobotOptions;
use raap_executord::server::Running;
use raap_executord::{Envelope, ServeOptions, serve};
use raap_sim::Task;
use serde_json::{Value, json};
use std::time::{Duration, Instant};

pub struct Daemon {
    pub running: Running,
    pub rt: tokio::runtime::Runtime,
    pub read: String,
    pub command: String,
    pub command2: String,
    pub log_dir: tempfile::TempDir,
}

pub const TASK: Task = Task::OpenDrawer;
pub const SEED: u64 = 3;

impl Daemon {
    /// `speed`: simulated seconds per wall second.
    pub fn start(envelope: Option<Envelope>, lease_s: f64, speed: f64) -> Daemon {
        Self::start_full(envelope, lease_s, speed, None, TASK, SEED, None)
    }

    /// Every option: a query engine for `rgbd` plans, the scene of `task` and `seed`, HTTPS with `tls`.
    pub fn start_full(
        envelope: Option<Envelope>,
        lease_s: f64,
        speed: f64,
        perception: Option<Perception>,
        task: Task,
        seed: u64,
        tls: Option<raap_executord::tls::TlsFiles>,
    ) -> Daemon {
        let mut tokens = TokenFile::default();
        let (read, _) = tokens.add(Scope::Read, "viewer");
        let (command, _) = tokens.add(Scope::Command, "planner");
        let (command2, _) = tokens.add(Scope::Command, "other");
        let log_dir = tempfile::tempdir().unwrap();
        let opts = ServeOptions {
            bind: "127.0.0.1:0".parse().unwrap(),
            insecure_bind: false,
            tls,
            tokens,
            envelope,
            lease_period: Duration::from_secs_f64(lease_s),
            robot: RobotOptions {
                log_dir: log_dir.path().to_path_buf(),
                log_hz: 50.0,
                hold_s: 0.3,
                idle_refresh: Duration::from_millis(200),
            },
            perception,
        };
        let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(2).enable_all().build().unwrap();
        let running = rt
            .block_on(serve(
                opts,
                Box::new(move || {
                    MujocoBackend::new(task, seed, speed)
                        .map(|b| Box::new(b) as Box<dyn Backend>)
                        .map_err(|e| e.to_string())
                }),
            ))
            .expect("daemon starts");
        Daemon { running, rt, read, command, command2, log_dir }
    }

    pub fn client(&self, token: Option<&str>) -> Client {
        Client::new(self.running.addr, token)
    }

    pub fn state(&self) -> Value {
        let r = self.client(Some(&self.read)).get("/v1/state").unwrap();
        assert_eq!(r.status, 200, "{}", r.body);
        r.body
    }

    /// Polls the state until `done` accepts it; panics after `timeout`.
    pub fn wait_state(&self, timeout: Duration, done: impl Fn(&Value) -> bool) -> Value {
        let t0 = Instant::now();
        loop {
            let s = self.state();
            if done(&s) {
                return s;
            }
            assert!(t0.elapsed() < timeout, "state not reached in {timeout:?}: {s:#}");
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        self.running.shutdown();
    }
}

/// The drawer's ground-truth 3D affordance as a plan request.
pub fn drawer_request() -> Value {
    let (contact, direction) = ground_truth_3d(TASK, SEED);
    json!({"source": "affordance_3d", "task": "open the drawer", "contact_world_m": contact, "direction_world": direction})
}

/// Plans the drawer; returns the plan.
pub fn plan(c: &Client) -> Value {
    let r = c.post("/v1/plans", &drawer_request()).unwrap();
    assert_eq!(r.status, 200, "plan: {}", r.body);
    r.body["plan"].clone()
}

pub fn dry_run(c: &Client, id: &str) -> Reply {
    c.post(&format!("/v1/plans/{id}/dry-run"), &json!({})).unwrap()
}

pub fn execute(c: &Client, id: &str) -> Reply {
    c.post(&format!("/v1/plans/{id}/execute"), &json!({})).unwrap()
}

/// Validates `path` with the reference Python reader (`--partial` for a cut file).
pub fn mcap_check(path: &std::path::Path, partial: bool) -> Value {
    raap_mcaplog::check::check(path, partial).unwrap()
}
