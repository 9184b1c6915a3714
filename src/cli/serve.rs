//! `edgelit serve [--listen 127.0.0.1:8080] [--token TOKEN] [--profile NAME] [--port PORT|mock]
//! [--data DIR]`: the operator's page (see [`edgelit::serve`]).

use super::Outcome;
use edgelit::error::{Error, Result};
use edgelit::serve::{serve, ServeOptions, DEFAULT_MAX_UPLOAD};
use std::io::Write;
use std::path::PathBuf;

/// Arguments of `edgelit serve`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Address and port to listen on; anything but loopback needs --token. Port 0 picks a free one.
    #[arg(long, value_name = "ADDR:PORT", default_value = "127.0.0.1:8080")]
    pub listen: String,
    /// A secret every request must carry (header X-Edgelit-Token, Authorization: Bearer, or the
    /// cookie the login form at /login sets). Required off loopback. Also read from $EDGELIT_TOKEN
    /// (which, unlike a flag, other users of the computer cannot see in the process list).
    #[arg(long, value_name = "TOKEN")]
    pub token: Option<String>,
    /// The machine profile the page starts with.
    #[arg(long, value_name = "NAME", default_value = edgelit::profile::DEFAULT_PROFILE)]
    pub profile: String,
    /// The port the page starts with: a serial device, tcp://HOST:PORT, or mock.
    #[arg(long, value_name = "PORT|mock")]
    pub port: Option<String>,
    /// Where scans, journals, burn logs and edited profiles are kept.
    #[arg(long, value_name = "DIR", default_value = "edgelit-data")]
    pub data: PathBuf,
    /// Largest scan upload in MiB.
    #[arg(long, value_name = "MIB", default_value_t = DEFAULT_MAX_UPLOAD >> 20)]
    pub max_upload: u64,
    /// Clock of the simulated engraver behind `mock`: realtime, NX (N times realtime) or max.
    #[arg(long, value_name = "realtime|NX|max", default_value = "realtime")]
    pub mock_speed: String,
}

/// Runs `serve` until Ctrl-C or SIGTERM.
pub fn run(args: Args) -> Result<Outcome> {
    let listen = args
        .listen
        .parse()
        .map_err(|_| Error::input(format!("--listen {:?}: expected ADDRESS:PORT, e.g. 127.0.0.1:8080", args.listen)))?;
    if let Some(p) = &args.port {
        edgelit::device::link::LinkSpec::parse(p)?;
    }
    let profile_dir = args.data.join("profiles");
    std::fs::create_dir_all(&profile_dir)
        .map_err(|e| Error::input(format!("--data {}: cannot create: {e}", args.data.display())))?;
    edgelit::profile::Profile::load(&args.profile, Some(&profile_dir))?;
    let mock_speed = match args.mock_speed.parse::<mock_device::Speed>() {
        Ok(mock_device::Speed::Max) => None,
        Ok(mock_device::Speed::Factor(f)) => Some(f),
        Err(e) => return Err(Error::input(format!("--mock-speed {:?}: {e}", args.mock_speed))),
    };
    if args.max_upload == 0 {
        return Err(Error::input("--max-upload must be at least 1 MiB"));
    }
    let options = ServeOptions {
        listen,
        token: args.token.or_else(|| std::env::var("EDGELIT_TOKEN").ok()),
        profile: args.profile,
        port: args.port,
        data: args.data,
        max_upload: args.max_upload << 20,
        mock_speed,
    };
    serve(options, |addr| {
        // One line on stdout that scripts (and the tests) read to find the page.
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "edgelit serve: listening on http://{addr}/");
        let _ = out.flush();
    })?;
    Ok(Outcome::ok(serde_json::json!({}), "serve: stopped".into()))
}
