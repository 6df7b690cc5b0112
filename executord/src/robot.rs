//! The robot thread: owns the backend (MuJoCo's renderer and data stay on one thread), runs commands one at a
//! time, and watches every control cycle of a motion — the stop request, the envelope, the episode log, the
//! published state.

use crate::backend::{Backend, BackendError, Cycle, CycleWatch, ExecEnd};
use crate::envelope::Envelope;
use crate::foxglove;
use crate::mcaplog::{EpisodeLog, Topic, now_ns};
use crate::plan::{Plan, PlanRequest};
use crate::state::{EpisodeView, Mode, Shared};
use serde_json::json;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::sync::mpsc;
use tokio::sync::oneshot;

pub enum Command {
    Plan {
        id: String,
        request_id: String,
        req: Box<PlanRequest>,
        reply: oneshot::Sender<Result<Plan, BackendError>>,
    },
    /// Replies when the motion has started (with the episode's MCAP path) or was refused.
    Execute {
        plan: Box<Plan>,
        request_id: String,
        reply: oneshot::Sender<Result<PathBuf, BackendError>>,
    },
    Recover {
        request_id: String,
        reply: oneshot::Sender<Result<(), BackendError>>,
    },
    Camera {
        reply: oneshot::Sender<Result<crate::backend::CameraView, BackendError>>,
    },
    Gripper {
        cmd: crate::backend::gripper::GripperCommand,
        reply: oneshot::Sender<Result<crate::backend::gripper::GripperView, BackendError>>,
    },
}

/// Settings of the robot thread.
#[derive(Debug, Clone)]
pub struct RobotOptions {
    pub log_dir: PathBuf,
    /// Joint states and transforms logged at this rate (Hz).
    pub log_hz: f64,
    /// Hold after a stop (s).
    pub hold_s: f64,
    /// How often the arm is read while no command runs.
    pub idle_refresh: std::time::Duration,
}

/// Every control cycle of a motion.
struct Watch<'a> {
    shared: &'a Shared,
    env: &'a Envelope,
    log: Option<&'a mut EpisodeLog>,
    names: Vec<String>,
    next_log_t: f64,
    next_publish_t: f64,
    log_period: f64,
    /// Holding after a stop: the envelope is not checked again (the stop already happened).
    holding: bool,
    phase: &'static str,
    /// Largest measured values of the motion (the envelope's quantities), reported with the outcome.
    peaks: Peaks,
}

#[derive(Debug, Clone, Copy, Default, serde::Serialize)]
struct Peaks {
    joint_speed_rad_s: f64,
    ee_speed_m_s: f64,
    force_n: f64,
    deviation_rad: f64,
}

