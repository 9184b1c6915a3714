//! `edgelit serve` through a real listening server on 127.0.0.1: the demo scan uploaded, the
//! view changed, a job on the mock followed over server-sent events to the end and its burn log
//! compared with the job; pause, resume, stop, a 409 on a second start, resume from the journal;
//! a job on mock-grbl over a pty that loses its link, says why and resumes to the whole plate;
//! the views sheet following the style and plate; Connect (`profile read`); the token, origin
//! and upload rules.

#[path = "support/serve.rs"]
mod serve;
#[path = "stream_support/mod.rs"]
mod stream_support;

use serde_json::json;
use serve::{demo_scan, upload_ready, Events, Server};

fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "not a PNG");
    let be = |i: usize| u32::from_be_bytes(bytes[i..i + 4].try_into().unwrap());
    (be(16), be(20))
}

#[test]
fn a_scan_goes_from_upload_to_a_plate_burned_on_the_mock() {
    let server = Server::start(&["--mock-speed", "max"]);
    let (id, summary) = upload_ready(&server, &demo_scan(server.data.path()), "bust.stl");
    let report = &summary["report"];
    assert!(report["quad"].is_object() && report["repair"].is_object(), "{report}");
    assert!(report["gcode"]["strokes"].as_u64().unwrap() > 0);
    let listed = server.get_json("/api/scans");
    assert_eq!(listed["scans"][0]["id"], id.as_str());

    let first = server.request("GET", &format!("/api/scans/{id}/preview.png"), &[], b"");
    assert_eq!(first.status, 200);
    assert_eq!(
        png_size(&first.body),
        png_size(&std::fs::read(server.data.path().join("scans").join(&id).join("preview.png")).unwrap())
    );
    let svg = server.request("GET", &format!("/api/scans/{id}/pattern.svg"), &[], b"");
    assert!(svg.text().contains("<svg"), "{}", svg.text());

    // The view: a named one, then turned in steps; the report says which view it is.
    let front = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"view": "front"}));
    assert_eq!(front.status, 200, "{}", front.text());
    assert_eq!(front.json()["pattern"]["view"], json!([0.0, 0.0, 0.0]));
    let turned = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"view": "30,10", "roll": 15}));
    assert_eq!(turned.status, 200, "{}", turned.text());
    let turned = turned.json();
    assert_eq!(turned["pattern"]["view"], json!([30.0, 10.0, 15.0]));
    let second = server.request("GET", &format!("/api/scans/{id}/preview.png"), &[], b"");
    assert_ne!(first.body, second.body, "the preview follows the view");
    // The job on disk is the one made for the new view.
    let gcode = server.request("GET", &format!("/api/scans/{id}/job.gcode"), &[], b"").text();
    let expected_lines = gcode.lines().count() as u64;
    assert_eq!(turned["gcode"]["lines"].as_u64().unwrap(), expected_lines);

    // Bad values get the CLI's messages and change nothing.
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"view": "sideways"}));
    assert_eq!(bad.status, 400);
    assert!(bad.json()["error"].as_str().unwrap().contains("--view \"sideways\": unknown view"), "{}", bad.text());
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"plate": "10x10"}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"material": "balsa"}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    assert!(bad.json()["error"].as_str().unwrap().contains("balsa"), "{}", bad.text());
    let now = server.get_json(&format!("/api/scans/{id}"));
    assert_eq!(now["report"]["pattern"]["view"], json!([30.0, 10.0, 15.0]));

    // A job on the mock, followed to the end.
    let ports = server.get_json("/api/ports");
    assert!(ports["ports"].as_array().unwrap().iter().any(|p| p["port"] == "mock"), "{ports}");
    let start = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": "mock"}));
    assert_eq!(start.status, 201, "{}", start.text());
    let job = start.json()["id"].as_u64().unwrap();
    let events = Events::open(&server, &format!("/api/jobs/{job}/events"));
    assert_eq!(events.status, 200);
    let mut last_acked = 0;
    let mut end = None;
    let mut track = 0;
    for (name, ev) in events {
        let acked = ev["lines_acked"].as_u64().unwrap();
        assert!(acked >= last_acked, "progress never goes back");
        last_acked = acked;
        track += ev["track"].as_array().unwrap().len();
        if name == "end" {
            end = Some(ev);
            break;
        }
        assert_eq!(name, "progress");
    }
    let end = end.expect("an end event");
    assert_eq!(end["outcome"], "completed", "{end}");
    assert_eq!(end["percent"], 100.0);
    assert_eq!(end["lines_acked"], end["lines_total"]);
    assert_eq!(end["report"]["outcome"], "completed");
    assert_eq!(track as u64, end["track_len"].as_u64().unwrap(), "every position report reached the page");
    assert!(track > 0);
    let status = server.get_json(&format!("/api/jobs/{job}"));
    assert_eq!(status["outcome"], "completed");
    // The keys the API names for a job, all there.
    for key in ["outcome", "lines_acked", "lines_total", "state", "position", "reason", "journal"] {
        assert!(status.get(key).is_some(), "GET /api/jobs/{{id}} has no {key:?}: {status}");
    }
    assert!(status["position"].is_array(), "{status}");
    let burns = stream_support::read_burns(std::path::Path::new(status["burn_log"].as_str().unwrap()));
    stream_support::assert_burns_match(&gcode, &burns, "the job of the turned view");

    // Controls on an ended job say so.
    let late = server.send_json("POST", &format!("/api/jobs/{job}/pause"), &json!({}));
    assert_eq!(late.status, 409, "{}", late.text());
    assert_eq!(server.request("GET", "/api/jobs/999", &[], b"").status, 404);
}

