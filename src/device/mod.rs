//! Everything that talks to a machine: the GRBL engraver (protocol, streamer, link, job driver; see
//! DESIGN.md) and the auxiliary peripherals over Modbus ([`modbus`]).

pub mod modbus;
