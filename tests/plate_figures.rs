//! Issue [fuse]'s plate figures through the real binary (`run --json`'s `plate_quality`): the
//! demo scan's default slices plate is one piece, and (when the real scans are there, found
//! through tests/support/scans.rs) the six scans meet the issue's figures on the default style
//! and the grid keeps its fill.

#[path = "support/scans.rs"]
mod scans;

use assert_cmd::Command;

fn edgelit() -> Command {
    Command::new(env!("CARGO_BIN_EXE_edgelit"))
}

/// `run --json` of `args` (the scan and options), into a fresh folder.
fn run_report(args: &[&str]) -> serde_json::Value {
    let dir = tempfile::tempdir().unwrap();
    let out = edgelit().arg("run").args(args).arg("--out").arg(dir.path()).arg("--json").output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

fn figure(q: &serde_json::Value, key: &str) -> f64 {
    q[key].as_f64().unwrap_or_else(|| panic!("plate_quality.{key} missing: {q}"))
}

/// The demo bust (a generated mesh) on the default slices, seen from the front and from three
/// quarters: its sections all run into the silhouette or each other, so the engraving is one
/// piece (on main before the slice ends were carried onto the silhouette: 11 and 9 pieces,
/// largest_share 0.88 and 0.91).
#[test]
fn the_demo_scans_slices_plate_is_one_piece() {
    for view in ["auto", "three-quarter-left"] {
        let report = run_report(&["--demo", "--view", view]);
        assert_eq!(report["pattern"]["style"], "slices");
        let q = &report["plate_quality"];
        assert_eq!(q["pieces"], 1, "{view}: {q}");
        assert_eq!((q["specks"].as_u64(), q["lone_quads"].as_u64()), (Some(0), Some(0)), "{view}: {q}");
        assert!(figure(q, "fill") >= 0.95, "{view}: {q}");
        assert!(q["warnings"].as_array().unwrap().is_empty(), "{view}: {q}");
    }
}

/// The issue's figures on the default style (slices), measured 2026-12-17 on the 2-core box
/// (release): fill / largest_share / pieces / specks
/// - igea 0.992 / 0.996 / 2 / 0 (main: 0.992 / 0.985 / 4 / 1)
/// - nefertiti 1.000 / 1.000 / 1 / 0 (1.000 / 0.919 / 7 / 2)
/// - armadillo 0.848 / 1.000 / 1 / 0 (0.849 / 0.942 / 9 / 5)
/// - Buddha 0.968 / 1.000 / 1 / 0 (0.973 / 0.939 / 19 / 13)
/// - face 0.992 / 0.939 / 4 / 0 (0.992 / 0.848 / 17 / 6; its ear was a piece of its own in the
///   scan, 10 mm from the face, until the fuse's zipper joined it: see the fuse module docs)
/// - bunny 0.991 / 1.000 / 1 / 0 (0.991 / 0.889 / 8 / 3)
///
/// The floors (the Buddha's, largest_share 0.95, lone_quads 3 and fill 0.9, are checked by
/// tests/fuse_cli.rs): the face fill 0.9, no
/// lone quad, one fused sheet beside the ear; the other four largest_share 0.97 and the fill of
/// main less 0.005. The fill's cell is twice the pitch measured on the drawing, which moves by
/// hundredths of a millimetre when line ends change (the armadillo's 4.794 mm on main, 4.751 mm
/// now), and the fill with it by up to half a percent (the armadillo's 0.849 then, 0.848 now;
/// 0.844 with a cell of 4.748 mm; 0.843 with 4.749 mm once the contour accents kept the loops the
/// smoothing had shortened under the crumb limit, which is main's 0.848 less 0.005).
#[test]
fn the_scans_meet_the_issues_plate_figures_on_the_default_style() {
    let fill_floor = [
        ("igea-head-269k.stl", 0.99),
        ("nefertiti-bust-100k.stl", 0.995),
        ("armadillo-346k.stl", 0.843),
        ("bunny-69k.stl", 0.986),
    ];
    for (file, floor) in fill_floor {
        let Some(scan) = scans::scan_or_skip("the_six_scans_meet_the_issues_plate_figures", file) else { continue };
        let q = run_report(&[scan.to_str().unwrap()])["plate_quality"].clone();
        eprintln!("{file}: {q}");
        assert!(figure(&q, "largest_share") >= 0.97, "{file}: {q}");
        assert!(figure(&q, "fill") >= floor, "{file}: {q}");
    }
    if let Some(scan) = scans::scan_or_skip("the_six_scans_meet_the_issues_plate_figures", "face-rangemap-raw-166k.stl")
    {
        let report = run_report(&[scan.to_str().unwrap()]);
        let q = &report["plate_quality"];
        eprintln!("face: {q}");
        assert!(figure(q, "fill") >= 0.9, "{q}");
        assert_eq!(q["lone_quads"], 0, "{q}");
        // One piece: the fuse's zipper joins the ear (a separate piece of the scan, 10-13 mm from
        // the face's border over 32 mm) to the cheek, and closes the slits of the forehead.
        assert_eq!(report["fuse"]["pieces_out"], 1, "{}", report["fuse"]);
        assert!(report["fuse"]["gaps_zipped"].as_u64().unwrap() > 0, "{}", report["fuse"]);
    }
}

/// The grid keeps its figures on the four clean scans: the fill of main (less 0.005, as above)
/// and a largest_share of at least main's as printed to 3 decimals (igea 1.000 / 0.998, nefertiti 1.000 / 0.998,
/// armadillo 0.550 / 0.978, bunny 0.964 / 1.000 on main). The bunny's floor is 0.999: since the
/// contour accents keep a hairpin cusp's short tip (so that recall finds the cusp drawn), one
/// 0.03–0.15 mm tip whose sides the grid's lines took is a piece of its own (0.9992).
#[test]
fn the_grid_keeps_its_plate_figures_on_the_clean_scans() {
    let floors = [
        ("igea-head-269k.stl", 0.995, 0.9975),
        ("nefertiti-bust-100k.stl", 0.995, 0.9975),
        ("armadillo-346k.stl", 0.545, 0.9775),
        ("bunny-69k.stl", 0.959, 0.999),
    ];
    for (file, fill, share) in floors {
        let Some(scan) = scans::scan_or_skip("the_grid_keeps_its_plate_figures", file) else { continue };
        let q = run_report(&[scan.to_str().unwrap(), "--style", "grid"])["plate_quality"].clone();
        eprintln!("{file} grid: {q}");
        assert!(figure(&q, "fill") >= fill, "{file}: {q}");
        assert!(figure(&q, "largest_share") >= share, "{file}: {q}");
    }
}

/// Issue 23's plate figures for `--style field` on the six scans: `plate_quality.largest_share`
/// at least 0.97, and `contour_recall` no lower than the grid's on the same scan. Measured
/// 2026-12-18 (release, with the field's fit; largest_share, field / grid recall): igea 0.999
/// (0.9985 / 0.9981), nefertiti 0.999 (1 / 1), armadillo 0.996 (1 / 1), Buddha 0.975 (1 / 1),
/// face 0.999 (1 / 1), bunny 0.998 (1 / 1). Before the recall took a contour step under 0.1 mm
/// along the contour's course too (see src/view/lines/recall.rs), the Buddha's field plate
/// read 0.99967 against the grid's 0.99969: four such steps missed against three.
#[test]
fn the_field_plates_meet_the_issues_figures() {
    let files = [
        "igea-head-269k.stl",
        "nefertiti-bust-100k.stl",
        "armadillo-346k.stl",
        "happy-buddha-rawscans-1949k.stl",
        "face-rangemap-raw-166k.stl",
        "bunny-69k.stl",
    ];
    for file in files {
        let Some(scan) = scans::scan_or_skip("the_field_plates_meet_the_issues_figures", file) else { continue };
        let field = run_report(&[scan.to_str().unwrap(), "--style", "field"]);
        let grid = run_report(&[scan.to_str().unwrap(), "--style", "grid"]);
        let q = &field["plate_quality"];
        let recall = |r: &serde_json::Value| {
            r["pattern"]["contour_recall"]
                .as_f64()
                .unwrap_or_else(|| panic!("{file}: no contour_recall: {}", r["pattern"]))
        };
        let (f, g) = (recall(&field), recall(&grid));
        eprintln!("{file} field: {q}, recall {f} (grid {g})");
        assert!(figure(q, "largest_share") >= 0.97, "{file}: {q}");
        assert!(f >= g, "{file}: field recall {f} < grid's {g}");
    }
}
