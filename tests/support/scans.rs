//! Where the real scans live, for tests and benchmarks: `$EDGELIT_SCANS` if set (and then only there), else
//! `../shared/scans` next to the package, else `/work/shared/scans`. A test that needs them and
//! finds none says so on stderr (`SKIPPED <test>: ...`), so a run without the folder never passes
//! silently; with `EDGELIT_REQUIRE_SCANS=1` a missing folder or file fails the test instead.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

/// The folder of real scans, or `None` when none of the places above exists.
pub fn scans_dir() -> Option<PathBuf> {
    if let Some(dir) = std::env::var_os("EDGELIT_SCANS") {
        return Some(PathBuf::from(dir)).filter(|p| p.is_dir());
    }
    let near = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/scans");
    [near, PathBuf::from("/work/shared/scans")].into_iter().find(|p| p.is_dir())
}

/// Whether a missing scan fails the test (`EDGELIT_REQUIRE_SCANS=1`) instead of skipping it.
fn required() -> bool {
    std::env::var("EDGELIT_REQUIRE_SCANS").is_ok_and(|v| v == "1")
}

/// The scans folder for test `test`; `None` (after saying so on stderr) when it is absent.
pub fn scans_or_skip(test: &str) -> Option<PathBuf> {
    let dir = scans_dir();
    if dir.is_none() {
        assert!(!required(), "{test}: EDGELIT_REQUIRE_SCANS=1 but no scans folder was found");
        eprintln!("SKIPPED {test}: no scans folder ($EDGELIT_SCANS, ../shared/scans or /work/shared/scans)");
    }
    dir
}

/// The path of scan `file` (e.g. `bunny-69k.stl`) for test `test`; `None` (after saying so on
/// stderr) when the folder or the file is absent.
pub fn scan_or_skip(test: &str, file: &str) -> Option<PathBuf> {
    let path = scans_or_skip(test)?.join(file);
    if !path.is_file() {
        assert!(!required(), "{test}: EDGELIT_REQUIRE_SCANS=1 but {} is missing", path.display());
        eprintln!("SKIPPED {test} on {file}: {} not found", path.display());
        return None;
    }
    Some(path)
}

/// The six scans' subjects as judged by eye (../shared/scans/README.md, file coordinates):
/// `(file, front, up, front tolerance in degrees)`, the front being the unit direction from the
/// subject toward the viewer who sees it. The bunny's face reads from a three-quarter or a profile
/// too, hence its wide tolerance.
pub const SUBJECTS: [(&str, glam::DVec3, glam::DVec3, f64); 6] = [
    ("igea-head-269k.stl", glam::DVec3::Z, glam::DVec3::Y, 20.0),
    ("nefertiti-bust-100k.stl", glam::DVec3::NEG_Y, glam::DVec3::Z, 20.0),
    ("armadillo-346k.stl", glam::DVec3::NEG_Z, glam::DVec3::Y, 20.0),
    ("face-rangemap-raw-166k.stl", glam::DVec3::Z, glam::DVec3::Y, 20.0),
    ("bunny-69k.stl", glam::DVec3::NEG_X, glam::DVec3::Y, 100.0),
    ("happy-buddha-rawscans-1949k.stl", glam::DVec3::Z, glam::DVec3::Y, 20.0),
];
