//! The HTTP API and the page: routes, the security check on every request, and the mapping of
//! the library's errors to status codes (bad input 400, a machine or state refusal 409, anything
//! else 500; always `{"error", "exit_code"}`). Nothing here decides geometry or machine rules:
//! scans go to [`super::scans`], jobs to [`super::jobs`], profiles to [`crate::profile`].

use super::jobs::{JobRequest, Jobs, MockOptions, StartError};
use super::scans::{ScanStore, Stage};
use super::security::{Guard, Refusal, RequestFacts, TOKEN_COOKIE, TOKEN_HEADER};
use crate::device::job::{Control, Journal};
use crate::error::{Error, ErrorKind};
use axum::body::Body;
use axum::extract::{Path as UrlPath, Query, Request, State};
use axum::http::{header, HeaderMap, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::{get, post};
use axum::{Json, Router};
use futures_util::StreamExt;
use serde_json::{json, Map, Value};
use std::collections::HashMap;
use std::convert::Infallible;
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;

/// Everything the handlers share.
pub struct App {
    /// Who may talk to us.
    pub guard: Guard,
    /// The scans.
    pub scans: ScanStore,
    /// The jobs (the device layer).
    pub jobs: Jobs,
    /// The technician's calibration grids.
    pub calibrations: super::calibration::Calibrations,
    /// `DATA/jobs`: journals and burn logs.
    pub jobs_dir: PathBuf,
    /// The port the page offers first (`--port`).
    pub default_port: Option<String>,
    /// The profile the page offers first (`--profile`).
    pub default_profile: String,
    /// Largest upload, bytes.
    pub max_upload: u64,
    /// Simulated seconds per wall second of `mock` (`None`: as fast as possible).
    pub mock_speed: Option<f64>,
}

type Shared = Arc<App>;

/// A JSON error response.
struct ApiError(StatusCode, String, u8);

impl From<Error> for ApiError {
    fn from(e: Error) -> Self {
        let status = match e.kind {
            ErrorKind::Input => StatusCode::BAD_REQUEST,
            ErrorKind::Refused => StatusCode::CONFLICT,
            ErrorKind::Other => StatusCode::INTERNAL_SERVER_ERROR,
        };
        let code = e.exit_code();
        ApiError(status, e.message, code)
    }
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        (self.0, Json(json!({ "error": self.1, "exit_code": self.2 }))).into_response()
    }
}

fn not_found(what: &str) -> ApiError {
    ApiError(StatusCode::NOT_FOUND, format!("{what}: not found"), 2)
}

type ApiResult<T> = Result<T, ApiError>;

/// The router of the whole server.
pub fn router(app: Shared) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/page.js", get(|| async { asset("text/javascript", super::page::JS) }))
        .route("/page.css", get(|| async { asset("text/css", super::page::CSS) }))
        .route("/login", get(login_form).post(login))
        .route("/api/config", get(config))
        .route("/api/scans", post(upload).get(list_scans))
        .route("/api/scans/{id}", get(scan_summary))
        .route("/api/scans/{id}/pattern", post(repattern))
        .route("/api/scans/{id}/{file}", get(scan_file))
        .route("/api/ports", get(ports))
        .route("/api/machine", post(read_machine))
        .route("/api/jobs", post(start_job))
        .route("/api/jobs/{id}", get(job_status))
        .route("/api/jobs/{id}/events", get(job_events))
        .route("/api/jobs/{id}/{action}", post(job_control))
        .route("/api/calibration", post(start_calibration))
        .route("/api/calibration/{id}", get(calibration_status))
        .route("/api/calibration/{id}/{file}", get(calibration_file))
        .route("/api/profiles", get(list_profiles))
        .route("/api/profiles/{name}", get(show_profile).put(put_profile))
        .layer(axum::middleware::from_fn_with_state(app.clone(), check_request))
        .with_state(app)
}

