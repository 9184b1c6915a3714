//! Shared by the `serve_*` tests: an `edgelit serve` child on 127.0.0.1 with a fresh data folder,
//! and a small HTTP/1.1 client over a plain TCP stream (requests, chunked bodies, server-sent
//! events), so the tests talk to the real listening server exactly as a browser or script would.
#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// A running `edgelit serve`.
pub struct Server {
    child: Child,
    /// `127.0.0.1:PORT` as bound.
    pub addr: String,
    /// Its `--data` folder.
    pub data: tempfile::TempDir,
}

impl Server {
    /// Starts `edgelit serve --listen 127.0.0.1:0 --data TMP` plus `args`; waits for its
    /// "listening on" line.
    pub fn start(args: &[&str]) -> Server {
        Self::start_on("127.0.0.1:0", args).expect("serve starts")
    }

    /// Starts on `listen`; `Err` with the exit code and stderr if it exits instead.
    pub fn start_on(listen: &str, args: &[&str]) -> Result<Server, (i32, String)> {
        let data = tempfile::tempdir().unwrap();
        let mut child = Command::new(env!("CARGO_BIN_EXE_edgelit"))
            .args(["serve", "--listen", listen, "--data"])
            .arg(data.path())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
        let Some(url) = line.trim().strip_prefix("edgelit serve: listening on http://") else {
            let status = child.wait().unwrap();
            let mut err = String::new();
            child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
            return Err((status.code().unwrap_or(-1), err));
        };
        let addr = url.trim_end_matches('/').to_string();
        Ok(Server { child, addr, data })
    }

    /// The server's process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// `http://ADDR`.
    pub fn origin(&self) -> String {
        format!("http://{}", self.addr)
    }

    /// A request with `Host` set to the server's address.
    pub fn request(&self, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> Reply {
        request(&self.addr, &self.addr, method, path, headers, body)
    }

    /// GET as JSON; panics unless 200.
    pub fn get_json(&self, path: &str) -> serde_json::Value {
        let r = self.request("GET", path, &[], b"");
        assert_eq!(r.status, 200, "GET {path}: {}", r.text());
        r.json()
    }

    /// POST/PUT of a JSON body from this server's own page (Origin set).
    pub fn send_json(&self, method: &str, path: &str, body: &serde_json::Value) -> Reply {
        let origin = self.origin();
        let text = body.to_string();
        self.request(
            method,
            path,
            &[("Content-Type", "application/json"), ("Origin", origin.as_str())],
            text.as_bytes(),
        )
    }

    /// Sends SIGTERM and waits; the exit status code and stderr.
    pub fn terminate(&mut self) -> (i32, String) {
        // SAFETY: kill(2) on our own child's pid.
        unsafe {
            libc::kill(self.child.id() as i32, libc::SIGTERM);
        }
        let status = self.child.wait().unwrap();
        let mut err = String::new();
        self.child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
        (status.code().unwrap_or(-1), err)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A response.
#[derive(Debug)]
pub struct Reply {
    /// Status code.
    pub status: u16,
    /// Headers, names in lower case.
    pub headers: Vec<(String, String)>,
    /// The body (de-chunked).
    pub body: Vec<u8>,
}

impl Reply {
    /// The body as text.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }
    /// The body as JSON.
    pub fn json(&self) -> serde_json::Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| panic!("not JSON ({e}): {}", self.text()))
    }
    /// A header.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers.iter().find(|(k, _)| k == name).map(|(_, v)| v.as_str())
    }
}

fn write_request(s: &mut TcpStream, host: &str, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) {
    let mut head = format!("{method} {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n");
    for (k, v) in headers {
        head.push_str(&format!("{k}: {v}\r\n"));
    }
    if !headers.iter().any(|(k, _)| k.eq_ignore_ascii_case("content-length")) {
        head.push_str(&format!("Content-Length: {}\r\n", body.len()));
    }
    head.push_str("\r\n");
    s.write_all(head.as_bytes()).unwrap();
    // The server may answer (and close) before the whole body is read, e.g. a 413.
    let _ = s.write_all(body);
}

fn read_head(r: &mut BufReader<TcpStream>) -> (u16, Vec<(String, String)>) {
    let mut status_line = String::new();
    r.read_line(&mut status_line).unwrap();
    let status = status_line.split_whitespace().nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    let mut headers = Vec::new();
    loop {
        let mut l = String::new();
        if r.read_line(&mut l).unwrap() == 0 || l.trim().is_empty() {
            break;
        }
        if let Some((k, v)) = l.split_once(':') {
            headers.push((k.trim().to_ascii_lowercase(), v.trim().to_string()));
        }
    }
    (status, headers)
}

