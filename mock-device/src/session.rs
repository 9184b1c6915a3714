//! The driver around the state machine: it moves bytes between a [`Link`] and [`Grbl`], runs
//! the simulated clock at the chosen [`Speed`], paces bytes at the baud rate, applies the byte
//! faults, and writes the transcript and the burn log as it goes.
//!
//! Clock rule (the "full look-ahead"): simulated time only advances while the parser is
//! blocked on a full planner (or a sync), or when no input is waiting. With `--speed max` the
//! driver jumps from event to event; "no input waiting" means the link was quiet (no byte either
//! way) for [`QUIET`], long enough for any host's round trip, so a host that streams as fast as it
//! can keeps the planner full and the job's motion time does not depend on its speed.

use crate::faults::{EveryNth, Fault};
use crate::grbl::{Grbl, GrblConfig};
use crate::link::Link;
use crate::records::{BurnRecord, Summary};
use crate::transcript::{Direction, Transcript};
use std::collections::VecDeque;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::PathBuf;
use std::str::FromStr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// How long the link must be silent before `--speed max` lets the clock run on its own.
pub const QUIET: Duration = Duration::from_millis(3);

/// How fast simulated time runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Speed {
    /// Simulated seconds per wall second (1 = realtime; `NX` gives N).
    Factor(f64),
    /// As fast as possible: event to event (for tests).
    Max,
}

impl FromStr for Speed {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let t = s.trim().to_ascii_lowercase();
        if t == "realtime" {
            return Ok(Speed::Factor(1.0));
        }
        if t == "max" {
            return Ok(Speed::Max);
        }
        if let Some(n) = t.strip_suffix('x') {
            if let Ok(f) = n.parse::<f64>() {
                if f > 0.0 && f.is_finite() {
                    return Ok(Speed::Factor(f));
                }
            }
        }
        Err(format!("speed {s:?}: expected realtime, NX (e.g. 10x) or max"))
    }
}

/// Everything a session needs besides its link.
#[derive(Clone, Debug)]
pub struct SessionConfig {
    /// The simulated machine.
    pub grbl: GrblConfig,
    /// Clock speed.
    pub speed: Speed,
    /// Baud rate for pacing (realtime only): baud/10 bytes per second each way.
    pub baud: u32,
    /// `--transcript` file.
    pub transcript: Option<PathBuf>,
    /// `--burn-log` file (JSONL, flushed per record).
    pub burn_log: Option<PathBuf>,
    /// Machine position of the head at power-up, mm (a real controller reports 0,0,0 wherever
    /// the head stands). A host that keeps one simulated machine across sessions (`edgelit
    /// serve`'s `mock`) passes the previous session's [`SessionReport::final_position`], as a
    /// machine that stayed powered between jobs keeps its position.
    pub start_position: [f64; 3],
}

impl Default for SessionConfig {
    fn default() -> Self {
        SessionConfig {
            grbl: GrblConfig::default(),
            speed: Speed::Factor(1.0),
            baud: 115_200,
            transcript: None,
            burn_log: None,
            start_position: [0.0; 3],
        }
    }
}

/// What a finished session leaves.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SessionReport {
    /// Counters.
    pub summary: Summary,
    /// Every burned move, in order.
    pub burns: Vec<BurnRecord>,
    /// Machine position of the head when the session ended, mm.
    pub final_position: [f64; 3],
}

/// Paces a byte stream at a fixed rate against the wall clock.
struct Pacer {
    per_byte: Duration,
    next_free: Instant,
}

impl Pacer {
    fn new(baud: u32) -> Self {
        let bytes_per_second = (baud.max(10) as f64) / 10.0;
        Pacer { per_byte: Duration::from_secs_f64(1.0 / bytes_per_second), next_free: Instant::now() }
    }
    /// How many bytes may go now out of `waiting`.
    fn allow(&mut self, waiting: usize) -> usize {
        let now = Instant::now();
        if self.next_free < now {
            // Idle time does not build up credit beyond one byte.
            self.next_free = self.next_free.max(now - self.per_byte);
        }
        let mut n = 0;
        while n < waiting && self.next_free <= now {
            self.next_free += self.per_byte;
            n += 1;
        }
        n
    }
}

