//! edgelit: turns a 3D scan into the engraving and cut pattern of an edge-lit acrylic "3D illusion"
//! lamp plate, and streams the job to a GRBL laser engraver.
//!
//! The pipeline (see docs/ARCHITECTURE.md): [`mesh`] (read, weld, repair, fuse, simplify, quad,
//! frame) → [`view`] → [`pattern`] → [`plan`] → [`gcode`] → [`device`]. Each stage is a library
//! function with typed input, output and report; [`pipeline`] holds the entry points that run
//! them in order (`mesh_stages`, `load_pattern_input`, `prepare`) and the pattern flags the
//! command line and the operator's page share (`pipeline::flags`).
//!
//! # The API
//!
//! The library's API is the pipeline's stages and their types: [`mesh`], [`view`], [`pattern`]
//! (with [`svg_read`]), [`plan`], [`gcode`] (`build_job`, `GcodeOptions`, `GcodeReport`),
//! [`device`] (`device::job::run_job`, `RunOptions`, `RunReport`), [`pipeline`], and beside them
//! [`calibrate`] (the test grid and its cut-through model), [`profile`] (machine profiles and
//! materials), [`preview`], [`plate_quality`], [`output`] (atomic file writes), [`error`] and the
//! front end [`serve`].
//!
//! The command line is the `edgelit` binary's own (`src/cli/`, a module of `src/main.rs`): it
//! parses arguments, calls these entry points and prints their reports. `alloc` is the binary's
//! allocator setting, public so the benches measure with it too; it is hidden from the
//! documentation.

#[doc(hidden)]
pub mod alloc;
pub mod calibrate;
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
