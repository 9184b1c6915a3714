//! The GRBL streamer as a pure state machine: job lines in, bytes to write out, reply bytes in,
//! [`Event`]s out. No I/O and no clock: the driver ([`crate::device::job`]) moves the bytes and
//! decides when to poll the status.
//!
//! Flow control (`doc/markdown/interface.md`, "streaming protocol"):
//! - [`Mode::CharacterCounting`]: a FIFO holds the byte count of every line sent and not yet
//!   answered, counting exactly the bytes written including the `\n`. A line goes out only if
//!   the sum plus its own length fits the RX buffer. Each `ok` or `error:N` pops exactly one
//!   entry. Realtime bytes (`?`, `!`, `~`, `0x18`, ≥ `0x80`) never enter the RX buffer and are
//!   not counted.
//! - [`Mode::SendResponse`]: one line in flight at a time (always safe, slower).
//! - Lines that write the EEPROM (`$x=`, `$N`x`=`, `$I=`, `$RST=`, `G10 L2/L20`, `G28.1`,
//!   `G30.1`) are sent alone: the streamer waits until nothing is in flight, sends the line, and
//!   sends nothing else until its reply (the AVR disables the RX interrupt while it writes).
//!
//! Acknowledged is not completed: an `ok` means the line is in the planner. GRBL frees a planner
//! block once the stepper has taken it into its segment buffer (6 segments on GRBL 1.1 AVR, each
//! possibly from another short block), so the streamer keeps the last
//! `planner_blocks + segment_buffer + 1` acknowledged motion lines as "possibly still executing"
//! (the documented completion window: 22 lines on GRBL 1.1 AVR); every
//! line before the oldest of them is known completed, and an `Idle` status report means every
//! acknowledged line is completed. Once a stop begins, nothing more is marked completed
//! (blocks flushed by the reset never ran). This window is the fallback: the job supervisor
//! learns the completed line from the status reports' positions when it has them
//! ([`crate::device::job::watch::PositionWatch::reached`]).

use super::protocol::{is_damaged_ok, parse_line, LineSplitter, MachineState, Message, Status};
use std::collections::VecDeque;

/// Flow control.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Fill the RX buffer by counting characters (fast; the default).
    CharacterCounting,
    /// One line at a time: wait for each reply (the fallback).
    SendResponse,
}

/// Configuration of a [`Streamer`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StreamConfig {
    /// The controller's RX buffer, bytes (128 on GRBL 1.1 AVR; confirmed by `[OPT:]`).
    pub rx_buffer: usize,
    /// Usable planner blocks (15 on GRBL 1.1 AVR).
    pub planner_blocks: usize,
    /// The stepper's segment buffer: blocks already freed from the planner that may still be
    /// running ([`SEGMENT_BUFFER`]).
    pub segment_buffer: usize,
    /// Flow control.
    pub mode: Mode,
    /// Check mode (`$C`): errors are collected instead of halting; acknowledged = completed.
    pub check_mode: bool,
}

impl Default for StreamConfig {
    fn default() -> Self {
        StreamConfig {
            rx_buffer: 128,
            planner_blocks: 15,
            segment_buffer: SEGMENT_BUFFER,
            mode: Mode::CharacterCounting,
            check_mode: false,
        }
    }
}

/// GRBL 1.1's `SEGMENT_BUFFER_SIZE` (stepper.h, AVR): up to 6 segments, each of which may be the
/// tail of another (short) block the planner has already freed.
pub const SEGMENT_BUFFER: usize = 6;

/// What a line does, as far as streaming cares.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LineKind {
    /// Has axis words (G0/G1/G2/G3 or a modal motion): makes planner blocks.
    Motion,
    /// Writes the EEPROM: sent alone.
    EepromWrite,
    /// Anything else (modal changes, M-codes, dwell).
    Other,
}

/// One job line ready to send.
#[derive(Debug, Clone, PartialEq)]
pub struct JobLine {
    /// 1-based line number in the job file.
    pub number: usize,
    /// The line as written in the file.
    pub text: String,
    /// What is sent, without the `\n`: comments and whitespace removed, upper case.
    pub send: String,
    /// Kind of line.
    pub kind: LineKind,
}

