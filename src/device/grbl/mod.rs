//! GRBL 1.1: [`protocol`] parses every reply line and knows what each error and alarm code means;
//! [`streamer`] is the pure flow-control state machine (character counting or send-response).
//! The GRBL 1.1 facts both rely on (character counting, buffer sizes, realtime bytes, status
//! reports, alarms, laser mode, check mode, soft reset) are written up in the repository's
//! `docs/GRBL.md`.

pub mod protocol;
pub mod streamer;

pub use protocol::{alarm_meaning, error_meaning, is_critical_alarm, parse_line, MachineState, Message, Status};
pub use streamer::{prepare_lines, Event, Halt, JobLine, LineKind, Mode, StreamConfig, Streamer};
