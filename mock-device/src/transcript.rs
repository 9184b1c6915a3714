//! `--transcript FILE`: every byte both ways, one line per chunk:
//! `<wall s> <sim s> <direction> <escaped bytes>` where `>` is host-to-device and `<` is
//! device-to-host; printable ASCII stays as is, `\r \n \t \\` are escaped, the rest is `\xNN`.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::Instant;

/// Direction of a chunk.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    /// Host to device.
    ToDevice,
    /// Device to host.
    ToHost,
}

/// An open transcript file.
pub struct Transcript {
    out: BufWriter<File>,
    start: Instant,
}

/// Escapes bytes for one transcript line.
pub fn escape(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len());
    for &b in bytes {
        match b {
            b'\r' => s.push_str("\\r"),
            b'\n' => s.push_str("\\n"),
            b'\t' => s.push_str("\\t"),
            b'\\' => s.push_str("\\\\"),
            0x20..=0x7E => s.push(b as char),
            _ => s.push_str(&format!("\\x{b:02X}")),
        }
    }
    s
}

impl Transcript {
    /// Creates (truncates) the file.
    pub fn create(path: &Path) -> io::Result<Self> {
        Ok(Transcript {
            out: BufWriter::new(File::create(path)?),
            start: Instant::now(),
        })
    }

    /// Logs one chunk; flushed at once so a killed session keeps its transcript.
    pub fn log(&mut self, dir: Direction, sim_seconds: f64, bytes: &[u8]) -> io::Result<()> {
        if bytes.is_empty() {
            return Ok(());
        }
        let arrow = match dir {
            Direction::ToDevice => '>',
            Direction::ToHost => '<',
        };
        writeln!(
            self.out,
            "{:.6} {:.6} {arrow} {}",
            self.start.elapsed().as_secs_f64(),
            sim_seconds,
            escape(bytes)
        )?;
        self.out.flush()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn escapes_control_and_realtime_bytes() {
        assert_eq!(
            super::escape(b"ok\r\n?\x18\x85\\"),
            "ok\\r\\n?\\x18\\x85\\\\"
        );
    }
}