impl CycleWatch for Watch<'_> {
    fn on_cycle(&mut self, c: &Cycle) -> Result<(), String> {
        let t_ns = now_ns();
        if c.t_s >= self.next_log_t
            && let Some(log) = self.log.as_deref_mut()
        {
            self.next_log_t = c.t_s + self.log_period;
            let r = log
                .joints(t_ns, &self.names, c.q_rad, c.qd_rad_s, c.q_cmd_rad)
                .and_then(|_| log.transform(t_ns, "world", "ee", c.ee_m, c.ee_xyzw));
            if let Err(e) = r {
                tracing::error!(error = %e, "episode log");
            }
        }
        if c.t_s >= self.next_publish_t {
            self.next_publish_t = c.t_s + 0.05;
            self.shared.update(|s| {
                s.q_rad = c.q_rad.to_vec();
                s.qd_rad_s = c.qd_rad_s.to_vec();
                s.ee_m = c.ee_m;
                s.force_n = c.force_n;
                s.t_s = c.t_s;
            });
        }
        if self.holding {
            return Ok(());
        }
        let p = &mut self.peaks;
        p.joint_speed_rad_s = c.qd_rad_s.iter().fold(p.joint_speed_rad_s, |m, v| m.max(v.abs()));
        p.ee_speed_m_s = p.ee_speed_m_s.max(c.ee_speed_m_s);
        p.force_n = p.force_n.max(c.force_n);
        p.deviation_rad = c.q_cmd_rad.iter().zip(c.q_rad).fold(p.deviation_rad, |m, (a, b)| m.max((a - b).abs()));
        if self.shared.stop_flag.load(Ordering::Relaxed) {
            let reason = self.shared.stop_reason.lock().expect("stop lock").clone().map(|r| r.0);
            return Err(reason.unwrap_or_else(|| "stop requested".into()));
        }
        let s = crate::envelope::Sample {
            q_rad: c.q_rad,
            qd_rad_s: Some(c.qd_rad_s),
            ee_m: c.ee_m,
            ee_speed_m_s: Some(c.ee_speed_m_s),
            force_n: Some(c.force_n),
            q_cmd_rad: Some(c.q_cmd_rad),
        };
        if let Some(v) = self.env.check_cycle(&s, c.t_s, self.phase) {
            let reason = format!(
                "envelope: {} exceeded by {:.4} {} ({:.4} > {:.4}) at {} ee {:?}",
                v.limit, v.excess, v.unit, v.value, v.bound, v.at, v.ee_m
            );
            tracing::warn!(%reason, "envelope violation");
            if let Some(log) = self.log.as_deref_mut() {
                let _ = log.write(Topic::Envelope, t_ns, &json!({"kind": "cycle", "violation": &v}));
            }
            self.shared.update(|s| s.last_violation = Some(v));
            return Err(reason);
        }
        Ok(())
    }
}

fn event(log: &mut Option<EpisodeLog>, what: &str, detail: serde_json::Value) {
    if let Some(l) = log.as_mut() {
        let r = l.write(Topic::Events, now_ns(), &json!({"event": what, "detail": detail})).and_then(|_| l.flush());
        if let Err(e) = r {
            tracing::error!(error = %e, "episode log");
        }
    }
}

/// Opens the episode's log and writes what is known before the motion: the camera image and pose, the
/// contact and grasp, the envelope box and the planned path, the command.
fn open_log(
    backend: &mut dyn Backend,
    env: &Envelope,
    plan: &Plan,
    request_id: &str,
    dir: &std::path::Path,
) -> Result<EpisodeLog, BackendError> {
    let fail = |e: &dyn std::fmt::Display| BackendError::Failed(format!("episode log: {e}"));
    std::fs::create_dir_all(dir).map_err(|e| fail(&e))?;
    let path = dir.join(format!("episode-{}-{}.mcap", now_ns() / 1_000_000, plan.id));
    let meta = [
        ("plan_id", plan.id.clone()),
        ("request_id", request_id.to_string()),
        ("task", plan.task.clone()),
        ("backend", backend.kind().to_string()),
        ("robot", backend.robot().to_string()),
        ("envelope", toml::to_string(env).unwrap_or_default()),
    ];
    let mut log = EpisodeLog::create(&path, meta.into_iter().map(|(k, v)| (k.to_string(), v)).collect(), 1.0)
        .map_err(|e| fail(&e))?;
    let t = now_ns();
    let r = (|| {
        if let Ok(cam) = backend.camera() {
            log.image(t, "camera", "png", &cam.png)?;
            let (p, q) = foxglove::transform_parts(&cam.world_from_camera);
            log.transform(t, "world", "camera", p, q)?;
        }
        log.pose(Topic::Contact, t, "world", plan.contact_world_m, foxglove::arrow_rotation(plan.direction_world))?;
        log.pose(Topic::Grasp, t, "world", plan.grasp.pinch_m, plan.grasp.rotation_xyzw)?;
        let mut path: Vec<[f64; 3]> = plan.waypoints.iter().map(|w| w.ee_m).collect();
        path.extend(plan.predicted_motion_m.iter().skip(1));
        let arrow = Some((plan.contact_world_m, foxglove::arrow_rotation(plan.direction_world), 0.15));
        log.write(
            Topic::Scene,
            t,
            &foxglove::scene_update(t, "world", env.workspace.min_m, env.workspace.max_m, &path, arrow),
        )?;
        log.write(Topic::Envelope, t, &json!({"kind": "dry_run", "plan_id": plan.id, "dry_run": plan.dry_run}))?;
        log.write(Topic::Commands, t, &json!({"command": "execute", "plan_id": plan.id, "request_id": request_id}))?;
        log.flush()
    })();
    r.map_err(|e| fail(&e))?;
    Ok(log)
}

