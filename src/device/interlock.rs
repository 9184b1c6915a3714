//! The machine's Modbus peripherals around a job (issue [modbus], job integration): before the
//! first motion line every interlock and the chiller limit are checked (the job is refused with the
//! exact reason) and exhaust and air assist are switched on; during the job the points are polled
//! at 2 Hz and the first fault stops the job through the driver's control channel (feed hold, soft
//! reset, laser off, journal written — `send --resume` finishes it once the fault is cleared);
//! after the job the air goes off and the exhaust runs on for `exhaust_after_s`.
//!
//! The Modbus protocol itself is in [`super::modbus`]; this file is only the orchestration.

use super::job::{Control, JobOutcome, JobReport};
use super::modbus::{Fault, Peripherals};
use crate::error::{Error, Result};
use crate::profile::peripherals::PeripheralsConfig;
use crossbeam_channel::Sender;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

/// A running watch over the peripherals during one job.
pub struct Interlocks {
    done: Arc<AtomicBool>,
    fault: Arc<Mutex<Option<Fault>>>,
    monitor: JoinHandle<Peripherals>,
}

impl Interlocks {
    /// Connects, checks every interlock and limit, switches the coils on and starts polling at
    /// [`super::modbus::peripherals::POLL_INTERVAL`]; a fault sends [`Control::Stop`] on `control`.
    /// Errors: a refusal (exit 3) naming the point and value, or the link failing (exit 1).
    pub fn start(config: &PeripheralsConfig, control: Sender<Control>) -> Result<Interlocks> {
        let mut peripherals = Peripherals::connect(config).map_err(|e| e.context("peripherals"))?;
        peripherals.start_job().map_err(|f| Error::refused(format!("peripherals: job refused: {f}")))?;
        let done = Arc::new(AtomicBool::new(false));
        let fault = Arc::new(Mutex::new(None));
        let (d, fl) = (done.clone(), fault.clone());
        let monitor = std::thread::spawn(move || {
            while !d.load(Ordering::Relaxed) {
                std::thread::sleep(super::modbus::peripherals::POLL_INTERVAL);
                if d.load(Ordering::Relaxed) {
                    break;
                }
                if let Err(f) = peripherals.poll() {
                    *fl.lock().expect("fault lock") = Some(f);
                    let _ = control.send(Control::Stop);
                    break;
                }
            }
            peripherals
        });
        Ok(Interlocks { done, fault, monitor })
    }

    /// Ends the watch after the job: names a fault in the report (a job the watch stopped says
    /// which point failed), switches the coils off, and keeps the exhaust on for its run-on time
    /// (this call waits for it, so the exhaust is never left running by a process that exits).
    pub fn finish(self, report: Option<&mut JobReport>) -> Result<()> {
        self.done.store(true, Ordering::Relaxed);
        let mut peripherals =
            self.monitor.join().map_err(|_| Error::other("peripherals: the monitor thread failed"))?;
        if let (Some(f), Some(report)) = (self.fault.lock().expect("fault lock").take(), report) {
            if report.outcome != JobOutcome::Completed {
                report.reason = Some(format!("peripheral fault, job stopped with the laser off: {f}"));
            } else {
                report.warnings.push(format!("peripheral fault after the last line: {f}"));
            }
        }
        let rundown = peripherals.end_job().map_err(|f| Error::other(format!("peripherals: switching off: {f}")))?;
        peripherals
            .finish_rundown_in_background(rundown)
            .join()
            .map_err(|_| Error::other("peripherals: run-on failed"))?
            .1
            .map_err(|f| Error::other(format!("peripherals: exhaust off: {f}")))
    }
}
