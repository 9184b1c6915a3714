//! The in-process mock: a [`Session`] on its own thread behind a [`ChannelLink`], for programs
//! (`edgelit run` without `--port`) and tests that want a GRBL without a pty.

use crate::link::{ChannelLink, Connector, MockStream};
use crate::session::{Session, SessionConfig, SessionReport};
use std::io;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Entry point of the in-process mock.
pub struct Mock;

impl Mock {
    /// Powers up a simulated controller on a background thread. Its banner is already waiting
    /// on the returned handle's stream. Fails if the transcript or burn-log file cannot be
    /// created.
    pub fn spawn(config: SessionConfig) -> io::Result<MockHandle> {
        let (link, connector, stream) = ChannelLink::new();
        let mut session = Session::new(config, link)?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = stop.clone();
        let thread = std::thread::Builder::new()
            .name("mock-grbl".into())
            .spawn(move || {
                session.run(&flag)?;
                session.finish(Duration::ZERO)
            })?;
        Ok(MockHandle {
            stream,
            connector,
            stop,
            thread: Some(thread),
        })
    }
}

/// A running in-process mock.
pub struct MockHandle {
    stream: MockStream,
    connector: Connector,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<io::Result<SessionReport>>>,
}

impl MockHandle {
    /// A handle on the current connection: `Read + Write`, with a read timeout (100 ms unless
    /// set), like an opened serial port.
    pub fn stream(&self) -> MockStream {
        self.stream.try_clone()
    }

    /// A new connection (the previous one sees end of stream), e.g. after a
    /// `disconnect-after` fault. The controller keeps its state, as behind a USB-serial
    /// bridge that re-enumerates without resetting the board.
    pub fn reconnect(&mut self) -> MockStream {
        self.stream = self.connector.connect();
        self.stream.try_clone()
    }

    /// Stops the controller and returns its summary and burned moves. Bytes already sent stay
    /// readable on the stream; afterwards reads return end of stream.
    pub fn stop(mut self) -> io::Result<SessionReport> {
        self.shutdown()
    }

    fn shutdown(&mut self) -> io::Result<SessionReport> {
        self.stop.store(true, Ordering::Relaxed);
        let report = match self.thread.take() {
            Some(t) => t
                .join()
                .map_err(|_| io::Error::other("mock thread panicked"))?,
            None => Ok(SessionReport::default()),
        };
        self.connector.close();
        report
    }
}

impl Drop for MockHandle {
    fn drop(&mut self) {
        if self.thread.is_some() {
            let _ = self.shutdown();
        }
    }
}
