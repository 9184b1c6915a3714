//! The thin driver around the [`Supervisor`]: it only moves bytes and time. It writes what the
//! supervisor queued, waits (one `crossbeam-channel` select) for reply bytes, an operator command
//! or a peripheral fault until the supervisor's next deadline, feeds what came with the time, and
//! hands every event on: journal points to the journal writer (a failure goes back in as
//! [`Supervisor::on_journal_failed`]), everything to the caller's sink.
//!
//! While it runs, the connection's writer is registered for the emergency stop: a panic in any
//! thread of the process (the panic hook installed by `EmergencyGuard::arm`) still sends feed
//! hold, soft reset and `M5` to the controller.

use super::events::{JobEvent, JournalPoint};
use super::supervisor::{Control, Supervisor};
use crate::device::conn::{emergency_stop, Conn, SharedWriter};
use crate::device::modbus::Fault;
use crossbeam_channel::{never, select, Receiver};
use std::sync::{Mutex, Once};
use std::time::{Duration, Instant};

/// Where journal points go; `Err` is the reason the write failed.
pub(crate) trait JournalWriter {
    /// Writes one point durably.
    fn write(&mut self, point: &JournalPoint) -> Result<(), String>;
    /// The journal's path, for the report.
    fn path(&self) -> String;
}

/// Runs `sup` over `conn` until it finishes. `clock` is the origin of the supervisor's time.
pub(crate) fn drive(
    sup: &mut Supervisor,
    conn: &mut Conn,
    control: Option<&Receiver<Control>>,
    faults: Option<&Receiver<Fault>>,
    clock: Instant,
    journal: &mut dyn JournalWriter,
    sink: &mut dyn FnMut(&JobEvent),
) {
    let now = || clock.elapsed();
    let incoming = conn.incoming().clone();
    let mut control = control.cloned().unwrap_or_else(never);
    let mut faults = faults.cloned().unwrap_or_else(never);
    loop {
        let out = sup.take_output();
        if !out.is_empty() {
            conn.write(&out);
            if let Some(why) = conn.lost.clone() {
                sup.on_link_lost(now(), &why);
            }
        }
        while let Some(ev) = sup.poll_event() {
            if let JobEvent::Journal(p) = &ev {
                if let Err(e) = journal.write(p) {
                    sup.on_journal_failed(now(), &journal.path(), &e);
                }
            }
            sink(&ev);
        }
        if sup.is_finished() {
            let out = sup.take_output();
            conn.write(&out);
            return;
        }
        let wait = sup.next_deadline().map_or(Duration::from_millis(100), |d| d.saturating_sub(now()));
        let input = select! {
            recv(incoming) -> item => Input::Link(item.ok()),
            recv(control) -> c => Input::Control(c.ok()),
            recv(faults) -> f => Input::Fault(f.ok()),
            default(wait) => Input::Time,
        };
        match input {
            Input::Link(Some(item)) => match conn.accept(item) {
                Some(bytes) => sup.on_bytes(now(), &bytes),
                None => {
                    let why = conn.lost.clone().unwrap_or_default();
                    sup.on_link_lost(now(), &why);
                }
            },
            Input::Link(None) => {
                conn.reader_gone();
                let why = conn.lost.clone().unwrap_or_default();
                sup.on_link_lost(now(), &why);
            }
            Input::Control(Some(c)) => sup.on_command(now(), c),
            Input::Control(None) => control = never(),
            Input::Fault(Some(f)) => sup.on_fault(now(), &f),
            Input::Fault(None) => faults = never(),
            Input::Time => {}
        }
        sup.on_tick(now());
    }
}

/// What one wait brought (`None`: that channel closed).
enum Input {
    Link(Option<crate::device::conn::Incoming>),
    Control(Option<Control>),
    Fault(Option<Fault>),
    Time,
}

/// The writers of the jobs running in this process, for the panic hook.
static ACTIVE: Mutex<Vec<(u64, SharedWriter)>> = Mutex::new(Vec::new());
static HOOK: Once = Once::new();
static NEXT_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

/// Registers a job's writer for the emergency stop while it lives.
pub(crate) struct EmergencyGuard {
    id: u64,
}

impl EmergencyGuard {
    /// Installs the panic hook (once per process, chained before the previous hook) and
    /// registers `writer`: until the guard drops, a panic in any thread sends `!`, `0x18` and,
    /// after [`crate::device::conn::EMERGENCY_BANNER_WAIT`], `M5` to this controller.
    pub(crate) fn arm(writer: SharedWriter) -> EmergencyGuard {
        HOOK.call_once(|| {
            let previous = std::panic::take_hook();
            std::panic::set_hook(Box::new(move |info| {
                let writers: Vec<SharedWriter> = match ACTIVE.try_lock() {
                    Ok(active) => active.iter().map(|(_, w)| w.clone()).collect(),
                    Err(_) => Vec::new(),
                };
                if !writers.is_empty() {
                    eprintln!("edgelit: a thread panicked during a job: emergency stop (feed hold, soft reset, M5)");
                    for w in &writers {
                        emergency_stop(w);
                    }
                }
                previous(info);
            }));
        });
        let id = NEXT_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        ACTIVE.lock().unwrap_or_else(|p| p.into_inner()).push((id, writer));
        EmergencyGuard { id }
    }
}

impl Drop for EmergencyGuard {
    fn drop(&mut self) {
        ACTIVE.lock().unwrap_or_else(|p| p.into_inner()).retain(|(id, _)| *id != self.id);
    }
}