/// A job line that cannot be sent safely.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadLine {
    /// 1-based line number in the file.
    pub number: usize,
    /// Why.
    pub reason: String,
}

/// GRBL's line buffer holds 79 significant characters.
pub const MAX_LINE_CHARS: usize = 79;

/// Prepares a job for streaming: strips `;` and `(...)` comments and whitespace (as GRBL's own
/// filter does, so the RX buffer holds only what matters), upper-cases, skips empty lines and `%`.
/// Refuses lines GRBL would reject by form: more than [`MAX_LINE_CHARS`] characters, a number in
/// exponent notation (`1e-3`), non-ASCII bytes, an unclosed comment.
pub fn prepare_lines(text: &str) -> Result<Vec<JobLine>, Vec<BadLine>> {
    let mut lines = Vec::new();
    let mut bad = Vec::new();
    for (i, raw) in text.lines().enumerate() {
        let number = i + 1;
        match compact_line(raw) {
            Ok(send) if send.is_empty() || send == "%" => {}
            Ok(send) => {
                if send.len() > MAX_LINE_CHARS {
                    bad.push(BadLine {
                        number,
                        reason: format!("{} characters after removing spaces and comments (GRBL takes at most {MAX_LINE_CHARS}: error:11)", send.len()),
                    });
                    continue;
                }
                if let Some(w) = exponent_word(&send) {
                    bad.push(BadLine {
                        number,
                        reason: format!("number in exponent notation near {w:?} (GRBL reads no exponents: error:20)"),
                    });
                    continue;
                }
                let kind = classify(&send);
                lines.push(JobLine { number, text: raw.to_string(), send, kind });
            }
            Err(reason) => bad.push(BadLine { number, reason }),
        }
    }
    if bad.is_empty() {
        Ok(lines)
    } else {
        Err(bad)
    }
}

/// The line as GRBL's filter sees it: no whitespace, no comments, upper case.
fn compact_line(raw: &str) -> Result<String, String> {
    if !raw.is_ascii() {
        return Err("non-ASCII characters".into());
    }
    let mut out = String::with_capacity(raw.len());
    let mut in_paren = false;
    for c in raw.chars() {
        if in_paren {
            if c == ')' {
                in_paren = false;
            }
            continue;
        }
        match c {
            '(' => in_paren = true,
            ';' => break,
            c if c <= ' ' => {}
            c => out.push(c.to_ascii_uppercase()),
        }
    }
    if in_paren {
        return Err("unclosed '(' comment".into());
    }
    Ok(out)
}

/// A digit or `.` directly followed by `E` and a digit or sign: `1E-3`.
fn exponent_word(send: &str) -> Option<String> {
    if send.starts_with('$') {
        return None;
    }
    let b = send.as_bytes();
    for i in 1..b.len() {
        if b[i] == b'E' && (b[i - 1].is_ascii_digit() || b[i - 1] == b'.') {
            let start = i.saturating_sub(6);
            return Some(send[start..(i + 3).min(send.len())].to_string());
        }
    }
    None
}

/// Sorts a compacted line into [`LineKind`].
pub fn classify(send: &str) -> LineKind {
    if let Some(rest) = send.strip_prefix('$') {
        // `$J=` jogs and `$C`/`$X`/`$H` do not write the EEPROM; `$x=v`, `$Nx=`, `$I=`, `$RST=` do.
        if rest.starts_with("J=") || !rest.contains('=') {
            return LineKind::Other;
        }
        return LineKind::EepromWrite;
    }
    let words = words(send);
    let has = |letter: char, value: &str| words.iter().any(|(l, v)| *l == letter && v == value);
    let g10_eeprom = has('G', "10") && (has('L', "2") || has('L', "20"));
    if g10_eeprom || has('G', "28.1") || has('G', "30.1") {
        return LineKind::EepromWrite;
    }
    if words.iter().any(|(l, _)| matches!(l, 'X' | 'Y' | 'Z')) {
        return LineKind::Motion;
    }
    LineKind::Other
}

