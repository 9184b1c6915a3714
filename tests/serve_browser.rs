//! The operator's page in a real browser: Debian's headless Chromium driven through chromedriver
//! (the W3C WebDriver protocol, plain HTTP) loads the page, gives it the demo scan through its
//! file input, picks a view by clicking the candidate views sheet, changes the line style (the
//! preview changes each time), turns the view, starts the job on the mock, waits for 100% and saves a
//! screenshot, which must not be blank; then the technician's tab streams a calibration grid on the
//! mock and shows its per-cell table. Without chromium the test says so on stderr and skips
//! (under CI, `CI` set, it fails instead: .ci/run installs it).

#[path = "support/serve.rs"]
mod serve;

use serde_json::{json, Value};
use serve::{demo_scan, Server};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CHROMIUM: &str = "/usr/bin/chromium";
const CHROMEDRIVER: &str = "/usr/bin/chromedriver";
const ELEMENT: &str = "element-6066-11e4-a52e-4f735466cecf";

struct Driver {
    child: Child,
    addr: String,
    session: String,
}

impl Drop for Driver {
    fn drop(&mut self) {
        let _ = serve::request(&self.addr, &self.addr, "DELETE", &format!("/session/{}", self.session), &[], b"");
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Driver {
    fn call(&self, method: &str, path: &str, body: Value) -> Value {
        let path = format!("/session/{}{path}", self.session);
        let text = if method == "GET" { String::new() } else { body.to_string() };
        let r = serve::request(
            &self.addr,
            &self.addr,
            method,
            &path,
            &[("Content-Type", "application/json")],
            text.as_bytes(),
        );
        let v = r.json();
        assert_eq!(r.status, 200, "{method} {path}: {v}");
        v["value"].clone()
    }

    fn find(&self, css: &str) -> String {
        let v = self.call("POST", "/element", json!({"using": "css selector", "value": css}));
        v[ELEMENT].as_str().unwrap_or_else(|| panic!("no element {css}: {v}")).to_string()
    }

    fn click(&self, css: &str) {
        let el = self.find(css);
        self.call("POST", &format!("/element/{el}/click"), json!({}));
    }

    /// A mouse click at `(dx, dy)` pixels from the centre of the element `css`.
    fn click_at(&self, css: &str, dx: i64, dy: i64) {
        let el = self.find(css);
        let actions = json!({"actions": [{"type": "pointer", "id": "mouse", "parameters": {"pointerType": "mouse"},
        "actions": [
            {"type": "pointerMove", "duration": 0, "origin": {ELEMENT: el}, "x": dx, "y": dy},
            {"type": "pointerDown", "button": 0},
            {"type": "pointerUp", "button": 0}
        ]}]});
        self.call("POST", "/actions", actions);
    }

    /// Saves a screenshot of the page under the test's target folder; returns its bytes.
    fn screenshot(&self, name: &str) -> Vec<u8> {
        let shot = base64_decode(self.call("GET", "/screenshot", json!({})).as_str().unwrap());
        let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
        std::fs::write(&path, &shot).unwrap();
        eprintln!("screenshot: {}", path.display());
        shot
    }

    fn script(&self, js: &str) -> Value {
        self.call("POST", "/execute/sync", json!({"script": js, "args": []}))
    }

    /// Polls the page until `js` returns true (the page's own state, read as the operator sees it).
    fn wait_until(&self, what: &str, js: &str, limit: Duration) {
        let start = Instant::now();
        while self.script(js) != json!(true) {
            let message = self.script("return document.getElementById('message').textContent");
            assert!(start.elapsed() < limit, "the page never showed {what} (message: {message})");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
}

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

fn start_driver(profile_dir: &std::path::Path) -> Driver {
    let port = free_port();
    let addr = format!("127.0.0.1:{port}");
    let child = Command::new(CHROMEDRIVER)
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("chromedriver starts");
    let start = Instant::now();
    loop {
        if std::net::TcpStream::connect(&addr).is_ok() {
            let r = serve::request(&addr, &addr, "GET", "/status", &[], b"");
            if r.status == 200 && r.json()["value"]["ready"] == true {
                break;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(60), "chromedriver did not come up");
        std::thread::sleep(Duration::from_millis(100));
    }
    let args = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--disable-dev-shm-usage",
        "--window-size=1400,1300",
    ];
    let mut args: Vec<String> = args.iter().map(|a| a.to_string()).collect();
    args.push(format!("--user-data-dir={}", profile_dir.display()));
    let caps = json!({"capabilities": {"alwaysMatch": {
        "browserName": "chrome",
        "goog:chromeOptions": {"binary": CHROMIUM, "args": args}
    }}});
    let r = serve::request(
        &addr,
        &addr,
        "POST",
        "/session",
        &[("Content-Type", "application/json")],
        caps.to_string().as_bytes(),
    );
    let v = r.json();
    assert_eq!(r.status, 200, "new session: {v}");
    let session = v["value"]["sessionId"].as_str().unwrap().to_string();
    Driver { child, addr, session }
}

/// Standard base64 (the screenshot) to bytes.
fn base64_decode(text: &str) -> Vec<u8> {
    let value = |c: u8| match c {
        b'A'..=b'Z' => c - b'A',
        b'a'..=b'z' => c - b'a' + 26,
        b'0'..=b'9' => c - b'0' + 52,
        b'+' => 62,
        b'/' => 63,
        _ => panic!("not base64: {c}"),
    };
    let clean: Vec<u8> = text.bytes().filter(|c| !c.is_ascii_whitespace() && *c != b'=').collect();
    let mut out = Vec::with_capacity(clean.len() * 3 / 4);
    for chunk in clean.chunks(4) {
        let v: Vec<u32> = chunk.iter().map(|&c| value(c) as u32).collect();
        let n = v.iter().enumerate().fold(0u32, |acc, (i, x)| acc | (x << (18 - 6 * i)));
        out.extend(&n.to_be_bytes()[1..chunk.len()]);
    }
    out
}

#[test]
fn the_page_takes_the_demo_scan_to_a_burned_plate_in_headless_chromium() {
    if !std::path::Path::new(CHROMIUM).exists() || !std::path::Path::new(CHROMEDRIVER).exists() {
        assert!(std::env::var_os("CI").is_none(), "CI: chromium and chromium-driver must be installed (.ci/run)");
        eprintln!("skipping the browser test: {CHROMIUM} or {CHROMEDRIVER} not installed (apt-get install chromium chromium-driver)");
        return;
    }
    let server = Server::start(&["--mock-speed", "max"]);
    let scan = demo_scan(server.data.path());
    let profile = tempfile::tempdir().unwrap();
    let d = start_driver(profile.path());
    d.call("POST", "/url", json!({"url": server.origin()}));
    d.wait_until("the ports", "return document.querySelectorAll('#port option').length > 0", Duration::from_secs(30));

    // The scan, through the drop zone's file input.
    let input = d.find("#file");
    d.call("POST", &format!("/element/{input}/value"), json!({"text": scan.display().to_string()}));
    d.wait_until("the scan ready", "return !document.getElementById('start').disabled", Duration::from_secs(300));
    d.wait_until(
        "the preview",
        "const i = document.getElementById('preview'); return i.complete && i.naturalWidth > 0",
        Duration::from_secs(30),
    );

    // The candidate views sheet: one button per view, the sheet's picture; a click on its second
    // cell picks that view and the preview changes.
    d.wait_until(
        "the views sheet",
        "const i = document.getElementById('views-img'); return i.complete && i.naturalWidth > 0 && \
         document.querySelectorAll('.view-pick').length >= 7",
        Duration::from_secs(30),
    );
    let before = d.script(PREVIEW_SIGNATURE);
    let n = d.script("return document.querySelectorAll('.view-pick').length").as_i64().unwrap();
    let size =
        d.script("const r = document.getElementById('views-img').getBoundingClientRect(); return [r.width, r.height]");
    let (w, h) = (size[0].as_f64().unwrap(), size[1].as_f64().unwrap());
    let (cols, rows) = (n.min(4) as f64, (n as f64 / 4.0).ceil());
    let second = d.script("return document.querySelectorAll('.view-pick')[1].dataset.view");
    d.click_at("#views-img", (w * (1.5 / cols - 0.5)) as i64, (h * (0.5 / rows - 0.5)) as i64);
    d.wait_until(
        &format!("the sheet's second view {second}"),
        &format!(
            "return document.getElementById('figures').dataset.view === {second} && \
             document.querySelector('.view-pick.active').dataset.view === {second}"
        ),
        Duration::from_secs(60),
    );
    let picked = wait_for_new_preview(&d, &before);
    d.script("document.getElementById('view-box').scrollIntoView()");
    d.screenshot("serve-browser-views.png");

    // The style: depth (the default is slices), a new plate.
    d.click("#style option[value=depth]");
    d.wait_until(
        "the depth style",
        "return document.getElementById('figures').dataset.style === 'depth'",
        Duration::from_secs(60),
    );
    wait_for_new_preview(&d, &picked);
    d.script("document.getElementById('preview-box').scrollIntoView()");
    d.screenshot("serve-browser-depth.png");

    // A view: front, then turned one step right.
    d.click("#view option[value=front]");
    d.wait_until(
        "the front view",
        "return document.getElementById('figures').textContent.includes('0°, 0°, 0°')",
        Duration::from_secs(60),
    );
    d.click("#turn-right");
    d.wait_until(
        "the turned view",
        "return document.getElementById('figures').textContent.includes('15°, 0°, 0°')",
        Duration::from_secs(60),
    );

    // The job on the mock, confirmed, to 100%.
    d.click("#port option[value=mock]");
    d.click("#start");
    let confirm = d.script("return document.getElementById('confirm-text').textContent");
    assert!(confirm.as_str().unwrap().contains("acrylic"), "the confirmation names the material: {confirm}");
    d.click("#confirm-yes");
    d.wait_until("100%", "return document.getElementById('percent').textContent === '100%'", Duration::from_secs(300));
    d.wait_until(
        "the outcome",
        "return document.getElementById('job-outcome').textContent.startsWith('completed')",
        Duration::from_secs(60),
    );
    d.script("document.getElementById('machine-box').scrollIntoView()");

    let shot = d.screenshot("serve-browser.png");
    let decoder = png::Decoder::new(std::io::Cursor::new(&shot));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().expect("the screenshot fits in memory")];
    let info = reader.next_frame(&mut buf).unwrap();
    let px = info.color_type.samples();
    let pixels: Vec<&[u8]> = buf[..info.buffer_size()].chunks(px).map(|p| &p[..3]).collect();
    let background = pixels[0];
    let differ = pixels.iter().filter(|p| *p != &background).count();
    let mut colours: Vec<[u8; 3]> = pixels.iter().map(|p| [p[0] & 0xf0, p[1] & 0xf0, p[2] & 0xf0]).collect();
    colours.sort_unstable();
    colours.dedup();
    assert!(differ * 10 > pixels.len(), "the screenshot is nearly blank ({differ} of {} pixels differ)", pixels.len());
    assert!(colours.len() > 30, "the screenshot has only {} colours", colours.len());
    // The burn canvas has the plate drawn on it (warm laser-on strokes).
    let warm = d.script(
        "const c = document.getElementById('burn'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; \
         let n = 0; for (let i = 0; i < d.length; i += 4) if (d[i] > 200 && d[i + 1] > 120 && d[i + 2] < 120) n++; return n;",
    );
    assert!(warm.as_u64().unwrap() > 500, "the burn canvas shows {warm} laser-on pixels");

    // The technician's tab: the calibration grid built and streamed on the mock, its table.
    d.click("#tab-technician");
    d.wait_until(
        "the calibration ports",
        "return document.querySelectorAll('#cal-port option').length > 0",
        Duration::from_secs(30),
    );
    d.script("document.getElementById('cal-power').value = '20:100:3'; document.getElementById('cal-speed').value = '600:1800:3';");
    d.click("#cal-stream");
    d.wait_until(
        "the calibration table",
        "return document.querySelectorAll('#cal-table td').length === 9",
        Duration::from_secs(300),
    );
    let result = d.script("return document.getElementById('cal-result').textContent");
    assert!(result.as_str().unwrap().contains("9 cells") && result.as_str().unwrap().contains("completed"), "{result}");
    d.script("document.getElementById('calibration-box').scrollIntoView()");
    d.screenshot("serve-browser-calibration.png");
}

/// A checksum of the preview's pixels as the page shows them, or null while it loads.
const PREVIEW_SIGNATURE: &str = "const i = document.getElementById('preview'); \
    if (!i.complete || !i.naturalWidth) return null; \
    const c = document.createElement('canvas'); c.width = i.naturalWidth; c.height = i.naturalHeight; \
    const g = c.getContext('2d'); g.drawImage(i, 0, 0); const d = g.getImageData(0, 0, c.width, c.height).data; \
    let s = 0; for (let k = 0; k < d.length; k += 4) s = (s * 31 + d[k] + 7 * d[k + 1] + 13 * d[k + 2]) % 1000000007; \
    return s;";

/// Waits until the preview has loaded and differs from `before`; its new signature.
fn wait_for_new_preview(d: &Driver, before: &Value) -> Value {
    let start = Instant::now();
    loop {
        let now = d.script(PREVIEW_SIGNATURE);
        if !now.is_null() && &now != before {
            return now;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "the preview never changed from {before}");
        std::thread::sleep(Duration::from_millis(100));
    }
}