#[test]
fn the_views_sheet_picks_a_view_and_the_line_styles_change_the_plate() {
    let server = Server::start(&[]);
    let (id, summary) = upload_ready(&server, &demo_scan(server.data.path()), "bust.stl");
    let report = &summary["report"];
    // The sheet of candidate views, and the list of its views in the sheet's order.
    let views = report["views"].as_array().expect("the report lists the candidate views");
    assert!(views.len() >= 7, "{report}");
    assert_eq!(views.iter().filter(|v| v["chosen"] == true).count(), 1, "one automatic choice");
    assert_eq!(views[0]["chosen"], true, "the automatic choice leads the sheet");
    for v in views {
        assert!(v["name"].is_string() && v["score"].is_number() && v["view_dir"].is_array(), "{v}");
    }
    let sheet = server.request("GET", &format!("/api/scans/{id}/views.png"), &[], b"");
    assert_eq!(sheet.status, 200);
    assert_eq!(sheet.header("content-type"), Some("image/png"));
    let (w, h) = png_size(&sheet.body);
    assert!(w > 400 && h > 300, "{w}x{h}");
    // The view and plate keys of `edgelit run`'s report.
    for key in ["view_dir", "up_dir", "front_source", "confidence", "plate_quality"] {
        assert!(!report[key].is_null(), "no {key:?} in {report}");
    }
    assert!(report["plate_quality"]["fill"].as_f64().unwrap() > 0.5, "{}", report["plate_quality"]);
    assert_eq!(report["pattern"]["style"], "slices", "the default style");

    // Pick a view of the sheet: the report names its direction, the keys follow.
    let other = views.iter().find(|v| v["chosen"] == false && v["name"] != "top").unwrap();
    let picked = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"view": other["name"]}));
    assert_eq!(picked.status, 200, "{}", picked.text());
    let picked = picked.json();
    let dir =
        |v: &serde_json::Value| -> Vec<f64> { v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect() };
    let (got, want) = (dir(&picked["view_dir"]), dir(&other["view_dir"]));
    assert!(got.iter().zip(&want).all(|(a, b)| (a - b).abs() < 1e-6), "{got:?} vs the sheet's {want:?}");
    assert_eq!(picked["view_dir"], picked["pattern"]["view_dir"]);
    assert!(picked["plate_quality"]["fill"].is_number());
    let grid_preview = server.request("GET", &format!("/api/scans/{id}/preview.png"), &[], b"").body;
    let grid_svg = server.request("GET", &format!("/api/scans/{id}/pattern.svg"), &[], b"").text();
    // Picking a view does not change the sheet: it shows every view already.
    let sheet_of = || server.request("GET", &format!("/api/scans/{id}/views.png"), &[], b"").body;
    assert_eq!(sheet_of(), sheet.body, "a view pick re-drew the sheet");
    assert_eq!(picked["views"], report["views"]);

    // Each style makes its own plate; the spacing and the accent lines are the CLI's flags.
    let slices =
        server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"style": "slices", "spacing": 4}));
    assert_eq!(slices.status, 200, "{}", slices.text());
    let slices = slices.json();
    assert_eq!(slices["pattern"]["style"], "slices");
    assert_eq!(slices["pattern"]["spacing_mm"], 4.0);
    assert_eq!(slices["view_dir"], picked["view_dir"], "a style change keeps the view");
    assert_ne!(server.request("GET", &format!("/api/scans/{id}/preview.png"), &[], b"").body, grid_preview);
    assert_ne!(server.request("GET", &format!("/api/scans/{id}/pattern.svg"), &[], b"").text(), grid_svg);
    // The sheet follows the spacing: views.png is drawn again, the report says when.
    let spaced_sheet = sheet_of();
    assert_ne!(spaced_sheet, sheet.body, "views.png still shows the 3 mm slices after a change to 4 mm");
    assert!(slices["timings"]["views"].as_f64().unwrap() > 0.0, "{}", slices["timings"]);
    assert_eq!(slices["views"].as_array().unwrap().len(), views.len());
    let depth = server.send_json(
        "POST",
        &format!("/api/scans/{id}/pattern"),
        &json!({"style": "depth", "lines": "contours,creases"}),
    );
    assert_eq!(depth.status, 200, "{}", depth.text());
    assert_eq!(depth.json()["pattern"]["style"], "depth");
    assert_eq!(depth.json()["pattern"]["lines"], "contours,creases");
    let depth_sheet = sheet_of();
    assert_ne!(depth_sheet, spaced_sheet, "views.png still shows the slices after a change to depth");
    // A plate change re-draws it at the new plate's proportions.
    let plate = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"plate": "200x150"}));
    assert_eq!(plate.status, 200, "{}", plate.text());
    let (w0, h0) = png_size(&depth_sheet);
    let (w1, h1) = png_size(&sheet_of());
    assert!((w1 as f64 / h1 as f64) > (w0 as f64 / h0 as f64) * 1.2, "{w0}x{h0} -> {w1}x{h1} for a landscape plate");
    let back = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"plate": null}));
    assert_eq!(back.status, 200, "{}", back.text());
    assert_eq!(server.get_json(&format!("/api/scans/{id}"))["settings"]["flags"]["style"], "depth");

    // Bad values: the CLI's messages (the same parser), nothing changes.
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"style": "quads"}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    let cli_style = edgelit::view::lines::Style::parse("quads").unwrap_err().message;
    assert_eq!(bad.json()["error"].as_str().unwrap(), cli_style);
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"lines": "hatch"}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    assert!(bad.json()["error"].as_str().unwrap().contains("unknown line kind \"hatch\""), "{}", bad.text());
    let bad = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"style": "slices", "spacing": -1}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    assert_eq!(server.get_json(&format!("/api/scans/{id}"))["report"]["pattern"]["style"], "depth");

    let config = server.get_json("/api/config");
    assert_eq!(config["styles"], json!(["grid", "slices", "depth"]));
}

