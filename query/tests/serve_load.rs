//! `raap-query serve` under load and under attack, on a real engine over its Unix socket (no network):
//! 8 clients for `RAAP_LOAD_SECONDS` (default 60) with no failed request, every client served, p50/p99 and the
//! server's RSS reported, the RSS flat; malformed, non-UTF-8, oversized and half-sent requests each get an
//! error reply and the server keeps answering; a client that holds its connection open blocks nobody.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use raap_geometry::stats::quantile;
use serde_json::{Value, json};

struct Server {
    child: Child,
    socket: PathBuf,
}

impl Server {
    fn start(memory: &str, root: &Path) -> Server {
        let socket = root.join("load.sock");
        let child = Command::new(env!("CARGO_BIN_EXE_raap-query"))
            .args(["serve", "--memory", memory, "--socket", socket.to_str().unwrap()])
            .args(["--read-timeout-s", "2", "--max-request-bytes", "65536"])
            .spawn()
            .unwrap();
        let t = Instant::now();
        while UnixStream::connect(&socket).is_err() {
            assert!(t.elapsed() < Duration::from_secs(180), "serve did not start");
            std::thread::sleep(Duration::from_millis(100));
        }
        Server { child, socket }
    }

    fn rss_kib(&self) -> u64 {
        let status = std::fs::read_to_string(format!("/proc/{}/status", self.child.id())).unwrap();
        let line = status.lines().find(|l| l.starts_with("VmRSS:")).unwrap();
        line.split_whitespace().nth(1).unwrap().parse().unwrap()
    }

