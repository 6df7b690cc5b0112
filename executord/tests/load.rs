//! The daemon under load and under attack, on loopback: 8 clients for `RAAP_LOAD_SECONDS` (default 60) — one
//! planner holding the lease (plans, dry-runs, heartbeats, malformed plan bodies), readers polling state and
//! the envelope, and attackers (no token, forged tokens, a read token on commands, a second command token
//! without the lease, raw garbage, oversized and half-sent requests; a half-sent one is closed by the
//! server within its header read timeout). Every reply has the expected status,
//! none is a 5xx or a dropped connection, p50/p99 and the process's RSS are reported, the RSS stays flat.
//! A lease replayed after it lapsed, or after another client took over, is refused.

mod common;

use common::*;
use raap_executord::client::{Client, Reply};
use raap_geometry::stats::quantile;
use serde_json::{Value, json};
use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

fn rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap();
    let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
    line.split_whitespace().nth(1).unwrap().parse().unwrap()
}

/// The status line of a raw request written as-is (the connection closed by the server after its reply).
fn raw(addr: std::net::SocketAddr, bytes: &[u8]) -> std::io::Result<u16> {
    let mut s = TcpStream::connect(addr)?;
    s.set_read_timeout(Some(Duration::from_secs(30)))?;
    s.write_all(bytes)?;
    let mut buf = [0u8; 64];
    let n = s.read(&mut buf)?;
    let head = String::from_utf8_lossy(&buf[..n]).into_owned();
    head.split_whitespace().nth(1).and_then(|c| c.parse().ok()).ok_or_else(|| std::io::Error::other(head))
}

#[derive(Default)]
struct Tally {
    latencies_ms: Vec<f64>,
    /// `(what, expected, got)` for every reply with another status, and every I/O failure.
    wrong: Vec<String>,
}

impl Tally {
    fn check(&mut self, what: &str, want: u16, t: Instant, got: std::io::Result<u16>) {
        self.latencies_ms.push(t.elapsed().as_secs_f64() * 1e3);
        match got {
            Ok(s) if s == want => {}
            Ok(s) => self.wrong.push(format!("{what}: expected {want}, got {s}")),
            Err(e) => self.wrong.push(format!("{what}: {e}")),
        }
    }

    fn reply(&mut self, what: &str, want: u16, f: impl FnOnce() -> std::io::Result<Reply>) -> Option<Value> {
        let t = Instant::now();
        let r = f();
        let body = r.as_ref().ok().map(|r| r.body.clone());
        self.check(what, want, t, r.map(|r| r.status));
        body
    }
}

