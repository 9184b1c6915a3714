//! The optional `[peripherals]` section of a machine profile: the Modbus link to the studio's
//! relay/IO modules and chiller, and the named points read and switched around a job.
//!
//! ```toml
//! [peripherals]
//! link = "tcp://127.0.0.1:1502"      # or "rtu:/dev/ttyUSB1?baud=9600&parity=N"
//! unit = 1
//! exhaust_after_s = 30               # optional, default 0: exhaust run-on after the job, seconds
//! # timeout_ms = 500                 # optional: reply timeout per attempt, ms
//! # retries = 2                      # optional: attempts after the first one on a timeout or bad frame
//!
//! [peripherals.points]
//! air_assist = { kind = "coil", address = 0 }
//! exhaust = { kind = "coil", address = 1 }
//! chiller_temp_c = { kind = "input_register", address = 0, scale = 0.1, max = 25.0 }
//! water_flow_ok = { kind = "discrete_input", address = 0 }
//! lid_closed = { kind = "discrete_input", address = 1 }
//! ```
//!
//! Rules (what [`crate::device::modbus::Peripherals`] enforces): a discrete input must read true
//! for a job to start or go on unless it says `required = false`; a register with `min` or `max`
//! must stay within them (after `scale`); coils are outputs the job switches on at its start and
//! off at its end (the one named `exhaust` after `exhaust_after_s`).
//!
//! Link syntax: `tcp://HOST[:PORT]` (port 502 when left out), or
//! `rtu:PATH[?baud=N][&parity=N|E|O][&stop_bits=1|2]` (defaults 9600 baud, no parity, and the
//! Modbus rule for stop bits: 2 without parity, 1 with).

use serde::{Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;

/// The default Modbus TCP port.
pub const DEFAULT_TCP_PORT: u16 = 502;
/// The default RTU baud rate.
pub const DEFAULT_RTU_BAUD: u32 = 9600;
/// The default reply timeout per attempt, ms.
pub const DEFAULT_TIMEOUT_MS: u32 = 500;
/// The default number of attempts after the first.
pub const DEFAULT_RETRIES: u32 = 2;

/// Serial parity of an RTU line.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parity {
    /// No parity bit (`N`).
    None,
    /// Even parity (`E`, the Modbus default in the specification).
    Even,
    /// Odd parity (`O`).
    Odd,
}

impl Parity {
    /// The letter used in link strings.
    pub fn letter(self) -> char {
        match self {
            Parity::None => 'N',
            Parity::Even => 'E',
            Parity::Odd => 'O',
        }
    }
}

/// Where the peripherals are: a Modbus TCP server (or gateway) or an RTU serial line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PeripheralLink {
    /// Modbus TCP to `host:port`.
    Tcp {
        /// Host name or address.
        host: String,
        /// TCP port.
        port: u16,
    },
    /// Modbus RTU on a serial device.
    Rtu {
        /// The device path, e.g. `/dev/ttyUSB1`.
        path: String,
        /// Baud rate.
        baud: u32,
        /// Parity.
        parity: Parity,
        /// Stop bits, 1 or 2.
        stop_bits: u8,
    },
}