#[test]
fn pause_resume_stop_a_409_on_a_second_start_and_resume_from_the_journal() {
    // Realtime: the demo plate takes minutes, so the job is surely running while we talk to it.
    let mut server = Server::start(&["--mock-speed", "realtime"]);
    let (id, _) = upload_ready(&server, &demo_scan(server.data.path()), "bust.stl");
    let start = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": "mock"}));
    assert_eq!(start.status, 201, "{}", start.text());
    let job = start.json()["id"].as_u64().unwrap();
    let mut events = Events::open(&server, &format!("/api/jobs/{job}/events"));
    let mut wait_for = |what: &str, ok: &dyn Fn(&serde_json::Value) -> bool| -> serde_json::Value {
        for (_, ev) in events.by_ref() {
            if ok(&ev) {
                return ev;
            }
            assert!(ev["running"] == true, "ended while waiting for {what}: {ev}");
        }
        panic!("the stream ended while waiting for {what}");
    };
    wait_for("the first acknowledged line", &|ev| ev["lines_acked"].as_u64().unwrap() > 0 && ev["state"] == "Run");

    let second = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": "mock"}));
    assert_eq!(second.status, 409, "{}", second.text());
    assert!(second.json()["error"].as_str().unwrap().contains("running"), "{}", second.text());
    // Connect is refused too while the machine runs a job: the port is the job's.
    let connect = server.send_json("POST", "/api/machine", &json!({"port": "mock"}));
    assert_eq!(connect.status, 409, "{}", connect.text());

    assert_eq!(server.send_json("POST", &format!("/api/jobs/{job}/pause"), &json!({})).status, 200);
    let held = wait_for("Hold", &|ev| ev["state"].as_str().unwrap().starts_with("Hold"));
    assert_eq!(server.send_json("POST", &format!("/api/jobs/{job}/resume"), &json!({})).status, 200);
    wait_for("Run again", &|ev| ev["state"] == "Run");
    assert_eq!(server.send_json("POST", &format!("/api/jobs/{job}/stop"), &json!({})).status, 200);
    let end = wait_for("the end", &|ev| ev["running"] == false);
    assert_eq!(end["outcome"], "stopped", "{end}");
    assert_eq!(end["reason"], "stopped by the operator");
    assert_eq!(end["report"]["laser_off"], true);
    assert!(end["lines_acked"].as_u64().unwrap() >= held["lines_acked"].as_u64().unwrap());
    let journal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(end["journal"].as_str().unwrap()).unwrap()).unwrap();
    assert_eq!(journal["finished"], false);
    let completed = journal["completed_line"].as_u64().unwrap();
    assert!(completed > 0, "{journal}");
    // What burned so far is part of the job, nothing else.
    let gcode = server.request("GET", &format!("/api/scans/{id}/job.gcode"), &[], b"").text();
    let burns = stream_support::read_burns(std::path::Path::new(end["burn_log"].as_str().unwrap()));
    let extra = stream_support::burns_not_in_job(&stream_support::job_burns(&gcode), &burns);
    assert!(extra.is_empty(), "{} burns not in the job", extra.len());

    // Resume from the journal: the rest of the job only.
    let again = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": "mock", "resume": job}));
    assert_eq!(again.status, 201, "{}", again.text());
    let resumed = again.json()["id"].as_u64().unwrap();
    let status = server.get_json(&format!("/api/jobs/{resumed}"));
    // The lines after the journal's completed line, behind a short preamble (laser off, move to
    // the end point, modal state restored).
    let all = edgelit::device::grbl::streamer::prepare_lines(&gcode).unwrap();
    let rest = all.iter().filter(|l| l.number as u64 > completed).count() as u64;
    assert!(rest < all.len() as u64);
    let total = status["lines_total"].as_u64().unwrap();
    assert!(total > rest && total <= rest + 16, "{total} lines for the {rest} after line {completed}: {status}");
    let mut events = Events::open(&server, &format!("/api/jobs/{resumed}/events"));
    let first = events.find(|(_, ev)| ev["lines_acked"].as_u64().unwrap() > 0).expect("the resumed job runs");
    assert_eq!(first.1["running"], true);

    // Stopping the server stops the running job the safe way and writes its journal.
    let journal_path = status["journal"].as_str().unwrap().to_string();
    let (code, stderr) = server.terminate();
    assert_eq!(code, 0, "{stderr}");
    assert!(stderr.contains("controlled stop"), "{stderr}");
    let journal: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&journal_path).unwrap()).unwrap();
    assert_eq!(journal["finished"], false);
    assert_eq!(journal["reason"], "stopped by the operator", "{journal}");
}

