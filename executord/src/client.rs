//! A small blocking HTTP/1.1 client for the daemon's API (tests, the benchmark, scripts): one connection per
//! request, JSON in and out, bearer token and lease headers.

use serde_json::Value;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

#[derive(Debug, Clone)]
pub struct Reply {
    pub status: u16,
    pub headers: Vec<(String, String)>,
    pub body: Value,
}

impl Reply {
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k.eq_ignore_ascii_case(name)).map(|(_, v)| v.as_str())
    }
}

#[derive(Debug, Clone)]
pub struct Client {
    pub addr: SocketAddr,
    pub token: Option<String>,
    pub lease: Option<String>,
    pub timeout: Duration,
}

impl Client {
    pub fn new(addr: SocketAddr, token: Option<&str>) -> Self {
        Client { addr, token: token.map(str::to_string), lease: None, timeout: Duration::from_secs(60) }
    }

    fn head(&self, method: &str, path: &str, body_len: usize) -> String {
        let mut h = format!("{method} {path} HTTP/1.1\r\nHost: {}\r\nConnection: close\r\n", self.addr);
        if let Some(t) = &self.token {
            h += &format!("Authorization: Bearer {t}\r\n");
        }
        if let Some(l) = &self.lease {
            h += &format!("X-Raap-Lease: {l}\r\n");
        }
        if body_len > 0 {
            h += &format!("Content-Type: application/json\r\nContent-Length: {body_len}\r\n");
        }
        h + "\r\n"
    }

    pub fn request(&self, method: &str, path: &str, body: Option<&Value>) -> std::io::Result<Reply> {
        let data = body.map(|b| b.to_string()).unwrap_or_default();
        let mut s = TcpStream::connect(self.addr)?;
        s.set_read_timeout(Some(self.timeout))?;
        s.write_all(self.head(method, path, data.len()).as_bytes())?;
        s.write_all(data.as_bytes())?;
        let mut r = BufReader::new(s);
        let mut line = String::new();
        r.read_line(&mut line)?;
        let status: u16 =
            line.split_whitespace().nth(1).and_then(|c| c.parse().ok()).ok_or_else(|| {
                std::io::Error::new(std::io::ErrorKind::InvalidData, format!("bad status line {line:?}"))
            })?;
        let mut headers = Vec::new();
        loop {
            line.clear();
            r.read_line(&mut line)?;
            let l = line.trim_end();
            if l.is_empty() {
                break;
            }
            if let Some((k, v)) = l.split_once(':') {
                headers.push((k.trim().to_string(), v.trim().to_string()));
            }
        }
        let mut raw = Vec::new();
        r.read_to_end(&mut raw)?;
        let body = if raw.is_empty() {
            Value::Null
        } else {
            serde_json::from_slice(&raw).unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&raw).into()))
        };
        Ok(Reply { status, headers, body })
    }

    pub fn get(&self, path: &str) -> std::io::Result<Reply> {
        self.request("GET", path, None)
    }

    pub fn post(&self, path: &str, body: &Value) -> std::io::Result<Reply> {
        self.request("POST", path, Some(body))
    }

    /// Takes the command lease as `client`; keeps its id for the following requests.
    pub fn acquire_lease(&mut self, client: &str) -> std::io::Result<Reply> {
        let r = self.post("/v1/lease", &serde_json::json!({"client": client}))?;
        if r.status == 200 {
            self.lease = r.body["lease_id"].as_str().map(str::to_string);
        }
        Ok(r)
    }

    /// Reads the SSE state stream until `until` accepts a state or `timeout` passes; the states seen.
    pub fn stream_states(
        &self,
        timeout: Duration,
        mut until: impl FnMut(&Value) -> bool,
    ) -> std::io::Result<Vec<Value>> {
        let mut s = TcpStream::connect(self.addr)?;
        s.set_read_timeout(Some(Duration::from_millis(200)))?;
        s.write_all(self.head("GET", "/v1/state/stream", 0).as_bytes())?;
        let t0 = std::time::Instant::now();
        let mut r = BufReader::new(s);
        let mut out = Vec::new();
        let mut line = String::new();
        while t0.elapsed() < timeout {
            line.clear();
            match r.read_line(&mut line) {
                Ok(0) => break,
                Ok(_) => {}
                Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) => continue,
                Err(e) => return Err(e),
            }
            if let Some(data) = line.trim_end().strip_prefix("data: ")
                && let Ok(v) = serde_json::from_str::<Value>(data)
            {
                let done = until(&v);
                out.push(v);
                if done {
                    break;
                }
            }
        }
        Ok(out)
    }
}