fn refuse_unless_idle(shared: &Shared) -> Result<(), BackendError> {
    let s = shared.state.lock().expect("state lock");
    if s.mode != Mode::Idle {
        return Err(BackendError::Unplannable(format!("the robot is {}: not idle", s.mode_text)));
    }
    Ok(())
}

fn set_mode(shared: &Shared, mode: Mode, text: String) {
    tracing::info!(mode = %text, "mode");
    shared.update(|s| {
        s.mode = mode;
        s.mode_text = text;
    });
}

/// Reads the arm while no command runs, so the state is current; a lost link becomes the mode.
fn refresh(backend: &mut dyn Backend, shared: &Shared) {
    match backend.measure() {
        Ok(m) => shared.update(|s| {
            s.q_rad = m.q_rad;
            s.qd_rad_s = m.qd_rad_s;
            s.ee_m = m.ee_m;
        }),
        Err(BackendError::LinkLost(m)) => {
            let lost = shared.state.lock().expect("state lock").mode == Mode::LinkLost;
            if !lost {
                tracing::error!(error = %m, "link to the arm lost");
                set_mode(shared, Mode::LinkLost, format!("link_lost: {m}"));
            }
        }
        Err(e) => tracing::warn!(error = %e, "reading the arm"),
    }
}

/// Runs the robot thread until every sender is gone.
pub fn run(mut backend: Box<dyn Backend>, shared: Arc<Shared>, rx: mpsc::Receiver<Command>, o: RobotOptions) {
    let names = backend.joint_names();
    let env = shared.envelope.clone();
    loop {
        if shared.closing.load(Ordering::SeqCst) {
            break;
        }
        let cmd = match rx.recv_timeout(o.idle_refresh) {
            Ok(cmd) => cmd,
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
            Err(mpsc::RecvTimeoutError::Timeout) => {
                refresh(backend.as_mut(), &shared);
                continue;
            }
        };
        shared.backend_calls.fetch_add(1, Ordering::Relaxed);
        match cmd {
            Command::Camera { reply } => {
                let _ = reply.send(backend.camera());
            }
            Command::Gripper { cmd, reply } => {
                let r = refuse_unless_idle(&shared).and_then(|_| backend.gripper(&cmd));
                tracing::info!(command = ?cmd, result = ?r, "gripper");
                let _ = reply.send(r);
            }
            Command::Plan { id, request_id, req, reply } => {
                let r = refuse_unless_idle(&shared).and_then(|_| {
                    set_mode(&shared, Mode::Planning, "planning".into());
                    let r = backend.plan(&id, &request_id, &req);
                    set_mode(&shared, Mode::Idle, "idle".into());
                    r
                });
                let _ = reply.send(r);
            }
            Command::Recover { request_id, reply } => {
                let r = backend.recover();
                if r.is_ok() {
                    shared.take_stop();
                    tracing::info!(%request_id, "recovered");
                    set_mode(&shared, Mode::Idle, "idle".into());
                    refresh(backend.as_mut(), &shared);
                }
                let _ = reply.send(r);
            }
            Command::Execute { plan, request_id, reply } => {
                if let Err(e) = refuse_unless_idle(&shared) {
                    let _ = reply.send(Err(e));
                    continue;
                }
                // A stop pressed before this execute belongs to an earlier motion.
                shared.take_stop();
                let mut log = match open_log(backend.as_mut(), &env, &plan, &request_id, &o.log_dir) {
                    Ok(l) => Some(l),
                    Err(e) => {
                        let _ = reply.send(Err(e));
                        continue;
                    }
                };
                let mcap = log.as_ref().map(|l| l.path().display().to_string()).unwrap_or_default();
                shared.update(|s| {
                    s.mode = Mode::Executing;
                    s.mode_text = format!("executing {}", plan.id);
                    s.last_violation = None;
                    s.episode = Some(EpisodeView {
                        plan_id: plan.id.clone(),
                        request_id: request_id.clone(),
                        mcap: mcap.clone(),
                        outcome: None,
                    });
                });
                tracing::info!(%request_id, plan = %plan.id, %mcap, "execution started");
                let _ = reply.send(Ok(PathBuf::from(&mcap)));
                event(&mut log, "executing", json!({"plan_id": plan.id, "request_id": request_id}));
                let mut watch = Watch {
                    shared: &shared,
                    env: &env,
                    log: log.as_mut(),
                    names: names.clone(),
                    next_log_t: 0.0,
                    next_publish_t: 0.0,
                    log_period: 1.0 / o.log_hz,
                    holding: false,
                    phase: "execute",
                    peaks: Peaks::default(),
                };
                let r = backend.execute(&plan, &mut watch);
                let (mode, text, outcome) = match r {
                    Ok(ExecEnd { success, reason, object_motion, unit, motion_s }) => {
                        let out = json!({"success": success, "reason": reason, "object_motion": object_motion,
                                         "unit": unit, "motion_s": motion_s});
                        (Mode::Idle, "idle".to_string(), out)
                    }
                    Err(BackendError::Stopped(reason)) => {
                        watch.holding = true;
                        if let Err(e) = backend.hold(o.hold_s, &mut watch) {
                            tracing::error!(error = %e, "hold after stop");
                        }
                        let estop = shared.take_stop().is_some_and(|(_, e)| e);
                        let mode = if estop { Mode::Estopped } else { Mode::Stopped };
                        let text = format!("{}: {reason}", if estop { "estopped" } else { "stopped" });
                        (mode, text, json!({"success": false, "reason": "stopped", "stopped": reason}))
                    }
                    Err(BackendError::Reflex(names)) => {
                        let text = format!("reflex: {}", names.join(", "));
                        tracing::warn!(mode = %text, "the arm's reflex ended the motion");
                        (Mode::Reflex, text, json!({"success": false, "reason": "reflex", "reflex": names}))
                    }
                    Err(BackendError::LinkLost(m)) => {
                        tracing::error!(error = %m, "link to the arm lost");
                        (Mode::LinkLost, format!("link_lost: {m}"), json!({"success": false, "reason": "link_lost"}))
                    }
                    Err(e) => {
                        tracing::error!(error = %e, "execution failed");
                        (Mode::Stopped, format!("stopped: {e}"), json!({"success": false, "reason": e.to_string()}))
                    }
                };
                let mut outcome = outcome;
                outcome["peaks"] = json!(watch.peaks);
                drop(watch);
                event(&mut log, "finished", json!({"mode": text, "outcome": outcome}));
                let m = backend.measure().ok();
                shared.update(|s| {
                    s.mode = mode;
                    s.mode_text = text.clone();
                    if let Some(m) = m {
                        s.q_rad = m.q_rad;
                        s.qd_rad_s = m.qd_rad_s;
                        s.ee_m = m.ee_m;
                    }
                    if let Some(ep) = s.episode.as_mut() {
                        ep.outcome = Some(outcome.clone());
                    }
                });
                if let Some(l) = log.take() {
                    match l.finish() {
                        Ok(stats) => tracing::info!(?stats, %mcap, "episode log written"),
                        Err(e) => tracing::error!(error = %e, "episode log"),
                    }
                }
                tracing::info!(%request_id, plan = %plan.id, mode = %text, %outcome, "execution ended");
            }
        }
    }
}
