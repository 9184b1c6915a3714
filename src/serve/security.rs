//! Who may talk to the page, as pure rules over a request's facts (no I/O here).
//!
//! - The server listens on 127.0.0.1 unless told otherwise; any address that is not loopback
//!   needs a token, or the server refuses to start ([`Guard::new`]).
//! - With a token, every request carries it: `Authorization: Bearer TOKEN`, `X-Edgelit-Token`,
//!   or the `edgelit_token` cookie the login form sets. Only the login form itself is open.
//! - Every request's `Host` must name this server (a page on another site cannot reach it through
//!   a DNS name that points here), and every request that changes something (any method but GET,
//!   HEAD, OPTIONS) must come from this server's own page: an `Origin` (or, without one, a
//!   `Referer`) other than `http://HOST` is refused, and so is `Sec-Fetch-Site: cross-site`.

use crate::error::{Error, Result};
use std::net::SocketAddr;

/// The cookie the login form sets.
pub const TOKEN_COOKIE: &str = "edgelit_token";
/// The header scripts may send the token in (besides `Authorization: Bearer`).
pub const TOKEN_HEADER: &str = "x-edgelit-token";

/// What the rules look at in one request (header values as received).
#[derive(Debug, Clone, Copy, Default)]
pub struct RequestFacts<'a> {
    /// `GET`, `POST`, ...
    pub method: &'a str,
    /// The path, without the query.
    pub path: &'a str,
    /// `Host`.
    pub host: Option<&'a str>,
    /// `Origin`.
    pub origin: Option<&'a str>,
    /// `Referer`.
    pub referer: Option<&'a str>,
    /// `Sec-Fetch-Site`.
    pub fetch_site: Option<&'a str>,
    /// `Authorization`.
    pub authorization: Option<&'a str>,
    /// `X-Edgelit-Token`.
    pub token_header: Option<&'a str>,
    /// `Cookie`.
    pub cookie: Option<&'a str>,
}

/// Why a request was refused.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Refusal {
    /// No token or a wrong one (401; the page shows the login form).
    Unauthorized,
    /// A request from elsewhere (403), and why.
    Forbidden(String),
}

/// The rules of one server.
#[derive(Debug, Clone)]
pub struct Guard {
    listen: SocketAddr,
    token: Option<String>,
}

impl Guard {
    /// The rules for a server on `listen`; refuses (exit 2) a non-loopback address without a token
    /// and an empty token.
    pub fn new(listen: SocketAddr, token: Option<String>) -> Result<Guard> {
        if let Some(t) = &token {
            if t.trim().is_empty() {
                return Err(Error::input("--token: empty; give a secret of at least 8 characters"));
            }
            if t.len() < 8 {
                return Err(Error::input("--token: too short; give a secret of at least 8 characters"));
            }
        }
        if !listen.ip().is_loopback() && token.is_none() {
            return Err(Error::input(format!(
                "--listen {listen}: not a loopback address, so anyone on the network could move the laser; \
                 give --token SECRET (every request then needs it) or listen on 127.0.0.1"
            )));
        }
        Ok(Guard { listen, token })
    }

    /// Whether requests need the token.
    pub fn needs_token(&self) -> bool {
        self.token.is_some()
    }

    /// Whether `given` is the token (in time independent of where they differ).
    pub fn token_matches(&self, given: &str) -> bool {
        self.token.as_deref().is_some_and(|t| constant_time_eq(t.as_bytes(), given.trim().as_bytes()))
    }

    /// Checks one request: `Ok` to serve it.
    pub fn check(&self, r: &RequestFacts<'_>) -> std::result::Result<(), Refusal> {
        let host = r.host.map(str::trim).unwrap_or("");
        if !self.host_allowed(host) {
            return Err(Refusal::Forbidden(format!("Host {host:?} is not this server ({}): refused", self.listen)));
        }
        let changes = !matches!(r.method, "GET" | "HEAD" | "OPTIONS");
        if changes {
            if r.fetch_site.is_some_and(|s| s.trim().eq_ignore_ascii_case("cross-site")) {
                return Err(Refusal::Forbidden("a request from another site: refused".into()));
            }
            let own = format!("http://{host}");
            let from = match (r.origin, r.referer) {
                (Some(o), _) => Some(o.trim().trim_end_matches('/').to_string()),
                (None, Some(referer)) => Some(origin_of(referer)),
                (None, None) => None,
            };
            if let Some(from) = from {
                if !from.eq_ignore_ascii_case(&own) {
                    return Err(Refusal::Forbidden(format!(
                        "a request from {from} to {own}: only this server's own page may change anything"
                    )));
                }
            }
        }
        if self.token.is_none() || r.path == "/login" {
            return Ok(());
        }
        let bearer = r.authorization.and_then(|a| a.trim().strip_prefix("Bearer "));
        let cookie = r.cookie.and_then(|c| {
            c.split(';').filter_map(|kv| kv.trim().split_once('=')).find(|(k, _)| *k == TOKEN_COOKIE).map(|(_, v)| v)
        });
        if [bearer, r.token_header, cookie].into_iter().flatten().any(|t| self.token_matches(t)) {
            Ok(())
        } else {
            Err(Refusal::Unauthorized)
        }
    }

