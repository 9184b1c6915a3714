//! The named peripheral points of a profile's `[peripherals]` section, and the job integration
//! API the GRBL job driver (`edgelit send` / `run`) calls around a job:
//!
//! ```text
//! let mut p = Peripherals::connect(&config)?;   // opens the link (TCP connects on first use)
//! p.start_job()?;              // preflight (every interlock, every limit), then every coil on
//! loop {                       // while streaming, every POLL_INTERVAL (2 Hz)
//!     if let Err(fault) = p.poll() { /* feed hold, laser off, report fault (names point + value) */ }
//! }
//! let rundown = p.end_job()?;  // coils off except the exhaust, which runs on for exhaust_after_s
//! p.finish_rundown_in_background(rundown);   // or: sleep until rundown.deadline, p.finish_rundown()
//! ```
//!
//! A point that cannot be read is a fault too (a silent chiller is not a cool one): the job must
//! not start or go on without every interlock read true.

use super::transport::Connection;
use super::ModbusError;
use crate::error::{Error, Result};
use crate::profile::fmt_num;
use crate::profile::peripherals::{PeripheralsConfig, Point, PointKind};
use serde::Serialize;
use std::collections::BTreeMap;
use std::fmt;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How often the job driver should call [`Peripherals::poll`] while a job runs (2 Hz).
pub const POLL_INTERVAL: Duration = Duration::from_millis(500);
/// The coil that keeps running for `exhaust_after_s` after a job.
pub const EXHAUST_POINT: &str = "exhaust";
/// The pseudo point name faults of the link itself carry.
pub const LINK_POINT: &str = "link";

/// A point's value: a bit for coils and discrete inputs, the scaled number for registers.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(untagged)]
pub enum PointValue {
    /// A coil or discrete input.
    Bool(bool),
    /// A register times its scale.
    Number(f64),
}

impl fmt::Display for PointValue {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PointValue::Bool(b) => write!(f, "{b}"),
            PointValue::Number(v) => f.write_str(&fmt_num(round_for_display(*v))),
        }
    }
}

/// Rounds away binary noise from `raw × 0.1` (`26.700000000000003` → `26.7`).
fn round_for_display(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

/// Something that must stop a job or keep it from starting.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Fault {
    /// The point that failed (or [`LINK_POINT`] when the link itself failed).
    pub point: String,
    /// The value it read, when it could be read.
    pub value: Option<PointValue>,
    /// Why it is a fault, naming the limit or rule.
    pub reason: String,
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.point, self.reason)
    }
}

impl From<Fault> for Error {
    fn from(f: Fault) -> Self {
        Error::refused(format!("peripheral fault: {f}"))
    }
}

/// Every point's value (`None` where it could not be read) and every fault, at one moment.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    /// Values by point name.
    pub points: BTreeMap<String, Option<PointValue>>,
    /// Every fault found, in point-name order (link faults first).
    pub faults: Vec<Fault>,
}

impl Status {
    /// Whether nothing is wrong.
    pub fn ok(&self) -> bool {
        self.faults.is_empty()
    }

    /// The first fault, if any.
    fn first_fault(&self) -> Option<Fault> {
        self.faults.first().cloned()
    }
}

/// The exhaust run-on after a job: switch the exhaust off at `deadline`.
#[derive(Debug, Clone, PartialEq, Eq)]
#[must_use = "the exhaust stays on until finish_rundown is called"]
pub struct Rundown {
    /// When the exhaust should go off.
    pub deadline: Instant,
    /// The exhaust coil's address, if the profile has an `exhaust` coil that is still on.
    exhaust_address: Option<u16>,
}

/// The peripherals of one machine: a Modbus connection and the profile's points.
pub struct Peripherals {
    config: PeripheralsConfig,
    connection: Connection,
}

impl Peripherals {
    /// Opens the link the section names. Errors: a serial port that cannot be opened (exit 1).
    pub fn connect(config: &PeripheralsConfig) -> Result<Peripherals> {
        let connection = Connection::open(config).map_err(Error::from)?;
        Ok(Self::with_connection(config.clone(), connection))
    }

    /// Uses an already open connection (a pty or an in-process link in tests).
    pub fn with_connection(config: PeripheralsConfig, connection: Connection) -> Peripherals {
        Peripherals { config, connection }
    }

    /// The section this was made from.
    pub fn config(&self) -> &PeripheralsConfig {
        &self.config
    }

    /// The connection (for direct requests and diagnostics).
    pub fn connection(&mut self) -> &mut Connection {
        &mut self.connection
    }

