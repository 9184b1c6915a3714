//! Byte transports to a controller: a serial port by path (`serialport`, baud from the profile,
//! DTR set explicitly from `dtr_on_open`), TCP (`tcp://HOST:PORT`, networked controllers), and the
//! in-process simulated engraver (`mock`). A [`Link`] is a reader half with a short read timeout
//! (for the driver's reader thread) and a writer half (for its single writer).

use crate::error::{Error, Result};
use mock_device::{Mock, MockHandle, SessionConfig, Speed};
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::Duration;

/// How long one read waits before the reader thread checks whether it should stop.
pub const READ_TIMEOUT: Duration = Duration::from_millis(20);

/// Where the controller is, as given to `--port`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkSpec {
    /// A serial device path (`/dev/ttyUSB0`, a pty).
    Serial(String),
    /// `tcp://HOST:PORT`.
    Tcp(String),
    /// The in-process simulated engraver.
    Mock,
}

impl LinkSpec {
    /// Parses `--port`: `mock`, `tcp://HOST:PORT`, or a device path. Error (exit 2) for an empty
    /// value or a TCP address without a port.
    pub fn parse(port: &str) -> Result<LinkSpec> {
        let p = port.trim();
        if p.is_empty() {
            return Err(Error::input("--port: empty; give a device path, tcp://HOST:PORT or mock"));
        }
        if p == "mock" {
            return Ok(LinkSpec::Mock);
        }
        if let Some(addr) = p.strip_prefix("tcp://") {
            let ok = addr.rsplit_once(':').is_some_and(|(h, port)| !h.is_empty() && port.parse::<u16>().is_ok());
            if !ok {
                return Err(Error::input(format!("--port {p}: expected tcp://HOST:PORT")));
            }
            // Port 0 means "any free port" to a listener: no controller can be there.
            if addr.rsplit_once(':').is_some_and(|(_, port)| port.parse::<u16>() == Ok(0)) {
                return Err(Error::input(format!(
                    "--port {p}: TCP port 0 is not a port a controller listens on (1-65535)"
                )));
            }
            return Ok(LinkSpec::Tcp(addr.to_string()));
        }
        Ok(LinkSpec::Serial(p.to_string()))
    }
}

/// Serial parameters from the machine profile.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SerialParams {
    /// Baud rate.
    pub baud: u32,
    /// DTR level set right after opening: `true` raises it (which resets an Arduino whose DTR is
    /// wired to reset), `false` keeps it low. Never left to the library's default (serialport-rs
    /// 4.7 changed that default and broke Arduino senders).
    pub dtr_on_open: bool,
}

/// An open connection to a controller.
pub struct Link {
    reader: Box<dyn Read + Send>,
    writer: Box<dyn Write + Send>,
    description: String,
    mock: Option<MockHandle>,
}

impl Link {
    /// Opens `spec`. For [`LinkSpec::Mock`] a simulated engraver is started with `mock` (or the
    /// default K40 session at [`Speed::Max`]). Errors (exit 1) name the port and the OS reason.
    pub fn open(spec: &LinkSpec, serial: SerialParams, mock: Option<SessionConfig>) -> Result<Link> {
        match spec {
            LinkSpec::Serial(path) => Self::open_serial(path, serial),
            LinkSpec::Tcp(addr) => Self::open_tcp(addr),
            LinkSpec::Mock => {
                let config = mock.unwrap_or(SessionConfig { speed: Speed::Max, ..SessionConfig::default() });
                let handle = Mock::spawn(config).map_err(|e| Error::other(format!("--port mock: {e}")))?;
                Ok(Self::from_mock(handle))
            }
        }
    }

