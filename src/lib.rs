//! edgelit: turns a 3D scan into an edge-lit acrylic lamp plate and its GRBL laser job.

pub mod error;
pub mod output;

pub use error::{Error, ErrorKind, Result};
