//! The connection to a controller: a reader thread that turns the link into a channel of byte
//! chunks, the one writer, and request/reply ([`Talk`]) for the exchanges before streaming
//! (connect handshake, `$$`, `$I`, check mode). Used by `settings` (`profile read`) and by the
//! job's pre-flight and driver; it knows nothing of either, so neither imports the other.
//!
//! The writer sits behind a shared lock so that an emergency stop ([`emergency_stop`]: a panic
//! hook or a drop guard of the job driver) can still reach the controller from any thread.

use super::grbl::protocol::{alarm_meaning, error_meaning, parse_line, LineSplitter, Message};
use super::link::is_timeout;
use crossbeam_channel::{Receiver, RecvTimeoutError};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// What the reader thread delivers.
pub enum Incoming {
    /// Bytes as read.
    Bytes(Vec<u8>),
    /// The link ended (end of stream or a read error), with why.
    Closed(String),
}

/// The controller's writer, shared with the emergency stop.
pub type SharedWriter = Arc<Mutex<Box<dyn Write + Send>>>;

/// A live connection: the reader thread's channel and the writer.
pub struct Conn {
    writer: SharedWriter,
    rx: Receiver<Incoming>,
    stop_reader: Arc<AtomicBool>,
    reader: Option<JoinHandle<()>>,
    /// When bytes last arrived.
    pub last_rx: Instant,
    /// Why the link is lost, once it is.
    pub lost: Option<String>,
    /// The last exchanged lines, for diagnosis.
    pub recent: VecDeque<String>,
}

const RECENT_LINES: usize = 40;

impl Conn {
    /// Starts the reader thread on `reader`; `writer` is the one writer.
    pub fn new(mut reader: Box<dyn Read + Send>, writer: Box<dyn Write + Send>) -> Conn {
        let (tx, rx) = crossbeam_channel::unbounded();
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let handle = std::thread::Builder::new()
            .name("grbl-reader".into())
            .spawn(move || {
                let mut buf = vec![0u8; 4096];
                while !flag.load(Ordering::Relaxed) {
                    match reader.read(&mut buf) {
                        Ok(0) => {
                            let _ = tx.send(Incoming::Closed("end of stream".into()));
                            return;
                        }
                        Ok(n) => {
                            if tx.send(Incoming::Bytes(buf[..n].to_vec())).is_err() {
                                return;
                            }
                        }
                        Err(e) if is_timeout(&e) => {}
                        Err(e) => {
                            let _ = tx.send(Incoming::Closed(e.to_string()));
                            return;
                        }
                    }
                }
            })
            .expect("spawn reader thread");
        Conn {
            writer: Arc::new(Mutex::new(writer)),
            rx,
            stop_reader: stop,
            reader: Some(handle),
            last_rx: Instant::now(),
            lost: None,
            recent: VecDeque::new(),
        }
    }

    fn note(&mut self, dir: &str, bytes: &[u8]) {
        let text: String = bytes
            .iter()
            .map(|&b| match b {
                b'\n' => "\\n".to_string(),
                b'\r' => "\\r".to_string(),
                0x20..=0x7e => (b as char).to_string(),
                _ => format!("\\x{b:02x}"),
            })
            .collect();
        self.recent.push_back(format!("{dir} {text}"));
        while self.recent.len() > RECENT_LINES {
            self.recent.pop_front();
        }
    }

    /// Writes everything; a failure marks the link lost.
    pub fn write(&mut self, bytes: &[u8]) {
        if bytes.is_empty() || self.lost.is_some() {
            return;
        }
        self.note(">", bytes);
        let mut w = self.writer.lock().unwrap_or_else(|p| p.into_inner());
        if let Err(e) = w.write_all(bytes).and_then(|()| w.flush()) {
            drop(w);
            self.lost = Some(format!("write failed: {e}"));
        }
    }

    /// The writer, for an emergency stop from another thread.
    pub fn shared_writer(&self) -> SharedWriter {
        self.writer.clone()
    }

    /// The reader thread's channel (to wait on it together with other inputs).
    pub fn incoming(&self) -> &Receiver<Incoming> {
        &self.rx
    }

    /// Takes in what the reader thread delivered: bytes (returned, noted, `last_rx` updated) or
    /// the end of the link (`lost` set).
    pub fn accept(&mut self, item: Incoming) -> Option<Vec<u8>> {
        match item {
            Incoming::Bytes(b) => {
                self.last_rx = Instant::now();
                self.note("<", &b);
                Some(b)
            }
            Incoming::Closed(why) => {
                self.lost = Some(why);
                None
            }
        }
    }

    /// Marks the link lost because the reader thread's channel closed.
    pub fn reader_gone(&mut self) {
        self.lost.get_or_insert_with(|| "reader stopped".into());
    }

    /// Waits up to `timeout` for bytes.
    pub fn recv(&mut self, timeout: Duration) -> Option<Vec<u8>> {
        if self.lost.is_some() {
            std::thread::sleep(timeout.min(Duration::from_millis(5)));
            return None;
        }
        match self.rx.recv_timeout(timeout) {
            Ok(item) => self.accept(item),
            Err(RecvTimeoutError::Timeout) => None,
            Err(RecvTimeoutError::Disconnected) => {
                self.reader_gone();
                None
            }
        }
    }

    /// Stops the reader thread and waits for it.
    pub fn close(mut self) {
        self.stop_reader.store(true, Ordering::Relaxed);
        if let Some(h) = self.reader.take() {
            let _ = h.join();
        }
    }
}