/// A running session: one [`Grbl`] behind one [`Link`].
pub struct Session<L: Link> {
    grbl: Grbl,
    link: L,
    speed: Speed,
    paced: bool,
    pace_in: Pacer,
    pace_out: Pacer,
    staged_in: VecDeque<u8>,
    staged_out: VecDeque<u8>,
    drop_filter: EveryNth,
    garble_filter: EveryNth,
    transcript: Option<Transcript>,
    burn_log: Option<BufWriter<File>>,
    burns: Vec<BurnRecord>,
    wall_start: Instant,
    sim_at_start: f64,
    last_activity: Instant,
    on_link_change: Option<LinkChangeHook>,
}

/// Called with the link's new description after a disconnect fault.
type LinkChangeHook = Box<dyn FnMut(&str) + Send>;

impl<L: Link> Session<L> {
    /// Powers the machine up behind `link`; creates the transcript and burn-log files.
    pub fn new(config: SessionConfig, link: L) -> io::Result<Self> {
        let transcript = config.transcript.as_deref().map(Transcript::create).transpose()?;
        let burn_log = config.burn_log.as_deref().map(|p| File::create(p).map(BufWriter::new)).transpose()?;
        let find = |f: fn(&Fault) -> Option<u64>| config.grbl.faults.iter().find_map(f);
        let drop_every = find(|f| match f {
            Fault::DropByte(n) => Some(*n),
            _ => None,
        });
        let garble_every = find(|f| match f {
            Fault::Garble(n) => Some(*n),
            _ => None,
        });
        Ok(Session {
            grbl: Grbl::powered_at(config.grbl.clone(), config.start_position),
            link,
            speed: config.speed,
            paced: config.speed == Speed::Factor(1.0),
            pace_in: Pacer::new(config.baud),
            pace_out: Pacer::new(config.baud),
            staged_in: VecDeque::new(),
            staged_out: VecDeque::new(),
            drop_filter: EveryNth::new(drop_every),
            garble_filter: EveryNth::new(garble_every),
            transcript,
            burn_log,
            burns: Vec::new(),
            wall_start: Instant::now(),
            sim_at_start: 0.0,
            last_activity: Instant::now(),
            on_link_change: None,
        })
    }

    /// Called with the new description (`pty /dev/pts/M`) when a disconnect fault re-creates
    /// the link under another name.
    pub fn on_link_change(&mut self, f: impl FnMut(&str) + Send + 'static) {
        self.on_link_change = Some(Box::new(f));
    }

    /// The link (for its description).
    pub fn link(&self) -> &L {
        &self.link
    }

    /// Runs until `stop` is set. Link errors end the run with the error.
    pub fn run(&mut self, stop: &AtomicBool) -> io::Result<()> {
        let mut buf = vec![0u8; 16 * 1024];
        while !stop.load(Ordering::Relaxed) {
            self.pump_output()?;
            let timeout = self.read_timeout();
            let n = self.link.read(&mut buf, timeout)?;
            if n > 0 {
                self.last_activity = Instant::now();
                if let Some(t) = self.transcript.as_mut() {
                    t.log(Direction::ToDevice, self.grbl.now(), &buf[..n])?;
                }
                let kept = self.drop_filter.drop_from(&buf[..n]);
                if self.paced {
                    self.staged_in.extend(kept);
                } else {
                    self.grbl.on_bytes(&kept);
                }
            }
            if self.paced && !self.staged_in.is_empty() {
                let k = self.pace_in.allow(self.staged_in.len());
                let bytes: Vec<u8> = self.staged_in.drain(..k).collect();
                self.grbl.on_bytes(&bytes);
            }
            self.run_clock();
            self.collect_burns()?;
            if self.grbl.take_disconnect() {
                self.pump_output()?;
                self.staged_out.clear();
                if let Some(desc) = self.link.disconnect()? {
                    if let Some(f) = self.on_link_change.as_mut() {
                        f(&desc);
                    }
                }
            }
        }
        Ok(())
    }