impl PeripheralLink {
    /// Parses a link string (see the module docs). `Err` says what is wrong, without the key.
    pub fn parse(text: &str) -> Result<PeripheralLink, String> {
        const EXPECTED: &str = "expected \"tcp://HOST:PORT\" or \"rtu:/dev/PATH?baud=9600&parity=N\"";
        if let Some(rest) = text.strip_prefix("tcp://") {
            let rest = rest.trim_end_matches('/');
            let (host, port) = match rest.rsplit_once(':') {
                // An IPv6 literal in brackets keeps its colons.
                Some((h, p)) if !h.is_empty() && (!h.contains(':') || h.starts_with('[')) => {
                    let port: u16 =
                        p.parse().map_err(|_| format!("\"{text}\": port \"{p}\" is not a number from 1 to 65535"))?;
                    if port == 0 {
                        return Err(format!("\"{text}\": port 0 is not a port (expected 1 to 65535)"));
                    }
                    (h.to_string(), port)
                }
                Some(("", _)) => (String::new(), DEFAULT_TCP_PORT),
                _ => (rest.to_string(), DEFAULT_TCP_PORT),
            };
            if host.is_empty() {
                return Err(format!("\"{text}\": no host ({EXPECTED})"));
            }
            let host = host.trim_start_matches('[').trim_end_matches(']').to_string();
            return Ok(PeripheralLink::Tcp { host, port });
        }
        if let Some(rest) = text.strip_prefix("rtu:") {
            let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
            if path.is_empty() {
                return Err(format!("\"{text}\": no serial device path ({EXPECTED})"));
            }
            let (mut baud, mut parity, mut stop_bits) = (DEFAULT_RTU_BAUD, Parity::None, None);
            for pair in query.split('&').filter(|p| !p.is_empty()) {
                let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
                match k {
                    "baud" => {
                        baud =
                            v.parse().ok().filter(|b| (300..=4_000_000).contains(b)).ok_or_else(|| {
                                format!("\"{text}\": baud \"{v}\" is not a number from 300 to 4000000")
                            })?;
                    }
                    "parity" => {
                        parity = match v {
                            "N" | "n" => Parity::None,
                            "E" | "e" => Parity::Even,
                            "O" | "o" => Parity::Odd,
                            _ => return Err(format!("\"{text}\": parity \"{v}\" is not one of N, E, O")),
                        }
                    }
                    "stop_bits" => {
                        stop_bits = Some(match v {
                            "1" => 1,
                            "2" => 2,
                            _ => return Err(format!("\"{text}\": stop_bits \"{v}\" is not 1 or 2")),
                        })
                    }
                    _ => {
                        return Err(format!("\"{text}\": unknown option \"{k}\" (expected baud, parity, stop_bits)"));
                    }
                }
            }
            // Modbus over serial line, §2.5.1: 11 bits a character, so no parity means 2 stop bits.
            let stop_bits = stop_bits.unwrap_or(if parity == Parity::None { 2 } else { 1 });
            return Ok(PeripheralLink::Rtu { path: path.to_string(), baud, parity, stop_bits });
        }
        Err(format!("\"{text}\" is not a Modbus link ({EXPECTED})"))
    }
}

impl fmt::Display for PeripheralLink {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PeripheralLink::Tcp { host, port } if host.contains(':') => write!(f, "tcp://[{host}]:{port}"),
            PeripheralLink::Tcp { host, port } => write!(f, "tcp://{host}:{port}"),
            PeripheralLink::Rtu { path, baud, parity, stop_bits } => {
                write!(f, "rtu:{path}?baud={baud}&parity={}&stop_bits={stop_bits}", parity.letter())
            }
        }
    }
}

impl Serialize for PeripheralLink {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// What a point is on the Modbus device (the four Modbus data tables).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PointKind {
    /// A read/write bit: a relay output (air assist, exhaust).
    Coil,
    /// A read-only bit: a switch or sensor input (lid, water flow).
    DiscreteInput,
    /// A read-only 16-bit register (a chiller's measured temperature).
    InputRegister,
    /// A read/write 16-bit register.
    HoldingRegister,
}

impl PointKind {
    /// The TOML spelling: `coil`, `discrete_input`, `input_register`, `holding_register`.
    pub fn name(self) -> &'static str {
        match self {
            PointKind::Coil => "coil",
            PointKind::DiscreteInput => "discrete_input",
            PointKind::InputRegister => "input_register",
            PointKind::HoldingRegister => "holding_register",
        }
    }

    /// Whether the point holds a bit (coil, discrete input) rather than a register.
    pub fn is_bit(self) -> bool {
        matches!(self, PointKind::Coil | PointKind::DiscreteInput)
    }
}

impl fmt::Display for PointKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.name().replace('_', " "))
    }
}

