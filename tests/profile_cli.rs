//! `edgelit profile ...` through the real binary.

use assert_cmd::Command;
use std::path::{Path, PathBuf};

const SHIPPED: [&str; 3] = ["grbl-1.1-co2-40w", "grbl-1.1-diode", "grblhal-co2-60w"];

fn edgelit() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_edgelit"));
    // Run from elsewhere: the built-in folder must be found from the executable, not the cwd.
    cmd.current_dir(std::env::temp_dir());
    cmd
}

fn shipped_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware-profiles").join(format!("{name}.toml"))
}

fn stdout_json(out: &std::process::Output) -> serde_json::Value {
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| panic!("stdout is not one JSON object: {e}"))
}

#[test]
fn list_shows_the_shipped_profiles_with_their_firmware() {
    let out = edgelit().args(["profile", "list", "--json"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json = stdout_json(&out);
    let profiles = json["profiles"].as_array().unwrap();
    let firmware = |name: &str| {
        let p = profiles.iter().find(|p| p["name"] == name).unwrap_or_else(|| panic!("{name} not listed"));
        assert!(Path::new(p["path"].as_str().unwrap()).is_file(), "{p}");
        assert_eq!(p["source"], "folder");
        assert_eq!(p["valid"], true);
        p["firmware"].as_str().unwrap().to_string()
    };
    assert_eq!(firmware("grbl-1.1-co2-40w"), "grbl-1.1");
    assert_eq!(firmware("grbl-1.1-diode"), "grbl-1.1");
    assert_eq!(firmware("grblhal-co2-60w"), "grblhal");
}

#[test]
fn profile_dir_adds_and_overrides_profiles() {
    let dir = tempfile::tempdir().unwrap();
    let mine = std::fs::read_to_string(shipped_path("grbl-1.1-diode"))
        .unwrap()
        .replace("name = \"grbl-1.1-diode\"", "name = \"my-diode\"");
    std::fs::write(dir.path().join("my-diode.toml"), &mine).unwrap();
    let override_40w =
        std::fs::read_to_string(shipped_path("grbl-1.1-co2-40w")).unwrap().replace("baud = 115200", "baud = 57600");
    std::fs::write(dir.path().join("grbl-1.1-co2-40w.toml"), override_40w).unwrap();
    let dir_arg = dir.path().to_str().unwrap();

    let out = edgelit().args(["profile", "list", "--profile-dir", dir_arg, "--json"]).output().unwrap();
    assert!(out.status.success());
    let json = stdout_json(&out);
    let names: Vec<&str> = json["profiles"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap()).collect();
    assert_eq!(names, vec!["grbl-1.1-co2-40w", "grbl-1.1-diode", "grblhal-co2-60w", "my-diode"]);
    assert_eq!(json["profiles"][0]["source"], "profile-dir");

    let out =
        edgelit().args(["profile", "show", "grbl-1.1-co2-40w", "--profile-dir", dir_arg, "--json"]).output().unwrap();
    assert_eq!(stdout_json(&out)["baud"], 57600, "the --profile-dir copy wins over the built-in folder");
    let out = edgelit().args(["profile", "show", "my-diode", "--profile-dir", dir_arg, "--json"]).output().unwrap();
    assert_eq!(stdout_json(&out)["name"], "my-diode");
}

#[test]
fn show_json_has_the_tomls_own_keys_and_values() {
    for name in SHIPPED {
        let out = edgelit().args(["profile", "show", name, "--json"]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let shown = stdout_json(&out);
        // The file read independently by the toml crate, converted to JSON.
        let text = std::fs::read_to_string(shipped_path(name)).unwrap();
        let file: toml::Value = toml::from_str(&text).unwrap();
        let file = serde_json::to_value(file).unwrap();
        assert_same_values(&file, &shown, name, name);
        assert!(shown["materials"].is_object());
    }
}

/// Equal structure and values, numbers compared as f64, optional `air_assist = false` allowed to
/// be written out by `show` where the file leaves it to its default.
fn assert_same_values(file: &serde_json::Value, shown: &serde_json::Value, path: &str, name: &str) {
    use serde_json::Value::*;
    match (file, shown) {
        (Object(a), Object(b)) => {
            for (k, v) in a {
                let other = b.get(k).unwrap_or_else(|| panic!("{name}: {path}.{k} missing from show --json"));
                assert_same_values(v, other, &format!("{path}.{k}"), name);
            }
            for (k, v) in b {
                if !a.contains_key(k) {
                    assert!(k == "air_assist" && *v == Bool(false), "{name}: {path}.{k} = {v} is not in the file");
                }
            }
        }
        (Array(a), Array(b)) => {
            assert_eq!(a.len(), b.len(), "{name}: {path}");
            for (x, y) in a.iter().zip(b) {
                assert_same_values(x, y, path, name);
            }
        }
        (Number(a), Number(b)) => assert_eq!(a.as_f64(), b.as_f64(), "{name}: {path}"),
        (a, b) => assert_eq!(a, b, "{name}: {path}"),
    }
}

#[test]
fn every_shipped_profile_passes_check_by_name_and_by_path() {
    for name in SHIPPED {
        let out = edgelit().args(["profile", "check", name, "--json"]).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        assert_eq!(stdout_json(&out)["ok"], true);
        let path = shipped_path(name);
        let out = edgelit().args(["profile", "check", path.to_str().unwrap()]).output().unwrap();
        assert!(out.status.success(), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(String::from_utf8_lossy(&out.stderr).contains(": ok ("));
    }
}

#[test]
fn check_lists_every_problem_and_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grbl-1.1-co2-40w.toml");
    let text = std::fs::read_to_string(shipped_path("grbl-1.1-co2-40w"))
        .unwrap()
        .replace("rx_buffer = 128 ", "rx_buffer = 0   ")
        .replacen("power_pct = 75", "power_pct = 120", 1)
        .replacen("speed_mm_min = 1800               # 30 mm/s", "speed_mm_min = 30000", 1);
    std::fs::write(&path, &text).unwrap();
    let line_of = |needle: &str| text.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    let p = path.display();
    let out = edgelit().args(["profile", "check", path.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let expected = format!(
        "edgelit: error: {p}:{}: rx_buffer: 0 is out of range (expected from 80 to 1048576)\n\
         {p}:{}: materials.acrylic-3mm-cast.engrave.speed_mm_min: 30000 mm/min is above the machine's max rate \
         24000 mm/min (the slower axis of max_rate_mm_min)\n\
         {p}:{}: materials.acrylic-3mm-cast.cut.power_pct: 120 is out of range (expected more than 0 and at most 100)\n",
        line_of("rx_buffer"),
        line_of("speed_mm_min = 30000"),
        line_of("power_pct = 120"),
    );
    assert_eq!(stderr, expected);

    let out = edgelit().args(["profile", "check", path.to_str().unwrap(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let json = stdout_json(&out);
    assert_eq!(json["exit_code"], 2);
    assert_eq!(json["error"].as_str().unwrap().lines().count(), 3);
}

#[test]
fn set_edits_one_value_and_keeps_every_other_byte() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grbl-1.1-co2-40w.toml");
    let original = std::fs::read_to_string(shipped_path("grbl-1.1-co2-40w")).unwrap();
    std::fs::write(&path, &original).unwrap();
    let out = edgelit()
        .args(["profile", "set", path.to_str().unwrap(), "materials.acrylic-3mm-cast.cut.power_pct=72", "--json"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json = stdout_json(&out);
    assert_eq!(json["changes"][0]["key"], "materials.acrylic-3mm-cast.cut.power_pct");
    assert_eq!((json["changes"][0]["old"].as_str(), json["changes"][0]["new"].as_str()), (Some("75"), Some("72")));
    let edited = std::fs::read_to_string(&path).unwrap();
    // Independent expectation: the two digits replaced, every other byte (comments included) kept.
    let at = original.find("power_pct = 75\n").unwrap() + "power_pct = ".len();
    let expected = format!("{}72{}", &original[..at], &original[at + 2..]);
    assert_eq!(edited, expected);
    let leftovers: Vec<_> = std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name()).collect();
    assert_eq!(leftovers.len(), 1, "no temporary file left: {leftovers:?}");
}

#[test]
fn set_by_name_in_profile_dir_and_refusals_leave_the_file_alone() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("grblhal-co2-60w.toml");
    let original = std::fs::read_to_string(shipped_path("grblhal-co2-60w")).unwrap();
    std::fs::write(&path, &original).unwrap();
    let dir_arg = dir.path().to_str().unwrap();
    let set = |kv: &str| {
        edgelit().args(["profile", "set", "grblhal-co2-60w", kv, "--profile-dir", dir_arg]).output().unwrap()
    };

    let out = set("materials.acrylic-3mm-cast.cut.power_pct=101");
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.starts_with("edgelit: error: not written, the edited profile would be invalid:\n"), "{stderr}");
    assert!(stderr.contains("materials.acrylic-3mm-cast.cut.power_pct: 101 is out of range"), "{stderr}");
    let out = set("materials.walnut.cut.power_pct=50");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no material named \"walnut\" (available: "));
    let out = set("max_speed=3");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("max_speed: unknown key"));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), original, "refused edits do not touch the file");

    let out = set("max_rate_mm_min=[30000, 30000]");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out =
        edgelit().args(["profile", "show", "grblhal-co2-60w", "--profile-dir", dir_arg, "--json"]).output().unwrap();
    assert_eq!(stdout_json(&out)["max_rate_mm_min"], serde_json::json!([30000.0, 30000.0]));
    // The shipped file is untouched: the --profile-dir copy was edited.
    assert_eq!(std::fs::read_to_string(shipped_path("grblhal-co2-60w")).unwrap(), original);
}

#[test]
fn unknown_profile_is_exit_2_naming_the_available_ones() {
    let out = edgelit().args(["profile", "show", "k40-laser"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.starts_with("edgelit: error: no profile named \"k40-laser\" (looked in "), "{stderr}");
    assert!(stderr.contains("available: grbl-1.1-co2-40w, grbl-1.1-diode, grblhal-co2-60w)"), "{stderr}");
    let out = edgelit().args(["profile", "list", "--profile-dir", "/nonexistent-edgelit-dir"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}