#[test]
fn a_job_on_mock_grbl_over_a_pty_loses_its_link_says_why_and_resumes_from_the_journal() {
    // The external simulated GRBL on a real pty drops the link after 40 lines (a USB cable
    // pulled); the page's job ends saying why, and the resume from its journal finishes the
    // plate: the burn log over both connections is the job.
    let mut mock = stream_support::MockProc::start(&["--fault", "disconnect-after:40"]);
    let server = Server::start(&[]);
    let (id, _) = upload_ready(&server, &demo_scan(server.data.path()), "bust.stl");
    let gcode = server.request("GET", &format!("/api/scans/{id}/job.gcode"), &[], b"").text();
    let follow = |job: u64| -> serde_json::Value {
        let mut last = None;
        for (_, ev) in Events::open(&server, &format!("/api/jobs/{job}/events")) {
            let done = ev["running"] == false;
            last = Some(ev);
            if done {
                break;
            }
        }
        last.expect("events until the end")
    };
    let start = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": mock.port}));
    assert_eq!(start.status, 201, "{}", start.text());
    let first = start.json()["id"].as_u64().unwrap();
    let end = follow(first);
    assert_eq!(end["running"], false, "{end}");
    assert_eq!(end["outcome"], "aborted", "{end}");
    assert!(end["reason"].as_str().unwrap().starts_with("link lost"), "{end}");
    let journal: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(end["journal"].as_str().unwrap()).unwrap()).unwrap();
    assert_eq!(journal["finished"], false);
    assert!(journal["completed_line"].as_u64().unwrap() > 0, "{journal}");
    assert_eq!(server.get_json(&format!("/api/jobs/{first}"))["reason"], end["reason"]);

    // The cable is back (the mock's next pty): Resume from the journal.
    let port = mock.next_port();
    let again = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": port, "resume": first}));
    assert_eq!(again.status, 201, "{}", again.text());
    let end = follow(again.json()["id"].as_u64().unwrap());
    assert_eq!(end["outcome"], "completed", "{end}");
    assert_eq!(end["percent"], 100.0, "{end}");
    let (_, burns) = mock.finish();
    stream_support::assert_burns_match(&gcode, &burns, "serve over a pty, link lost then resumed");
}