/// The words of a compacted line: (letter, value text), with leading zeros of G/M values removed.
pub fn words(send: &str) -> Vec<(char, String)> {
    let mut out: Vec<(char, String)> = Vec::new();
    for c in send.chars() {
        if c.is_ascii_alphabetic() {
            out.push((c, String::new()));
        } else if let Some(last) = out.last_mut() {
            last.1.push(c);
        }
    }
    for (l, v) in &mut out {
        if matches!(l, 'G' | 'M' | 'L') {
            let t = v.trim_start_matches('0');
            *v = if t.is_empty() || t.starts_with('.') { format!("0{t}") } else { t.to_string() };
        }
    }
    out
}

/// What the streamer saw.
#[derive(Debug, Clone, PartialEq)]
pub enum Event {
    /// `ok` for job line `index` (into the prepared lines).
    Acked {
        /// Index of the line.
        index: usize,
    },
    /// `error:code` for job line `index`: the line was not executed.
    Rejected {
        /// Index of the line.
        index: usize,
        /// GRBL error code.
        code: u8,
    },
    /// `ALARM:code`.
    Alarm(u8),
    /// A welcome line: the controller was reset (by us or not).
    Reset(String),
    /// A status report.
    Status(Status),
    /// `[MSG:...]`.
    Feedback(String),
    /// A damaged reply that can only have been `ok`, counted as one.
    DamagedOk(String),
    /// A damaged status report or push message, ignored (it answered no line).
    Noise(String),
    /// A damaged reply that may have answered a line: the count can no longer be trusted.
    Unreadable(String),
    /// An `ok`/`error` with no line in flight (e.g. the `ok` GRBL prints for the blocked line
    /// after a reset out of a critical alarm).
    Stray(String),
    /// Any other message (settings, version, parser state, startup lines).
    Other(Message),
}

/// Why the streamer stopped sending on its own.
#[derive(Debug, Clone, PartialEq)]
pub enum Halt {
    /// `error:code` for line `index`.
    Error {
        /// Index of the line.
        index: usize,
        /// Error code.
        code: u8,
    },
    /// `ALARM:code`.
    Alarm(u8),
    /// A welcome line nobody asked for: the controller reset itself; position lost.
    Reset,
    /// An unreadable reply: which line it answered is unknown.
    Unreadable(String),
    /// The driver asked ([`Streamer::stop`]).
    Requested,
}

/// The streamer. See the module doc.
#[derive(Debug, Clone)]
pub struct Streamer {
    cfg: StreamConfig,
    lines: Vec<JobLine>,
    next: usize,
    /// (line index, bytes) per line sent and not answered.
    in_flight: VecDeque<(usize, usize)>,
    in_flight_bytes: usize,
    max_in_flight: usize,
    bytes_sent: u64,
    acked: usize,
    /// Acknowledged motion lines that may still be in the planner, oldest first.
    maybe_running: VecDeque<usize>,
    completed: Option<usize>,
    halt: Option<Halt>,
    stopping: bool,
    expect_reset: bool,
    out: Vec<u8>,
    events: VecDeque<Event>,
    splitter: LineSplitter,
    last_state: Option<MachineState>,
    last_position: Option<[f64; 3]>,
    last_wco: Option<[f64; 3]>,
    /// An `Idle` report arrived while nothing was in flight (and nothing was sent since).
    idle_and_drained: bool,
    resets: usize,
}

impl Streamer {
    /// A streamer for `lines` (from [`prepare_lines`]). Panics if the buffer cannot hold the
    /// longest line plus its `\n`; the driver checks `rx_buffer ≥ 81` first.
    pub fn new(cfg: StreamConfig, lines: Vec<JobLine>) -> Streamer {
        let longest = lines.iter().map(|l| l.send.len() + 1).max().unwrap_or(0);
        assert!(cfg.rx_buffer >= longest, "rx_buffer {} cannot hold a {longest}-byte line", cfg.rx_buffer);
        let mut s = Streamer {
            cfg,
            lines,
            next: 0,
            in_flight: VecDeque::new(),
            in_flight_bytes: 0,
            max_in_flight: 0,
            bytes_sent: 0,
            acked: 0,
            maybe_running: VecDeque::new(),
            completed: None,
            halt: None,
            stopping: false,
            expect_reset: false,
            out: Vec::new(),
            events: VecDeque::new(),
            splitter: LineSplitter::new(),
            last_state: None,
            last_position: None,
            last_wco: None,
            idle_and_drained: false,
            resets: 0,
        };
        s.fill();
        s
    }