    /// A `Host` that names this server: its address and port, and for loopback also `localhost`;
    /// on an unspecified address (0.0.0.0, ::) any name with the right port (the token guards it).
    fn host_allowed(&self, host: &str) -> bool {
        let port = self.listen.port();
        let Some((name, p)) = host.rsplit_once(':') else {
            return false;
        };
        if p.parse::<u16>() != Ok(port) || name.is_empty() {
            return false;
        }
        let ip = self.listen.ip();
        if ip.is_unspecified() {
            return true;
        }
        let name = name.trim_start_matches('[').trim_end_matches(']');
        if name.parse::<std::net::IpAddr>().is_ok_and(|n| n == ip) {
            return true;
        }
        ip.is_loopback() && name.eq_ignore_ascii_case("localhost")
    }
}

/// `http://host:port` of a URL.
fn origin_of(url: &str) -> String {
    let url = url.trim();
    match url.find("://") {
        Some(i) => {
            let rest = &url[i + 3..];
            let end = rest.find('/').unwrap_or(rest.len());
            format!("{}{}", &url[..i + 3], &rest[..end])
        }
        None => url.to_string(),
    }
}

fn constant_time_eq(a: &[u8], b: &[u8]) -> bool {
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn guard(listen: &str, token: Option<&str>) -> Guard {
        Guard::new(listen.parse().unwrap(), token.map(str::to_string)).unwrap()
    }

    fn post<'a>(host: &'a str, origin: Option<&'a str>) -> RequestFacts<'a> {
        RequestFacts { method: "POST", path: "/api/jobs", host: Some(host), origin, ..Default::default() }
    }

    #[test]
    fn a_network_listen_needs_a_token() {
        let e = Guard::new("0.0.0.0:8080".parse().unwrap(), None).unwrap_err();
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("--token"), "{e}");
        assert!(Guard::new("192.168.1.5:8080".parse().unwrap(), Some("short".into())).is_err());
        assert!(Guard::new("192.168.1.5:8080".parse().unwrap(), Some("long enough".into())).is_ok());
        assert!(Guard::new("[::1]:8080".parse().unwrap(), None).is_ok());
    }

    #[test]
    fn cross_origin_changes_are_refused_and_own_page_ones_pass() {
        let g = guard("127.0.0.1:8080", None);
        assert_eq!(g.check(&post("127.0.0.1:8080", Some("http://127.0.0.1:8080"))), Ok(()));
        assert_eq!(g.check(&post("localhost:8080", Some("http://localhost:8080"))), Ok(()));
        assert_eq!(g.check(&post("127.0.0.1:8080", None)), Ok(()), "a script without Origin");
        assert!(matches!(g.check(&post("127.0.0.1:8080", Some("http://evil.example"))), Err(Refusal::Forbidden(_))));
        assert!(matches!(g.check(&post("127.0.0.1:8080", Some("null"))), Err(Refusal::Forbidden(_))));
        let referer = RequestFacts { referer: Some("http://evil.example/page"), ..post("127.0.0.1:8080", None) };
        assert!(matches!(g.check(&referer), Err(Refusal::Forbidden(_))));
        let site = RequestFacts { fetch_site: Some("cross-site"), ..post("127.0.0.1:8080", None) };
        assert!(matches!(g.check(&site), Err(Refusal::Forbidden(_))));
        // DNS rebinding: a name that is not this server, even on a GET.
        let get = RequestFacts { method: "GET", path: "/", host: Some("evil.example:8080"), ..Default::default() };
        assert!(matches!(g.check(&get), Err(Refusal::Forbidden(_))));
        assert!(matches!(g.check(&post("127.0.0.1:9999", None)), Err(Refusal::Forbidden(_))));
        // A cross-site GET reads nothing that changes the machine: allowed by these rules.
        let get = RequestFacts { method: "GET", path: "/", host: Some("127.0.0.1:8080"), ..Default::default() };
        assert_eq!(g.check(&get), Ok(()));
    }

    #[test]
    fn the_token_is_taken_from_header_bearer_or_cookie() {
        let g = guard("0.0.0.0:8080", Some("s3cret-token"));
        let base =
            RequestFacts { method: "GET", path: "/api/ports", host: Some("10.0.0.2:8080"), ..Default::default() };
        assert_eq!(g.check(&base), Err(Refusal::Unauthorized));
        assert_eq!(g.check(&RequestFacts { token_header: Some("wrong-token!"), ..base }), Err(Refusal::Unauthorized));
        assert_eq!(g.check(&RequestFacts { token_header: Some("s3cret-token"), ..base }), Ok(()));
        assert_eq!(g.check(&RequestFacts { authorization: Some("Bearer s3cret-token"), ..base }), Ok(()));
        assert_eq!(g.check(&RequestFacts { cookie: Some("a=b; edgelit_token=s3cret-token"), ..base }), Ok(()));
        assert_eq!(g.check(&RequestFacts { path: "/login", ..base }), Ok(()), "the login form is open");
    }
}