#[test]
fn connect_reads_the_machine_and_its_differences_from_the_profile_as_profile_read_does() {
    let server = Server::start(&[]);
    let r = server.send_json("POST", "/api/machine", &json!({"port": "mock", "profile": "grbl-1.1-co2-40w"}));
    assert_eq!(r.status, 200, "{}", r.text());
    let m = r.json();
    // The same report as `edgelit profile read --port mock --json`.
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["profile", "read", "--profile", "grbl-1.1-co2-40w", "--port", "mock", "--json"])
        .output()
        .unwrap();
    assert_eq!(cli.status.code(), Some(0), "{}", String::from_utf8_lossy(&cli.stderr));
    let cli: serde_json::Value = serde_json::from_slice(&cli.stdout).unwrap();
    for key in ["firmware", "version", "state", "settings", "compared", "differences"] {
        assert_eq!(m[key], cli[key], "{key}: the page's {} vs the CLI's {}", m[key], cli[key]);
    }
    assert_eq!(m["firmware"], "grbl-1.1");
    assert_eq!(m["state"], "Idle");
    assert!(m["compared"].as_array().unwrap().len() > 5, "{m}");
    // The technician edits the profile (the page's copy): the machine now differs from it, and
    // Connect names that one difference.
    let put = server.send_json("PUT", "/api/profiles/grbl-1.1-co2-40w", &json!({"s_max": 255}));
    assert_eq!(put.status, 200, "{}", put.text());
    let r = server.send_json("POST", "/api/machine", &json!({"port": "mock", "profile": "grbl-1.1-co2-40w"}));
    assert_eq!(r.status, 200, "{}", r.text());
    let differences = r.json()["differences"].as_array().unwrap().clone();
    assert_eq!(differences.len(), 1, "{differences:?}");
    assert_eq!(differences[0]["setting"], "$30");
    assert_eq!(differences[0]["key"], "s_max");
    // Bad requests: the library's messages.
    let r = server.send_json("POST", "/api/machine", &json!({"port": "mock", "profile": "no-such-profile"}));
    assert_eq!(r.status, 400, "{}", r.text());
    assert!(r.json()["error"].as_str().unwrap().contains("no-such-profile"), "{}", r.text());
    // A port that cannot be opened: the link's message, naming the port (exit 1, as the CLI).
    let r = server.send_json("POST", "/api/machine", &json!({"port": "/dev/edgelit-no-such-port"}));
    assert!(r.json()["error"].as_str().unwrap().contains("/dev/edgelit-no-such-port: cannot open"), "{}", r.text());
    assert_eq!(r.json()["exit_code"], 1, "{}", r.text());
}

