//! Interop with the reference peer: Debian's libmodbus (package libmodbus-dev) serving coils,
//! discrete inputs, input and holding registers over TCP on 127.0.0.1 and over RTU on a pty.
//! The peer (tests/peers/modbus_server.c) is compiled here with `cc` and
//! `pkg-config --cflags --libs libmodbus`. Without them these tests print why they were skipped,
//! unless the environment variable CI is set: then they fail.
//!
//! Also here: the timeout on a pty nobody answers on (needs no libmodbus).

use edgelit::device::modbus::client::{Client, ClientConfig};
use edgelit::device::modbus::transport::{Connection, SerialLink, TcpLink};
use edgelit::device::modbus::ModbusError;
use serialport::SerialPort;
use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The compiled peer, or why there is none.
fn peer_binary() -> Result<PathBuf, String> {
    static BUILT: OnceLock<Result<PathBuf, String>> = OnceLock::new();
    BUILT
        .get_or_init(|| {
            let flags = Command::new("pkg-config")
                .args(["--cflags", "--libs", "libmodbus"])
                .output()
                .map_err(|e| format!("pkg-config not runnable ({e}); install pkg-config and libmodbus-dev"))?;
            if !flags.status.success() {
                return Err(format!(
                    "pkg-config does not know libmodbus ({}); install libmodbus-dev",
                    String::from_utf8_lossy(&flags.stderr).lines().next().unwrap_or("").trim()
                ));
            }
            let flags = String::from_utf8_lossy(&flags.stdout).to_string();
            let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/peers/modbus_server.c");
            let out = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("modbus_server");
            let status = Command::new("cc")
                .arg("-O1")
                .arg("-o")
                .arg(&out)
                .arg(&src)
                .args(flags.split_whitespace())
                .status()
                .map_err(|e| format!("cc not runnable ({e}); install a C compiler"))?;
            if !status.success() {
                return Err(format!("cc failed to build {} ({status})", src.display()));
            }
            Ok(out)
        })
        .clone()
}

/// The peer binary, or `None` after printing why the test is skipped (panics under CI).
fn peer_or_skip(test: &str) -> Option<PathBuf> {
    match peer_binary() {
        Ok(p) => Some(p),
        Err(why) if std::env::var_os("CI").is_some() => panic!("{test}: libmodbus peer unavailable under CI: {why}"),
        Err(why) => {
            eprintln!("{test}: SKIPPED: {why}");
            None
        }
    }
}

/// A running peer, killed when dropped.
struct Peer {
    child: Child,
    ready: String,
}

impl Drop for Peer {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn start_peer(bin: &PathBuf, args: &[&str]) -> Peer {
    let mut child = Command::new(bin).args(args).stdout(Stdio::piped()).stderr(Stdio::inherit()).spawn().unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.starts_with("ready "), "peer did not start: {line:?}");
    Peer { child, ready: line["ready ".len()..].trim().to_string() }
}

const TIMEOUT: Duration = Duration::from_millis(500);

fn tcp_connection(peer: &Peer) -> Connection {
    let port: u16 = peer.ready.parse().unwrap();
    let client = Client::new(ClientConfig::tcp(1, TIMEOUT, 1));
    Connection::new(client, Box::new(TcpLink::new("127.0.0.1", port, TIMEOUT)))
}

/// An RTU peer on a fresh pty: libmodbus opens the slave side, the client gets the master.
/// The returned slave handle keeps the pty up until the test ends.
fn rtu_connection(bin: &PathBuf, unit: u8, client_unit: u8) -> (Peer, Connection, serialport::TTYPort) {
    let (master, slave) = serialport::TTYPort::pair().unwrap();
    let path = slave.name().unwrap();
    let peer = start_peer(bin, &["rtu", &path, &unit.to_string()]);
    let client = Client::new(ClientConfig::rtu(client_unit, 9600, 11, TIMEOUT, 1));
    (peer, Connection::new(client, Box::new(SerialLink::from_port(Box::new(master), "rtu:pty"))), slave)
}

/// Reads and writes every point type and checks the values against the peer's tables
/// (coil i = i % 3 == 0, discrete input i = i odd, input register i = 1000 + i, holding 2000 + i).
fn every_point_type(c: &mut Connection) {
    let coils: Vec<bool> = (0..16).map(|i| i % 3 == 0).collect();
    assert_eq!(c.read_coils(0, 16).unwrap(), coils);
    assert_eq!(c.read_coils(3, 5).unwrap(), coils[3..8].to_vec(), "a range not starting at 0");
    let discretes: Vec<bool> = (0..16).map(|i| i % 2 == 1).collect();
    assert_eq!(c.read_discrete_inputs(0, 16).unwrap(), discretes);
    assert_eq!(c.read_discrete_inputs(1, 1).unwrap(), vec![true]);
    assert_eq!(c.read_input_registers(0, 16).unwrap(), (1000..1016).collect::<Vec<u16>>());
    assert_eq!(c.read_holding_registers(4, 3).unwrap(), vec![2004, 2005, 2006]);

    c.write_coil(1, true).unwrap();
    assert_eq!(c.read_coils(1, 1).unwrap(), vec![true]);
    c.write_coil(0, false).unwrap();
    assert_eq!(c.read_coils(0, 2).unwrap(), vec![false, true]);
    let pattern = [true, true, false, true, false, false, true, true, true, false];
    c.write_coils(5, &pattern).unwrap();
    assert_eq!(c.read_coils(5, 10).unwrap(), pattern.to_vec());

    c.write_register(2, 0xBEEF).unwrap();
    assert_eq!(c.read_holding_registers(2, 1).unwrap(), vec![0xBEEF]);
    c.write_registers(10, &[1, 2, 65535]).unwrap();
    assert_eq!(c.read_holding_registers(9, 5).unwrap(), vec![2009, 1, 2, 65535, 2013]);
}

