//! What a session leaves on record: the [`Summary`] counters and one [`BurnRecord`] per burned
//! move, both serialisable as the `--summary` JSON and the `--burn-log` JSONL.

use serde::{Deserialize, Serialize};

/// Session counters, written as JSON by `--summary` and returned by the in-process mock.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Complete lines the protocol loop took in (each gets exactly one `ok`/`error:N`, unless a
    /// reset or the end of the session cut it off).
    pub lines: u64,
    /// `ok` responses sent.
    pub oks: u64,
    /// `error:N` responses sent.
    pub errors: u64,
    /// Bytes dropped because the RX buffer was full (the fault `drop-byte` is not counted).
    pub bytes_dropped: u64,
    /// Times the planner ran empty between two motions of a job because no line was waiting.
    pub planner_starved: u64,
    /// Simulated seconds from the first motion's start to the last motion's end (G0 included).
    pub motion_seconds: f64,
    /// `ALARM:N` messages sent.
    pub alarms: u64,
    /// Resets (soft, `$C` off, `$RST`, or the `reset-after` fault).
    pub resets: u64,
}

/// One burned move in machine coordinates and simulated time: the `--burn-log` line
/// `{"from":[x,y,z],"to":[x,y,z],"s":S,"feed":F,"mode":"M4","t0":..,"t1":..}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BurnRecord {
    /// Start, machine mm.
    pub from: [f64; 3],
    /// End, machine mm.
    pub to: [f64; 3],
    /// Laser S after override and the `$30`/`$31` clamp.
    pub s: f64,
    /// Programmed feed, mm/min.
    pub feed: f64,
    /// `M3` (constant power) or `M4` (dynamic power).
    pub mode: String,
    /// Start, simulated seconds.
    pub t0: f64,
    /// End, simulated seconds.
    pub t1: f64,
}

impl BurnRecord {
    /// Path length, mm.
    pub fn length(&self) -> f64 {
        let d: f64 = (0..3).map(|a| (self.to[a] - self.from[a]).powi(2)).sum();
        d.sqrt()
    }
}
