//! The long-lived mode: one [`Engine`] behind a Unix socket. Each request is one JSON line ([`QueryFiles`]),
//! each reply one JSON line: `{"ok": true, "answer": {...}}` or `{"ok": false, "error": "..."}`.

use std::io::{BufRead, BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;

use serde_json::json;

use crate::{Engine, QueryFiles, picture};

fn answer_line(engine: &Engine, line: &str) -> serde_json::Value {
    let run = || -> anyhow::Result<serde_json::Value> {
        let req: QueryFiles = serde_json::from_str(line)?;
        let q = req.load(engine.max_k())?;
        let (answer, _) = engine.query(&q)?;
        if let Some(path) = &req.viz {
            picture(engine, &q.image, &answer)?.save(path)?;
        }
        Ok(serde_json::to_value(&answer)?)
    };
    match run() {
        Ok(a) => json!({"ok": true, "answer": a}),
        Err(e) => json!({"ok": false, "error": format!("{e:#}")}),
    }
}

fn handle(engine: &Engine, stream: UnixStream) -> std::io::Result<()> {
    let mut out = stream.try_clone()?;
    for line in BufReader::new(stream).lines() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let reply = answer_line(engine, &line);
        writeln!(out, "{reply}")?;
    }
    Ok(())
}

/// Serves queries on `socket` until the process is stopped (or `max_connections` clients were served).
pub fn serve(engine: &Engine, socket: &Path, max_connections: Option<usize>) -> std::io::Result<()> {
    if socket.exists() {
        // A stale socket from a previous run would make bind fail.
        std::fs::remove_file(socket)?;
    }
    let listener = UnixListener::bind(socket)?;
    tracing::info!(socket = %socket.display(), "raap-query serving");
    for (n, stream) in listener.incoming().enumerate() {
        if let Err(e) = stream.and_then(|s| handle(engine, s)) {
            tracing::warn!("client: {e}");
        }
        if max_connections.is_some_and(|m| n + 1 >= m) {
            break;
        }
    }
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
