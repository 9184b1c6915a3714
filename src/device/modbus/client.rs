//! The Modbus client as a pure state machine: no I/O, no clock, no threads. The driver around it
//! ([`super::transport::Connection`]) moves bytes and time in:
//!
//! - [`Client::start`] queues one request (Modbus serial lines are half-duplex: one at a time);
//! - [`Client::poll_transmit`] hands out the frame to write once the line may be written
//!   (on RTU, after 3.5 character times of silence since the last byte seen or sent);
//! - [`Client::on_bytes`] takes what the link received, [`Client::on_tick`] lets time pass
//!   (reply timeout, silence inside a frame);
//! - [`Client::poll_result`] gives the request's outcome; [`Client::next_deadline`] says when the
//!   driver must call again at the latest.
//!
//! Failures that a second try can fix (no reply, a garbled, truncated or wrong reply) are retried
//! up to `retries` times; an exception reply is the device's answer and is not retried.

use super::frame::{decode, encode, reply_length, FrameLength, Framing, Request, Response};
use super::ModbusError;
use std::time::{Duration, Instant};

/// How the client frames, times and retries its requests.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ClientConfig {
    /// RTU or TCP framing.
    pub framing: Framing,
    /// The unit (slave) id every request goes to.
    pub unit: u8,
    /// How long to wait for a complete reply after sending, per attempt.
    pub response_timeout: Duration,
    /// Attempts after the first, on a timeout or a broken reply.
    pub retries: u32,
    /// RTU: the silence required before sending (3.5 character times; see [`rtu_frame_gap`]).
    pub frame_gap: Duration,
    /// RTU: a silence this long inside a reply ends it as truncated. Longer than 3.5 character
    /// times on purpose: USB serial adapters deliver bytes in bursts 1-16 ms apart.
    pub byte_timeout: Duration,
}

impl ClientConfig {
    /// RTU framing at `baud` with `bits_per_char` bits a character (11 for Modbus RTU: start, 8
    /// data, parity or a second stop bit, stop).
    pub fn rtu(unit: u8, baud: u32, bits_per_char: u32, response_timeout: Duration, retries: u32) -> Self {
        let frame_gap = rtu_frame_gap(baud, bits_per_char);
        Self {
            framing: Framing::Rtu,
            unit,
            response_timeout,
            retries,
            frame_gap,
            byte_timeout: (frame_gap * 4).max(Duration::from_millis(50)),
        }
    }

    /// TCP framing (no inter-frame timing: the MBAP header says each reply's length).
    pub fn tcp(unit: u8, response_timeout: Duration, retries: u32) -> Self {
        Self {
            framing: Framing::Tcp,
            unit,
            response_timeout,
            retries,
            frame_gap: Duration::ZERO,
            byte_timeout: response_timeout,
        }
    }
}

/// The RTU inter-frame silence: 3.5 character times, or the fixed 1.75 ms the specification sets
/// above 19200 baud (Modbus over serial line v1.02, §2.5.1.1).
pub fn rtu_frame_gap(baud: u32, bits_per_char: u32) -> Duration {
    if baud > 19200 {
        Duration::from_micros(1750)
    } else {
        Duration::from_secs_f64(3.5 * f64::from(bits_per_char) / f64::from(baud.max(1)))
    }
}

#[derive(Debug)]
enum Phase {
    /// Waiting for the line to be free (RTU silence) to send attempt `attempt + 1`.
    ReadyToSend,
    /// Sent; waiting for the reply until `deadline`.
    AwaitingReply { deadline: Instant },
}

#[derive(Debug)]
struct Transaction {
    request: Request,
    transaction_id: u16,
    frame: Vec<u8>,
    attempts: u32,
    phase: Phase,
}

/// Counters for diagnostics.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ClientStats {
    /// Frames handed out by [`Client::poll_transmit`] (retries included).
    pub frames_sent: u64,
    /// Attempts that failed and were retried.
    pub retries: u64,
    /// Bytes received while no reply was expected (dropped).
    pub stray_bytes: u64,
}

