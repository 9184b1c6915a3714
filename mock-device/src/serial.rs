//! The receive side of the firmware: which bytes are realtime commands (picked off before the
//! buffer), the RX ring that silently drops bytes when full (`grbl/serial.c`), and the line
//! assembler that filters and upper-cases characters into the 80-byte line buffer
//! (`grbl/protocol.c`).

use std::collections::VecDeque;

/// `LINE_BUFFER_SIZE` is 80, so a line holds at most 79 significant characters.
pub const MAX_LINE_CHARS: usize = 79;

/// True for the bytes the serial ISR handles itself instead of buffering: `?`, `!`, `~`, `0x18`
/// and everything from `0x80` up (unknown ones are discarded there too).
pub fn is_realtime(b: u8) -> bool {
    matches!(b, b'?' | b'!' | b'~' | 0x18) || b >= 0x80
}

/// The RX ring: holds bytes the protocol loop has not consumed yet; a byte arriving when it
/// holds `capacity` bytes is dropped.
#[derive(Clone, Debug)]
pub struct RxBuffer {
    bytes: VecDeque<u8>,
    capacity: usize,
}

impl RxBuffer {
    /// An empty ring of `capacity` usable bytes (128 on a stock AVR build).
    pub fn new(capacity: usize) -> Self {
        RxBuffer {
            bytes: VecDeque::with_capacity(capacity),
            capacity,
        }
    }
    /// Stores `b`; returns false when it was dropped because the ring is full.
    pub fn push(&mut self, b: u8) -> bool {
        if self.bytes.len() >= self.capacity {
            return false;
        }
        self.bytes.push_back(b);
        true
    }
    /// The oldest byte, if any.
    pub fn pop(&mut self) -> Option<u8> {
        self.bytes.pop_front()
    }
    /// Bytes waiting.
    pub fn len(&self) -> usize {
        self.bytes.len()
    }
    /// Nothing waiting.
    pub fn is_empty(&self) -> bool {
        self.bytes.is_empty()
    }
    /// Free bytes (the `Bf:` second number).
    pub fn available(&self) -> usize {
        self.capacity - self.bytes.len()
    }
    /// Usable size.
    pub fn capacity(&self) -> usize {
        self.capacity
    }
    /// True when the next byte would be dropped.
    pub fn is_full(&self) -> bool {
        self.bytes.len() >= self.capacity
    }
    /// Flushes everything (`serial_reset_read_buffer` after a reset).
    pub fn clear(&mut self) {
        self.bytes.clear();
    }
}

/// A line as the protocol loop hands it on.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Line {
    /// More than 79 significant characters: answered with `error:11`, not executed.
    Overflow,
    /// The filtered, upper-cased text (may be empty: answered with `ok`).
    Text(String),
}

/// Assembles bytes into lines exactly as `protocol_main_loop` does: `\r` and `\n` each end a
/// line; whitespace and control characters are dropped; `/` is ignored; `( ... )` and `; ...`
/// comments are dropped; lower case is upper-cased; characters past the 79th set the overflow flag.
#[derive(Clone, Debug, Default)]
pub struct LineAssembler {
    buf: String,
    paren: bool,
    semicolon: bool,
    overflow: bool,
}

impl LineAssembler {
    /// Feeds one non-realtime byte; returns the line when `b` ends one.
    pub fn push(&mut self, b: u8) -> Option<Line> {
        if b == b'\n' || b == b'\r' {
            let line = if self.overflow {
                Line::Overflow
            } else {
                Line::Text(std::mem::take(&mut self.buf))
            };
            self.clear();
            return Some(line);
        }
        if self.paren || self.semicolon || self.overflow {
            if b == b')' {
                self.paren = false;
            }
            return None;
        }
        match b {
            0..=b' ' | b'/' => {}
            b'(' => self.paren = true,
            b';' => self.semicolon = true,
            _ if self.buf.len() >= MAX_LINE_CHARS => self.overflow = true,
            b'a'..=b'z' => self.buf.push((b - b'a' + b'A') as char),
            // Bytes >= 0x80 never get here (realtime); keep the rest as ASCII.
            _ => self.buf.push(b as char),
        }
        None
    }
    /// Drops a partly assembled line (reset).
    pub fn clear(&mut self) {
        self.buf.clear();
        self.paren = false;
        self.semicolon = false;
        self.overflow = false;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lines(input: &[u8]) -> Vec<Line> {
        let mut a = LineAssembler::default();
        input.iter().filter_map(|&b| a.push(b)).collect()
    }

    #[test]
    fn filters_like_the_protocol_loop() {
        assert_eq!(
            lines(b"g1 x1.5 (comment) y2 ; tail\n"),
            vec![Line::Text("G1X1.5Y2".into())]
        );
        assert_eq!(
            lines(b"G21\r\n"),
            vec![Line::Text("G21".into()), Line::Text(String::new())]
        );
        assert_eq!(lines(b"/G0\n"), vec![Line::Text("G0".into())]);
    }

    #[test]
    fn seventy_nine_characters_fit_eighty_overflow() {
        let mut ok = vec![b'X'; 79];
        ok.push(b'\n');
        assert_eq!(lines(&ok), vec![Line::Text("X".repeat(79))]);
        let mut long = vec![b'X'; 80];
        long.extend_from_slice(b"\nG0\n");
        assert_eq!(lines(&long), vec![Line::Overflow, Line::Text("G0".into())]);
        // Spaces do not count.
        let spaced: Vec<u8> = "X "
            .repeat(79)
            .into_bytes()
            .into_iter()
            .chain(*b"\n")
            .collect();
        assert_eq!(lines(&spaced), vec![Line::Text("X".repeat(79))]);
    }

    #[test]
    fn ring_drops_when_full() {
        let mut r = RxBuffer::new(2);
        assert!(r.push(1) && r.push(2));
        assert!(!r.push(3));
        assert_eq!(r.available(), 0);
        assert_eq!(r.pop(), Some(1));
        assert!(r.push(4));
    }
}
