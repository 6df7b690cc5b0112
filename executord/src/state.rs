//! What the daemon shares between the API, the watchdog and the robot thread: the published state, the
//! stop request a motion's every cycle reads, the lease, the plans.

use crate::envelope::{Envelope, Violation};
use crate::plan::Plan;
use serde::Serialize;
use std::collections::HashMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// The robot's mode, as `GET /v1/state` names it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    Idle,
    Planning,
    Executing,
    /// A motion was stopped (stop, lease lapse, envelope violation): the arm holds; `recover` to go on.
    Stopped,
    Estopped,
    /// Reflexes of a real arm (`reflex: <names>` in `mode_text`), and a lost link: `recover`.
    Reflex,
    LinkLost,
}

#[derive(Debug, Clone, Serialize)]
pub struct LeaseView {
    pub holder: String,
    pub token_id: String,
    pub expires_in_s: f64,
    pub period_s: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct EpisodeView {
    pub plan_id: String,
    pub request_id: String,
    pub mcap: String,
    pub outcome: Option<serde_json::Value>,
}

/// The published state.
#[derive(Debug, Clone, Serialize)]
pub struct RobotState {
    pub seq: u64,
    pub mode: Mode,
    /// The mode in words with its reason: `stopped: lease lapsed (holder planner)`, `reflex: joint_velocity`.
    pub mode_text: String,
    pub backend: String,
    pub robot: String,
    pub joint_names: Vec<String>,
    pub q_rad: Vec<f64>,
    pub qd_rad_s: Vec<f64>,
    pub ee_m: [f64; 3],
    pub force_n: f64,
    pub t_s: f64,
    pub lease: Option<LeaseView>,
    pub episode: Option<EpisodeView>,
    pub last_violation: Option<Violation>,
    /// Commands the backend has handled since start (a refused request leaves it unchanged).
    pub backend_calls: u64,
}

pub struct Lease {
    pub id: String,
    pub client: String,
    pub token_id: String,
    pub period: Duration,
    pub last_beat: Instant,
}

impl Lease {
    pub fn expired(&self, now: Instant) -> bool {
        now.duration_since(self.last_beat) > self.period
    }

    pub fn holder(&self) -> String {
        format!("{} (token {})", self.client, self.token_id)
    }

    pub fn view(&self, now: Instant) -> LeaseView {
        LeaseView {
            holder: self.client.clone(),
            token_id: self.token_id.clone(),
            expires_in_s: (self.period.as_secs_f64() - now.duration_since(self.last_beat).as_secs_f64()).max(0.0),
            period_s: self.period.as_secs_f64(),
        }
    }
}

pub struct Shared {
    pub state: Mutex<RobotState>,
    pub tx: tokio::sync::watch::Sender<RobotState>,
    /// Set by stop, estop and the watchdog; every control cycle reads it.
    pub stop_flag: AtomicBool,
    pub stop_reason: Mutex<Option<(String, bool)>>,
    pub lease: Mutex<Option<Lease>>,
    pub plans: Mutex<HashMap<String, Plan>>,
    pub envelope: Envelope,
    pub backend_calls: AtomicU64,
    pub lease_period: Duration,
    /// Set when the daemon shuts down: the robot thread stops any motion and ends, so the process never exits
    /// with it still inside the backend (MuJoCo and the renderer free their memory at exit).
    pub closing: AtomicBool,
    counter: AtomicU64,
}

impl Shared {
    pub fn new(initial: RobotState, envelope: Envelope, lease_period: Duration) -> Arc<Self> {
        let (tx, _) = tokio::sync::watch::channel(initial.clone());
        Arc::new(Shared {
            state: Mutex::new(initial),
            tx,
            stop_flag: AtomicBool::new(false),
            stop_reason: Mutex::new(None),
            lease: Mutex::new(None),
            plans: Mutex::new(HashMap::new()),
            envelope,
            backend_calls: AtomicU64::new(0),
            closing: AtomicBool::new(false),
            lease_period,
            counter: AtomicU64::new(0),
        })
    }

    /// A fresh id: `prefix-<counter>-<random>`.
    pub fn next_id(&self, prefix: &str) -> String {
        let n = self.counter.fetch_add(1, Ordering::Relaxed) + 1;
        format!("{prefix}-{n:04}-{:08x}", rand::random::<u32>())
    }

    /// Changes the state and publishes it (SSE subscribers see every change).
    pub fn update(&self, f: impl FnOnce(&mut RobotState)) {
        let mut s = self.state.lock().expect("state lock");
        f(&mut s);
        s.seq += 1;
        s.backend_calls = self.backend_calls.load(Ordering::Relaxed);
        s.lease = self.lease.lock().expect("lease lock").as_ref().map(|l| l.view(Instant::now()));
        self.tx.send_replace(s.clone());
    }

    pub fn snapshot(&self) -> RobotState {
        let mut s = self.state.lock().expect("state lock").clone();
        s.lease = self.lease.lock().expect("lease lock").as_ref().map(|l| l.view(Instant::now()));
        s.backend_calls = self.backend_calls.load(Ordering::Relaxed);
        s
    }

    /// Asks the running motion (if any) to stop at its next cycle.
    pub fn request_stop(&self, reason: &str, estop: bool) {
        let mut r = self.stop_reason.lock().expect("stop lock");
        // An estop is not downgraded by a later plain stop.
        if r.as_ref().is_none_or(|(_, e)| !e || estop) {
            *r = Some((reason.into(), estop));
        }
        self.stop_flag.store(true, Ordering::SeqCst);
    }

    pub fn take_stop(&self) -> Option<(String, bool)> {
        self.stop_flag.store(false, Ordering::SeqCst);
        self.stop_reason.lock().expect("stop lock").take()
    }
}
