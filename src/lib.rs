//! edgelit: turns a 3D scan into the engraving and cut pattern of an edge-lit acrylic "3D illusion"
//! lamp plate, and streams the job to a GRBL laser engraver.
//!
//! The pipeline (see docs/ARCHITECTURE.md): [`mesh`] (read, weld, repair, simplify, quad) → view → plan →
//! G-code → device. Each stage is a library function with typed input, output and report; the
//! [`cli`] module only parses arguments and prints reports.

pub mod alloc;
pub mod calibrate;
pub mod cli;
pub mod device;
pub mod error;
pub mod gcode;
pub mod mesh;
pub mod output;
pub mod pattern;
pub mod pipeline;
pub mod plan;
pub mod plate_quality;
pub mod preview;
pub mod profile;
pub mod serve;
pub mod svg_read;
pub mod view;

pub use error::{Error, ErrorKind, Result};