    /// A serial port by path with the profile's baud and an explicit DTR level.
    pub fn open_serial(path: &str, serial: SerialParams) -> Result<Link> {
        let port = serialport::new(path, serial.baud)
            .timeout(READ_TIMEOUT)
            .dtr_on_open(serial.dtr_on_open)
            .open()
            .map_err(|e| Error::other(format!("--port {path}: cannot open: {e}")))?;
        let writer = port.try_clone().map_err(|e| Error::other(format!("--port {path}: {e}")))?;
        Ok(Link {
            reader: Box::new(port),
            writer: Box::new(writer),
            description: format!("serial {path} at {} baud", serial.baud),
            mock: None,
        })
    }

    /// A TCP connection (`HOST:PORT`), with Nagle off so single realtime bytes leave at once.
    pub fn open_tcp(addr: &str) -> Result<Link> {
        let err = |e: io::Error| Error::other(format!("--port tcp://{addr}: {e}"));
        let sock = addr.to_socket_addrs().map_err(err)?.next().ok_or_else(|| err(io::Error::other("no address")))?;
        let stream = TcpStream::connect_timeout(&sock, Duration::from_secs(5)).map_err(err)?;
        stream.set_nodelay(true).map_err(err)?;
        stream.set_read_timeout(Some(READ_TIMEOUT)).map_err(err)?;
        let writer = stream.try_clone().map_err(err)?;
        Ok(Link { reader: Box::new(stream), writer: Box::new(writer), description: format!("tcp {addr}"), mock: None })
    }

    /// The in-process mock behind `handle` (kept, so its report can be taken at the end).
    pub fn from_mock(handle: MockHandle) -> Link {
        let mut reader = handle.stream();
        reader.set_read_timeout(READ_TIMEOUT);
        let writer = handle.stream();
        Link {
            reader: Box::new(reader),
            writer: Box::new(writer),
            description: "mock (in-process)".into(),
            mock: Some(handle),
        }
    }

    /// Any reader/writer pair (tests; the reader must time out as [`READ_TIMEOUT`] does).
    pub fn from_parts(reader: Box<dyn Read + Send>, writer: Box<dyn Write + Send>, description: &str) -> Link {
        Link { reader, writer, description: description.to_string(), mock: None }
    }

    /// The same link with its reader and writer replaced by `wrap(reader, writer)` (a tap that
    /// watches the bytes going by); the description and the in-process mock are kept.
    pub fn map_io(
        self,
        wrap: impl FnOnce(Box<dyn Read + Send>, Box<dyn Write + Send>) -> (Box<dyn Read + Send>, Box<dyn Write + Send>),
    ) -> Link {
        let (reader, writer) = wrap(self.reader, self.writer);
        Link { reader, writer, description: self.description, mock: self.mock }
    }

    /// What this link is (`serial /dev/ttyUSB0 at 115200 baud`).
    pub fn description(&self) -> &str {
        &self.description
    }

    /// The parts: reader, writer, and the in-process mock if this is one.
    pub fn into_parts(self) -> (Box<dyn Read + Send>, Box<dyn Write + Send>, Option<MockHandle>) {
        (self.reader, self.writer, self.mock)
    }
}

/// True for the read errors that only mean "nothing arrived in time".
pub fn is_timeout(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn port_specs_parse() {
        assert_eq!(LinkSpec::parse("mock").unwrap(), LinkSpec::Mock);
        assert_eq!(LinkSpec::parse("tcp://127.0.0.1:23").unwrap(), LinkSpec::Tcp("127.0.0.1:23".into()));
        assert_eq!(LinkSpec::parse("/dev/ttyUSB0").unwrap(), LinkSpec::Serial("/dev/ttyUSB0".into()));
        assert_eq!(LinkSpec::parse("tcp://host").unwrap_err().exit_code(), 2);
        assert_eq!(LinkSpec::parse(" ").unwrap_err().exit_code(), 2);
    }

    #[test]
    fn a_missing_serial_port_is_named() {
        let e = Link::open_serial("/dev/does-not-exist-edgelit", SerialParams { baud: 115_200, dtr_on_open: false })
            .err()
            .unwrap();
        assert!(e.message.contains("/dev/does-not-exist-edgelit"), "{e}");
    }
}