    /// The prepared lines.
    pub fn lines(&self) -> &[JobLine] {
        &self.lines
    }

    /// Bytes to write now (lines and realtime bytes, in order). The caller must write all of them.
    pub fn take_output(&mut self) -> Vec<u8> {
        self.fill();
        std::mem::take(&mut self.out)
    }

    /// Queues a realtime byte (`?`, `!`, `~`, `0x18`, overrides). Not counted against the buffer.
    pub fn realtime(&mut self, byte: u8) {
        debug_assert!(matches!(byte, b'?' | b'!' | b'~' | 0x18 | 0x80..=0xFF), "not a realtime byte: {byte:#x}");
        self.out.push(byte);
    }

    /// Feeds reply bytes (any split); events and newly allowed lines follow.
    pub fn on_bytes(&mut self, bytes: &[u8]) {
        for line in self.splitter.push(bytes) {
            self.on_line(&line);
        }
        self.fill();
    }

    /// The next event, oldest first.
    pub fn poll_event(&mut self) -> Option<Event> {
        self.events.pop_front()
    }

    /// Stops sending job lines (operator stop, or the driver's policy). From now on nothing more
    /// is marked completed.
    pub fn stop(&mut self) {
        self.stopping = true;
        if self.halt.is_none() {
            self.halt = Some(Halt::Requested);
        }
    }

    /// Announces that the driver is about to reset the controller (`0x18`): the next welcome line
    /// is expected. Clears the in-flight count (the reset flushes GRBL's RX buffer).
    pub fn expect_reset(&mut self) {
        self.stop();
        self.expect_reset = true;
    }

    fn on_line(&mut self, line: &str) {
        match parse_line(line) {
            Message::Ok => self.response(None, line),
            Message::Error(code) => self.response(Some(code), line),
            Message::Alarm(code) => {
                self.halt_with(Halt::Alarm(code));
                self.events.push_back(Event::Alarm(code));
            }
            Message::Welcome(version) => {
                self.resets += 1;
                self.splitter.clear();
                self.in_flight.clear();
                self.in_flight_bytes = 0;
                self.maybe_running.clear();
                if !std::mem::take(&mut self.expect_reset) {
                    self.halt_with(Halt::Reset);
                }
                self.stopping = true;
                self.events.push_back(Event::Reset(version));
            }
            Message::Status(s) => {
                if let Some(w) = s.wco {
                    self.last_wco = Some(w);
                }
                if let Some(p) = s.machine_position(self.last_wco) {
                    self.last_position = Some(p);
                }
                self.last_state = s.state;
                self.idle_and_drained = s.state == Some(MachineState::Idle) && self.in_flight.is_empty();
                if s.state == Some(MachineState::Idle) && !self.stopping {
                    // Planner empty: every acknowledged line ran to its end.
                    self.maybe_running.clear();
                    self.mark_completed();
                }
                self.events.push_back(Event::Status(s));
            }
            Message::Feedback(text) => self.events.push_back(Event::Feedback(text)),
            Message::Unknown(text) => {
                if is_damaged_ok(&text) {
                    self.events.push_back(Event::DamagedOk(text.clone()));
                    self.response(None, &text);
                } else if text.starts_with(['<', '[']) || text.ends_with(['>', ']']) {
                    self.events.push_back(Event::Noise(text));
                } else {
                    if !self.in_flight.is_empty() {
                        self.halt_with(Halt::Unreadable(text.clone()));
                    }
                    self.events.push_back(Event::Unreadable(text));
                }
            }
            other => self.events.push_back(Event::Other(other)),
        }
    }

