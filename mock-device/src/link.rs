//! Byte transports between the simulated controller and a host: a raw pseudo-terminal (what a
//! USB-serial adapter looks like to the host), loopback TCP, and in-process pipes. Each is a
//! [`Link`] that the session driver polls.

use serialport::{SerialPort, TTYPort};
use std::collections::VecDeque;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

/// A byte transport as the session driver sees it.
pub trait Link: Send {
    /// Waits up to `timeout` for bytes from the host; `Ok(0)` when none came.
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize>;
    /// Sends bytes to the host (dropped when no host is connected).
    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()>;
    /// Drops the host's connection (the `disconnect-after` fault). Returns the new description
    /// when the link comes back under another name (a new pty).
    fn disconnect(&mut self) -> io::Result<Option<String>>;
    /// Waits, at most `timeout`, until the host has read everything sent.
    fn drain(&mut self, timeout: Duration);
    /// `pty /dev/pts/N` or `tcp 127.0.0.1:PORT` (the first line the binary prints).
    fn describe(&self) -> String;
}

/// A raw pty pair. The mock keeps the master and its own slave handle open, so a host may
/// close and reopen the slave path without the mock seeing a hang-up.
pub struct PtyLink {
    master: TTYPort,
    slave: TTYPort,
    path: String,
    symlink: Option<PathBuf>,
}

impl PtyLink {
    /// Opens a pty pair; with `symlink`, (re)points that path at the slave device.
    pub fn open(symlink: Option<&Path>) -> io::Result<Self> {
        let (master, slave) = TTYPort::pair().map_err(io::Error::other)?;
        let path = slave.name().ok_or_else(|| io::Error::other("pty slave has no name"))?;
        if let Some(link) = symlink {
            match std::fs::remove_file(link) {
                Ok(()) => {}
                Err(e) if e.kind() == io::ErrorKind::NotFound => {}
                Err(e) => return Err(e),
            }
            std::os::unix::fs::symlink(&path, link)?;
        }
        Ok(PtyLink { master, slave, path, symlink: symlink.map(Path::to_path_buf) })
    }

    /// The slave device path a host opens.
    pub fn path(&self) -> &str {
        &self.path
    }
}

impl Drop for PtyLink {
    fn drop(&mut self) {
        if let Some(link) = &self.symlink {
            let _ = std::fs::remove_file(link);
        }
    }
}

fn timed_out(e: &io::Error) -> bool {
    matches!(e.kind(), io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted)
}

impl Link for PtyLink {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        self.master.set_timeout(timeout).map_err(io::Error::other)?;
        match self.master.read(buf) {
            Ok(n) => Ok(n),
            Err(e) if timed_out(&e) => Ok(0),
            Err(e) => Err(e),
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.master.set_timeout(Duration::from_secs(1)).map_err(io::Error::other)?;
        match self.master.write_all(bytes) {
            Ok(()) => Ok(()),
            // Nobody reads and the pty queue is full: the bytes are lost, as on a dead wire.
            Err(e) if timed_out(&e) => Ok(()),
            Err(e) => Err(e),
        }
    }

    fn disconnect(&mut self) -> io::Result<Option<String>> {
        let fresh = PtyLink::open(None)?;
        let old_symlink = self.symlink.take();
        // Replacing the pair closes the old master and slave: the host sees a hang-up.
        let old = std::mem::replace(self, fresh);
        drop(old);
        if let Some(link) = old_symlink {
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink(&self.path, &link)?;
            self.symlink = Some(link);
        }
        Ok(Some(self.describe()))
    }

    fn drain(&mut self, timeout: Duration) {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            match self.slave.bytes_to_read() {
                Ok(0) | Err(_) => return,
                Ok(_) => std::thread::sleep(Duration::from_millis(2)),
            }
        }
    }

    fn describe(&self) -> String {
        format!("pty {}", self.path)
    }
}

/// Loopback TCP: one host at a time; a host that leaves may be followed by another. What the
/// controller sends while no host is connected (the banner at power-up) waits for the next one,
/// up to [`TCP_BACKLOG`] bytes.
pub struct TcpLink {
    listener: TcpListener,
    addr: SocketAddr,
    client: Option<TcpStream>,
    backlog: Vec<u8>,
}

