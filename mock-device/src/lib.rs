//! mock-device: a simulated GRBL 1.1 laser engraver. The simulator lands with the [mock-device] issue;
//! until then this crate only reserves its place in the workspace.
pub mod modbus_sim;