#[test]
fn a_network_listen_needs_the_token_and_every_request_carries_it() {
    let (code, stderr) = Server::start_on("0.0.0.0:0", &[]).err().expect("refused without a token");
    assert_eq!(code, 2, "{stderr}");
    assert!(stderr.contains("--token"), "{stderr}");

    let server = Server::start_on("0.0.0.0:0", &["--token", "s3cret-token"]).unwrap();
    let port = server.addr.rsplit(':').next().unwrap().to_string();
    let addr = format!("127.0.0.1:{port}");
    let get = |headers: &[(&str, &str)]| serve::request(&addr, &addr, "GET", "/api/ports", headers, b"");
    assert_eq!(get(&[]).status, 401);
    assert!(get(&[]).json()["error"].as_str().unwrap().contains("token"));
    assert_eq!(get(&[("X-Edgelit-Token", "wrong-token")]).status, 401);
    assert_eq!(get(&[("X-Edgelit-Token", "s3cret-token")]).status, 200);
    assert_eq!(get(&[("Authorization", "Bearer s3cret-token")]).status, 200);
    // The page sends a browser to the login form, whose cookie then works.
    let page = serve::request(&addr, &addr, "GET", "/", &[], b"");
    assert_eq!(page.status, 303);
    assert_eq!(page.header("location"), Some("/login"));
    assert_eq!(serve::request(&addr, &addr, "GET", "/login", &[], b"").status, 200);
    let origin = format!("http://{addr}");
    let form = [("Content-Type", "application/x-www-form-urlencoded"), ("Origin", origin.as_str())];
    let wrong = serve::request(&addr, &addr, "POST", "/login", &form, b"token=nope");
    assert_eq!(wrong.status, 401);
    let login = serve::request(&addr, &addr, "POST", "/login", &form, b"token=s3cret-token");
    assert_eq!(login.status, 303);
    let cookie = login.header("set-cookie").unwrap().split(';').next().unwrap().to_string();
    assert_eq!(get(&[("Cookie", cookie.as_str())]).status, 200);
    assert_eq!(serve::request(&addr, &addr, "GET", "/", &[("Cookie", cookie.as_str())], b"").status, 200);
}

#[test]
fn cross_origin_and_foreign_host_requests_are_refused() {
    let server = Server::start(&[]);
    let body = json!({"scan": "x", "port": "mock"}).to_string();
    let post = |headers: &[(&str, &str)]| server.request("POST", "/api/jobs", headers, body.as_bytes());
    let json_type = ("Content-Type", "application/json");
    let r = post(&[json_type, ("Origin", "http://evil.example")]);
    assert_eq!(r.status, 403, "{}", r.text());
    assert!(r.json()["error"].as_str().unwrap().contains("evil.example"));
    assert_eq!(post(&[json_type, ("Sec-Fetch-Site", "cross-site")]).status, 403);
    assert_eq!(post(&[json_type, ("Referer", "http://evil.example/x")]).status, 403);
    // The same request from the page itself reaches the handler (and fails there: no such scan).
    let own = server.origin();
    assert_eq!(post(&[json_type, ("Origin", own.as_str())]).status, 404);
    // A name that is not this server (DNS rebinding) is refused even for reading.
    let r = serve::request(&server.addr, "evil.example:80", "GET", "/api/ports", &[], b"");
    assert_eq!(r.status, 403);
}

