//! `edgelit serve`: the operator's page, a local web server from scan to burned plate.
//!
//! [`serve`] binds the listen address (127.0.0.1 unless told otherwise; anything else needs a
//! token, see [`security`]), serves the page built into the binary ([`page`]) and its JSON API
//! ([`api`]), and on Ctrl-C or SIGTERM stops every running job the safe way ([`jobs`]) before it
//! exits. Scans live in `DATA/scans/ID/`, journals and burn logs in `DATA/jobs/`, profiles the
//! technician edits in `DATA/profiles/`, calibration grids in `DATA/calibration/ID/`.

pub mod api;
pub mod calibration;
pub mod jobs;
pub mod page;
pub mod scans;
pub mod security;

use crate::error::{Error, Result};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// The default upload limit: 256 MiB (a 2-million-triangle binary STL is about 100 MB).
pub const DEFAULT_MAX_UPLOAD: u64 = 256 << 20;

/// What `edgelit serve` is told.
#[derive(Debug, Clone)]
pub struct ServeOptions {
    /// Where to listen.
    pub listen: SocketAddr,
    /// The token every request must carry (required off loopback).
    pub token: Option<String>,
    /// The profile the page offers first.
    pub profile: String,
    /// The port the page offers first.
    pub port: Option<String>,
    /// Where scans, journals and edited profiles go.
    pub data: PathBuf,
    /// Largest upload, bytes.
    pub max_upload: u64,
    /// Simulated seconds per wall second of `mock` (`None`: as fast as possible).
    pub mock_speed: Option<f64>,
}

/// Runs the server until Ctrl-C or SIGTERM; then stops running jobs the safe way and returns.
/// `ready` is called with the bound address once the server accepts connections.
pub fn serve(options: ServeOptions, ready: impl FnOnce(SocketAddr)) -> Result<()> {
    // Refused before anything listens: a network address without a token.
    security::Guard::new(options.listen, options.token.clone())?;
    std::fs::create_dir_all(&options.data)
        .map_err(|e| Error::input(format!("--data {}: cannot create: {e}", options.data.display())))?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::other(format!("serve: cannot start the runtime: {e}")))?;
    let app = runtime.block_on(async {
        let listener = tokio::net::TcpListener::bind(options.listen)
            .await
            .map_err(|e| Error::input(format!("--listen {}: cannot listen: {e}", options.listen)))?;
        let bound = listener.local_addr().map_err(|e| Error::other(format!("serve: {e}")))?;
        let app = Arc::new(api::App {
            // The Host and Origin rules name the address as bound (port 0 picks one).
            guard: security::Guard::new(bound, options.token.clone())?,
            scans: scans::ScanStore::new(options.data.join("scans"), options.data.join("profiles")),
            jobs: jobs::Jobs::default(),
            calibrations: calibration::Calibrations::new(options.data.join("calibration")),
            jobs_dir: options.data.join("jobs"),
            default_port: options.port.clone(),
            default_profile: options.profile.clone(),
            max_upload: options.max_upload,
            mock_speed: options.mock_speed,
        });
        ready(bound);
        let app2 = app.clone();
        let stopped = Arc::new(tokio::sync::Notify::new());
        let stopped2 = stopped.clone();
        let shutdown = async move {
            stop_signal().await;
            eprintln!("serve: stopping: running jobs get a controlled stop (feed hold, reset, laser off, journal)");
            let _ = tokio::task::spawn_blocking(move || app2.jobs.stop_all()).await;
            stopped2.notify_one();
        };
        let server = axum::serve(listener, api::router(app.clone())).with_graceful_shutdown(shutdown);
        // Once the jobs have stopped, connections still open (an upload, a page's event stream)
        // get a few seconds to finish.
        tokio::select! {
            r = server => r.map_err(|e| Error::other(format!("serve: {e}")))?,
            _ = async {
                stopped.notified().await;
                tokio::time::sleep(std::time::Duration::from_secs(3)).await;
            } => {},
        }
        Ok::<_, Error>(app)
    })?;
    runtime.shutdown_timeout(std::time::Duration::from_secs(2));
    app.jobs.stop_all();
    Ok(())
}

/// Ctrl-C or SIGTERM.
async fn stop_signal() {
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}