#[test]
fn eight_clients_with_attackers_every_reply_as_expected() {
    // A 10 s lease: the planner's heartbeats come between plans, which a loaded machine may slow to seconds.
    let d = Daemon::start(None, 10.0, 4.0);
    let seconds: f64 = std::env::var("RAAP_LOAD_SECONDS").ok().and_then(|v| v.parse().ok()).unwrap_or(60.0);
    let addr = d.running.addr;
    let mut planner = d.client(Some(&d.command));
    assert_eq!(planner.acquire_lease("load-planner").unwrap().status, 200);
    // Warm-up: one plan, so the backend's first-use costs are not in the flat-memory check.
    let warm = plan(&planner);
    assert_eq!(dry_run(&planner, warm["id"].as_str().unwrap()).body["passed"], true);
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let d = &d;

    let (tallies, rss) = std::thread::scope(|scope| {
        let mut handles = vec![];
        // 1 planner: plans, dry-runs, heartbeats, and malformed bodies with the lease.
        handles.push(scope.spawn(move || {
            let mut t = Tally::default();
            let mut n = 0u64;
            while Instant::now() < deadline {
                t.reply("heartbeat", 200, || planner.post("/v1/lease/heartbeat", &json!({})));
                if let Some(b) = t.reply("plan", 200, || planner.post("/v1/plans", &drawer_request())) {
                    let id = b["plan"]["id"].as_str().unwrap_or_default().to_string();
                    t.reply("dry-run", 200, || dry_run(&planner, &id).pipe_ok());
                    t.reply("get plan", 200, || planner.get(&format!("/v1/plans/{id}")));
                }
                let bad = [
                    json!({"source": "affordance_3d"}),
                    json!({"source": "warp_drive"}),
                    json!({"source": "affordance_3d", "contact_world_m": [1, 2], "direction_world": [0, 0, 1]}),
                    json!({"source": "rgbd", "task": "x", "rgb_png_base64": "!!", "depth_png_base64": "",
                           "intrinsics": [1, 1, 1, 1], "world_from_camera": [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]}),
                    json!([1, 2, 3]),
                ];
                let body = &bad[(n % bad.len() as u64) as usize];
                // rgbd without a query engine is 422; every other malformed body is 400.
                let want = if body["source"] == "rgbd" { 422 } else { 400 };
                t.reply("malformed plan", want, || planner.post("/v1/plans", body));
                t.reply("unknown plan", 404, || dry_run(&planner, "plan-9999-deadbeef").pipe_ok());
                n += 1;
            }
            t
        }));
        // 4 readers.
        for _ in 0..4 {
            handles.push(scope.spawn(move || {
                let mut t = Tally::default();
                let c = d.client(Some(&d.read));
                while Instant::now() < deadline {
                    t.reply("state", 200, || c.get("/v1/state"));
                    t.reply("envelope", 200, || c.get("/v1/envelope"));
                    t.reply("health", 200, || c.get("/v1/health"));
                }
                t
            }));
        }
        // 2 auth attackers.
        for k in 0..2u64 {
            handles.push(scope.spawn(move || {
                let mut t = Tally::default();
                let mut n = k;
                while Instant::now() < deadline {
                    let forged = format!("raap_{:064x}", n.wrapping_mul(0x9E37_79B9_7F4A_7C15));
                    let none = Client::new(addr, None);
                    let fake = Client::new(addr, Some(&forged));
                    let read = d.client(Some(&d.read));
                    let mut other = d.client(Some(&d.command2));
                    t.reply("no token state", 401, || none.get("/v1/state"));
                    t.reply("no token plan", 401, || none.post("/v1/plans", &drawer_request()));
                    t.reply("forged token estop", 401, || fake.post("/v1/estop", &json!({})));
                    t.reply("read token plan", 403, || read.post("/v1/plans", &drawer_request()));
                    t.reply("read token lease", 403, || read.post("/v1/lease", &json!({})));
                    t.reply("second client lease", 409, || other.acquire_lease("intruder"));
                    other.lease = Some(format!("lease-{n:04}"));
                    // (stop and estop take any command token, by design: only the holder's commands need it)
                    t.reply("guessed lease", 409, || other.post("/v1/recover", &json!({})));
                    n += 2;
                }
                t
            }));
        }
        // 1 raw-socket attacker: garbage, oversized, half-sent, lying Content-Length.
        handles.push(scope.spawn(move || {
            let mut t = Tally::default();
            let mut held = vec![];
            while Instant::now() < deadline {
                let s = Instant::now();
                t.check("garbage", 400, s, raw(addr, b"GARBAGE\r\n\r\n"));
                let s = Instant::now();
                // Just over axum's 2 MiB body limit, so what the server leaves unread fits the socket buffers.
                let huge = vec![b'x'; (2 << 20) + 4096];
                let mut req = format!(
                    "POST /v1/plans HTTP/1.1\r\nHost: x\r\nConnection: close\r\nAuthorization: Bearer {}\r\n\
                     Content-Type: application/json\r\nContent-Length: {}\r\n\r\n",
                    d.command,
                    huge.len()
                )
                .into_bytes();
                req.extend_from_slice(&huge);
                // Refused before the body is read (the lease is checked first) or as too large: never a 5xx.
                let got = raw(addr, &req).map(|s| if s == 409 || s == 413 { 413 } else { s });
                t.check("oversized body", 413, s, got);
                // Half a request, then silence: it must not hold its connection (or anyone else up).
                if held.len() < 16 {
                    let mut h = TcpStream::connect(addr).unwrap();
                    h.write_all(b"POST /v1/plans HTTP/1.1\r\nHost: x\r\nContent-Le").unwrap();
                    held.push((Instant::now(), h));
                }
                std::thread::sleep(Duration::from_millis(200));
            }
            // The server closes each within its header read timeout (slack for a loaded machine).
            let limit = raap_executord::http::HEADER_READ_TIMEOUT + Duration::from_secs(5);
            for (opened, mut h) in held {
                let wait = limit.saturating_sub(opened.elapsed()).max(Duration::from_millis(100));
                h.set_read_timeout(Some(wait)).unwrap();
                let mut buf = [0u8; 64];
                let closed = match h.read(&mut buf) {
                    Ok(0) => true,
                    Ok(n) => String::from_utf8_lossy(&buf[..n]).starts_with("HTTP/1.1 408"),
                    Err(e) => e.kind() == std::io::ErrorKind::ConnectionReset,
                };
                if !closed {
                    t.wrong.push(format!(
                        "a half-sent request was still open {:.1} s later",
                        opened.elapsed().as_secs_f64()
                    ));
                }
            }
            t
        }));
        let mut rss = vec![];
        while Instant::now() < deadline {
            rss.push(rss_kib() as f64);
            std::thread::sleep(Duration::from_secs(1));
        }
        (handles.into_iter().map(|h| h.join().unwrap()).collect::<Vec<Tally>>(), rss)
    });
    let mut all: Vec<f64> = tallies.iter().flat_map(|t| t.latencies_ms.clone()).collect();
    all.sort_by(f64::total_cmp);
    let wrong: Vec<&String> = tallies.iter().flat_map(|t| &t.wrong).collect();
    let third = rss.len() / 3;
    let median = |v: &[f64]| quantile(v, 0.5);
    let (mid, end) = (median(&rss[third..2 * third]), median(&rss[2 * third..]));
    eprintln!(
        "daemon load: {} requests from 8 clients in {seconds} s, p50 {:.1} ms, p99 {:.1} ms, max {:.0} ms; \
         RSS {:.0} MiB mid-run, {:.0} MiB at the end; {} unexpected",
        all.len(),
        quantile(&all, 0.5),
        quantile(&all, 0.99),
        all.last().unwrap(),
        mid / 1024.0,
        end / 1024.0,
        wrong.len()
    );
    assert!(wrong.is_empty(), "unexpected replies: {:?}", &wrong[..wrong.len().min(20)]);
    assert!(end <= mid * 1.10 + 16.0 * 1024.0, "RSS grew from {mid} KiB to {end} KiB");
    assert_eq!(d.client(Some(&d.read)).get("/v1/health").unwrap().status, 200);
}

