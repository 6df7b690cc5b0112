//! Authentication and scopes over a real socket: no token and unknown tokens get 401, a read token on a command
//! gets 403, and none of them reaches the robot (its command count and mode are unchanged). The CLI's
//! `token add` stores only hashes; a non-loopback bind is refused without `--insecure-bind`.

mod common;

use common::*;
use raap_executord::client::Client;
use serde_json::json;

const COMMANDS: [(&str, &str); 9] = [
    ("POST", "/v1/lease"),
    ("POST", "/v1/lease/heartbeat"),
    ("DELETE", "/v1/lease"),
    ("POST", "/v1/plans"),
    ("POST", "/v1/plans/plan-0001-00000000/dry-run"),
    ("POST", "/v1/plans/plan-0001-00000000/execute"),
    ("POST", "/v1/stop"),
    ("POST", "/v1/estop"),
    ("POST", "/v1/recover"),
];

#[test]
fn refused_requests_never_reach_the_robot() {
    let d = Daemon::start(None, 2.0, 2.0);
    let before = d.state();
    let calls = before["backend_calls"].as_u64().unwrap();
    let body = drawer_request();
    for (who, token, want) in
        [("no token", None, 401), ("unknown token", Some("raap_0123"), 401), ("read token", Some(d.read.as_str()), 403)]
    {
        let c = Client::new(d.running.addr, token);
        for (method, path) in COMMANDS {
            let r = c.request(method, path, Some(&body)).unwrap();
            assert_eq!(r.status, want, "{who} {method} {path}: {}", r.body);
            let rid = r.header("x-request-id").expect("request id header");
            assert_eq!(r.body["request_id"], json!(rid), "{who} {method} {path}");
            assert!(r.body["error"].is_string());
        }
        if token.is_none() || want == 401 {
            for path in ["/v1/state", "/v1/camera", "/v1/state/stream", "/v1/envelope"] {
                assert_eq!(c.get(path).unwrap().status, 401, "{who} GET {path}");
            }
        }
    }
    let after = d.state();
    assert_eq!(after["backend_calls"].as_u64().unwrap(), calls, "a refused request reached the robot");
    assert_eq!(after["mode"], "idle", "the refused estop did nothing");
    assert!(after["lease"].is_null(), "no lease was taken");
    // The read token reads; the command token commands.
    assert_eq!(d.client(Some(&d.read)).get("/v1/envelope").unwrap().body["envelope"]["robot"], "ur5e");
    let mut c = d.client(Some(&d.command));
    assert_eq!(c.acquire_lease("auth-test").unwrap().status, 200);
    assert_eq!(d.state()["lease"]["holder"], "auth-test");
}

#[test]
fn token_add_stores_hashes_and_prints_the_token_once() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("tokens.json");
    let add = |scope: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_raap-executord"))
            .args(["token", "add", "--tokens", file.to_str().unwrap(), "--scope", scope, "--label", "ci"])
            .output()
            .unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8(out.stdout).unwrap().trim().to_string()
    };
    let read = add("read");
    let command = add("command");
    assert!(read.starts_with("raap_") && read.len() == 5 + 64 && read != command);
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(!text.contains(&read[5..]) && !text.contains(&command[5..]), "the file holds hashes only");
    let f = raap_executord::auth::TokenFile::load(&file).unwrap();
    assert_eq!(f.tokens.len(), 2);
    assert_eq!(f.verify(&command).unwrap().scope, raap_executord::auth::Scope::Command);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(std::fs::metadata(&file).unwrap().permissions().mode() & 0o777, 0o600);
    }
    // Serving without any token, or on another interface without --insecure-bind, is a usage error.
    let empty = dir.path().join("none.json");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_raap-executord"))
        .args(["--tokens", empty.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_non_loopback_bind_needs_insecure_bind() {
    let rt = tokio::runtime::Runtime::new().unwrap();
    let opts = raap_executord::ServeOptions {
        // A non-loopback address that is no interface here (RFC 5737 TEST-NET-1): refused before any bind,
        // and even a broken check could not listen beyond 127.0.0.1 with it.
        bind: "192.0.2.1:0".parse().unwrap(),
        insecure_bind: false,
        tls: None,
        tokens: Default::default(),
        envelope: None,
        lease_period: std::time::Duration::from_secs(2),
        robot: raap_executord::robot::RobotOptions {
            log_dir: std::env::temp_dir(),
            log_hz: 50.0,
            hold_s: 0.3,
            idle_refresh: std::time::Duration::from_millis(200),
        },
        perception: None,
    };
    let started = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let s2 = started.clone();
    let r = rt.block_on(raap_executord::serve(
        opts,
        Box::new(move || {
            s2.store(true, std::sync::atomic::Ordering::SeqCst);
            Err("not reached".into())
        }),
    ));
    let e = r.err().expect("refused");
    assert!(e.to_string().contains("--insecure-bind"), "{e}");
    assert!(!started.load(std::sync::atomic::Ordering::SeqCst), "no backend was started");
}
