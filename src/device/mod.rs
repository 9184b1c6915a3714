//! Everything that talks to a machine: the GRBL protocol and streamer, the byte links, the job driver.

pub mod grbl;
pub mod job;
pub mod link;