    fn response(&mut self, error: Option<u8>, text: &str) {
        let Some((index, bytes)) = self.in_flight.pop_front() else {
            self.events.push_back(Event::Stray(text.to_string()));
            return;
        };
        self.in_flight_bytes -= bytes;
        self.acked = index + 1;
        match error {
            None => {
                if self.lines[index].kind == LineKind::Motion && !self.cfg.check_mode {
                    self.maybe_running.push_back(index);
                    while self.maybe_running.len() > self.cfg.planner_blocks + self.cfg.segment_buffer + 1 {
                        self.maybe_running.pop_front();
                    }
                }
                self.events.push_back(Event::Acked { index });
            }
            Some(code) => {
                if !self.cfg.check_mode {
                    self.halt_with(Halt::Error { index, code });
                }
                self.events.push_back(Event::Rejected { index, code });
            }
        }
        if !self.stopping {
            self.mark_completed();
        }
    }

    fn mark_completed(&mut self) {
        let done = match self.maybe_running.front() {
            Some(&oldest) => oldest.checked_sub(1),
            None => self.acked.checked_sub(1),
        };
        if done > self.completed {
            self.completed = done;
        }
    }

    fn halt_with(&mut self, why: Halt) {
        self.stopping = true;
        if self.halt.is_none() || self.halt == Some(Halt::Requested) {
            self.halt = Some(why);
        }
    }

    /// Queues every line the flow control allows now.
    fn fill(&mut self) {
        while self.halt.is_none() && self.next < self.lines.len() {
            let line = &self.lines[self.next];
            let len = line.send.len() + 1;
            let alone_in_flight =
                self.in_flight.front().is_some_and(|&(i, _)| self.lines[i].kind == LineKind::EepromWrite);
            if alone_in_flight {
                break;
            }
            let fits = match self.cfg.mode {
                Mode::SendResponse => self.in_flight.is_empty(),
                Mode::CharacterCounting => self.in_flight_bytes + len <= self.cfg.rx_buffer,
            };
            if !fits || (line.kind == LineKind::EepromWrite && !self.in_flight.is_empty()) {
                break;
            }
            // `$x=` needs Idle (error:8 while the planner still moves): wait for an Idle report
            // after the drain. G10/G28.1/G30.1 make GRBL sync by itself.
            if line.kind == LineKind::EepromWrite && line.send.starts_with('$') && !self.idle_and_drained {
                break;
            }
            self.idle_and_drained = false;
            self.out.extend_from_slice(line.send.as_bytes());
            self.out.push(b'\n');
            self.in_flight.push_back((self.next, len));
            self.in_flight_bytes += len;
            self.max_in_flight = self.max_in_flight.max(self.in_flight_bytes);
            self.bytes_sent += len as u64;
            self.next += 1;
        }
    }

    /// Lines written so far.
    pub fn lines_sent(&self) -> usize {
        self.next
    }

    /// Lines answered (`ok` or `error`), in order: lines `0..lines_acked()`.
    pub fn lines_acked(&self) -> usize {
        self.acked
    }

    /// Index of the last line known completed (all before it too), if any.
    pub fn completed(&self) -> Option<usize> {
        self.completed
    }

    /// Line bytes written so far (realtime bytes not included).
    pub fn bytes_sent(&self) -> u64 {
        self.bytes_sent
    }

    /// Bytes in flight now.
    pub fn in_flight_bytes(&self) -> usize {
        self.in_flight_bytes
    }

    /// Lines in flight now.
    pub fn in_flight_lines(&self) -> usize {
        self.in_flight.len()
    }

    /// The highest byte count ever in flight (never above the RX buffer).
    pub fn max_in_flight(&self) -> usize {
        self.max_in_flight
    }

    /// Why sending stopped, if it did.
    pub fn halt(&self) -> Option<&Halt> {
        self.halt.as_ref()
    }

    /// True when every line was sent and answered, and nothing stopped the job.
    pub fn all_acked(&self) -> bool {
        self.halt.is_none() && self.next == self.lines.len() && self.in_flight.is_empty()
    }

    /// True when every line is known completed.
    pub fn all_completed(&self) -> bool {
        self.lines.is_empty() || self.completed == Some(self.lines.len() - 1)
    }

    /// Welcome lines seen so far.
    pub fn resets(&self) -> usize {
        self.resets
    }

    /// The state of the last status report.
    pub fn last_state(&self) -> Option<MachineState> {
        self.last_state
    }

