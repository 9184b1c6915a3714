//! mock-device: a simulated GRBL 1.1h laser engraver (a K40-class CO2 machine by default), for
//! every test, demo and calibration run that has no machine attached. It behaves like the
//! firmware where senders break: the 128-byte RX buffer that silently drops bytes, the 15-block
//! planner that withholds `ok`, the 79-character line limit, `\r` and `\n` as two line ends,
//! real error and alarm numbers, the critical-alarm silence, check mode, jogging, laser mode
//! `$32`, and motion timed by GRBL's own planner model on a simulated clock.
//!
//! # Layers
//! - [`Grbl`] (`grbl.rs`): the firmware as a pure, deterministic state machine. Bytes in with
//!   [`Grbl::on_bytes`], bytes out with [`Grbl::take_output`], time only moves with
//!   [`Grbl::advance_to`]. It uses [`serial`] (RX ring and line assembly), [`gcode`] (the
//!   parser, as `gc_execute_line`), [`planner`] (block buffer, junction deviation, trapezoids)
//!   and [`report`] (every byte it prints).
//! - [`session::Session`]: the driver that moves bytes between a [`Link`] and the state machine,
//!   runs the clock at a [`Speed`], paces at the baud rate, applies byte faults, and writes the
//!   transcript and burn log.
//! - [`link`]: a raw pty ([`link::PtyLink`]), loopback TCP ([`link::TcpLink`]) and in-process
//!   pipes ([`link::ChannelLink`]).
//! - [`Mock`]: the in-process mock on its own thread, for `edgelit run` / `edgelit send --port
//!   mock` and for tests.
//! - The `mock-grbl` binary: the same over a pty or TCP, from the command line.
//!
//! # Timing model
//! Blocks are planned as `planner.c` plans them: per-block acceleration and rate are the largest
//! that keep every axis within `$12x` / `$11x`; the junction speed comes from `$11` with GRBL's
//! sin(θ/2) approximation, capped by both blocks' nominal speeds; the backward and forward passes
//! make every block able to stop at the end of the chain. The executing block's trapezoid is
//! recomputed from its current speed whenever the plan changes. With `$32=1`, S changes between
//! G1 moves do not stop the machine. The clock only advances while the parser is blocked on the
//! planner or no input is waiting, so a job's `motion_seconds` does not depend on how fast it
//! was streamed (as long as the host keeps up: see [`session::QUIET`]).
//!
//! # In-process use
//! ```
//! use mock_device::{Mock, SessionConfig, Speed};
//! use std::io::{Read, Write};
//! use std::time::Duration;
//!
//! let config = SessionConfig { speed: Speed::Max, ..SessionConfig::default() };
//! let mock = Mock::spawn(config).unwrap();
//! let mut port = mock.stream();
//! port.set_read_timeout(Duration::from_millis(50));
//! port.write_all(b"G1 X10 F3000 M4 S500\nM5\n").unwrap();
//!
//! // Banner, then one `ok` per line (M5 waits for the move to end).
//! let mut got = String::new();
//! let mut buf = [0u8; 256];
//! while got.matches("ok").count() < 2 {
//!     match port.read(&mut buf) {
//!         Ok(n) => got.push_str(&String::from_utf8_lossy(&buf[..n])),
//!         Err(e) if e.kind() == std::io::ErrorKind::TimedOut => continue,
//!         Err(e) => panic!("{e}"),
//!     }
//! }
//! assert_eq!(got, "\r\nGrbl 1.1h ['$' for help]\r\nok\r\nok\r\n");
//!
//! let report = mock.stop().unwrap();
//! assert_eq!(report.summary.oks, 2);
//! assert_eq!(report.burns.len(), 1);
//! assert_eq!(report.burns[0].to, [10.0, 0.0, 0.0]);
//! ```

pub mod faults;
pub mod gcode;
pub mod grbl;
pub mod link;
pub mod mock;
pub mod planner;
pub mod records;
pub mod render;
pub mod report;
pub mod serial;
pub mod session;
pub mod settings;
pub mod transcript;

pub use faults::Fault;
pub use grbl::{Grbl, GrblConfig, State};
pub use link::{Link, MockStream};
pub use mock::{Mock, MockHandle};
pub use records::{BurnRecord, Summary};
pub use session::{SessionConfig, SessionReport, Speed};
pub use settings::Settings;

pub mod modbus_sim;
