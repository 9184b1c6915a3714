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