/// The last resort when the job driver cannot finish its own stop (a panic): feed hold and a
/// soft reset (`!`, `0x18`: the reset flushes the planner and switches the spindle off), then,
/// after the time a controller needs to print its banner, `M5` in case the reset did not take.
/// Blocking; write errors are ignored (there is nobody left to tell). The writer's lock is only
/// tried (for up to 200 ms), so a thread that panicked while writing cannot deadlock it.
pub fn emergency_stop(writer: &SharedWriter) {
    let write = |bytes: &[u8]| {
        for _ in 0..20 {
            match writer.try_lock() {
                Ok(mut w) => {
                    let _ = w.write_all(bytes).and_then(|()| w.flush());
                    return;
                }
                Err(std::sync::TryLockError::Poisoned(p)) => {
                    let mut w = p.into_inner();
                    let _ = w.write_all(bytes).and_then(|()| w.flush());
                    return;
                }
                Err(std::sync::TryLockError::WouldBlock) => std::thread::sleep(Duration::from_millis(10)),
            }
        }
    };
    write(&[b'!', 0x18]);
    std::thread::sleep(EMERGENCY_BANNER_WAIT);
    write(b"M5\n");
}

/// How long [`emergency_stop`] waits after the reset before `M5` (GRBL prints its banner within
/// a few ms; bytes sent before it are flushed by the reset).
pub const EMERGENCY_BANNER_WAIT: Duration = Duration::from_millis(300);

/// Request/response over the connection before streaming (pre-flight, check mode switch).
pub struct Talk {
    splitter: LineSplitter,
    /// Lines read after the one a wait ended on (one read can bring `ok` and an `ALARM:1`
    /// behind it): the next wait sees them first.
    pending: VecDeque<String>,
}

impl Default for Talk {
    fn default() -> Self {
        Talk::new()
    }
}

impl Talk {
    /// A talk with an empty line buffer.
    pub fn new() -> Talk {
        Talk { splitter: LineSplitter::new(), pending: VecDeque::new() }
    }

    /// Reads messages until `done` says stop or `timeout` passes; returns what was read and
    /// whether `done` was satisfied.
    pub fn read_until(
        &mut self,
        conn: &mut Conn,
        timeout: Duration,
        done: impl FnMut(&Message) -> bool,
    ) -> (Vec<Message>, bool) {
        self.read_until_quiet(conn, timeout, None, done)
    }

    /// As [`Talk::read_until`]; with `restart_on_bytes = Some(cap)` every arriving byte restarts
    /// the `timeout` (so it bounds the silence), never past `cap` after the start.
    fn read_until_quiet(
        &mut self,
        conn: &mut Conn,
        timeout: Duration,
        restart_on_bytes: Option<Duration>,
        mut done: impl FnMut(&Message) -> bool,
    ) -> (Vec<Message>, bool) {
        let started = Instant::now();
        let mut end = started + timeout;
        let cap = started + restart_on_bytes.unwrap_or(timeout).max(timeout);
        let mut got = Vec::new();
        while let Some(line) = self.pending.pop_front() {
            let m = parse_line(&line);
            let stop = done(&m);
            got.push(m);
            if stop {
                return (got, true);
            }
        }
        while Instant::now() < end && conn.lost.is_none() {
            let Some(bytes) = conn.recv(Duration::from_millis(10).min(end.saturating_duration_since(Instant::now())))
            else {
                continue;
            };
            if restart_on_bytes.is_some() {
                end = (Instant::now() + timeout).min(cap);
            }
            let mut lines = self.splitter.push(&bytes).into_iter();
            while let Some(line) = lines.next() {
                let m = parse_line(&line);
                let stop = done(&m);
                got.push(m);
                if stop {
                    self.pending.extend(lines);
                    return (got, true);
                }
            }
        }
        (got, false)
    }

    /// Sends a command line and collects messages up to its `ok`/`error`. `timeout` is the
    /// silence allowed: every byte that arrives (a long `$$` listing on a busy host) restarts
    /// it, up to [`COMMAND_CAP`] in all, so a slow but talking controller is not taken for a mute one.
    pub fn command(
        &mut self,
        conn: &mut Conn,
        line: &str,
        timeout: Duration,
    ) -> std::result::Result<Vec<Message>, String> {
        conn.write(format!("{line}\n").as_bytes());
        let (msgs, ok) = self.read_until_quiet(conn, timeout, Some(COMMAND_CAP), |m| {
            matches!(m, Message::Ok | Message::Error(_) | Message::Alarm(_))
        });
        if !ok {
            return Err(format!("no reply to {line} within {:.1} s", timeout.as_secs_f64()));
        }
        match msgs.last() {
            Some(Message::Error(c)) => Err(format!("{line} answered error:{c} ({})", error_meaning(*c))),
            Some(Message::Alarm(c)) => Err(format!("{line} answered ALARM:{c} ({})", alarm_meaning(*c))),
            _ => Ok(msgs),
        }
    }

    /// Polls `?` until a status report arrives.
    pub fn status(&mut self, conn: &mut Conn, timeout: Duration) -> Option<super::grbl::Status> {
        let end = Instant::now() + timeout;
        while Instant::now() < end && conn.lost.is_none() {
            conn.write(b"?");
            let (msgs, ok) = self.read_until(conn, Duration::from_millis(250), |m| matches!(m, Message::Status(_)));
            if ok {
                if let Some(Message::Status(s)) = msgs.into_iter().last() {
                    return Some(s);
                }
            }
        }
        None
    }
}

/// The longest a [`Talk::command`] waits while the controller keeps sending bytes.
pub const COMMAND_CAP: Duration = Duration::from_secs(60);
