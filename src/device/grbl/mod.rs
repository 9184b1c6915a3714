//! GRBL 1.1: [`protocol`] parses every reply line and knows what each error and alarm code means;
//! [`streamer`] is the pure flow-control state machine (character counting or send-response).
//! Protocol facts: `shared/reference/GRBL.md`; the failures this guards against:
//! `shared/reference/STREAMER_PITFALLS.md`.

pub mod protocol;
pub mod streamer;

pub use protocol::{alarm_meaning, error_meaning, is_critical_alarm, parse_line, MachineState, Message, Status};
pub use streamer::{prepare_lines, Event, Halt, JobLine, LineKind, Mode, StreamConfig, Streamer};
