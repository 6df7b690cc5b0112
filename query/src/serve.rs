//! The long-lived mode: one [`Engine`] behind a Unix socket. Each request is one JSON line ([`QueryFiles`]),
//! each reply one JSON line: `{"ok": true, "answer": {...}}` or `{"ok": false, "error": "..."}`.
//!
//! Every client gets its own thread, so one that holds its connection open never blocks the others; queries
//! run one at a time on the shared engine (the models already use every core). A client is refused, with a
//! reply that says why, when its line is over [`Limits::max_request_bytes`], when it sends half a line and
//! then nothing for [`Limits::read_timeout`], or when [`Limits::max_clients`] are already connected. A panic inside one query is
//! that query's error; the server lives on.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use serde_json::json;

use crate::{Engine, QueryFiles, picture};

/// What one client may do before it is refused.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// A request line longer than this is refused (paths and a task: a real one is under 4 KiB).
    pub max_request_bytes: usize,
    /// A client silent this long mid-line, or idle this long between requests, is disconnected.
    pub read_timeout: Duration,
    /// Clients connected at once; one more is told the server is busy.
    pub max_clients: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Limits { max_request_bytes: 1 << 20, read_timeout: Duration::from_secs(30), max_clients: 64 }
    }
}

fn answer_line(engine: &Engine, line: &str, one_at_a_time: &Mutex<()>) -> serde_json::Value {
    let run = || -> anyhow::Result<serde_json::Value> {
        let req: QueryFiles = serde_json::from_str(line)?;
        let q = req.load(engine.max_k())?;
        let _turn = one_at_a_time.lock().unwrap_or_else(|e| e.into_inner());
        let (answer, _) = engine.query(&q)?;
        if let Some(path) = &req.viz {
            picture(engine, &q.image, &answer)?.save(path)?;
        }
        Ok(serde_json::to_value(&answer)?)
    };
    match catch_unwind(AssertUnwindSafe(run)) {
        Ok(Ok(a)) => json!({"ok": true, "answer": a}),
        Ok(Err(e)) => json!({"ok": false, "error": format!("{e:#}")}),
        Err(_) => json!({"ok": false, "error": "internal error while answering (logged); the server is still up"}),
    }
}

/// One request line: `Ok(None)` at a clean end of the stream, `Err(reply)` for a line the server refuses.
fn read_request(reader: &mut BufReader<UnixStream>, buf: &mut Vec<u8>, limits: &Limits) -> Result<Option<()>, String> {
    buf.clear();
    let limit = limits.max_request_bytes as u64 + 1;
    match reader.by_ref().take(limit).read_until(b'\n', buf) {
        Ok(0) => Ok(None),
        Ok(_) if buf.last() == Some(&b'\n') => Ok(Some(())),
        Ok(n) if n as u64 >= limit => Err(format!("request over {} bytes without a newline", limits.max_request_bytes)),
        // The client closed mid-line: nobody is left to answer.
        Ok(_) => Ok(None),
        Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => {
            if buf.is_empty() {
                Ok(None)
            } else {
                Err(format!("request incomplete: no newline within {} s", limits.read_timeout.as_secs_f64()))
            }
        }
        Err(e) => Err(format!("cannot read the request: {e}")),
    }
}

fn handle(engine: &Engine, stream: UnixStream, one_at_a_time: &Mutex<()>, limits: &Limits) -> std::io::Result<()> {
    stream.set_read_timeout(Some(limits.read_timeout))?;
    let mut out = stream.try_clone()?;
    let mut reader = BufReader::new(stream);
    let mut buf = Vec::new();
    loop {
        match read_request(&mut reader, &mut buf, limits) {
            Ok(None) => return Ok(()),
            Ok(Some(())) => {
                let reply = match std::str::from_utf8(&buf) {
                    Ok(line) if line.trim().is_empty() => continue,
                    Ok(line) => answer_line(engine, line, one_at_a_time),
                    Err(e) => json!({"ok": false, "error": format!("request is not UTF-8: {e}")}),
                };
                writeln!(out, "{reply}")?;
            }
            Err(why) => {
                tracing::warn!("client refused: {why}");
                // The rest of the stream cannot be framed: answer and hang up.
                writeln!(out, "{}", json!({"ok": false, "error": why}))?;
                return Ok(());
            }
        }
    }
}

/// Serves queries on `socket` until the process is stopped (or `max_connections` clients were accepted, and
/// they are done).
pub fn serve(engine: &Engine, socket: &Path, max_connections: Option<usize>, limits: &Limits) -> std::io::Result<()> {
    if socket.exists() {
        // A stale socket from a previous run would make bind fail.
        std::fs::remove_file(socket)?;
    }
    let listener = UnixListener::bind(socket)?;
    tracing::info!(socket = %socket.display(), "raap-query serving");
    let one_at_a_time = Mutex::new(());
    let connected = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for (n, stream) in listener.incoming().enumerate() {
            match stream {
                Ok(mut s) => {
                    if connected.fetch_add(1, Ordering::SeqCst) >= limits.max_clients {
                        connected.fetch_sub(1, Ordering::SeqCst);
                        let busy =
                            json!({"ok": false, "error": format!("busy: {} clients connected", limits.max_clients)});
                        let _ = writeln!(s, "{busy}");
                    } else {
                        let (one, conn) = (&one_at_a_time, &connected);
                        scope.spawn(move || {
                            if let Err(e) = handle(engine, s, one, limits) {
                                tracing::warn!("client: {e}");
                            }
                            conn.fetch_sub(1, Ordering::SeqCst);
                        });
                    }
                }
                Err(e) => tracing::warn!("accept: {e}"),
            }
            if max_connections.is_some_and(|m| n + 1 >= m) {
                break;
            }
        }
    });
    Ok(())
}

/// Sends one request to a serving engine and returns its reply.
pub fn ask(socket: &Path, request: &QueryFiles) -> std::io::Result<serde_json::Value> {
    let mut stream = UnixStream::connect(socket)?;
    writeln!(stream, "{}", serde_json::to_string(request)?)?;
    let mut line = String::new();
    BufReader::new(stream).read_line(&mut line)?;
    serde_json::from_str(&line).map_err(std::io::Error::other)
}