#[test]
fn oversized_and_truncated_uploads_are_refused_with_the_clis_messages() {
    let server = Server::start(&["--max-upload", "1"]);
    let origin = server.origin();
    let big = vec![0u8; (1 << 20) + 1];
    let r = server.request("POST", "/api/scans?name=big.stl", &[("Origin", origin.as_str())], &big);
    assert_eq!(r.status, 413, "{}", r.text());
    assert!(r.json()["error"].as_str().unwrap().contains("limit of 1048576 bytes"), "{}", r.text());

    // A binary STL cut short: the same message as `edgelit inspect` gives for the same file.
    let dir = tempfile::tempdir().unwrap();
    let mut stl = vec![0u8; 80];
    stl.extend(10u32.to_le_bytes());
    stl.extend(vec![0u8; 50 * 3 + 20]);
    std::fs::write(dir.path().join("cut.stl"), &stl).unwrap();
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["inspect", "cut.stl"])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert_eq!(cli.status.code(), Some(2));
    let cli_message = String::from_utf8_lossy(&cli.stderr).trim().strip_prefix("edgelit: error: ").unwrap().to_string();
    let r = server.request("POST", "/api/scans?name=cut.stl", &[("Origin", origin.as_str())], &stl);
    assert_eq!(r.status, 400, "{}", r.text());
    assert_eq!(r.json()["error"].as_str().unwrap(), cli_message);
    assert_eq!(r.json()["exit_code"], 2);
    // Nothing of a refused upload is left.
    assert!(std::fs::read_dir(server.data.path().join("scans")).unwrap().next().is_none());
    assert_eq!(server.get_json("/api/scans")["scans"], json!([]));

    let r = server.request("POST", "/api/scans?name=notes.txt", &[("Origin", origin.as_str())], b"hello");
    assert_eq!(r.status, 400);
}

#[test]
fn profiles_are_listed_shown_and_edited_with_profile_sets_rules() {
    let server = Server::start(&[]);
    let list = server.get_json("/api/profiles");
    let names: Vec<&str> = list["profiles"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert!(names.contains(&"grbl-1.1-diode"), "{names:?}");
    let shown = server.get_json("/api/profiles/grbl-1.1-diode");
    assert!(shown["toml"].as_str().unwrap().contains("name = \"grbl-1.1-diode\""));
    let material = shown["materials"].as_object().unwrap().keys().next().unwrap().clone();

    let key = format!("materials.{material}.cut.power_pct");
    let r = server.send_json("PUT", "/api/profiles/grbl-1.1-diode", &json!({ key.clone(): 55 }));
    assert_eq!(r.status, 200, "{}", r.text());
    let r = r.json();
    assert_eq!(r["changes"][0]["key"], key.as_str());
    assert_eq!(r["changes"][0]["new"], "55");
    // Written to the page's own folder; the shipped file is untouched.
    let copy = server.data.path().join("profiles").join("grbl-1.1-diode.toml");
    assert_eq!(r["path"], copy.display().to_string());
    let shown = server.get_json("/api/profiles/grbl-1.1-diode");
    assert_eq!(shown["materials"][&material]["cut"]["power_pct"], 55.0);
    let shipped = edgelit::profile::sources::resolve("grbl-1.1-diode", None).unwrap();
    assert!(!shipped.text.contains("power_pct = 55"), "the shipped profile was edited");

    // A bad value: the same message as `edgelit profile set` for the same file.
    let r = server.send_json("PUT", "/api/profiles/grbl-1.1-diode", &json!({ key.clone(): 150 }));
    assert_eq!(r.status, 400, "{}", r.text());
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["profile", "set", "grbl-1.1-diode", &format!("{key}=150"), "--profile-dir"])
        .arg(server.data.path().join("profiles"))
        .output()
        .unwrap();
    assert_eq!(cli.status.code(), Some(2));
    let cli_message = String::from_utf8_lossy(&cli.stderr).trim().strip_prefix("edgelit: error: ").unwrap().to_string();
    assert_eq!(r.json()["error"].as_str().unwrap(), cli_message);
    let r = server.send_json("PUT", "/api/profiles/grbl-1.1-diode", &json!({"no_such_key": 1}));
    assert_eq!(r.status, 400);
    assert!(r.json()["error"].as_str().unwrap().contains("unknown key"), "{}", r.text());
    assert_eq!(server.request("GET", "/api/profiles/..%2Fetc", &[], b"").status, 400);
}

