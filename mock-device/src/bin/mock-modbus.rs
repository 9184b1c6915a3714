//! `mock-modbus`: the simulated Modbus peripherals (relay module + chiller) for tests and demos.
//!
//! ```text
//! mock-modbus [--tcp ADDR] [--rtu-pty] [--unit N] [--temp C] [--fault SPEC]...
//!   --tcp ADDR     serve Modbus TCP on ADDR (default 127.0.0.1:1502; port 0 picks a free one)
//!   --rtu-pty      also serve Modbus RTU on a new pseudo-terminal
//!   --unit N       the unit id to answer to (default 1)
//!   --temp C       the chiller water temperature at the start (default 20.0)
//!   --fault SPEC   lid-open-after:S | lid-close-after:S | flow-lost-after:S | flow-back-after:S |
//!                  temp-rise:C_PER_S[@S]   (repeatable)
//! ```
//! Prints `tcp HOST:PORT` and `rtu /dev/pts/N` on stdout once serving, then reads script commands
//! from stdin (`lid open|closed`, `flow ok|lost`, `temp C`, `status`), answering each with the
//! state line. At the end of stdin it keeps serving until killed. Register map: see
//! `mock_device::modbus_sim`.

use mock_device::modbus_sim::{SimConfig, SimFault, Simulator};
use serialport::SerialPort;
use std::io::{BufRead, Write};
use std::net::TcpListener;
use std::process::ExitCode;

fn usage(msg: &str) -> ExitCode {
    eprintln!("mock-modbus: {msg}");
    eprintln!("usage: mock-modbus [--tcp ADDR] [--rtu-pty] [--unit N] [--temp C] [--fault SPEC]...");
    ExitCode::from(2)
}

fn main() -> ExitCode {
    let mut config = SimConfig::default();
    let mut tcp = "127.0.0.1:1502".to_string();
    let mut rtu = false;
    let mut args = std::env::args().skip(1);
    while let Some(arg) = args.next() {
        let mut value = |name: &str| args.next().ok_or_else(|| format!("{name} needs a value"));
        let result: Result<(), String> = match arg.as_str() {
            "--tcp" => value("--tcp").map(|v| tcp = v),
            "--rtu-pty" => {
                rtu = true;
                Ok(())
            }
            "--unit" => value("--unit").and_then(|v| {
                v.parse().map(|u| config.unit = u).map_err(|_| format!("--unit \"{v}\": expected 0 to 255"))
            }),
            "--temp" => value("--temp")
                .and_then(|v| v.parse().map(|t| config.temp_c = t).map_err(|_| format!("--temp \"{v}\": expected °C"))),
            "--fault" => value("--fault").and_then(|v| v.parse::<SimFault>().map(|f| config.faults.push(f))),
            "-h" | "--help" => return usage("the simulated Modbus peripherals"),
            other => Err(format!("unknown argument \"{other}\"")),
        };
        if let Err(msg) = result {
            return usage(&msg);
        }
    }
    let sim = Simulator::new(&config);
    let listener = match TcpListener::bind(&tcp) {
        Ok(l) => l,
        Err(e) => {
            eprintln!("mock-modbus: cannot listen on {tcp}: {e}");
            return ExitCode::from(1);
        }
    };
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "tcp {}", listener.local_addr().map(|a| a.to_string()).unwrap_or(tcp));
    sim.serve_tcp(listener);
    // The pty's slave side must stay open for the pty to stay up; keep the handle alive.
    let mut _slave = None;
    if rtu {
        match serialport::TTYPort::pair() {
            Ok((master, slave)) => {
                let name = slave.name().unwrap_or_default();
                let _ = writeln!(out, "rtu {name}");
                sim.serve_rtu(Box::new(master));
                _slave = Some(slave);
            }
            Err(e) => {
                eprintln!("mock-modbus: cannot open a pty: {e}");
                return ExitCode::from(1);
            }
        }
    }
    let _ = out.flush();
    for line in std::io::stdin().lock().lines() {
        let Ok(line) = line else { break };
        if line.trim().is_empty() {
            continue;
        }
        let reply = sim.command(&line).unwrap_or_else(|e| format!("error: {e}"));
        let _ = writeln!(out, "{reply}");
        let _ = out.flush();
    }
    loop {
        std::thread::park();
    }
}
