//! HTTPS: the daemon with a certificate (made by the openssl CLI) answers curl over TLS with its CA; plain HTTP
//! and clients that do not trust the certificate get no answer and the daemon lives on; with TLS a
//! non-loopback bind is allowed; a bad key file is refused naming it.

mod common;

use common::*;
use raap_executord::tls::TlsFiles;
use std::path::Path;
use std::process::Command;

/// A self-signed certificate for 127.0.0.1 and localhost (P-256), valid one day.
fn certificate(dir: &Path) -> TlsFiles {
    let (cert, key) = (dir.join("cert.pem"), dir.join("key.pem"));
    let o = Command::new("openssl")
        .args(["req", "-x509", "-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1", "-nodes", "-days", "1"])
        .args(["-subj", "/CN=raap-executord", "-addext", "subjectAltName=IP:127.0.0.1,DNS:localhost"])
        .arg("-keyout")
        .arg(&key)
        .arg("-out")
        .arg(&cert)
        .output()
        .expect("openssl (Debian's openssl package; set-up installs it)");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    TlsFiles { cert, key }
}

fn curl(args: &[&str]) -> (i32, String) {
    let o = Command::new("curl").args(["-s", "--max-time", "20"]).args(args).output().expect("curl");
    (o.status.code().unwrap_or(-1), String::from_utf8_lossy(&o.stdout).into_owned())
}

#[test]
fn https_with_the_certificate_works_and_plain_or_untrusted_clients_get_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let tls = certificate(dir.path());
    let cert = tls.cert.to_str().unwrap().to_string();
    let d = Daemon::start_full(None, 2.0, 2.0, None, TASK, SEED, Some(tls));
    let port = d.running.addr.port();
    let auth = format!("Authorization: Bearer {}", d.read);
    let url = format!("https://127.0.0.1:{port}/v1/state");
    let (code, body) = curl(&["--cacert", &cert, "-H", &auth, &url]);
    assert_eq!(code, 0, "{body}");
    let v: serde_json::Value = serde_json::from_str(&body).unwrap();
    assert_eq!(v["mode"], "idle", "{v:#}");
    // Plain HTTP on the TLS port: no HTTP answer.
    let (code, body) = curl(&["-H", &auth, &format!("http://127.0.0.1:{port}/v1/state")]);
    assert_ne!(code, 0, "plain HTTP was answered: {body}");
    // A client without the CA refuses the certificate (curl: 60, peer certificate cannot be authenticated).
    let (code, _) = curl(&["-H", &auth, &url]);
    assert_eq!(code, 60);
    // Tokens are still checked over TLS, and the daemon still serves.
    let (code, body) = curl(&["--cacert", &cert, "-o", "/dev/null", "-w", "%{http_code}", &url]);
    assert_eq!((code, body.as_str()), (0, "401"));
    let (code, _) = curl(&["--cacert", &cert, "-H", &auth, &url]);
    assert_eq!(code, 0);
}

#[test]
fn with_tls_a_non_loopback_bind_is_allowed_and_a_bad_key_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap();
    let tls = certificate(dir.path());
    let rt = tokio::runtime::Runtime::new().unwrap();
    let opts = |bind: &str, tls: TlsFiles| raap_executord::ServeOptions {
        // RFC 5737 TEST-NET-1, no interface here: the policy lets it through, the bind itself fails.
        bind: bind.parse().unwrap(),
        insecure_bind: false,
        tls: Some(tls),
        tokens: Default::default(),
        envelope: None,
        lease_period: std::time::Duration::from_secs(2),
        robot: raap_executord::robot::RobotOptions {
            log_dir: dir.path().to_path_buf(),
            log_hz: 50.0,
            hold_s: 0.3,
            idle_refresh: std::time::Duration::from_millis(200),
        },
        perception: None,
    };
    let backend = || -> raap_executord::server::BackendFactory {
        Box::new(|| {
            raap_executord::backend::mujoco::MujocoBackend::new(TASK, SEED, 1.0)
                .map(|b| Box::new(b) as Box<dyn raap_executord::backend::Backend>)
                .map_err(|e| e.to_string())
        })
    };
    let e =
        rt.block_on(raap_executord::serve(opts("192.0.2.1:0", tls.clone()), backend())).err().expect("no such address");
    assert!(matches!(e, raap_executord::server::ServeError::Bind(..)), "{e}");
    std::fs::write(&tls.key, b"not a key").unwrap();
    let e = rt.block_on(raap_executord::serve(opts("127.0.0.1:0", tls.clone()), backend())).err().expect("bad key");
    assert!(e.to_string().contains("key.pem"), "{e}");
}