/// `dry_run` returns a `Reply`; the tally wants an `io::Result`.
trait PipeOk {
    fn pipe_ok(self) -> std::io::Result<Reply>;
}

impl PipeOk for Reply {
    fn pipe_ok(self) -> std::io::Result<Reply> {
        Ok(self)
    }
}

#[test]
fn a_replayed_lease_is_refused_after_it_lapsed_or_moved() {
    let d = Daemon::start(None, 1.0, 2.0);
    let mut a = d.client(Some(&d.command));
    assert_eq!(a.acquire_lease("operator-a").unwrap().status, 200);
    let stale = a.lease.clone().unwrap();
    std::thread::sleep(Duration::from_millis(2500));
    assert!(d.state()["lease"].is_null(), "the lease lapsed: {}", d.state()["lease"]);
    let calls = d.state()["backend_calls"].as_u64().unwrap();
    for (path, body) in
        [("/v1/lease/heartbeat", json!({})), ("/v1/plans", drawer_request()), ("/v1/recover", json!({}))]
    {
        let r = a.post(path, &body).unwrap();
        assert_eq!(r.status, 409, "replayed lapsed lease on {path}: {}", r.body);
        assert!(r.body["error"].as_str().unwrap().contains("no command lease"), "{}", r.body);
    }
    // Another client takes the lease: the old id is refused and the new holder named.
    let mut b = d.client(Some(&d.command2));
    assert_eq!(b.acquire_lease("operator-b").unwrap().status, 200);
    assert_ne!(b.lease.as_deref(), Some(stale.as_str()), "a new lease gets a new id");
    let r = a.post("/v1/plans", &drawer_request()).unwrap();
    assert_eq!(r.status, 409);
    assert!(r.body["error"].as_str().unwrap().contains("operator-b"), "{}", r.body);
    // The holder's own token with the old id is refused too.
    let mut b_old = d.client(Some(&d.command2));
    b_old.lease = Some(stale);
    assert_eq!(b_old.post("/v1/recover", &json!({})).unwrap().status, 409);
    assert_eq!(d.state()["backend_calls"].as_u64().unwrap(), calls, "a refused request reached the robot");
}
