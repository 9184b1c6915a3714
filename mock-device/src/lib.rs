//! mock-device: a simulated GRBL 1.1h laser engraver.
//!
//! The core is [`Grbl`], a deterministic state machine with no I/O and no wall clock.
pub mod faults;
pub mod gcode;
pub mod grbl;
pub mod planner;
pub mod records;
pub mod report;
pub mod serial;
pub mod settings;

pub use faults::Fault;
pub use grbl::{Grbl, GrblConfig, State};
pub use records::{BurnRecord, Summary};
pub use settings::Settings;
pub mod link;
pub mod mock;
pub mod render;
pub mod session;
pub mod transcript;

pub use link::{Link, MockStream};
pub use mock::{Mock, MockHandle};
pub use session::{SessionConfig, SessionReport, Speed};