/// One chunk of a chunked body; `None` at the end.
fn read_chunk(r: &mut BufReader<TcpStream>) -> Option<Vec<u8>> {
    let mut size = String::new();
    if r.read_line(&mut size).ok()? == 0 {
        return None;
    }
    let n = usize::from_str_radix(size.trim().split(';').next()?, 16).ok()?;
    if n == 0 {
        return None;
    }
    let mut buf = vec![0; n + 2];
    r.read_exact(&mut buf).ok()?;
    buf.truncate(n);
    Some(buf)
}

/// One request to `addr` with `Host: host`; reads the whole response.
pub fn request(addr: &str, host: &str, method: &str, path: &str, headers: &[(&str, &str)], body: &[u8]) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(600))).unwrap();
    write_request(&mut s, host, method, path, headers, body);
    let mut r = BufReader::new(s);
    let (status, headers) = read_head(&mut r);
    let chunked = headers.iter().any(|(k, v)| k == "transfer-encoding" && v.contains("chunked"));
    let mut body = Vec::new();
    if chunked {
        while let Some(c) = read_chunk(&mut r) {
            body.extend(c);
        }
    } else if let Some(n) = headers.iter().find(|(k, _)| k == "content-length").and_then(|(_, v)| v.trim().parse().ok())
    {
        // A server that keeps the connection open (chromedriver does) sends no EOF: read exactly
        // the body it announced.
        body = vec![0; n];
        r.read_exact(&mut body).unwrap();
    } else {
        let _ = r.read_to_end(&mut body);
    }
    Reply { status, headers, body }
}

/// A server-sent event stream.
pub struct Events {
    reader: BufReader<TcpStream>,
    pending: String,
    /// The response status.
    pub status: u16,
}

impl Events {
    /// Opens `GET path` on `server` as an event stream.
    pub fn open(server: &Server, path: &str) -> Events {
        let mut s = TcpStream::connect(&server.addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(600))).unwrap();
        write_request(&mut s, &server.addr, "GET", path, &[("Accept", "text/event-stream")], b"");
        let mut reader = BufReader::new(s);
        let (status, _) = read_head(&mut reader);
        Events { reader, pending: String::new(), status }
    }
}

impl Iterator for Events {
    /// (event name, data parsed as JSON); keep-alive comments are skipped.
    type Item = (String, serde_json::Value);
    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(end) = self.pending.find("\n\n") {
                let block: String = self.pending.drain(..end + 2).collect();
                let mut name = "message".to_string();
                let mut data = String::new();
                for l in block.lines() {
                    if let Some(v) = l.strip_prefix("event:") {
                        name = v.trim().to_string();
                    } else if let Some(v) = l.strip_prefix("data:") {
                        data.push_str(v.trim_start());
                    }
                }
                if data.is_empty() {
                    continue;
                }
                return Some((name, serde_json::from_str(&data).unwrap()));
            }
            let chunk = read_chunk(&mut self.reader)?;
            self.pending.push_str(&String::from_utf8_lossy(&chunk));
        }
    }
}

/// The demo scan (`edgelit demo-scan`) written into `dir`; its path.
pub fn demo_scan(dir: &std::path::Path) -> std::path::PathBuf {
    let path = dir.join("bust.stl");
    let out = Command::new(env!("CARGO_BIN_EXE_edgelit")).args(["demo-scan", "-o"]).arg(&path).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

/// Uploads `path` as `name` and waits for the stages; the scan id and its summary.
pub fn upload_ready(server: &Server, path: &std::path::Path, name: &str) -> (String, serde_json::Value) {
    let bytes = std::fs::read(path).unwrap();
    let origin = server.origin();
    let r = server.request("POST", &format!("/api/scans?name={name}"), &[("Origin", origin.as_str())], &bytes);
    assert_eq!(r.status, 201, "upload: {}", r.text());
    let id = r.json()["id"].as_str().unwrap().to_string();
    loop {
        let s = server.get_json(&format!("/api/scans/{id}"));
        match s["stage"].as_str().unwrap() {
            "ready" => return (id, s),
            "failed" => panic!("scan failed: {}", s["error"]),
            _ => std::thread::sleep(Duration::from_millis(100)),
        }
    }
}
