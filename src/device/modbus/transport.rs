//! The thin I/O edge around [`Client`]: byte links (Modbus TCP over `std::net::TcpStream`, RTU
//! over `serialport`) and [`Connection`], the blocking driver that runs one request at a time.

use super::client::{Client, ClientConfig};
use super::frame::{Request, Response};
use super::ModbusError;
use crate::profile::peripherals::{Parity, PeripheralLink, PeripheralsConfig};
use std::io::{self, Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::time::{Duration, Instant};

/// A byte transport: write a frame, read what arrives within a timeout.
pub trait ByteLink: Send {
    /// Writes all of `bytes`.
    fn send(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Reads what arrives within `timeout` into `buf`; `Ok(0)` when nothing did.
    fn receive(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Drops any connection state so the next send starts clean (TCP: reconnect).
    fn reset(&mut self) -> io::Result<()> {
        Ok(())
    }
    /// How messages name this link (`tcp://host:port`, `rtu:/dev/ttyUSB1`).
    fn describe(&self) -> String;
}

/// Modbus TCP: one `TcpStream`, connected lazily and again after a failure.
pub struct TcpLink {
    host: String,
    port: u16,
    connect_timeout: Duration,
    stream: Option<TcpStream>,
}

impl TcpLink {
    /// A link to `host:port` (not connected until the first send).
    pub fn new(host: &str, port: u16, connect_timeout: Duration) -> Self {
        Self { host: host.to_string(), port, connect_timeout, stream: None }
    }

    fn stream(&mut self) -> io::Result<&mut TcpStream> {
        if self.stream.is_none() {
            let addrs: Vec<_> = (self.host.as_str(), self.port).to_socket_addrs()?.collect();
            let mut last = io::Error::new(io::ErrorKind::NotFound, "host has no address");
            for addr in addrs {
                match TcpStream::connect_timeout(&addr, self.connect_timeout) {
                    Ok(s) => {
                        s.set_nodelay(true)?;
                        self.stream = Some(s);
                        break;
                    }
                    Err(e) => last = e,
                }
            }
            if self.stream.is_none() {
                return Err(last);
            }
        }
        Ok(self.stream.as_mut().expect("connected above"))
    }
}

impl ByteLink for TcpLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        let r = self.stream().and_then(|s| s.write_all(bytes));
        if r.is_err() {
            self.stream = None;
        }
        r
    }

    fn receive(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let stream = self.stream()?;
        stream.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        match stream.read(buf) {
            Ok(0) => {
                self.stream = None;
                Err(io::Error::new(io::ErrorKind::ConnectionAborted, "the server closed the connection"))
            }
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => Ok(0),
            Err(e) => {
                self.stream = None;
                Err(e)
            }
        }
    }

    fn reset(&mut self) -> io::Result<()> {
        self.stream = None;
        Ok(())
    }

    fn describe(&self) -> String {
        format!("tcp://{}:{}", self.host, self.port)
    }
}

/// Modbus RTU on a serial port.
pub struct SerialLink {
    port: Box<dyn serialport::SerialPort>,
    name: String,
}

impl SerialLink {
    /// Opens `path` at `baud` with 8 data bits, `parity` and `stop_bits`.
    pub fn open(path: &str, baud: u32, parity: Parity, stop_bits: u8) -> io::Result<Self> {
        let port = serialport::new(path, baud)
            .data_bits(serialport::DataBits::Eight)
            .parity(match parity {
                Parity::None => serialport::Parity::None,
                Parity::Even => serialport::Parity::Even,
                Parity::Odd => serialport::Parity::Odd,
            })
            .stop_bits(if stop_bits == 2 { serialport::StopBits::Two } else { serialport::StopBits::One })
            .flow_control(serialport::FlowControl::None)
            .timeout(Duration::from_millis(10))
            .open()
            .map_err(io::Error::from)?;
        Ok(Self { port, name: format!("rtu:{path}") })
    }

    /// Wraps a port that is already open (a pty master in tests).
    pub fn from_port(port: Box<dyn serialport::SerialPort>, name: &str) -> Self {
        Self { port, name: name.to_string() }
    }
}

impl ByteLink for SerialLink {
    fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.port.write_all(bytes)?;
        self.port.flush()
    }

    fn receive(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.port.set_timeout(timeout.max(Duration::from_millis(1))).map_err(io::Error::from)?;
        match self.port.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if matches!(e.kind(), io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn describe(&self) -> String {
        self.name.clone()
    }
}

/// A client and a link: runs requests to completion, blocking the calling thread.
pub struct Connection {
    client: Client,
    link: Box<dyn ByteLink>,
}

impl Connection {
    /// Joins a client and a link.
    pub fn new(client: Client, link: Box<dyn ByteLink>) -> Self {
        Self { client, link }
    }

    /// Opens the link a `[peripherals]` section names, with its unit, timeout and retries.
    /// Errors: the serial port cannot be opened ([`ModbusError::Io`]). TCP connects on first use.
    pub fn open(config: &PeripheralsConfig) -> Result<Connection, ModbusError> {
        let timeout = Duration::from_millis(u64::from(config.timeout_ms));
        match &config.link {
            PeripheralLink::Tcp { host, port } => {
                let client = Client::new(ClientConfig::tcp(config.unit, timeout, config.retries));
                Ok(Connection::new(client, Box::new(TcpLink::new(host, *port, timeout.max(Duration::from_secs(1))))))
            }
            PeripheralLink::Rtu { path, baud, parity, stop_bits } => {
                let link = SerialLink::open(path, *baud, *parity, *stop_bits)
                    .map_err(|e| ModbusError::Io(format!("rtu:{path}: cannot open: {e}")))?;
                // start + 8 data + parity + stop bits
                let bits = 1 + 8 + u32::from(*parity != Parity::None) + u32::from(*stop_bits);
                let client = Client::new(ClientConfig::rtu(config.unit, *baud, bits, timeout, config.retries));
                Ok(Connection::new(client, Box::new(link)))
            }
        }
    }

    /// The client state machine (for its config and stats).
    pub fn client(&self) -> &Client {
        &self.client
    }

    /// How messages name the link.
    pub fn describe(&self) -> String {
        self.link.describe()
    }

    /// Sends `request` and waits for its outcome (bounded by timeout × attempts).
    pub fn call(&mut self, request: Request) -> Result<Response, ModbusError> {
        self.client.start(request)?;
        let mut buf = [0u8; 512];
        loop {
            if let Some(outcome) = self.client.poll_result() {
                if matches!(outcome, Err(ModbusError::Malformed(_) | ModbusError::Crc { .. })) {
                    // A TCP stream that carried garbage is out of step: start a fresh one.
                    let _ = self.link.reset();
                }
                return outcome;
            }
            let now = Instant::now();
            if let Some(frame) = self.client.poll_transmit(now) {
                if let Err(e) = self.link.send(&frame) {
                    self.abandon();
                    return Err(ModbusError::Io(format!("{}: cannot send: {e}", self.link.describe())));
                }
                continue;
            }
            let wait =
                self.client.next_deadline().map_or(Duration::from_millis(1), |d| d.saturating_duration_since(now));
            match self.link.receive(&mut buf, wait) {
                Ok(n) => self.client.on_bytes(Instant::now(), &buf[..n]),
                Err(e) => {
                    self.abandon();
                    return Err(ModbusError::Io(format!("{}: {e}", self.link.describe())));
                }
            }
            self.client.on_tick(Instant::now());
        }
    }

    /// After an I/O failure: a fresh client (same config), so the next call starts clean.
    fn abandon(&mut self) {
        let config = self.client.config().clone();
        self.client = Client::new(config);
        let _ = self.link.reset();
    }

    /// Reads `count` coils from `address`.
    pub fn read_coils(&mut self, address: u16, count: u16) -> Result<Vec<bool>, ModbusError> {
        bits(self.call(Request::ReadCoils { address, count })?)
    }

    /// Reads `count` discrete inputs from `address`.
    pub fn read_discrete_inputs(&mut self, address: u16, count: u16) -> Result<Vec<bool>, ModbusError> {
        bits(self.call(Request::ReadDiscreteInputs { address, count })?)
    }

    /// Reads `count` holding registers from `address`.
    pub fn read_holding_registers(&mut self, address: u16, count: u16) -> Result<Vec<u16>, ModbusError> {
        registers(self.call(Request::ReadHoldingRegisters { address, count })?)
    }

    /// Reads `count` input registers from `address`.
    pub fn read_input_registers(&mut self, address: u16, count: u16) -> Result<Vec<u16>, ModbusError> {
        registers(self.call(Request::ReadInputRegisters { address, count })?)
    }

    /// Writes one coil.
    pub fn write_coil(&mut self, address: u16, value: bool) -> Result<(), ModbusError> {
        self.call(Request::WriteSingleCoil { address, value }).map(drop)
    }

    /// Writes one holding register.
    pub fn write_register(&mut self, address: u16, value: u16) -> Result<(), ModbusError> {
        self.call(Request::WriteSingleRegister { address, value }).map(drop)
    }

    /// Writes consecutive coils from `address`.
    pub fn write_coils(&mut self, address: u16, values: &[bool]) -> Result<(), ModbusError> {
        self.call(Request::WriteMultipleCoils { address, values: values.to_vec() }).map(drop)
    }

    /// Writes consecutive holding registers from `address`.
    pub fn write_registers(&mut self, address: u16, values: &[u16]) -> Result<(), ModbusError> {
        self.call(Request::WriteMultipleRegisters { address, values: values.to_vec() }).map(drop)
    }
}

fn bits(r: Response) -> Result<Vec<bool>, ModbusError> {
    match r {
        Response::Bits(b) => Ok(b),
        other => Err(ModbusError::Malformed(format!("expected bits, got {other:?}"))),
    }
}

fn registers(r: Response) -> Result<Vec<u16>, ModbusError> {
    match r {
        Response::Registers(r) => Ok(r),
        other => Err(ModbusError::Malformed(format!("expected registers, got {other:?}"))),
    }
}
