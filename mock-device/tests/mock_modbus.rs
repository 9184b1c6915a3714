//! The `mock-modbus` binary: serves TCP and RTU-on-pty, applies `--fault` schedules, takes script
//! commands on stdin. Driven with raw frames from rmodbus's client side.

use rmodbus::client::ModbusRequest;
use rmodbus::ModbusProto;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};
use std::time::Duration;

struct Mock {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
}

impl Drop for Mock {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Mock {
    fn start(args: &[&str]) -> Mock {
        let mut child = Command::new(env!("CARGO_BIN_EXE_mock-modbus"))
            .args(["--tcp", "127.0.0.1:0"])
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .unwrap();
        let stdin = child.stdin.take().unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        Mock { child, stdin, stdout }
    }

    fn line(&mut self) -> String {
        let mut l = String::new();
        self.stdout.read_line(&mut l).unwrap();
        l.trim().to_string()
    }

    fn command(&mut self, cmd: &str) -> String {
        writeln!(self.stdin, "{cmd}").unwrap();
        self.line()
    }
}

fn tcp_discretes(stream: &mut TcpStream) -> Vec<bool> {
    let mut req = ModbusRequest::new_tcp_udp(1, 9);
    let mut frame = Vec::new();
    req.generate_get_discretes(0, 2, &mut frame).unwrap();
    stream.write_all(&frame).unwrap();
    let mut reply = vec![0u8; 10];
    stream.read_exact(&mut reply).unwrap();
    let mut bits = Vec::new();
    req.parse_bool(&reply, &mut bits).unwrap();
    bits
}

#[test]
fn tcp_lid_opens_after_the_scripted_delay_and_closes_on_command() {
    let mut mock = Mock::start(&["--fault", "lid-open-after:0.3"]);
    let addr = mock.line().strip_prefix("tcp ").unwrap().to_string();
    let mut stream = TcpStream::connect(&addr).unwrap();
    assert_eq!(tcp_discretes(&mut stream), vec![true, true], "water flow ok, lid closed");
    std::thread::sleep(Duration::from_millis(350));
    assert_eq!(tcp_discretes(&mut stream), vec![true, false], "lid open");
    assert!(mock.command("lid closed").contains("lid_closed=true"));
    assert_eq!(tcp_discretes(&mut stream), vec![true, true]);
    assert!(mock.command("flow lost").contains("water_flow_ok=false"));
    assert_eq!(tcp_discretes(&mut stream), vec![false, true]);
    assert!(mock.command("fly").starts_with("error: unknown command"));
}

#[test]
fn rtu_on_a_pty_reports_the_rising_temperature() {
    let mut mock = Mock::start(&["--rtu-pty", "--unit", "3", "--temp", "21.5", "--fault", "temp-rise:20"]);
    let _tcp = mock.line();
    let path = mock.line().strip_prefix("rtu ").unwrap().to_string();
    let mut port = serialport::new(&path, 9600).timeout(Duration::from_millis(500)).open().unwrap();
    let read_temp = |port: &mut Box<dyn serialport::SerialPort>| {
        let mut req = ModbusRequest::new(3, ModbusProto::Rtu);
        let mut frame = Vec::new();
        req.generate_get_inputs(0, 1, &mut frame).unwrap();
        port.write_all(&frame).unwrap();
        let mut reply = vec![0u8; 7];
        port.read_exact(&mut reply).unwrap();
        let mut regs = Vec::new();
        req.parse_u16(&reply, &mut regs).unwrap();
        f64::from(regs[0]) / 10.0
    };
    let first = read_temp(&mut port);
    assert!((21.5..22.5).contains(&first), "{first}");
    std::thread::sleep(Duration::from_millis(300));
    let later = read_temp(&mut port);
    assert!(later >= first + 20.0 * 0.25, "20 °C/s for 300 ms: {first} -> {later}");
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    let out = Command::new(env!("CARGO_BIN_EXE_mock-modbus")).args(["--fault", "lid-open-after:x"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("\"x\" is not a number"));
}
