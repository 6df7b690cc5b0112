//! Starting the daemon: the robot thread with its backend, the lease watchdog, the HTTP listener.

use crate::api::{App, router};
use crate::auth::TokenFile;
use crate::backend::Backend;
use crate::envelope::Envelope;
use crate::robot::{self, RobotOptions};
use crate::state::{Mode, RobotState, Shared};
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Makes the backend on the robot thread (MuJoCo's renderer lives on the thread that made it).
pub type BackendFactory = Box<dyn FnOnce() -> Result<Box<dyn Backend>, String> + Send>;

pub struct ServeOptions {
    pub bind: SocketAddr,
    pub insecure_bind: bool,
    /// Serve HTTPS with these PEM files (required beyond loopback, unless `insecure_bind`).
    pub tls: Option<crate::tls::TlsFiles>,
    pub tokens: TokenFile,
    pub envelope: Option<Envelope>,
    pub lease_period: Duration,
    pub robot: RobotOptions,
    /// The query engine for `rgbd` plans (`--memory`).
    pub perception: Option<crate::perceive::Perception>,
}

#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    #[error(
        "{0}: not a loopback address: give the daemon a certificate (--tls-cert, --tls-key), or say --insecure-bind"
    )]
    NotLoopback(SocketAddr),
    #[error(transparent)]
    Tls(#[from] crate::tls::TlsError),
    #[error("backend: {0}")]
    Backend(String),
    #[error("binding {0}: {1}")]
    Bind(SocketAddr, std::io::Error),
}

pub struct Running {
    pub addr: SocketAddr,
    pub shared: Arc<Shared>,
    shutdown: Option<tokio::sync::oneshot::Sender<()>>,
    pub task: tokio::task::JoinHandle<()>,
    robot: Option<std::thread::JoinHandle<()>>,
}

impl Running {
    /// Stops serving, stops any motion (the arm holds) and waits for the robot thread to end.
    pub fn shutdown(&mut self) {
        if let Some(tx) = self.shutdown.take() {
            let _ = tx.send(());
        }
        self.shared.closing.store(true, std::sync::atomic::Ordering::SeqCst);
        if self.shared.state.lock().expect("state lock").mode == crate::state::Mode::Executing {
            self.shared.request_stop("the daemon is shutting down", false);
        }
        if let Some(robot) = self.robot.take() {
            let _ = robot.join();
        }
    }
}

/// Ends an expired lease; a motion under it stops (checked every 50 ms, so well within a period).
async fn watchdog(shared: Arc<Shared>) {
    let mut tick = tokio::time::interval(Duration::from_millis(50));
    loop {
        tick.tick().await;
        let lapsed = {
            let mut lease = shared.lease.lock().expect("lease lock");
            match lease.as_ref() {
                Some(l) if l.expired(Instant::now()) => {
                    let who = l.holder();
                    let silent = l.last_beat.elapsed().as_secs_f64();
                    *lease = None;
                    Some(format!("lease lapsed: no heartbeat from {who} for {silent:.2} s"))
                }
                _ => None,
            }
        };
        if let Some(reason) = lapsed {
            tracing::warn!(%reason, "watchdog");
            if shared.state.lock().expect("state lock").mode == Mode::Executing {
                shared.request_stop(&reason, false);
            }
            shared.update(|_| {});
        }
    }
}

/// Starts the daemon; returns once it listens.
pub async fn serve(o: ServeOptions, make_backend: BackendFactory) -> Result<Running, ServeError> {
    if !o.bind.ip().is_loopback() && o.tls.is_none() {
        if !o.insecure_bind {
            return Err(ServeError::NotLoopback(o.bind));
        }
        tracing::warn!(bind = %o.bind, "binding a non-loopback address WITHOUT TLS (--insecure-bind): tokens cross the network in clear");
    }
    // Read before anything starts: a bad certificate or key is refused with its file named.
    let acceptor = o.tls.as_ref().map(crate::tls::acceptor).transpose()?;
    let (robot_tx, robot_rx) = std::sync::mpsc::channel();
    let (ready_tx, ready_rx) = tokio::sync::oneshot::channel();
    let envelope_given = o.envelope;
    let robot_opts = o.robot;
    let lease_period = o.lease_period;
    let robot = std::thread::Builder::new()
        .name("robot".into())
        .spawn(move || {
            let mut backend = match make_backend() {
                Ok(b) => b,
                Err(e) => {
                    let _ = ready_tx.send(Err(e));
                    return;
                }
            };
            let envelope = match envelope_given.map(Ok).unwrap_or_else(|| Envelope::default_for(backend.robot())) {
                Ok(e) => e,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            if envelope.joints.names.len() != backend.joint_names().len() {
                let _ = ready_tx.send(Err(format!(
                    "the envelope is for {} joints ({}), the {} arm has {}",
                    envelope.joints.names.len(),
                    envelope.robot,
                    backend.robot(),
                    backend.joint_names().len()
                )));
                return;
            }
            let m = match backend.measure() {
                Ok(m) => m,
                Err(e) => {
                    let _ = ready_tx.send(Err(e.to_string()));
                    return;
                }
            };
            let (mode, mode_text) = match backend.fault() {
                None => (Mode::Idle, "idle".to_string()),
                Some(e @ crate::backend::BackendError::Reflex(_)) => (Mode::Reflex, e.to_string()),
                Some(e @ crate::backend::BackendError::LinkLost(_)) => (Mode::LinkLost, e.to_string()),
                Some(e) => (Mode::Stopped, format!("stopped: {e}")),
            };
            let initial = RobotState {
                seq: 0,
                mode,
                mode_text,
                backend: backend.kind().into(),
                robot: backend.robot().into(),
                joint_names: backend.joint_names(),
                q_rad: m.q_rad,
                qd_rad_s: m.qd_rad_s,
                ee_m: m.ee_m,
                force_n: 0.0,
                t_s: 0.0,
                lease: None,
                episode: None,
                last_violation: None,
                backend_calls: 0,
            };
            let shared = Shared::new(initial, envelope, lease_period);
            let _ = ready_tx.send(Ok(shared.clone()));
            robot::run(backend, shared, robot_rx, robot_opts);
        })
        .map_err(|e| ServeError::Backend(e.to_string()))?;
    let shared = ready_rx
        .await
        .map_err(|_| ServeError::Backend("the robot thread ended while starting".into()))?
        .map_err(ServeError::Backend)?;
    let app = App {
        shared: shared.clone(),
        tokens: Arc::new(o.tokens),
        robot: robot_tx,
        perception: o.perception.map(Arc::new),
    };
    let listener = tokio::net::TcpListener::bind(o.bind).await.map_err(|e| ServeError::Bind(o.bind, e))?;
    let addr = listener.local_addr().map_err(|e| ServeError::Bind(o.bind, e))?;
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let wd = tokio::spawn(watchdog(shared.clone()));
    let task = tokio::spawn(async move {
        let stop = async {
            let _ = stop_rx.await;
        };
        match acceptor {
            Some(acceptor) => {
                crate::http::serve(crate::tls::TlsListener { tcp: listener, acceptor }, router(app), stop).await
            }
            None => crate::http::serve(listener, router(app), stop).await,
        }
        wd.abort();
    });
    tracing::info!(%addr, tls = o.tls.is_some(), "listening");
    Ok(Running { addr, shared, shutdown: Some(stop_tx), task, robot: Some(robot) })
}