/// The security rules on every request (see [`super::security`]).
async fn check_request(State(app): State<Shared>, request: Request, next: Next) -> Response {
    let h = request.headers();
    let text = |name: &str| h.get(name).and_then(|v| v.to_str().ok());
    let facts = RequestFacts {
        method: request.method().as_str(),
        path: request.uri().path(),
        host: text("host"),
        origin: text("origin"),
        referer: text("referer"),
        fetch_site: text("sec-fetch-site"),
        authorization: text("authorization"),
        token_header: text(TOKEN_HEADER),
        cookie: text("cookie"),
    };
    match app.guard.check(&facts) {
        Ok(()) => next.run(request).await,
        Err(Refusal::Unauthorized) if request.method() == "GET" && !request.uri().path().starts_with("/api/") => {
            (StatusCode::SEE_OTHER, [(header::LOCATION, "/login")]).into_response()
        }
        Err(Refusal::Unauthorized) => ApiError(
            StatusCode::UNAUTHORIZED,
            format!("this server needs its token: send {TOKEN_HEADER} or log in at /login"),
            2,
        )
        .into_response(),
        Err(Refusal::Forbidden(why)) => ApiError(StatusCode::FORBIDDEN, why, 2).into_response(),
    }
}

fn asset(kind: &'static str, body: &'static str) -> Response {
    ([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-cache")], body).into_response()
}

async fn page() -> Response {
    asset("text/html; charset=utf-8", super::page::HTML)
}

async fn login_form() -> Html<&'static str> {
    Html(super::page::LOGIN)
}

/// `POST /login` (form `token=...`): sets the token cookie and goes to the page.
async fn login(State(app): State<Shared>, body: String) -> Response {
    let token = body
        .split('&')
        .filter_map(|kv| kv.split_once('='))
        .find(|(k, _)| *k == "token")
        .map(|(_, v)| percent_decode(v))
        .unwrap_or_default();
    if !app.guard.token_matches(&token) {
        return (StatusCode::UNAUTHORIZED, Html(super::page::LOGIN_FAILED)).into_response();
    }
    let cookie = format!("{TOKEN_COOKIE}={token}; Path=/; HttpOnly; SameSite=Strict");
    let mut r = (StatusCode::SEE_OTHER, [(header::LOCATION, "/")]).into_response();
    if let Ok(v) = HeaderValue::from_str(&cookie) {
        r.headers_mut().insert(header::SET_COOKIE, v);
    }
    r
}

/// `application/x-www-form-urlencoded` decoding of one value.
fn percent_decode(s: &str) -> String {
    let b = s.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'+' => out.push(b' '),
            b'%' if i + 3 <= b.len() => {
                match u8::from_str_radix(std::str::from_utf8(&b[i + 1..i + 3]).unwrap_or("zz"), 16) {
                    Ok(v) => {
                        out.push(v);
                        i += 2;
                    }
                    Err(_) => out.push(b'%'),
                }
            }
            c => out.push(c),
        }
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// `GET /api/config`: what the page starts with.
async fn config(State(app): State<Shared>) -> Json<Value> {
    Json(json!({
        "port": app.default_port,
        "profile": app.default_profile,
        "material": crate::profile::DEFAULT_MATERIAL,
        "max_upload": app.max_upload,
        "pattern_keys": super::scans::PATTERN_KEYS,
        "views": crate::view::orient::NAMED_VIEWS.iter().map(|v| v.0).collect::<Vec<_>>(),
        "styles": crate::view::lines::Style::ALL.iter().map(|s| s.name()).collect::<Vec<_>>(),
        "line_kinds": crate::view::lines::LineSet::NAMES,
        "max_style_lines": crate::view::lines::styles::MAX_STYLE_LINES,
    }))
}

/// `POST /api/scans?name=FILE.stl` (body: the file) → `{"id"}` (201). The upload is written to
/// disk as it arrives and refused past the size limit; the file is parsed before the answer
/// (the CLI's messages, 400); the stages then run in the background (`GET /api/scans/{id}`).
async fn upload(
    State(app): State<Shared>,
    Query(query): Query<HashMap<String, String>>,
    headers: HeaderMap,
    body: Body,
) -> ApiResult<Response> {
    let name = query
        .get("name")
        .cloned()
        .or_else(|| headers.get("x-file-name").and_then(|v| v.to_str().ok()).map(str::to_string))
        .ok_or_else(|| Error::input("upload: name the file: POST /api/scans?name=bust.stl"))?;
    let limit = app.max_upload;
    let too_big = |n: u64| {
        ApiError(
            StatusCode::PAYLOAD_TOO_LARGE,
            format!("upload {name:?}: {n} bytes is over the limit of {limit} bytes (--max-upload)"),
            2,
        )
    };
    let declared = headers.get(header::CONTENT_LENGTH).and_then(|v| v.to_str().ok()?.parse::<u64>().ok());
    if let Some(n) = declared.filter(|&n| n > limit) {
        return Err(too_big(n));
    }
    let (id, path) = app.scans.new_upload(&name)?;
    let dir = path.parent().expect("an upload is inside its folder").to_path_buf();
    let written = receive(body, &path, limit).await;
    let size = match written {
        Ok(n) => n,
        Err(e) => {
            let _ = std::fs::remove_dir_all(&dir);
            return Err(match e {
                Received::TooBig(n) => too_big(n),
                Received::Failed(m) => ApiError(StatusCode::BAD_REQUEST, format!("upload {name:?}: {m}"), 2),
            });
        }
    };
    if let Some(n) = declared.filter(|&n| n != size) {
        let _ = std::fs::remove_dir_all(&dir);
        return Err(ApiError(
            StatusCode::BAD_REQUEST,
            format!("upload {name:?}: truncated: {size} of the {n} bytes announced arrived"),
            2,
        ));
    }
    let app2 = app.clone();
    let (scan, mesh) = tokio::task::spawn_blocking(move || app2.scans.load(&id, &path))
        .await
        .map_err(|e| Error::other(format!("upload: {e}")))??;
    let triangles = mesh.faces.len();
    let id = scan.id.clone();
    let app2 = app.clone();
    std::thread::spawn(move || app2.scans.process(&scan, mesh));
    Ok((StatusCode::CREATED, Json(json!({ "id": id, "bytes": size, "triangles": triangles }))).into_response())
}

enum Received {
    TooBig(u64),
    Failed(String),
}

/// Streams `body` into `path`, at most `limit` bytes; the byte count.
async fn receive(body: Body, path: &std::path::Path, limit: u64) -> Result<u64, Received> {
    let file = std::fs::File::create(path).map_err(|e| Received::Failed(format!("cannot store: {e}")))?;
    let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
    let mut stream = body.into_data_stream();
    let mut n: u64 = 0;
    while let Some(chunk) = stream.next().await {
        let chunk = chunk.map_err(|e| Received::Failed(format!("the upload broke off: {e}")))?;
        n += chunk.len() as u64;
        if n > limit {
            return Err(Received::TooBig(n));
        }
        out.write_all(&chunk).map_err(|e| Received::Failed(format!("cannot store: {e}")))?;
    }
    out.flush().map_err(|e| Received::Failed(format!("cannot store: {e}")))?;
    Ok(n)
}

async fn list_scans(State(app): State<Shared>) -> Json<Value> {
    Json(json!({ "scans": app.scans.list() }))
}

async fn scan_summary(State(app): State<Shared>, UrlPath(id): UrlPath<String>) -> ApiResult<Json<Value>> {
    let scan = app.scans.get(&id).ok_or_else(|| not_found(&format!("scan {id}")))?;
    Ok(Json(scan.summary()))
}

/// `GET /api/scans/{id}/views.png|preview.png|pattern.svg|job.gcode|report.json`.
async fn scan_file(State(app): State<Shared>, UrlPath((id, file)): UrlPath<(String, String)>) -> ApiResult<Response> {
    let scan = app.scans.get(&id).ok_or_else(|| not_found(&format!("scan {id}")))?;
    let (path, kind) = match file.as_str() {
        "preview.png" => (&scan.files.preview, "image/png"),
        "pattern.svg" => (&scan.files.pattern, "image/svg+xml"),
        "job.gcode" => (&scan.files.job, "text/plain; charset=utf-8"),
        "report.json" => (&scan.files.report, "application/json"),
        "views.png" => (&scan.files.views, "image/png"),
        _ => return Err(not_found(&format!("scan {id}: {file}"))),
    };
    if scan.stage() != Stage::Ready {
        return Err(ApiError(StatusCode::CONFLICT, format!("scan {id}: not ready ({:?})", scan.stage()), 3));
    }
    let bytes = tokio::fs::read(path).await.map_err(|e| Error::other(format!("{file}: {e}")))?;
    Ok(([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-store")], bytes).into_response())
}

/// `POST /api/scans/{id}/pattern` (view, roll, plate, outline_offset, base_tab, profile,
/// material, ...) → the new report.
async fn repattern(
    State(app): State<Shared>,
    UrlPath(id): UrlPath<String>,
    Json(changes): Json<Map<String, Value>>,
) -> ApiResult<Json<Value>> {
    let scan = app.scans.get(&id).ok_or_else(|| not_found(&format!("scan {id}")))?;
    let app2 = app.clone();
    let report = tokio::task::spawn_blocking(move || app2.scans.repattern(&scan, &changes))
        .await
        .map_err(|e| Error::other(format!("pattern: {e}")))??;
    Ok(Json(report))
}

/// `GET /api/ports`: the serial ports of this computer, then `mock`.
async fn ports(State(app): State<Shared>) -> Json<Value> {
    let mut list: Vec<Value> = serialport::available_ports()
        .unwrap_or_default()
        .into_iter()
        .map(|p| {
            let kind = match p.port_type {
                serialport::SerialPortType::UsbPort(u) => {
                    format!("usb {:04x}:{:04x} {}", u.vid, u.pid, u.product.unwrap_or_default())
                }
                serialport::SerialPortType::PciPort => "pci".into(),
                serialport::SerialPortType::BluetoothPort => "bluetooth".into(),
                serialport::SerialPortType::Unknown => "serial".into(),
            };
            json!({ "port": p.port_name, "kind": kind.trim() })
        })
        .collect();
    list.push(json!({ "port": "mock", "kind": "simulated GRBL 1.1 engraver (in-process)" }));
    Json(json!({ "ports": list, "default": app.default_port }))
}

/// `POST /api/machine {"port", "profile"}` (the page's Connect) → what `edgelit profile read`
/// reports, with its keys: `{"port", "profile", "firmware", "version", "banner", "state",
/// "position", "settings", "compared", "differences"}`, each comparison `{"setting", "key",
/// "profile", "machine", "differs"}` and `differences` those that differ; 409 when the port has a job running or another Connect is reading it, the library's errors otherwise (a port that
/// does not answer, a machine in Alarm).
async fn read_machine(State(app): State<Shared>, Json(body): Json<Map<String, Value>>) -> ApiResult<Json<Value>> {
    let port = body
        .get("port")
        .and_then(Value::as_str)
        .map(str::to_string)
        .or_else(|| app.default_port.clone())
        .ok_or_else(|| Error::input("machine: \"port\": a serial device, tcp://HOST:PORT or mock is required"))?;
    let name = match body.get("profile") {
        None | Some(Value::Null) => app.default_profile.clone(),
        Some(v) => v.as_str().ok_or_else(|| Error::input("machine: \"profile\": expected a name"))?.to_string(),
    };
    let profile = crate::profile::Profile::load(&name, Some(app.scans.profile_dir()))?;
    let app2 = app.clone();
    let (port2, profile2) = (port.clone(), profile.clone());
    let read = tokio::task::spawn_blocking(move || app2.jobs.read_machine(&port2, &profile2))
        .await
        .map_err(|e| Error::other(format!("machine: {e}")))?;
    let machine = match read {
        Ok(m) => m,
        Err(StartError::Busy { job }) => {
            return Err(ApiError(
                StatusCode::CONFLICT,
                format!("a job (id {job}) is running on this machine: its settings are read when it has ended"),
                3,
            ))
        }
        Err(StartError::Reading) => return Err(reading_conflict()),
        Err(StartError::Failed(e)) => return Err(e.into()),
    };
    let comparisons = crate::device::settings::compare(&profile, &machine);
    let differences: Vec<&crate::device::settings::Comparison> = comparisons.iter().filter(|c| c.differs).collect();
    let settings: Map<String, Value> = machine.settings.iter().map(|(n, v)| (format!("${n}"), json!(v))).collect();
    Ok(Json(json!({
        "port": port,
        "profile": profile.name,
        "firmware": machine.firmware,
        "version": machine.version,
        "banner": machine.banner,
        "state": machine.state,
        "position": machine.position,
        "settings": settings,
        "compared": comparisons,
        "differences": differences,
    })))
}

/// `POST /api/jobs {"scan", "port", "profile", "material", "resume"}` → `{"id"}` (201); 409 when
/// the port has a job running or a Connect is reading it.
async fn start_job(State(app): State<Shared>, Json(body): Json<Map<String, Value>>) -> ApiResult<Response> {
    let text = |k: &str| body.get(k).and_then(Value::as_str).map(str::to_string);
    let scan_id = text("scan").ok_or_else(|| Error::input("jobs: \"scan\": the id of a ready scan is required"))?;
    let scan = app.scans.get(&scan_id).ok_or_else(|| not_found(&format!("scan {scan_id}")))?;
    let port = text("port")
        .or_else(|| app.default_port.clone())
        .ok_or_else(|| Error::input("jobs: \"port\": a serial device, tcp://HOST:PORT or mock is required"))?;
    let resume = match body.get("resume") {
        None | Some(Value::Null) => None,
        Some(v) => {
            let id = v.as_u64().ok_or_else(|| Error::input("jobs: \"resume\": the id of an earlier job"))?;
            let (status, _) = app.jobs.status(id).ok_or_else(|| not_found(&format!("job {id}")))?;
            Some(Journal::load(std::path::Path::new(&status.journal))?)
        }
    };
    // The job is made for the profile and material asked for: re-plan when they differ.
    let mut changes = Map::new();
    let settings = scan.settings();
    for (key, current) in [("profile", settings.profile), ("material", settings.material)] {
        if let Some(v) = text(key).filter(|v| *v != current) {
            changes.insert(key.into(), v.into());
        }
    }
    let app2 = app.clone();
    let scan2 = scan.clone();
    let (profile, est, gcode) = tokio::task::spawn_blocking(move || -> crate::Result<_> {
        let report = if changes.is_empty() && scan2.stage() == Stage::Ready {
            scan2.summary()["report"].clone()
        } else {
            app2.scans.repattern(&scan2, &changes)?
        };
        let profile = app2.scans.profile_of(&scan2)?;
        let gcode = std::fs::read_to_string(&scan2.files.job)
            .map_err(|e| Error::other(format!("{}: {e}", scan2.files.job.display())))?;
        Ok((profile, report["gcode"]["est_seconds"].as_f64().unwrap_or(0.0), gcode))
    })
    .await
    .map_err(|e| Error::other(format!("jobs: {e}")))??;
    std::fs::create_dir_all(&app.jobs_dir)
        .map_err(|e| Error::other(format!("{}: cannot create: {e}", app.jobs_dir.display())))?;
    let stamp = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default().as_millis();
    let base = app.jobs_dir.join(format!("{scan_id}-{stamp:x}"));
    let request = JobRequest {
        port,
        profile,
        text: gcode,
        label: scan.files.job.display().to_string(),
        journal: base.with_extension("journal.json"),
        resume,
        mock: MockOptions { speed: app.mock_speed, burn_log: Some(base.with_extension("burns.jsonl")) },
        est_seconds: est,
    };
    match app.jobs.start(request) {
        Ok(id) => Ok((StatusCode::CREATED, Json(json!({ "id": id }))).into_response()),
        Err(StartError::Busy { job }) => Err(ApiError(
            StatusCode::CONFLICT,
            format!("a job (id {job}) is running on this machine: stop it or wait for it to finish"),
            3,
        )),
        Err(StartError::Reading) => Err(reading_conflict()),
        Err(StartError::Failed(e)) => Err(e.into()),
    }
}

/// HTTP 409 for a start or a Connect while a Connect reads the same port.
fn reading_conflict() -> ApiError {
    ApiError(
        StatusCode::CONFLICT,
        "this machine's settings are being read (Connect): try again when that has ended".into(),
        3,
    )
}

fn job_id(text: &str) -> ApiResult<u64> {
    text.parse().map_err(|_| not_found(&format!("job {text}")))
}

/// `GET /api/jobs/{id}`: the status so far and, at the end, the run's report.
async fn job_status(State(app): State<Shared>, UrlPath(id): UrlPath<String>) -> ApiResult<Json<Value>> {
    let id = job_id(&id)?;
    let (status, report) = app.jobs.status(id).ok_or_else(|| not_found(&format!("job {id}")))?;
    let mut v = serde_json::to_value(status).expect("status serialises");
    v["report"] = report.unwrap_or(Value::Null);
    Ok(Json(v))
}

/// `GET /api/jobs/{id}/events`: server-sent events, one `progress` per change, then `end`.
async fn job_events(State(app): State<Shared>, UrlPath(id): UrlPath<String>) -> ApiResult<Response> {
    let id = job_id(&id)?;
    let feed = app.jobs.events(id).ok_or_else(|| not_found(&format!("job {id}")))?;
    let stream = futures_util::stream::unfold(feed, |mut feed| async move {
        let ev = feed.next().await?;
        let kind = if ev.status.running { "progress" } else { "end" };
        let event = Event::default().event(kind).json_data(&ev).unwrap_or_else(|_| Event::default());
        Some((Ok::<_, Infallible>(event), feed))
    });
    Ok(Sse::new(stream).keep_alive(KeepAlive::default()).into_response())
}

/// `POST /api/jobs/{id}/pause|resume|stop`.
async fn job_control(
    State(app): State<Shared>,
    UrlPath((id, action)): UrlPath<(String, String)>,
) -> ApiResult<Json<Value>> {
    let id = job_id(&id)?;
    let command = match action.as_str() {
        "pause" => Control::Pause,
        "resume" => Control::Resume,
        "stop" => Control::Stop,
        _ => return Err(not_found(&format!("job {id}: {action}"))),
    };
    match app.jobs.control(id, command) {
        None => Err(not_found(&format!("job {id}"))),
        Some(false) => Err(ApiError(StatusCode::CONFLICT, format!("job {id} has ended: nothing to {action}"), 3)),
        Some(true) => Ok(Json(json!({ "id": id, "sent": action }))),
    }
}

/// `GET /api/profiles`: as `profile list --json`, with the page's profile folder first.
async fn list_profiles(State(app): State<Shared>) -> ApiResult<Json<Value>> {
    let profiles = crate::profile::sources::list_profiles(Some(app.scans.profile_dir()))?;
    Ok(Json(json!({ "profiles": profiles, "profile_dir": app.scans.profile_dir().display().to_string() })))
}

/// `GET /api/profiles/{name}`: the validated profile (as `profile show --json`), its file and text.
async fn show_profile(State(app): State<Shared>, UrlPath(name): UrlPath<String>) -> ApiResult<Json<Value>> {
    let resolved = crate::profile::sources::resolve(&plain_profile_name(&name)?, Some(app.scans.profile_dir()))?;
    let text = resolved.text.clone();
    let label = resolved.label();
    let mut v = serde_json::to_value(resolved.parse()?).expect("a profile serialises");
    v["path"] = label.into();
    v["toml"] = text.into();
    Ok(Json(v))
}

/// `PUT /api/profiles/{name}` `{"KEY": VALUE, ...}` (the keys of `profile set`): validated as
/// `profile set` does, written to the page's profile folder (a shipped profile is copied there
/// first, so the shipped file is never edited from the network). → `{"path", "name", "changes"}`.
async fn put_profile(
    State(app): State<Shared>,
    UrlPath(name): UrlPath<String>,
    Json(body): Json<Map<String, Value>>,
) -> ApiResult<Json<Value>> {
    use crate::profile::sources::{resolve, ProfileSource};
    let name = plain_profile_name(&name)?;
    let dir = app.scans.profile_dir().to_path_buf();
    let mut resolved = resolve(&name, Some(&dir))?;
    let assignments = body
        .iter()
        .map(|(k, v)| {
            let value = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            crate::profile::edit::parse_assignment(&format!("{k}={value}"))
        })
        .collect::<crate::Result<Vec<_>>>()?;
    if assignments.is_empty() {
        return Err(Error::input("profile: nothing to set (send {\"KEY\": VALUE, ...})").into());
    }
    if resolved.source != ProfileSource::ProfileDir {
        // Validate against the shipped text first, so a bad edit leaves no copy behind.
        crate::profile::edit::set_values(&resolved.text, &assignments, &resolved.label(), Some(&resolved.name))?;
        std::fs::create_dir_all(&dir).map_err(|e| Error::other(format!("{}: cannot create: {e}", dir.display())))?;
        let copy = dir.join(format!("{name}.toml"));
        crate::output::write_atomic(&copy, |w| w.write_all(resolved.text.as_bytes()))?;
        resolved = resolve(&name, Some(&dir))?;
    }
    let changes = crate::profile::edit::set_in_file(&resolved, &assignments)?;
    Ok(Json(json!({ "path": resolved.label(), "name": resolved.name, "changes": changes })))
}

/// `POST /api/calibration {"profile", "material", "mode", "power", "speed", "cell", "port",
/// "laser_watts"}` (the flags of `edgelit calibrate`) → the grid (201), and with `port` its job
/// started: `{"id", "job", "cells", "power_pct", "speed_mm_min", "est_seconds", ...}`; 409 when
/// the machine has a job running.
async fn start_calibration(State(app): State<Shared>, Json(body): Json<Map<String, Value>>) -> ApiResult<Response> {
    let profile_name = match body.get("profile").and_then(Value::as_str) {
        Some(p) => plain_profile_name(p)?,
        None => app.default_profile.clone(),
    };
    let port = body.get("port").and_then(Value::as_str).map(str::trim).filter(|p| !p.is_empty()).map(str::to_string);
    let app2 = app.clone();
    let streamed = port.is_some();
    let built = tokio::task::spawn_blocking(move || -> crate::Result<_> {
        let profile = crate::profile::Profile::load(&profile_name, Some(app2.scans.profile_dir()))?;
        let built = app2.calibrations.build(profile, &body)?;
        if streamed {
            // The job grammar and the work area before the port opens (as `edgelit calibrate`).
            let label = built.gcode_path().display().to_string();
            crate::gcode::streamable::check_streamable(
                &label,
                built.text.as_bytes(),
                &crate::gcode::grammar::Policy::default(),
                built.profile.work_area_mm,
                &built.profile.name,
            )?;
        }
        Ok(built)
    })
    .await
    .map_err(|e| Error::other(format!("calibration: {e}")))??;
    if let Some(port) = port {
        let request = JobRequest {
            port,
            profile: built.profile.clone(),
            text: built.text.clone(),
            label: built.gcode_path().display().to_string(),
            journal: built.journal(),
            resume: None,
            mock: MockOptions { speed: app.mock_speed, burn_log: Some(built.burn_log()) },
            est_seconds: built.est_seconds,
        };
        match app.jobs.start(request) {
            Ok(id) => built.set_job(id),
            Err(StartError::Busy { job }) => {
                return Err(ApiError(
                    StatusCode::CONFLICT,
                    format!("a job (id {job}) is running on this machine: stop it or wait for it to finish"),
                    3,
                ))
            }
            Err(StartError::Reading) => return Err(reading_conflict()),
            Err(StartError::Failed(e)) => return Err(e.into()),
        }
    }
    Ok((StatusCode::CREATED, Json(built.summary())).into_response())
}

/// `GET /api/calibration/{id}`: the grid, its job's status, and once a run on `mock` has ended
/// the per-cell table (`table`: energy per mm and cut-through of every cell).
async fn calibration_status(State(app): State<Shared>, UrlPath(id): UrlPath<String>) -> ApiResult<Json<Value>> {
    let c = app.calibrations.get(&id).ok_or_else(|| not_found(&format!("calibration {id}")))?;
    let mut v = c.summary();
    if let Some(job) = c.job() {
        let (status, _) = app.jobs.status(job).ok_or_else(|| not_found(&format!("job {job}")))?;
        let ended_on_mock = !status.running && status.burn_log.is_some();
        v["status"] = serde_json::to_value(&status).expect("status serialises");
        if ended_on_mock {
            let c2 = c.clone();
            v["table"] = tokio::task::spawn_blocking(move || c2.table())
                .await
                .map_err(|e| Error::other(format!("calibration: {e}")))??;
        }
    }
    Ok(Json(v))
}

/// `GET /api/calibration/{id}/grid.svg|grid.gcode`.
async fn calibration_file(
    State(app): State<Shared>,
    UrlPath((id, file)): UrlPath<(String, String)>,
) -> ApiResult<Response> {
    let c = app.calibrations.get(&id).ok_or_else(|| not_found(&format!("calibration {id}")))?;
    let (path, kind) = match file.as_str() {
        "grid.svg" => (c.svg_path(), "image/svg+xml"),
        "grid.gcode" => (c.gcode_path(), "text/plain; charset=utf-8"),
        _ => return Err(not_found(&format!("calibration {id}: {file}"))),
    };
    let bytes = tokio::fs::read(&path).await.map_err(|e| Error::other(format!("{}: {e}", path.display())))?;
    Ok(([(header::CONTENT_TYPE, kind), (header::CACHE_CONTROL, "no-store")], bytes).into_response())
}

/// A profile name from the URL: a name, never a path.
fn plain_profile_name(name: &str) -> crate::Result<String> {
    if name.is_empty() || !name.chars().all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c)) || name.contains("..") {
        return Err(Error::input(format!("profile {name:?}: expected a profile name (letters, digits, - _ .)")));
    }
    Ok(name.trim_end_matches(".toml").to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn form_values_decode() {
        assert_eq!(percent_decode("a+b%21c"), "a b!c");
        assert_eq!(percent_decode("100%"), "100%");
        assert_eq!(percent_decode("%zz"), "%zz");
    }

    #[test]
    fn profile_names_are_not_paths() {
        assert_eq!(plain_profile_name("grbl-1.1-diode").unwrap(), "grbl-1.1-diode");
        assert!(plain_profile_name("../etc/passwd").is_err());
        assert!(plain_profile_name("a/b").is_err());
    }
}