/// One named point of the peripherals.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Point {
    /// The Modbus table the point lives in.
    pub kind: PointKind,
    /// The 0-based address in that table (the on-the-wire address, not a 1-based "40001" number).
    pub address: u16,
    /// Registers only: the value is `raw × scale` (e.g. 0.1 for a temperature in tenths of °C).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub scale: Option<f64>,
    /// Registers only: the lowest allowed scaled value during a job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min: Option<f64>,
    /// Registers only: the highest allowed scaled value during a job.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max: Option<f64>,
    /// Discrete inputs only: whether the input must read true for a job to start or go on
    /// (default true).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub required: Option<bool>,
}

impl Point {
    /// The register scale (1 when not given).
    pub fn scale(&self) -> f64 {
        self.scale.unwrap_or(1.0)
    }

    /// Whether this is a discrete input a job needs to read true.
    pub fn is_interlock(&self) -> bool {
        self.kind == PointKind::DiscreteInput && self.required.unwrap_or(true)
    }
}

/// The validated `[peripherals]` section.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PeripheralsConfig {
    /// Where the Modbus device is.
    pub link: PeripheralLink,
    /// The Modbus unit (slave) id.
    pub unit: u8,
    /// How long the exhaust keeps running after a job, seconds.
    pub exhaust_after_s: f64,
    /// Reply timeout per attempt, ms.
    pub timeout_ms: u32,
    /// Attempts after the first one, on a timeout or a broken reply.
    pub retries: u32,
    /// The named points, by name.
    pub points: BTreeMap<String, Point>,
}

impl PeripheralsConfig {
    /// The point called `name`, or an error listing the names there are.
    pub fn point(&self, name: &str) -> Result<&Point, String> {
        self.points.get(name).ok_or_else(|| {
            let names: Vec<&str> = self.points.keys().map(String::as_str).collect();
            format!("no peripheral point named \"{name}\" (points: {})", names.join(", "))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn link_strings_parse_with_defaults() {
        assert_eq!(
            PeripheralLink::parse("tcp://127.0.0.1:1502"),
            Ok(PeripheralLink::Tcp { host: "127.0.0.1".into(), port: 1502 })
        );
        assert_eq!(
            PeripheralLink::parse("tcp://gateway.local"),
            Ok(PeripheralLink::Tcp { host: "gateway.local".into(), port: 502 })
        );
        assert_eq!(
            PeripheralLink::parse("rtu:/dev/ttyUSB1?baud=19200&parity=E"),
            Ok(PeripheralLink::Rtu { path: "/dev/ttyUSB1".into(), baud: 19200, parity: Parity::Even, stop_bits: 1 })
        );
        assert_eq!(
            PeripheralLink::parse("rtu:/dev/ttyUSB1"),
            Ok(PeripheralLink::Rtu { path: "/dev/ttyUSB1".into(), baud: 9600, parity: Parity::None, stop_bits: 2 })
        );
        let link = PeripheralLink::parse("rtu:/dev/ttyS0?baud=9600&parity=N&stop_bits=1").unwrap();
        assert_eq!(PeripheralLink::parse(&link.to_string()), Ok(link));
    }

    #[test]
    fn bad_link_strings_say_what_is_wrong() {
        let err = |s: &str| PeripheralLink::parse(s).unwrap_err();
        assert!(err("http://x").contains("is not a Modbus link"), "{}", err("http://x"));
        assert!(err("tcp://h:99999").contains("port \"99999\" is not a number"));
        assert!(err("tcp://:502").contains("no host"));
        assert!(err("rtu:?baud=9600").contains("no serial device path"));
        assert!(err("rtu:/dev/x?baud=fast").contains("baud \"fast\""));
        assert!(err("rtu:/dev/x?parity=X").contains("parity \"X\" is not one of N, E, O"));
        assert!(err("rtu:/dev/x?speed=1").contains("unknown option \"speed\""));
    }
}