    fn read_timeout(&self) -> Duration {
        if !self.staged_out.is_empty() || !self.staged_in.is_empty() {
            return Duration::from_millis(1);
        }
        match self.speed {
            Speed::Max => {
                if self.grbl.is_blocked() && !self.grbl.rx_is_full() {
                    Duration::ZERO
                } else if self.grbl.next_event().is_some() {
                    QUIET.saturating_sub(self.last_activity.elapsed())
                } else {
                    Duration::from_millis(20)
                }
            }
            Speed::Factor(f) => match self.grbl.next_event() {
                Some(t) => {
                    let wait = ((t - self.grbl.now()) / f).clamp(0.0, 0.005);
                    Duration::from_secs_f64(wait)
                }
                None => Duration::from_millis(5),
            },
        }
    }

    fn run_clock(&mut self) {
        match self.speed {
            Speed::Max => {
                let Some(t) = self.grbl.next_event() else {
                    return;
                };
                let blocked = self.grbl.is_blocked() && !self.grbl.rx_is_full();
                let quiet = self.last_activity.elapsed() >= QUIET;
                if blocked || quiet {
                    self.grbl.advance_to(t);
                }
            }
            Speed::Factor(f) => {
                let target = self.sim_at_start + self.wall_start.elapsed().as_secs_f64() * f;
                self.grbl.advance_to(target);
            }
        }
    }

    fn pump_output(&mut self) -> io::Result<()> {
        let mut out = self.grbl.take_output();
        if !out.is_empty() {
            self.garble_filter.garble(&mut out);
            self.staged_out.extend(out);
        }
        if self.staged_out.is_empty() {
            return Ok(());
        }
        let k = if self.paced { self.pace_out.allow(self.staged_out.len()) } else { self.staged_out.len() };
        if k == 0 {
            return Ok(());
        }
        let bytes: Vec<u8> = self.staged_out.drain(..k).collect();
        if let Some(t) = self.transcript.as_mut() {
            t.log(Direction::ToHost, self.grbl.now(), &bytes)?;
        }
        self.last_activity = Instant::now();
        self.link.write_all(&bytes)
    }

    fn collect_burns(&mut self) -> io::Result<()> {
        let new = self.grbl.take_burns();
        if new.is_empty() {
            return Ok(());
        }
        if let Some(w) = self.burn_log.as_mut() {
            for b in &new {
                serde_json::to_writer(&mut *w, b).map_err(io::Error::other)?;
                w.write_all(b"\n")?;
            }
            w.flush()?;
        }
        self.burns.extend(new);
        Ok(())
    }

    /// Ends the session: sends what is still queued, waits up to `drain` for the host to read
    /// it (a pty drops unread bytes when the master closes), and returns the report.
    pub fn finish(mut self, drain: Duration) -> io::Result<SessionReport> {
        self.collect_burns()?;
        let out = self.grbl.take_output();
        self.staged_out.extend(out);
        let rest: Vec<u8> = self.staged_out.drain(..).collect();
        if !rest.is_empty() {
            if let Some(t) = self.transcript.as_mut() {
                t.log(Direction::ToHost, self.grbl.now(), &rest)?;
            }
            self.link.write_all(&rest)?;
        }
        self.link.drain(drain);
        Ok(SessionReport {
            summary: self.grbl.summary(),
            burns: std::mem::take(&mut self.burns),
            final_position: self.grbl.position(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_parses() {
        assert_eq!("realtime".parse(), Ok(Speed::Factor(1.0)));
        assert_eq!("10X".parse(), Ok(Speed::Factor(10.0)));
        assert_eq!("max".parse(), Ok(Speed::Max));
        assert!("fast".parse::<Speed>().is_err());
        assert!("0x".parse::<Speed>().is_err());
    }
}