fn illegal_address(c: &mut Connection) {
    let e = c.read_holding_registers(100, 1).unwrap_err();
    assert_eq!(e, ModbusError::Exception { function: 0x03, code: 0x02 });
    assert_eq!(e.to_string(), "device answered read holding registers with exception 0x02 (illegal data address)");
    assert_eq!(c.write_coil(16, true).unwrap_err(), ModbusError::Exception { function: 0x05, code: 0x02 });
    assert_eq!(c.read_discrete_inputs(10, 7).unwrap_err(), ModbusError::Exception { function: 0x02, code: 0x02 });
    // The connection is still usable after an exception.
    assert_eq!(c.read_input_registers(15, 1).unwrap(), vec![1015]);
}

#[test]
fn tcp_reads_and_writes_every_point_type_against_libmodbus() {
    let Some(bin) = peer_or_skip("tcp_reads_and_writes_every_point_type_against_libmodbus") else { return };
    let peer = start_peer(&bin, &["tcp", "0"]);
    every_point_type(&mut tcp_connection(&peer));
}

#[test]
fn rtu_reads_and_writes_every_point_type_against_libmodbus() {
    let Some(bin) = peer_or_skip("rtu_reads_and_writes_every_point_type_against_libmodbus") else { return };
    let (_peer, mut c, _slave) = rtu_connection(&bin, 7, 7);
    every_point_type(&mut c);
    assert_eq!(c.client().stats().retries, 0, "no attempt needed a retry");
}

#[test]
fn tcp_illegal_address_is_an_exception_error() {
    let Some(bin) = peer_or_skip("tcp_illegal_address_is_an_exception_error") else { return };
    let peer = start_peer(&bin, &["tcp", "0"]);
    illegal_address(&mut tcp_connection(&peer));
}

#[test]
fn rtu_illegal_address_is_an_exception_error() {
    let Some(bin) = peer_or_skip("rtu_illegal_address_is_an_exception_error") else { return };
    let (_peer, mut c, _slave) = rtu_connection(&bin, 7, 7);
    illegal_address(&mut c);
}

#[test]
fn rtu_request_to_another_unit_times_out() {
    let Some(bin) = peer_or_skip("rtu_request_to_another_unit_times_out") else { return };
    // libmodbus stays silent to requests for other units, as an RS-485 bus member must.
    let (_peer, mut c, _slave) = rtu_connection(&bin, 7, 8);
    let e = c.read_coils(0, 1).unwrap_err();
    assert_eq!(e, ModbusError::Timeout { unit: 8, attempts: 2, timeout: TIMEOUT });
}

#[test]
fn tcp_connection_refused_is_an_io_error() {
    // A port that was free a moment ago: nobody listens there.
    let port = std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let client = Client::new(ClientConfig::tcp(1, TIMEOUT, 1));
    let mut c = Connection::new(client, Box::new(TcpLink::new("127.0.0.1", port, TIMEOUT)));
    let e = c.read_coils(0, 1).unwrap_err();
    assert!(matches!(&e, ModbusError::Io(m) if m.starts_with(&format!("tcp://127.0.0.1:{port}: cannot send"))), "{e}");
}

#[test]
fn rtu_timeout_on_a_pty_that_never_answers_retries_then_fails() {
    let (master, mut slave) = serialport::TTYPort::pair().unwrap();
    let timeout = Duration::from_millis(60);
    let client = Client::new(ClientConfig::rtu(1, 9600, 11, timeout, 2));
    let mut c = Connection::new(client, Box::new(SerialLink::from_port(Box::new(master), "rtu:pty")));
    let t0 = Instant::now();
    let e = c.read_holding_registers(0, 10).unwrap_err();
    let took = t0.elapsed();
    assert_eq!(e, ModbusError::Timeout { unit: 1, attempts: 3, timeout });
    assert_eq!(e.to_string(), "no reply from unit 1 within 60 ms (3 attempts)");
    assert!(took >= timeout * 3, "gave up after {took:?}, before 3 full timeouts");
    assert!(took < Duration::from_secs(2), "took {took:?}");
    // What went down the line: the same request three times, each a valid RTU frame.
    let mut seen = vec![0u8; 64];
    slave.set_timeout(Duration::from_millis(100)).unwrap();
    let n = slave.read(&mut seen).unwrap();
    let frame = [0x01, 0x03, 0x00, 0x00, 0x00, 0x0A, 0xC5, 0xCD];
    assert_eq!(&seen[..n], frame.repeat(3).as_slice());
}
