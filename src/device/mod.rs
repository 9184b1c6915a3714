//! Everything that talks to a machine: the GRBL engraver (protocol, streamer, byte links, job
//! driver; see docs/ARCHITECTURE.md) and the auxiliary peripherals over Modbus ([`modbus`]).

pub mod conn;
pub mod grbl;
pub mod interlock;
pub mod job;
pub mod link;
pub mod modbus;
pub mod settings;