    /// The machine position of the last status report, mm.
    pub fn last_position(&self) -> Option<[f64; 3]> {
        self.last_position
    }

    /// The last work coordinate offset reported (`WCO:`), mm.
    pub fn last_wco(&self) -> Option<[f64; 3]> {
        self.last_wco
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn job(text: &str) -> Vec<JobLine> {
        prepare_lines(text).unwrap()
    }

    fn feed_bytewise(s: &mut Streamer, bytes: &[u8]) {
        for b in bytes {
            s.on_bytes(&[*b]);
        }
    }

    fn events(s: &mut Streamer) -> Vec<Event> {
        std::iter::from_fn(|| s.poll_event()).collect()
    }

    #[test]
    fn prepare_strips_comments_and_space_and_refuses_what_grbl_rejects() {
        let lines = job("; header\nG21 G90 (mm)\n\n%\ng1 x1.5 y2 f100 ; burn\n$32=1\nG10 L20 P1 X0\nG28.1\nG4 P0.01\n");
        let sends: Vec<&str> = lines.iter().map(|l| l.send.as_str()).collect();
        assert_eq!(sends, ["G21G90", "G1X1.5Y2F100", "$32=1", "G10L20P1X0", "G28.1", "G4P0.01"]);
        assert_eq!(lines[0].number, 2);
        assert_eq!(lines[1].number, 5);
        let kinds: Vec<LineKind> = lines.iter().map(|l| l.kind).collect();
        use LineKind::*;
        assert_eq!(kinds, [Other, Motion, EepromWrite, EepromWrite, EepromWrite, Other]);
        assert_eq!(classify("$J=G91X1F100"), Other);
        assert_eq!(classify("$X"), Other);
        assert_eq!(classify("$N0=G54"), EepromWrite);
        assert_eq!(classify("G010L02P1X0"), EepromWrite);
        let long = format!("G1X{}", "1".repeat(80));
        let bad = prepare_lines(&format!("G21\nG92X0Y2.14748E+06\n{long}\n(open\n")).unwrap_err();
        assert_eq!(bad.iter().map(|b| b.number).collect::<Vec<_>>(), [2, 3, 4]);
        assert!(bad[0].reason.contains("exponent"), "{}", bad[0].reason);
        assert!(bad[1].reason.contains("83 characters"), "{}", bad[1].reason);
    }

    #[test]
    fn character_counting_exchange_is_byte_exact() {
        // 10 lines of 16 bytes: 8 fill the 128-byte buffer exactly, the 9th waits for the first ok.
        let text: String = (0..10).map(|i| format!("G1 X{i}0.000 Y5.000\n")).collect();
        let mut s = Streamer::new(StreamConfig::default(), job(&text));
        let first = s.take_output();
        let expect: String = (0..8).map(|i| format!("G1X{i}0.000Y5.000\n")).collect();
        assert_eq!(String::from_utf8(first).unwrap(), expect);
        assert_eq!(s.in_flight_bytes(), 128);
        s.realtime(b'?');
        assert_eq!(s.take_output(), b"?", "realtime bytes go out at once and are not counted");
        assert_eq!(s.in_flight_bytes(), 128);
        feed_bytewise(&mut s, b"o");
        assert!(s.take_output().is_empty(), "half an ok frees nothing");
        feed_bytewise(&mut s, b"k\r\n");
        assert_eq!(s.take_output(), b"G1X80.000Y5.000\n");
        assert_eq!(events(&mut s), [Event::Acked { index: 0 }]);
        feed_bytewise(&mut s, b"ok\r\nerror");
        assert_eq!(String::from_utf8(s.take_output()).unwrap(), "G1X90.000Y5.000\n");
        assert_eq!(s.lines_sent(), 10);
        assert_eq!(s.max_in_flight(), 128);
        feed_bytewise(&mut s, b":20\r\n");
        assert_eq!(s.halt(), Some(&Halt::Error { index: 2, code: 20 }));
        feed_bytewise(&mut s, &b"ok\r\n".repeat(7));
        assert_eq!(s.lines_acked(), 10);
        assert_eq!(s.in_flight_bytes(), 0);
        assert_eq!(s.bytes_sent(), 160);
    }

    #[test]
    fn send_response_keeps_one_line_in_flight() {
        let cfg = StreamConfig { mode: Mode::SendResponse, ..StreamConfig::default() };
        let mut s = Streamer::new(cfg, job("G21\nG90\nM5\n"));
        assert_eq!(s.take_output(), b"G21\n");
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.take_output(), b"G90\n");
        s.on_bytes(b"ok\r\nok\r\n");
        assert_eq!(s.take_output(), b"M5\n");
        assert_eq!(events(&mut s).last(), Some(&Event::Stray("ok".into())), "an ok for nothing in flight is reported");
        s.on_bytes(b"ok\r\n");
        assert!(s.all_acked());
        assert_eq!(s.max_in_flight(), 4);
    }