#[test]
fn the_calibration_grid_is_built_streamed_on_the_mock_and_tabled_per_cell() {
    let server = Server::start(&["--mock-speed", "max"]);
    // Built only: the grid of `edgelit calibrate`, its program and SVG.
    let built = server.send_json("POST", "/api/calibration", &json!({"power": "20:100:3", "speed": "600:1800:2"}));
    assert_eq!(built.status, 201, "{}", built.text());
    let built = built.json();
    assert_eq!(built["cells"], 6);
    assert_eq!(built["power_pct"], json!([20.0, 60.0, 100.0]));
    assert!(built["job"].is_null());
    let id = built["id"].as_str().unwrap();
    let svg = server.request("GET", &format!("/api/calibration/{id}/grid.svg"), &[], b"");
    assert!(svg.text().contains("<svg"), "{}", svg.text());
    let gcode = server.request("GET", &format!("/api/calibration/{id}/grid.gcode"), &[], b"").text();
    assert_eq!(gcode.lines().count() as u64, built["lines"].as_u64().unwrap());

    // Bad ranges: `edgelit calibrate`'s message for the same flag.
    let bad = server.send_json("POST", "/api/calibration", &json!({"power": "20:100"}));
    assert_eq!(bad.status, 400, "{}", bad.text());
    let cli = std::process::Command::new(env!("CARGO_BIN_EXE_edgelit"))
        .args(["calibrate", "--power", "20:100", "-o"])
        .arg(server.data.path().join("cli.gcode"))
        .output()
        .unwrap();
    assert_eq!(cli.status.code(), Some(2));
    let cli_message = String::from_utf8_lossy(&cli.stderr).trim().strip_prefix("edgelit: error: ").unwrap().to_string();
    assert_eq!(bad.json()["error"].as_str().unwrap(), cli_message);
    let bad = server.send_json("POST", "/api/calibration", &json!({"mode": "etch"}));
    assert_eq!(bad.status, 400, "{}", bad.text());

    // Streamed on the mock: the job runs to the end, then each cell's energy per mm.
    let run = server.send_json(
        "POST",
        "/api/calibration",
        &json!({"mode": "cut", "power": "20:100:3", "speed": "300:900:2", "port": "mock"}),
    );
    assert_eq!(run.status, 201, "{}", run.text());
    let run = run.json();
    let job = run["job"].as_u64().expect("a job was started");
    let end = Events::open(&server, &format!("/api/jobs/{job}/events")).find(|(name, _)| name == "end").unwrap().1;
    assert_eq!(end["outcome"], "completed", "{end}");
    let id = run["id"].as_str().unwrap();
    let status = server.get_json(&format!("/api/calibration/{id}"));
    let table = &status["table"];
    let cells = table["cells"].as_array().unwrap_or_else(|| panic!("no table: {status}"));
    assert_eq!(cells.len(), 6);
    for c in cells {
        assert!(c["moves"].as_u64().unwrap() > 0 && c["energy_j_per_mm"].as_f64().unwrap() > 0.0, "{c}");
    }
    // More power at the same speed deposits more energy; slower at the same power too.
    let e = |i: usize| cells[i]["deposited_j_per_mm"].as_f64().unwrap();
    assert!(e(0) < e(1) && e(1) < e(2), "{table}");
    assert!(e(0) > e(3), "300 mm/min deposits more than 900: {table}");
    assert!(table["model"]["cut_through_j_per_mm"].as_f64().unwrap() > 0.0);
}