/// The Modbus client state machine (see the module docs).
#[derive(Debug)]
pub struct Client {
    config: ClientConfig,
    next_transaction_id: u16,
    current: Option<Transaction>,
    rx: Vec<u8>,
    last_activity: Option<Instant>,
    result: Option<Result<Response, ModbusError>>,
    stats: ClientStats,
}

impl Client {
    /// A client with nothing in flight.
    pub fn new(config: ClientConfig) -> Self {
        Self {
            config,
            next_transaction_id: 1,
            current: None,
            rx: Vec::new(),
            last_activity: None,
            result: None,
            stats: ClientStats::default(),
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ClientConfig {
        &self.config
    }

    /// The counters so far.
    pub fn stats(&self) -> &ClientStats {
        &self.stats
    }

    /// Whether no request is in flight and no result is waiting to be taken.
    pub fn is_idle(&self) -> bool {
        self.current.is_none() && self.result.is_none()
    }

    /// Queues `request`. Errors: [`ModbusError::Busy`] while another request is in flight or its
    /// result has not been taken; [`ModbusError::Request`] for counts outside the protocol.
    pub fn start(&mut self, request: Request) -> Result<(), ModbusError> {
        if !self.is_idle() {
            return Err(ModbusError::Busy);
        }
        let transaction_id = self.next_transaction_id;
        self.next_transaction_id = self.next_transaction_id.wrapping_add(1);
        let frame = encode(self.config.framing, self.config.unit, transaction_id, &request)?;
        self.current = Some(Transaction { request, transaction_id, frame, attempts: 0, phase: Phase::ReadyToSend });
        Ok(())
    }

    /// The frame to write now, if the line may be written (`None` otherwise; see
    /// [`Client::next_deadline`] for when to ask again).
    pub fn poll_transmit(&mut self, now: Instant) -> Option<Vec<u8>> {
        let t = self.current.as_mut()?;
        if !matches!(t.phase, Phase::ReadyToSend) {
            return None;
        }
        if let Some(last) = self.last_activity {
            if now < last + self.config.frame_gap {
                return None;
            }
        }
        // On TCP a new attempt gets a new transaction id, so a late reply to the old one is
        // recognised and dropped instead of being taken for the new one's.
        if t.attempts > 0 && self.config.framing == Framing::Tcp {
            t.transaction_id = self.next_transaction_id;
            self.next_transaction_id = self.next_transaction_id.wrapping_add(1);
            t.frame = encode(self.config.framing, self.config.unit, t.transaction_id, &t.request).ok()?;
        }
        t.attempts += 1;
        t.phase = Phase::AwaitingReply { deadline: now + self.config.response_timeout };
        self.rx.clear();
        self.last_activity = Some(now);
        self.stats.frames_sent += 1;
        Some(t.frame.clone())
    }

    /// Takes bytes the link received at `now`.
    pub fn on_bytes(&mut self, now: Instant, bytes: &[u8]) {
        if bytes.is_empty() {
            return;
        }
        self.last_activity = Some(now);
        let awaiting = matches!(self.current, Some(Transaction { phase: Phase::AwaitingReply { .. }, .. }));
        if !awaiting {
            // Late bytes of an abandoned reply, or noise: dropped, but they keep the line busy.
            self.stats.stray_bytes += bytes.len() as u64;
            return;
        }
        self.rx.extend_from_slice(bytes);
        self.try_complete();
    }

    /// Lets time pass: fails the attempt whose reply did not come in time, or whose reply stopped
    /// halfway (RTU: silence longer than the byte timeout).
    pub fn on_tick(&mut self, now: Instant) {
        let Some(t) = &self.current else { return };
        let Phase::AwaitingReply { deadline } = t.phase else { return };
        let stalled = self.config.framing == Framing::Rtu
            && !self.rx.is_empty()
            && self.last_activity.is_some_and(|last| now >= last + self.config.byte_timeout);
        if now >= deadline || stalled {
            let error = if self.rx.is_empty() {
                ModbusError::Timeout {
                    unit: self.config.unit,
                    attempts: t.attempts,
                    timeout: self.config.response_timeout,
                }
            } else {
                let expected = match reply_length(self.config.framing, self.config.unit, &t.request, &self.rx) {
                    FrameLength::Known(n) => format!("{n}"),
                    _ => "more".to_string(),
                };
                ModbusError::Malformed(format!(
                    "truncated reply: {} of {expected} bytes ({}), then silence",
                    self.rx.len(),
                    hex(&self.rx)
                ))
            };
            self.attempt_failed(error);
        }
    }

    /// The outcome of the request, once there is one (taking it makes the client idle).
    pub fn poll_result(&mut self) -> Option<Result<Response, ModbusError>> {
        self.result.take()
    }

    /// The latest time the driver must call [`Client::on_tick`] or [`Client::poll_transmit`]
    /// again (`None` when idle).
    pub fn next_deadline(&self) -> Option<Instant> {
        let t = self.current.as_ref()?;
        match t.phase {
            Phase::ReadyToSend => Some(self.last_activity.map_or_else(Instant::now, |l| l + self.config.frame_gap)),
            Phase::AwaitingReply { deadline } => {
                if self.config.framing == Framing::Rtu && !self.rx.is_empty() {
                    let stall = self.last_activity.map(|l| l + self.config.byte_timeout);
                    Some(stall.map_or(deadline, |s| s.min(deadline)))
                } else {
                    Some(deadline)
                }
            }
        }
    }

    fn try_complete(&mut self) {
        let framing = self.config.framing;
        let unit = self.config.unit;
        loop {
            let Some(t) = &self.current else { return };
            match reply_length(framing, unit, &t.request, &self.rx) {
                FrameLength::NeedMore => return,
                FrameLength::Broken(e) => {
                    self.attempt_failed(e);
                    return;
                }
                FrameLength::Known(n) if self.rx.len() < n => return,
                FrameLength::Known(n) => {
                    let frame: Vec<u8> = self.rx.drain(..n).collect();
                    if framing == Framing::Tcp {
                        let tid = u16::from_be_bytes([frame[0], frame[1]]);
                        if tid != t.transaction_id {
                            // A reply to an earlier attempt that timed out: not this one's.
                            self.stats.stray_bytes += frame.len() as u64;
                            continue;
                        }
                    }
                    let outcome = decode(framing, unit, t.transaction_id, &t.request, &frame);
                    match outcome {
                        Ok(response) => self.finish(Ok(response)),
                        Err(e @ ModbusError::Exception { .. }) => self.finish(Err(e)),
                        Err(e) => self.attempt_failed(e),
                    }
                    // Anything after the reply on an RTU line is noise; drop it.
                    self.stats.stray_bytes += self.rx.len() as u64;
                    self.rx.clear();
                    return;
                }
            }
        }
    }

    fn attempt_failed(&mut self, error: ModbusError) {
        self.rx.clear();
        let Some(t) = self.current.as_mut() else { return };
        if t.attempts <= self.config.retries {
            self.stats.retries += 1;
            t.phase = Phase::ReadyToSend;
            return;
        }
        let error = match error {
            ModbusError::Timeout { unit, timeout, .. } => ModbusError::Timeout { unit, attempts: t.attempts, timeout },
            ModbusError::Malformed(m) if t.attempts > 1 => {
                ModbusError::Malformed(format!("{m} (after {} attempts)", t.attempts))
            }
            other => other,
        };
        self.finish(Err(error));
    }

    fn finish(&mut self, outcome: Result<Response, ModbusError>) {
        self.current = None;
        self.result = Some(outcome);
    }
}

/// Bytes as `01 03 00 0A`, at most 32 of them.
pub fn hex(bytes: &[u8]) -> String {
    let mut s: Vec<String> = bytes.iter().take(32).map(|b| format!("{b:02X}")).collect();
    if bytes.len() > 32 {
        s.push("...".into());
    }
    s.join(" ")
}