    fn alive(&mut self) -> bool {
        self.child.try_wait().unwrap().is_none()
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One JSON line out, one back.
fn ask(stream: &mut BufReader<UnixStream>, request: &[u8]) -> Value {
    stream.get_mut().write_all(request).unwrap();
    let mut line = String::new();
    stream.read_line(&mut line).unwrap();
    serde_json::from_str(&line).unwrap_or_else(|e| panic!("reply {line:?}: {e}"))
}

fn connect(s: &Server) -> BufReader<UnixStream> {
    let stream = UnixStream::connect(&s.socket).unwrap();
    stream.set_read_timeout(Some(Duration::from_secs(300))).unwrap();
    BufReader::new(stream)
}

fn good_request(f: &common::Fixture, task: &str) -> Vec<u8> {
    let mut r = json!({"image": f.query, "task": task, "k": 2, "box": "20,20,220,170"}).to_string().into_bytes();
    r.push(b'\n');
    r
}

#[test]
fn eight_clients_for_a_minute_no_failure_and_flat_memory() {
    let f = common::fixture();
    let mut server = Server::start(&f.memory, &f.root);
    let seconds: f64 = std::env::var("RAAP_LOAD_SECONDS").ok().and_then(|v| v.parse().ok()).unwrap_or(60.0);
    // Warm-up: the first queries grow the runtime's arenas; the flat-memory check starts after them.
    let mut warm = connect(&server);
    for _ in 0..3 {
        assert_eq!(ask(&mut warm, &good_request(&f, "pick up the mug"))["ok"], true);
    }
    let deadline = Instant::now() + Duration::from_secs_f64(seconds);
    let tasks = ["pick up the mug", "open the drawer", "pick up the cup", "open a drawer"];
    let results: Vec<(usize, Vec<f64>, Vec<String>)> = std::thread::scope(|scope| {
        let clients: Vec<_> = (0..8)
            .map(|c| {
                let (server, f) = (&server, &f);
                scope.spawn(move || {
                    let mut conn = connect(server);
                    let (mut lat, mut failures) = (vec![], vec![]);
                    let mut n = 0;
                    while Instant::now() < deadline {
                        let t = Instant::now();
                        let reply = ask(&mut conn, &good_request(f, tasks[(c + n) % tasks.len()]));
                        lat.push(t.elapsed().as_secs_f64() * 1e3);
                        if reply["ok"] != true {
                            failures.push(reply.to_string());
                        }
                        n += 1;
                    }
                    (c, lat, failures)
                })
            })
            .collect();
        // The server's RSS once a second while the clients run.
        let mut rss = vec![];
        while Instant::now() < deadline {
            rss.push(server.rss_kib());
            std::thread::sleep(Duration::from_secs(1));
        }
        let mut out: Vec<_> = clients.into_iter().map(|h| h.join().unwrap()).collect();
        out.push((usize::MAX, rss.iter().map(|&r| r as f64).collect(), vec![]));
        out
    });
    let (rss, clients) = results.split_last().unwrap();
    let rss = &rss.1;
    let mut all: Vec<f64> = clients.iter().flat_map(|(_, l, _)| l.clone()).collect();
    all.sort_by(f64::total_cmp);
    let failures: Vec<&String> = clients.iter().flat_map(|(_, _, f)| f).collect();
    let third = rss.len() / 3;
    let median = |v: &[f64]| quantile(v, 0.5);
    let (rss_mid, rss_end) = (median(&rss[third..2 * third]), median(&rss[2 * third..]));
    eprintln!(
        "serve load: {} requests from 8 clients in {seconds} s, p50 {:.0} ms, p99 {:.0} ms, max {:.0} ms; \
         RSS {:.0} MiB mid-run, {:.0} MiB at the end; per client {:?}",
        all.len(),
        quantile(&all, 0.5),
        quantile(&all, 0.99),
        all.last().unwrap(),
        rss_mid / 1024.0,
        rss_end / 1024.0,
        clients.iter().map(|(_, l, _)| l.len()).collect::<Vec<_>>()
    );
    assert!(failures.is_empty(), "failed requests: {failures:?}");
    for (c, lat, _) in clients {
        assert!(!lat.is_empty(), "client {c} was never served");
    }
    // Flat: the last third's median RSS within 10 % (+16 MiB) of the middle third's.
    assert!(rss_end <= rss_mid * 1.10 + 16.0 * 1024.0, "RSS grew from {rss_mid} KiB to {rss_end} KiB");
    assert!(server.alive());
}

#[test]
fn bad_requests_get_errors_and_the_server_lives() {
    let f = common::fixture();
    let mut server = Server::start(&f.memory, &f.root);

    // A client that connects and says nothing does not block the others.
    let _idle = connect(&server);
    let mut c = connect(&server);
    assert_eq!(ask(&mut c, &good_request(&f, "pick up the mug"))["ok"], true);

    let expect_error = |c: &mut BufReader<UnixStream>, req: &[u8], needle: &str| {
        let r = ask(c, req);
        assert_eq!(r["ok"], false, "{r}");
        let e = r["error"].as_str().unwrap();
        assert!(e.contains(needle), "{needle:?} not in {e:?}");
    };
    expect_error(&mut c, b"{not json\n", "key must be a string");
    expect_error(&mut c, b"{\"image\": 3}\n", "invalid type");
    expect_error(&mut c, b"\xff\xfe\n", "not UTF-8");
    let missing = json!({"image": "/nonexistent/q.png", "task": "open the drawer"}).to_string() + "\n";
    expect_error(&mut c, missing.as_bytes(), "/nonexistent/q.png");
    let big_k = json!({"image": f.query, "task": "open the drawer", "k": 99}).to_string() + "\n";
    expect_error(&mut c, big_k.as_bytes(), "-k 99");
    // The same connection still answers after each refusal.
    assert_eq!(ask(&mut c, &good_request(&f, "open the drawer"))["ok"], true);

    // Over the size limit: refused, and that connection is closed (its stream cannot be framed any more).
    let mut big = connect(&server);
    let mut huge = vec![b'x'; 200_000];
    huge.push(b'\n');
    expect_error(&mut big, &huge, "over 65536 bytes");
    let mut rest = String::new();
    assert_eq!(big.read_to_string(&mut rest).unwrap_or(0), 0, "the connection is closed after an oversized line");

    // Half a request and then silence: refused after the read timeout (2 s here).
    let mut half = connect(&server);
    half.get_mut().write_all(b"{\"image\": \"/tmp/q.png\", \"ta").unwrap();
    let t = Instant::now();
    let mut line = String::new();
    half.read_line(&mut line).unwrap();
    let r: Value = serde_json::from_str(&line).unwrap();
    assert!(r["error"].as_str().unwrap().contains("request incomplete"), "{r}");
    assert!(t.elapsed() < Duration::from_secs(10));

    // Many clients at once, each hanging up mid-request.
    for _ in 0..50 {
        let mut s = UnixStream::connect(&server.socket).unwrap();
        s.write_all(b"{\"image\":").unwrap();
    }
    let mut after = connect(&server);
    assert_eq!(ask(&mut after, &good_request(&f, "pick up the mug"))["ok"], true);
    assert!(server.alive());
}
