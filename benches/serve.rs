//! `edgelit serve` figures, through the real listening server (run with `cargo bench --bench
//! serve`; release build):
//! - a view change on the 20,000-face demo mesh: `timings.preview_ready` (pattern + preview PNG on
//!   disk, server-side) and the whole request as the client sees it, over 12 changes; the same
//!   over 9 style changes, which also re-draw the views sheet (limit 0.3 s for the preview);
//! - how long job events take from the link to the page: each SSE event's `at_unix_ms` (when the
//!   tap saw the change) against the time it was read, over a realtime mock job;
//! - peak memory (VmHWM) of the server with the 1.9M-triangle Buddha scan loaded, when the
//!   scans folder is there (found by `tests/support/scans.rs`), and how long the page and the
//!   scan's state take to answer while its stages run (limit `RESPONSIVE_S`).
//!
//! The figures are recorded through `benches/support/record.rs` (target/bench-results/serve.json,
//! compared with benches/baselines/serve.json when there is one).

#[path = "support/record.rs"]
mod record;
#[path = "../tests/support/scans.rs"]
mod scans;
#[path = "../tests/support/serve.rs"]
mod serve;

use serde_json::json;
use std::time::{Duration, Instant};

/// The page stays responsive while a scan is processed: the page and the scan's state, together,
/// within this (s), the time after which an operator notices a click go unanswered.
const RESPONSIVE_S: f64 = 0.25;

/// Prints the count, median, p90 and max of `v`; returns the median and the max.
fn stats(name: &str, unit: &str, mut v: Vec<f64>) -> (f64, f64) {
    v.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |f: f64| v[((v.len() - 1) as f64 * f).round() as usize];
    println!("{name}: n={} median {:.3} {unit}, p90 {:.3}, max {:.3}", v.len(), q(0.5), q(0.9), q(1.0));
    (q(0.5), q(1.0))
}

fn peak_rss_mib(pid: u32) -> f64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    let kb: f64 =
        status.lines().find(|l| l.starts_with("VmHWM:")).unwrap().split_whitespace().nth(1).unwrap().parse().unwrap();
    kb / 1024.0
}

fn main() {
    let mut rec = record::Record::new("serve");
    let server = serve::Server::start(&["--mock-speed", "realtime"]);
    let (id, summary) = serve::upload_ready(&server, &serve::demo_scan(server.data.path()), "bust.stl");
    println!("demo scan: {} faces after simplification", summary["report"]["simplify"]["faces_out"]);
    let (mut ready, mut wall) = (Vec::new(), Vec::new());
    let views = ["front", "30,10", "-30,10", "right", "15,-10", "left"];
    for i in 0..12 {
        let t = Instant::now();
        let r = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"view": views[i % views.len()]}));
        wall.push(t.elapsed().as_secs_f64());
        assert_eq!(r.status, 200, "{}", r.text());
        ready.push(r.json()["timings"]["preview_ready"].as_f64().unwrap());
    }
    let (m, max) = stats("view change, preview on disk (server-side)", "s", ready);
    rec.add_with_limit("demo/view change preview ready seconds (median)", m, "s", 0.3);
    rec.add_with_limit("demo/view change preview ready seconds (max)", max, "s", 0.3);
    let (m, _) = stats("view change, whole request with the new plan", "s", wall);
    rec.add("demo/view change whole request seconds (median)", m, "s");
    // A style change also re-draws the views sheet (beside the plan, after the preview).
    let (mut ready, mut wall) = (Vec::new(), Vec::new());
    let styles = ["depth", "grid", "slices"];
    for i in 0..9 {
        let t = Instant::now();
        let r = server.send_json("POST", &format!("/api/scans/{id}/pattern"), &json!({"style": styles[i % 3]}));
        wall.push(t.elapsed().as_secs_f64());
        assert_eq!(r.status, 200, "{}", r.text());
        ready.push(r.json()["timings"]["preview_ready"].as_f64().unwrap());
    }
    let (m, max) = stats("style change, preview on disk (server-side)", "s", ready);
    rec.add_with_limit("demo/style change preview ready seconds (median)", m, "s", 0.3);
    rec.add_with_limit("demo/style change preview ready seconds (max)", max, "s", 0.3);
    let (m, _) = stats("style change, whole request with the new plan and views sheet", "s", wall);
    rec.add("demo/style change whole request seconds (median)", m, "s");

    let start = server.send_json("POST", "/api/jobs", &json!({"scan": id, "port": "mock"}));
    assert_eq!(start.status, 201, "{}", start.text());
    let job = start.json()["id"].as_u64().unwrap();
    let events = serve::Events::open(&server, &format!("/api/jobs/{job}/events"));
    let mut latency = Vec::new();
    let began = Instant::now();
    for (_, ev) in events {
        let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_secs_f64() * 1e3;
        latency.push(now - ev["at_unix_ms"].as_f64().unwrap());
        if latency.len() >= 200 || began.elapsed() > Duration::from_secs(60) {
            break;
        }
    }
    let _ = server.send_json("POST", &format!("/api/jobs/{job}/stop"), &json!({}));
    let (m, max) = stats("job event, link to client", "ms", latency);
    rec.add_with_limit("demo/job event link to client ms (median)", m, "ms", 100.0);
    rec.add_with_limit("demo/job event link to client ms (max)", max, "ms", 100.0);
    drop(server);

    if let Some(buddha) = scans::scan_or_skip("bench serve", "happy-buddha-rawscans-1949k.stl") {
        let server = serve::Server::start(&[]);
        let bytes = std::fs::read(&buddha).unwrap();
        let origin = server.origin();
        let t = Instant::now();
        let r = server.request(
            "POST",
            "/api/scans?name=happy-buddha-rawscans-1949k.stl",
            &[("Origin", origin.as_str())],
            &bytes,
        );
        assert_eq!(r.status, 201, "upload: {}", r.text());
        let id = r.json()["id"].as_str().unwrap().to_string();
        // While the stages run, the page and the scan's state answer: each request's time.
        let mut answers = Vec::new();
        let s = loop {
            let q = Instant::now();
            let page = server.request("GET", "/", &[], &[]);
            assert_eq!(page.status, 200, "the page while a scan is processed");
            let s = server.get_json(&format!("/api/scans/{id}"));
            answers.push(q.elapsed().as_secs_f64());
            match s["stage"].as_str().unwrap() {
                "ready" => break s,
                "failed" => panic!("scan failed: {}", s["error"]),
                _ => std::thread::sleep(Duration::from_millis(20)),
            }
        };
        let (ready_s, peak) = (t.elapsed().as_secs_f64(), peak_rss_mib(server.pid()));
        let (m, max) = stats("page + scan state while the Buddha is processed", "s", answers);
        rec.add("happy-buddha/page answers while processing seconds (median)", m, "s");
        rec.add_with_limit("happy-buddha/page answers while processing seconds (max)", max, "s", RESPONSIVE_S);
        println!(
            "Buddha (1.9M triangles): upload to ready {ready_s:.1} s, {} faces after simplification; serve peak RSS {peak:.0} MiB",
            s["report"]["simplify"]["faces_out"],
        );
        rec.add("happy-buddha/upload to ready seconds", ready_s, "s");
        rec.add_with_limit("happy-buddha/serve peak RSS MiB", peak, "MiB", 1.2 * 1024.0);
    }
    rec.finish();
}