/// Bytes kept for a host that has not connected yet.
pub const TCP_BACKLOG: usize = 64 * 1024;

impl TcpLink {
    /// Listens on `addr` (port 0 picks a free port).
    pub fn bind(addr: &str) -> io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        let addr = listener.local_addr()?;
        Ok(TcpLink { listener, addr, client: None, backlog: Vec::new() })
    }

    /// The bound address.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }
}

impl Link for TcpLink {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        if self.client.is_none() {
            match self.listener.accept() {
                Ok((mut stream, _)) => {
                    stream.set_nonblocking(false)?;
                    stream.set_nodelay(true)?;
                    if stream.write_all(&self.backlog).is_ok() {
                        self.backlog.clear();
                        self.client = Some(stream);
                    }
                }
                Err(e) if timed_out(&e) => {
                    std::thread::sleep(timeout.min(Duration::from_millis(5)));
                    return Ok(0);
                }
                Err(e) => return Err(e),
            }
        }
        let Some(stream) = self.client.as_mut() else {
            return Ok(0);
        };
        let result = if timeout.is_zero() {
            stream.set_nonblocking(true)?;
            let r = stream.read(buf);
            stream.set_nonblocking(false)?;
            r
        } else {
            stream.set_read_timeout(Some(timeout))?;
            stream.read(buf)
        };
        match result {
            Ok(0) => {
                self.client = None;
                Ok(0)
            }
            Ok(n) => Ok(n),
            Err(e) if timed_out(&e) => Ok(0),
            Err(_) => {
                self.client = None;
                Ok(0)
            }
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self.client.as_mut() {
            Some(stream) => {
                if stream.write_all(bytes).is_err() {
                    self.client = None;
                }
            }
            None => {
                let room = TCP_BACKLOG.saturating_sub(self.backlog.len());
                self.backlog.extend_from_slice(&bytes[..bytes.len().min(room)]);
            }
        }
        Ok(())
    }

    fn disconnect(&mut self) -> io::Result<Option<String>> {
        if let Some(stream) = self.client.take() {
            let _ = stream.shutdown(std::net::Shutdown::Both);
        }
        Ok(None)
    }

    fn drain(&mut self, _timeout: Duration) {
        if let Some(stream) = self.client.as_mut() {
            let _ = stream.flush();
        }
    }

    fn describe(&self) -> String {
        format!("tcp {}", self.addr)
    }
}

/// One direction of an in-process byte stream.
#[derive(Default)]
struct Pipe {
    state: Mutex<PipeState>,
    ready: Condvar,
}

#[derive(Default)]
struct PipeState {
    data: VecDeque<u8>,
    closed: bool,
}

impl Pipe {
    fn push(&self, bytes: &[u8]) -> io::Result<()> {
        let mut s = self.state.lock().map_err(|_| io::Error::other("poisoned"))?;
        if s.closed {
            return Err(io::ErrorKind::BrokenPipe.into());
        }
        s.data.extend(bytes);
        self.ready.notify_all();
        Ok(())
    }

    /// Waits up to `timeout`; `None` on timeout, `Some(0)` when closed and empty.
    fn pop(&self, buf: &mut [u8], timeout: Duration) -> io::Result<Option<usize>> {
        let end = Instant::now() + timeout;
        let mut s = self.state.lock().map_err(|_| io::Error::other("poisoned"))?;
        loop {
            if !s.data.is_empty() {
                let n = buf.len().min(s.data.len());
                for (slot, b) in buf.iter_mut().zip(s.data.drain(..n)) {
                    *slot = b;
                }
                return Ok(Some(n));
            }
            if s.closed {
                return Ok(Some(0));
            }
            let now = Instant::now();
            if now >= end {
                return Ok(None);
            }
            s = self.ready.wait_timeout(s, end - now).map_err(|_| io::Error::other("poisoned"))?.0;
        }
    }

    fn close(&self) {
        if let Ok(mut s) = self.state.lock() {
            s.closed = true;
            self.ready.notify_all();
        }
    }

    fn is_empty(&self) -> bool {
        self.state.lock().map(|s| s.data.is_empty()).unwrap_or(true)
    }
}

