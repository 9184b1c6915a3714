//! Faults for tests (`--fault KIND:ARG`): their parsing, and the two that act on the raw byte
//! streams (`drop-byte`, `garble`) as small pure filters. The line-counted ones are carried out by
//! the state machine ([`crate::Grbl`]) so that they hit exactly after the N-th line.

use std::fmt;
use std::str::FromStr;

/// One fault.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Fault {
    /// Drop every N-th byte received (line noise).
    DropByte(u64),
    /// Flip bit 0 of every N-th byte sent.
    Garble(u64),
    /// The link goes away after this many lines were answered (a USB hiccup).
    DisconnectAfter(u64),
    /// A hardware reset (banner, position lost) after this many lines were answered.
    ResetAfter(u64),
    /// A hard limit (ALARM:1, critical) after this many lines were answered.
    AlarmAfter(u64),
    /// Every `ok` is delayed by this many milliseconds of simulated time.
    StallOk(u64),
    /// The safety door opens after this many lines were answered.
    DoorAfter(u64),
}

impl FromStr for Fault {
    type Err = String;
    fn from_str(spec: &str) -> Result<Self, String> {
        let (kind, arg) = spec
            .split_once(':')
            .ok_or_else(|| format!("fault {spec:?}: expected KIND:ARG"))?;
        let n: u64 = arg
            .trim()
            .parse()
            .map_err(|_| format!("fault {spec:?}: {arg:?} is not a whole number"))?;
        let positive = |f: fn(u64) -> Fault| {
            if n == 0 {
                Err(format!("fault {spec:?}: the argument must be at least 1"))
            } else {
                Ok(f(n))
            }
        };
        match kind.trim() {
            "drop-byte" => positive(Fault::DropByte),
            "garble" => positive(Fault::Garble),
            "disconnect-after" => Ok(Fault::DisconnectAfter(n)),
            "reset-after" => Ok(Fault::ResetAfter(n)),
            "alarm-after" => Ok(Fault::AlarmAfter(n)),
            "stall-ok" => Ok(Fault::StallOk(n)),
            "door-after" => Ok(Fault::DoorAfter(n)),
            other => Err(format!(
                "fault {spec:?}: unknown kind {other:?} (drop-byte, garble, disconnect-after, \
                 reset-after, alarm-after, stall-ok, door-after)"
            )),
        }
    }
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::DropByte(n) => write!(f, "drop-byte:{n}"),
            Fault::Garble(n) => write!(f, "garble:{n}"),
            Fault::DisconnectAfter(n) => write!(f, "disconnect-after:{n}"),
            Fault::ResetAfter(n) => write!(f, "reset-after:{n}"),
            Fault::AlarmAfter(n) => write!(f, "alarm-after:{n}"),
            Fault::StallOk(n) => write!(f, "stall-ok:{n}"),
            Fault::DoorAfter(n) => write!(f, "door-after:{n}"),
        }
    }
}

/// Drops every N-th byte of a stream (counted over the whole session).
#[derive(Clone, Debug, Default)]
pub struct EveryNth {
    every: Option<u64>,
    count: u64,
}

impl EveryNth {
    /// A filter acting on every `every`-th byte, or a no-op for `None`.
    pub fn new(every: Option<u64>) -> Self {
        EveryNth { every, count: 0 }
    }
    /// True when the next byte is the N-th one.
    fn hit(&mut self) -> bool {
        match self.every {
            Some(n) => {
                self.count += 1;
                self.count.is_multiple_of(n)
            }
            None => false,
        }
    }
    /// `drop-byte`: `bytes` without every N-th byte.
    pub fn drop_from(&mut self, bytes: &[u8]) -> Vec<u8> {
        bytes.iter().copied().filter(|_| !self.hit()).collect()
    }
    /// `garble`: flips bit 0 of every N-th byte in place.
    pub fn garble(&mut self, bytes: &mut [u8]) {
        for b in bytes {
            if self.hit() {
                *b ^= 0x01;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_every_kind_and_rejects_nonsense() {
        assert_eq!("drop-byte:7".parse(), Ok(Fault::DropByte(7)));
        assert_eq!("stall-ok:250".parse(), Ok(Fault::StallOk(250)));
        assert_eq!(
            "door-after:3".parse::<Fault>().unwrap().to_string(),
            "door-after:3"
        );
        assert!("drop-byte:0".parse::<Fault>().is_err());
        assert!("drop-byte".parse::<Fault>().is_err());
        assert!("melt:3".parse::<Fault>().is_err());
        assert!("garble:x".parse::<Fault>().is_err());
    }

    #[test]
    fn filters_count_across_calls() {
        let mut d = EveryNth::new(Some(3));
        assert_eq!(d.drop_from(b"abcd"), b"abd");
        assert_eq!(d.drop_from(b"ef"), b"e");
        let mut g = EveryNth::new(Some(2));
        let mut out = *b"okok";
        g.garble(&mut out);
        assert_eq!(&out, b"ojoj");
    }
}
