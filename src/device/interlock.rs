//! The machine's Modbus peripherals around a job (issue \[modbus\], job integration), started by
//! the job runner itself ([`super::job::run_job`]), so no front end can stream without them:
//! before the first line every interlock and the chiller limit are checked (the job is refused
//! with the point named) and exhaust and air assist are switched on; during the job the points
//! are polled at 2 Hz and the first fault goes to the supervisor on a channel (a controlled stop
//! naming the point; `send --resume` finishes the job once the fault is cleared); after the job
//! the air goes off and the exhaust runs on for `exhaust_after_s`.
//!
//! The Modbus protocol itself is in [`super::modbus`]; this file is only the orchestration.

use super::modbus::{Fault, Peripherals};
use crate::error::{Error, Result};
use crate::profile::peripherals::PeripheralsConfig;
use crossbeam_channel::Sender;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;

/// A running watch over the peripherals during one job.
pub struct Interlocks {
    done: Arc<AtomicBool>,
    monitor: JoinHandle<Peripherals>,
}

impl Interlocks {
    /// Connects, checks every interlock and limit, switches the coils on and starts polling at
    /// [`super::modbus::peripherals::POLL_INTERVAL`]; the first fault is sent on `faults` and
    /// ends the polling. `Ok(Err(fault))`: the job is refused (the point and value named; the
    /// coils already switched on are switched off again). `Err`: the peripherals' link cannot be
    /// opened (exit 1).
    pub fn start(config: &PeripheralsConfig, faults: Sender<Fault>) -> Result<std::result::Result<Interlocks, Fault>> {
        let mut peripherals = Peripherals::connect(config).map_err(|e| e.context("peripherals"))?;
        if let Err(f) = peripherals.start_job() {
            let _ = peripherals.end_job().map(|r| peripherals.finish_rundown(r));
            return Ok(Err(f));
        }
        let done = Arc::new(AtomicBool::new(false));
        let d = done.clone();
        let monitor = std::thread::Builder::new()
            .name("interlocks".into())
            .spawn(move || {
                while !d.load(Ordering::Relaxed) {
                    std::thread::sleep(super::modbus::peripherals::POLL_INTERVAL);
                    if d.load(Ordering::Relaxed) {
                        break;
                    }
                    if let Err(f) = peripherals.poll() {
                        let _ = faults.send(f);
                        break;
                    }
                }
                peripherals
            })
            .map_err(|e| Error::other(format!("peripherals: cannot start the monitor thread: {e}")))?;
        Ok(Ok(Interlocks { done, monitor }))
    }

    /// Ends the watch after the job: switches the coils off and keeps the exhaust on for its
    /// run-on time (this call waits for it, so the exhaust is never left running by a process
    /// that exits). `Err` names what could not be switched.
    pub fn finish(self) -> Result<()> {
        self.done.store(true, Ordering::Relaxed);
        let mut peripherals =
            self.monitor.join().map_err(|_| Error::other("peripherals: the monitor thread failed"))?;
        let rundown = peripherals.end_job().map_err(|f| Error::other(format!("peripherals: switching off: {f}")))?;
        peripherals
            .finish_rundown_in_background(rundown)
            .join()
            .map_err(|_| Error::other("peripherals: run-on failed"))?
            .1
            .map_err(|f| Error::other(format!("peripherals: exhaust off: {f}")))
    }
}