    #[test]
    fn eeprom_writes_go_alone_after_the_buffer_drained() {
        let mut s = Streamer::new(StreamConfig::default(), job("G21\nG90\n$32=1\nG10 L20 P1 X0\nM5\n"));
        assert_eq!(s.take_output(), b"G21\nG90\n", "the setting waits for the buffer to drain");
        s.on_bytes(b"ok\r\n");
        assert!(s.take_output().is_empty());
        s.on_bytes(b"ok\r\n");
        assert!(s.take_output().is_empty(), "`$x=` also waits for an Idle report (error:8 while moving)");
        s.on_bytes(b"<Run|MPos:0.000,0.000,0.000|FS:0,0>\r\n");
        assert!(s.take_output().is_empty());
        s.on_bytes(b"<Idle|MPos:0.000,0.000,0.000|FS:0,0>\r\n");
        assert_eq!(s.take_output(), b"$32=1\n");
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.take_output(), b"G10L20P1X0\n", "alone again; GRBL syncs G10 itself");
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.take_output(), b"M5\n");
    }

    #[test]
    fn an_error_halts_sending_and_names_the_line() {
        let mut s = Streamer::new(StreamConfig::default(), job("G21\nG5\nG1X1F100\nG1X2\n"));
        assert_eq!(s.take_output(), b"G21\nG5\nG1X1F100\nG1X2\n");
        s.on_bytes(b"ok\r\nerror:20\r\nok\r\n");
        assert_eq!(s.halt(), Some(&Halt::Error { index: 1, code: 20 }));
        let ev = events(&mut s);
        assert_eq!(ev[1], Event::Rejected { index: 1, code: 20 });
        assert_eq!(s.lines()[1].number, 2);
        assert_eq!(s.lines_acked(), 3, "later buffered lines keep being answered");
    }

    #[test]
    fn check_mode_collects_errors_without_halting() {
        let cfg = StreamConfig { check_mode: true, ..StreamConfig::default() };
        let mut s = Streamer::new(cfg, job("G21\nG5\nG1X1F100\n"));
        s.take_output();
        s.on_bytes(b"ok\r\nerror:20\r\nok\r\n");
        assert!(s.halt().is_none());
        assert!(s.all_acked());
        assert_eq!(s.completed(), Some(2), "in check mode nothing moves: acknowledged = completed");
    }

    #[test]
    fn completion_follows_the_planner_model_and_idle_status() {
        let text: String =
            std::iter::once("G21\n".to_string()).chain((1..=20).map(|i| format!("G1X{i}F6000\n"))).collect();
        let cfg = StreamConfig { rx_buffer: 1024, planner_blocks: 3, segment_buffer: 0, ..StreamConfig::default() };
        let mut s = Streamer::new(cfg, job(&text));
        s.take_output();
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.completed(), Some(0), "a non-motion line completes when acknowledged");
        s.on_bytes(&b"ok\r\n".repeat(4));
        assert_eq!(s.completed(), Some(0), "4 motion lines acknowledged: all may still be in a 3+1 block planner");
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.completed(), Some(1), "the 5th pushes the first out");
        s.on_bytes(b"<Run|MPos:3.000,0.000,0.000|FS:6000,0>\r\n");
        assert_eq!(s.completed(), Some(1));
        s.on_bytes(b"<Idle|MPos:5.000,0.000,0.000|FS:0,0>\r\n");
        assert_eq!(s.completed(), Some(5), "idle: everything acknowledged ran");
        assert_eq!(s.last_position(), Some([5.0, 0.0, 0.0]));
        s.stop();
        s.on_bytes(b"ok\r\n<Idle|MPos:5.000,0.000,0.000|FS:0,0>\r\n");
        assert_eq!(s.completed(), Some(5), "after a stop began, nothing more completes");
    }

    #[test]
    fn the_completion_window_counts_the_segment_buffer_too() {
        // GRBL 1.1 frees a block into the stepper's segment buffer: with 3 planner blocks and a
        // 2-segment buffer, the last 3 + 2 + 1 acknowledged motion lines may still run.
        let text: String = (1..=10).map(|i| format!("G1X{i}F6000\n")).collect();
        let cfg = StreamConfig { rx_buffer: 1024, planner_blocks: 3, segment_buffer: 2, ..StreamConfig::default() };
        let mut s = Streamer::new(cfg, job(&text));
        s.take_output();
        s.on_bytes(&b"ok\r\n".repeat(6));
        assert_eq!(s.completed(), None, "6 acknowledged motions: all may still run");
        s.on_bytes(b"ok\r\n");
        assert_eq!(s.completed(), Some(0), "the 7th pushes the first out of the window");
        assert_eq!(StreamConfig::default().segment_buffer, SEGMENT_BUFFER);
        assert_eq!(SEGMENT_BUFFER, 6);
    }

    #[test]
    fn damaged_replies() {
        let mut s = Streamer::new(StreamConfig::default(), job("G21\nG90\nG91\nG90\n"));
        s.take_output();
        // Bit 0 flipped in 'k' and in '\n' (0x0b): still one ok each; a damaged status is noise.
        feed_bytewise(&mut s, b"oj\r\x0bok\r\n<Hdle|MPos:0,0,0>\r\n");
        assert_eq!(s.lines_acked(), 2);
        let ev = events(&mut s);
        assert_eq!(ev[0], Event::DamagedOk("oj".into()));
        assert!(matches!(ev.last(), Some(Event::Noise(_))));
        assert!(s.halt().is_none());
        // A damaged line that may have been an error: halt, the count is unknown.
        feed_bytewise(&mut s, b"errnr:20\r\n");
        assert_eq!(s.halt(), Some(&Halt::Unreadable("errnr:20".into())));
        assert_eq!(s.lines_acked(), 2);
    }

    #[test]
    fn unexpected_welcome_halts_and_clears_the_count() {
        let mut s = Streamer::new(StreamConfig::default(), job("G21\nG1X1F100\nG1X2\n"));
        s.take_output();
        s.on_bytes(b"ok\r\n\r\nGrbl 1.1h ['$' for help]\r\n");
        assert_eq!(s.halt(), Some(&Halt::Reset));
        assert_eq!(s.in_flight_bytes(), 0);
        assert_eq!(events(&mut s).last(), Some(&Event::Reset("1.1h".into())));
        // Our own reset is expected: no Reset halt on a streamer stopped by request.
        let mut t = Streamer::new(StreamConfig::default(), job("G21\n"));
        t.take_output();
        t.expect_reset();
        t.on_bytes(b"\r\nGrbl 1.1h ['$' for help]\r\n");
        assert_eq!(t.halt(), Some(&Halt::Requested));
    }

    #[test]
    fn critical_alarm_halts_and_the_stray_ok_after_reset_completes_nothing() {
        let text: String = (1..=4).map(|i| format!("G1X{i}F100\n")).collect();
        let mut s = Streamer::new(StreamConfig::default(), job(&text));
        s.take_output();
        s.on_bytes(b"ok\r\nALARM:1\r\n[MSG:Reset to continue]\r\n");
        assert_eq!(s.halt(), Some(&Halt::Alarm(1)));
        s.realtime(0x18);
        s.expect_reset();
        assert_eq!(s.take_output(), [0x18]);
        s.on_bytes(b"ok\r\n\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\n<Idle|MPos:0,0,0>\r\n");
        assert_eq!(s.completed(), None, "the aborted lines are not completed");
        assert_eq!(s.halt(), Some(&Halt::Alarm(1)), "the first reason stays");
    }
}