    /// Reads every point and checks every rule (interlocks true, registers within min/max).
    /// Never fails: what cannot be read is `None` plus a fault. Consecutive addresses of one kind
    /// are read in one request; after a link failure (timeout, I/O) the rest is not tried.
    pub fn status(&mut self) -> Status {
        let mut points: BTreeMap<String, Option<PointValue>> =
            self.config.points.keys().map(|name| (name.clone(), None)).collect();
        let mut faults = Vec::new();
        for run in runs(&self.config.points) {
            let first = run.points[0].1;
            let count = run.points.len() as u16;
            let read = match run.kind {
                PointKind::Coil => self.connection.read_coils(first.address, count).map(bits_to_values),
                PointKind::DiscreteInput => {
                    self.connection.read_discrete_inputs(first.address, count).map(bits_to_values)
                }
                PointKind::InputRegister => {
                    self.connection.read_input_registers(first.address, count).map(|r| scale(&r, &run.points))
                }
                PointKind::HoldingRegister => {
                    self.connection.read_holding_registers(first.address, count).map(|r| scale(&r, &run.points))
                }
            };
            match read {
                Ok(values) => {
                    for ((name, _), value) in run.points.iter().zip(values) {
                        points.insert(name.to_string(), Some(value));
                    }
                }
                Err(e @ (ModbusError::Timeout { .. } | ModbusError::Io(_))) => {
                    // I/O messages already name the link.
                    let reason = match e {
                        ModbusError::Io(m) => m,
                        e => format!("{}: {e}", self.connection.describe()),
                    };
                    faults.insert(0, Fault { point: LINK_POINT.into(), value: None, reason });
                    break;
                }
                Err(e) => {
                    for (name, point) in &run.points {
                        let reason = format!("cannot read {} {}: {e}", point.kind, point.address);
                        faults.push(Fault { point: name.to_string(), value: None, reason });
                    }
                }
            }
        }
        for (name, point) in &self.config.points {
            if let Some(Some(value)) = points.get(name) {
                if let Some(reason) = rule_broken(point, *value) {
                    faults.push(Fault { point: name.clone(), value: Some(*value), reason });
                }
            }
        }
        let link_faults = faults.iter().take_while(|f| f.point == LINK_POINT).count();
        faults[link_faults..].sort_by(|a, b| a.point.cmp(&b.point));
        Status { points, faults }
    }

    /// Before the first motion line: every interlock and limit must hold. `Err` is the first
    /// fault (its text is the exact reason to refuse the job); `Ok` the status read.
    pub fn preflight(&mut self) -> std::result::Result<Status, Fault> {
        let status = self.status();
        match status.first_fault() {
            Some(fault) => Err(fault),
            None => Ok(status),
        }
    }

    /// [`Peripherals::preflight`], then every coil on (air assist, exhaust). `Err`: the refusal
    /// reason, or the coil that could not be switched (the job must not start).
    pub fn start_job(&mut self) -> std::result::Result<Status, Fault> {
        let status = self.preflight()?;
        let coils: Vec<(String, u16)> = self.coils().collect();
        for (name, address) in coils {
            self.switch(&name, address, true)?;
        }
        Ok(status)
    }

    /// During the job (at [`POLL_INTERVAL`]): `Err` is the first fault, naming the point and the
    /// value read; the driver feed-holds with the laser off and reports it.
    pub fn poll(&mut self) -> std::result::Result<Status, Fault> {
        self.preflight()
    }

    /// After the job: every coil off except the exhaust, which stays on for `exhaust_after_s`.
    /// Returns the [`Rundown`] to finish (without blocking) with [`Peripherals::finish_rundown`]
    /// at its deadline, or in the background with [`Peripherals::finish_rundown_in_background`].
    /// With `exhaust_after_s = 0` the exhaust goes off now too.
    pub fn end_job(&mut self) -> std::result::Result<Rundown, Fault> {
        let now = Instant::now();
        let coils: Vec<(String, u16)> = self.coils().collect();
        let mut exhaust_address = None;
        let mut first_error = None;
        // Switch every coil off even when one fails, then report the first failure.
        for (name, address) in coils {
            if name == EXHAUST_POINT && self.config.exhaust_after_s > 0.0 {
                exhaust_address = Some(address);
                continue;
            }
            if let Err(f) = self.switch(&name, address, false) {
                first_error.get_or_insert(f);
            }
        }
        if let Some(f) = first_error {
            return Err(f);
        }
        let deadline = now + Duration::from_secs_f64(self.config.exhaust_after_s);
        Ok(Rundown { deadline, exhaust_address })
    }

