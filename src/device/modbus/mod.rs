//! Auxiliary peripherals over Modbus: air assist, exhaust, chiller and interlocks on RS-485 relay/IO
//! modules (RTU) or Modbus TCP gateways.
//!
//! Layers, bottom up, each usable on its own:
//! - [`frame`]: requests encoded with `rmodbus`, replies checked strictly, CRC-16 (pure functions);
//! - [`client`]: the client state machine (`start`, `poll_transmit`, `on_bytes`, `on_tick`,
//!   `poll_result`): timeouts, bounded retries, RTU inter-frame timing; no I/O;
//! - [`transport`]: byte links (TCP, serial) and [`Connection`], the blocking driver;
//! - [`peripherals`]: [`Peripherals`], the named points of a profile's `[peripherals]` section
//!   and the job integration API the GRBL job driver calls (`preflight`, `start_job`, `poll`,
//!   `end_job`).

pub mod client;
pub mod frame;
pub mod peripherals;
pub mod transport;

pub use client::{Client, ClientConfig};
pub use frame::{Framing, Request, Response};
pub use peripherals::{Fault, Peripherals, PointValue, Rundown, Status};
pub use transport::{ByteLink, Connection, SerialLink, TcpLink};

use std::fmt;
use std::time::Duration;

/// Why a Modbus request failed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ModbusError {
    /// The device answered with an exception (e.g. 0x02 illegal data address: no such point).
    Exception {
        /// The request's function code.
        function: u8,
        /// The exception code.
        code: u8,
    },
    /// No (complete) reply within the timeout, on every attempt.
    Timeout {
        /// The unit asked.
        unit: u8,
        /// How many times the request was sent.
        attempts: u32,
        /// The timeout per attempt.
        timeout: Duration,
    },
    /// An RTU reply whose CRC does not match its bytes (line noise, wrong baud or parity).
    Crc {
        /// The CRC computed over the bytes.
        expected: u16,
        /// The CRC the reply carried.
        found: u16,
    },
    /// A reply that is not a reply to the request: garbage, truncated, wrong unit or function.
    Malformed(String),
    /// The request itself is invalid (count out of the protocol's range).
    Request(String),
    /// Another request is still in flight.
    Busy,
    /// The link failed (cannot open, connection refused or closed).
    Io(String),
}

impl fmt::Display for ModbusError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModbusError::Exception { function, code } => write!(
                f,
                "device answered {} with exception {code:#04x} ({})",
                frame::function_name(*function),
                frame::exception_name(*code)
            ),
            ModbusError::Timeout { unit, attempts, timeout } => write!(
                f,
                "no reply from unit {unit} within {} ms ({attempts} attempt{})",
                timeout.as_millis(),
                if *attempts == 1 { "" } else { "s" }
            ),
            ModbusError::Crc { expected, found } => {
                write!(
                    f,
                    "reply CRC {found:#06x} does not match its bytes (CRC {expected:#06x}): check baud and parity"
                )
            }
            ModbusError::Malformed(m) => write!(f, "bad reply: {m}"),
            ModbusError::Request(m) => write!(f, "invalid request: {m}"),
            ModbusError::Busy => f.write_str("a request is already in flight"),
            ModbusError::Io(m) => f.write_str(m),
        }
    }
}

impl std::error::Error for ModbusError {}

impl From<ModbusError> for crate::Error {
    fn from(e: ModbusError) -> Self {
        crate::Error::other(format!("modbus: {e}"))
    }
}