#[derive(Default)]
struct Pipes {
    to_device: Arc<Pipe>,
    to_host: Arc<Pipe>,
}

/// The host's end of an in-process link: a byte stream like an opened serial port, with a read
/// timeout. `read` returns `ErrorKind::TimedOut` when nothing arrived in time (as serialport
/// does) and `Ok(0)` once the mock disconnected or stopped.
pub struct MockStream {
    to_device: Arc<Pipe>,
    to_host: Arc<Pipe>,
    timeout: Duration,
}

impl MockStream {
    /// Sets how long `read` waits for bytes (default 100 ms, like serialport).
    pub fn set_read_timeout(&mut self, timeout: Duration) {
        self.timeout = timeout;
    }

    /// A second handle on the same stream (for a reader and a writer thread).
    pub fn try_clone(&self) -> MockStream {
        MockStream { to_device: self.to_device.clone(), to_host: self.to_host.clone(), timeout: self.timeout }
    }
}

impl Read for MockStream {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.to_host.pop(buf, self.timeout)? {
            Some(n) => Ok(n),
            None => Err(io::ErrorKind::TimedOut.into()),
        }
    }
}

impl Write for MockStream {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.to_device.push(buf)?;
        Ok(buf.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

/// The device's end of the in-process link. Its [`Connector`] (from [`ChannelLink::new`]) hands out host streams;
/// a new connection replaces the previous one.
pub struct ChannelLink {
    pipes: Arc<Mutex<Pipes>>,
}

/// Creates new host connections to a [`ChannelLink`].
#[derive(Clone)]
pub struct Connector {
    pipes: Arc<Mutex<Pipes>>,
}

impl Connector {
    /// A fresh host stream; the previous one (if any) sees end of stream.
    pub fn connect(&self) -> MockStream {
        let fresh = Pipes::default();
        let stream = MockStream {
            to_device: fresh.to_device.clone(),
            to_host: fresh.to_host.clone(),
            timeout: Duration::from_millis(100),
        };
        if let Ok(mut p) = self.pipes.lock() {
            p.to_device.close();
            p.to_host.close();
            *p = fresh;
        }
        stream
    }

    /// Closes the current connection (the mock stopped).
    pub fn close(&self) {
        if let Ok(p) = self.pipes.lock() {
            p.to_device.close();
            p.to_host.close();
        }
    }
}

impl ChannelLink {
    /// A link with one open connection, returned as its host stream.
    pub fn new() -> (ChannelLink, Connector, MockStream) {
        let pipes = Arc::new(Mutex::new(Pipes::default()));
        let connector = Connector { pipes: pipes.clone() };
        let stream = connector.connect();
        (ChannelLink { pipes }, connector, stream)
    }

    fn current(&self) -> (Arc<Pipe>, Arc<Pipe>) {
        match self.pipes.lock() {
            Ok(p) => (p.to_device.clone(), p.to_host.clone()),
            Err(_) => (Arc::default(), Arc::default()),
        }
    }
}

impl Link for ChannelLink {
    fn read(&mut self, buf: &mut [u8], timeout: Duration) -> io::Result<usize> {
        let (to_device, _) = self.current();
        match to_device.pop(buf, timeout)? {
            Some(0) => {
                // A closed pipe returns at once: do not spin.
                std::thread::sleep(timeout.min(Duration::from_millis(1)));
                Ok(0)
            }
            Some(n) => Ok(n),
            None => Ok(0),
        }
    }

    fn write_all(&mut self, bytes: &[u8]) -> io::Result<()> {
        let (_, to_host) = self.current();
        // A closed connection swallows the bytes, as a dead wire would.
        let _ = to_host.push(bytes);
        Ok(())
    }

    fn disconnect(&mut self) -> io::Result<Option<String>> {
        let (a, b) = self.current();
        a.close();
        b.close();
        Ok(None)
    }

    fn drain(&mut self, timeout: Duration) {
        let end = Instant::now() + timeout;
        let (_, to_host) = self.current();
        while !to_host.is_empty() && Instant::now() < end {
            std::thread::sleep(Duration::from_millis(1));
        }
    }

    fn describe(&self) -> String {
        "in-process".to_string()
    }
}