    /// Switches the exhaust off now (call at or after `rundown.deadline`).
    pub fn finish_rundown(&mut self, rundown: Rundown) -> std::result::Result<(), Fault> {
        match rundown.exhaust_address {
            Some(address) => self.switch(EXHAUST_POINT, address, false),
            None => Ok(()),
        }
    }

    /// Moves the peripherals to a thread that sleeps until the deadline and switches the exhaust
    /// off; join the handle to learn whether that worked (and to get the peripherals back).
    pub fn finish_rundown_in_background(
        mut self,
        rundown: Rundown,
    ) -> JoinHandle<(Peripherals, std::result::Result<(), Fault>)> {
        std::thread::spawn(move || {
            let wait = rundown.deadline.saturating_duration_since(Instant::now());
            std::thread::sleep(wait);
            let result = self.finish_rundown(rundown);
            (self, result)
        })
    }

    /// Switches the coil `name` and reads it back. Errors (exit 2): no such point, or a point
    /// that is not a coil; (exit 1) the link or device failed.
    pub fn set_coil(&mut self, name: &str, on: bool) -> Result<bool> {
        let point = self.config.point(name).map_err(Error::input)?;
        if point.kind != PointKind::Coil {
            return Err(Error::input(format!(
                "\"{name}\" is a {} point: only coils can be switched on or off",
                point.kind.name()
            )));
        }
        let address = point.address;
        self.connection
            .write_coil(address, on)
            .map_err(|e| Error::from(e).context(format!("{name} (coil {address})")))?;
        let read = self
            .connection
            .read_coils(address, 1)
            .map_err(|e| Error::from(e).context(format!("{name} (coil {address})")))?;
        Ok(read[0])
    }

    fn coils(&self) -> impl Iterator<Item = (String, u16)> + '_ {
        self.config.points.iter().filter(|(_, p)| p.kind == PointKind::Coil).map(|(n, p)| (n.clone(), p.address))
    }

    fn switch(&mut self, name: &str, address: u16, on: bool) -> std::result::Result<(), Fault> {
        self.connection.write_coil(address, on).map_err(|e| Fault {
            point: name.to_string(),
            value: None,
            reason: format!("cannot switch coil {address} {}: {e}", if on { "on" } else { "off" }),
        })
    }
}

/// Why `value` breaks `point`'s rule, if it does.
fn rule_broken(point: &Point, value: PointValue) -> Option<String> {
    match value {
        PointValue::Bool(false) if point.is_interlock() => {
            Some(format!("reads false ({} {} must read true for the laser to fire)", point.kind, point.address))
        }
        PointValue::Number(v) => {
            let shown = PointValue::Number(v);
            if let Some(max) = point.max.filter(|&m| v > m) {
                return Some(format!("{shown} is above max {} ({} {})", fmt_num(max), point.kind, point.address));
            }
            if let Some(min) = point.min.filter(|&m| v < m) {
                return Some(format!("{shown} is below min {} ({} {})", fmt_num(min), point.kind, point.address));
            }
            None
        }
        PointValue::Bool(_) => None,
    }
}

/// Points of one kind at consecutive addresses, read in one request.
struct Run<'a> {
    kind: PointKind,
    points: Vec<(&'a str, &'a Point)>,
}

fn runs(points: &BTreeMap<String, Point>) -> Vec<Run<'_>> {
    let mut sorted: Vec<(&str, &Point)> = points.iter().map(|(n, p)| (n.as_str(), p)).collect();
    sorted.sort_by_key(|(_, p)| (p.kind, p.address));
    let mut out: Vec<Run<'_>> = Vec::new();
    for (name, point) in sorted {
        let limit = if point.kind.is_bit() { 2000 } else { 125 };
        match out.last_mut() {
            Some(run)
                if run.kind == point.kind
                    && run
                        .points
                        .last()
                        .is_some_and(|(_, last)| u32::from(last.address) + 1 == u32::from(point.address))
                    && run.points.len() < limit =>
            {
                run.points.push((name, point))
            }
            _ => out.push(Run { kind: point.kind, points: vec![(name, point)] }),
        }
    }
    out
}

fn bits_to_values(bits: Vec<bool>) -> Vec<PointValue> {
    bits.into_iter().map(PointValue::Bool).collect()
}

fn scale(raw: &[u16], points: &[(&str, &Point)]) -> Vec<PointValue> {
    raw.iter().zip(points).map(|(&r, (_, p))| PointValue::Number(round_for_display(f64::from(r) * p.scale()))).collect()
}
