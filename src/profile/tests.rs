use super::edit::{parse_assignment, set_values};
use super::sources::{list_in, resolve_in, EMBEDDED};
use super::*;

/// A valid profile whose line numbers the tests below refer to.
const BASE: &str = r#"name = "test"
firmware = "grbl-1.1"
baud = 115200
rx_buffer = 128
planner_blocks = 15
laser_mode = true
s_max = 1000
s_min = 0
work_area_mm = [300, 200]
max_rate_mm_min = [6000, 5000]
accel_mm_s2 = [3000, 3000]
junction_deviation_mm = 0.01
origin = "front-left"
dtr_on_open = false
power_command = "M4"
air_assist = "M8"

[materials.acrylic]
thickness_mm = 3
kerf_mm = 0.2

[materials.acrylic.engrave]
power_pct = 15
speed_mm_min = 1800
passes = 1

[materials.acrylic.cut]
power_pct = 75
speed_mm_min = 300
passes = 1
air_assist = true
"#;

/// BASE with 1-based line `n` replaced by `new` (an empty `new` deletes the line's content).
fn with_line(text: &str, n: usize, new: &str) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    lines[n - 1] = new;
    lines.join("\n") + "\n"
}

/// Every problem of `text` as displayed for the file `t.toml` whose stem is `test`.
fn problems(text: &str) -> Vec<String> {
    check_text(text, Some("test")).iter().map(|p| p.display("t.toml")).collect()
}

fn one_problem(text: &str) -> String {
    let p = problems(text);
    assert_eq!(p.len(), 1, "expected exactly one problem, got {p:#?}");
    p[0].clone()
}

#[test]
fn base_profile_is_valid_and_typed() {
    let p = Profile::parse(BASE, "t.toml", Some("test")).unwrap();
    assert_eq!(p.name, "test");
    assert_eq!(p.max_rate_mm_min, [6000.0, 5000.0]);
    assert_eq!(p.max_feed_mm_min(), 5000.0);
    let m = p.material("acrylic").unwrap();
    assert_eq!(m.name, "acrylic");
    assert_eq!(m.cut, Operation { power_pct: 75.0, speed_mm_min: 300.0, passes: 1, z_step_mm: None, air_assist: true });
    assert!(!m.engrave.air_assist, "air_assist defaults to false");
}

#[test]
fn every_shipped_profile_passes_check() {
    assert_eq!(EMBEDDED.len(), 3);
    for (name, text) in EMBEDDED {
        let problems: Vec<String> = check_text(text, Some(name)).iter().map(|p| p.display(name)).collect();
        assert!(problems.is_empty(), "{name}: {problems:#?}");
        let p = Profile::parse(text, name, Some(name)).unwrap();
        assert!(!p.materials.is_empty());
        assert!(text.contains("calibration replaces them"), "{name} must say calibration replaces its values");
    }
}

#[test]
fn shipped_folder_matches_embedded_copies() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("firmware-profiles");
    for (name, text) in EMBEDDED {
        let on_disk = std::fs::read_to_string(dir.join(format!("{name}.toml"))).unwrap();
        assert_eq!(&on_disk, text, "{name}: the embedded copy is stale (rebuild)");
    }
}

#[test]
fn default_profile_equals_the_simulated_engravers_defaults() {
    let (_, text) = EMBEDDED.iter().find(|(n, _)| *n == DEFAULT_PROFILE).unwrap();
    let p = Profile::parse(text, DEFAULT_PROFILE, Some(DEFAULT_PROFILE)).unwrap();
    assert_eq!(p.firmware, Firmware::Grbl11);
    assert_eq!((p.baud, p.rx_buffer, p.planner_blocks), (115200, 128, 15));
    assert!(p.laser_mode);
    assert_eq!((p.s_max, p.s_min), (1000.0, 0.0));
    assert_eq!(p.work_area_mm, [300.0, 200.0]);
    assert_eq!(p.max_rate_mm_min, [24000.0, 24000.0]);
    assert_eq!(p.accel_mm_s2, [3000.0, 3000.0]);
    assert_eq!(p.junction_deviation_mm, 0.010);
    assert_eq!(p.origin, Origin::FrontLeft);
    assert!(!p.dtr_on_open);
    assert_eq!(p.power_command, PowerCommand::M4);
    assert_eq!(p.air_assist, AirAssistCommand::M8);
    let m = p.material(DEFAULT_MATERIAL).unwrap();
    assert_eq!((m.thickness_mm, m.kerf_mm), (3.0, 0.2));
    assert_eq!(
        m.engrave,
        Operation { power_pct: 15.0, speed_mm_min: 1800.0, passes: 1, z_step_mm: None, air_assist: false }
    );
    assert_eq!(m.cut, Operation { power_pct: 75.0, speed_mm_min: 300.0, passes: 1, z_step_mm: None, air_assist: true });
    assert_eq!(
        p.material_names(),
        vec!["acrylic-3mm-cast", "acrylic-3mm-extruded", "acrylic-5mm-cast"],
        "the issue's three CO2 materials"
    );
    assert_eq!(
        p.expected_settings(),
        vec![
            (11, 0.010),
            (30, 1000.0),
            (31, 0.0),
            (32, 1.0),
            (110, 24000.0),
            (111, 24000.0),
            (120, 3000.0),
            (121, 3000.0),
            (130, 300.0),
            (131, 200.0)
        ]
    );
    assert_eq!(p.s_value(75.0), 750.0);
}

#[test]
fn shipped_machines_are_what_the_issue_asks_for() {
    let load = |n: &str| {
        let (_, t) = EMBEDDED.iter().find(|(name, _)| *name == n).unwrap();
        Profile::parse(t, n, Some(n)).unwrap()
    };
    let diode = load("grbl-1.1-diode");
    assert_eq!(diode.work_area_mm, [400.0, 400.0]);
    assert!(diode.materials.contains_key("plywood-3mm"));
    assert!(diode.materials.keys().all(|m| !m.contains("cast") && !m.contains("clear")), "a diode cannot do clear");
    let hal = load("grblhal-co2-60w");
    assert_eq!((hal.firmware, hal.rx_buffer, hal.work_area_mm), (Firmware::GrblHal, 1024, [600.0, 400.0]));
    // A 60 W tube cuts 3 mm cast acrylic at about 65-75 % and 10-15 mm/s.
    let cut = &hal.material("acrylic-3mm-cast").unwrap().cut;
    assert!((65.0..=75.0).contains(&cut.power_pct) && (600.0..=900.0).contains(&cut.speed_mm_min));
}

#[test]
fn round_trip_parse_write_parse() {
    for (name, text) in EMBEDDED.iter().map(|(n, t)| (*n, *t)).chain([("test", BASE)]) {
        let first = Profile::parse(text, name, Some(name)).unwrap();
        let written = first.to_toml_string();
        let second = Profile::parse(&written, "written", Some(name)).unwrap_or_else(|e| panic!("{e}\n{written}"));
        assert_eq!(first, second, "{name}");
        assert_eq!(written, second.to_toml_string(), "{name}: writing is stable");
    }
    let mut with_z = Profile::parse(BASE, "t", None).unwrap();
    with_z.materials.get_mut("acrylic").unwrap().cut.z_step_mm = Some(0.5);
    assert_eq!(Profile::parse(&with_z.to_toml_string(), "t", None).unwrap(), with_z);
}

#[test]
fn inline_operation_tables_are_accepted() {
    let text = BASE.replace(
        "[materials.acrylic.engrave]\npower_pct = 15\nspeed_mm_min = 1800\npasses = 1\n",
        "[materials.acrylic]\n",
    );
    // Move the engrave table inline into the material table.
    let text = text.replacen(
        "[materials.acrylic]\nthickness_mm = 3\n",
        "[materials.acrylic]\nthickness_mm = 3\nengrave = { power_pct = 15, speed_mm_min = 1800, passes = 1 }\n",
        1,
    );
    let text = text.replacen("\n[materials.acrylic]\n\n", "\n", 1);
    let p = Profile::parse(&text, "t", Some("test")).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(p.material("acrylic").unwrap().engrave.speed_mm_min, 1800.0);
    let bad = text.replace("power_pct = 15,", "power_pct = 150,");
    assert_eq!(
        one_problem(&bad),
        "t.toml:20: materials.acrylic.engrave.power_pct: 150 is out of range (expected more than 0 and at most 100)"
    );
}

#[test]
fn unknown_top_level_key() {
    assert_eq!(
        one_problem(&with_line(BASE, 17, "colour = \"red\"")),
        "t.toml:17: colour: unknown key (expected one of: name, firmware, baud, rx_buffer, planner_blocks, \
         laser_mode, s_max, s_min, work_area_mm, max_rate_mm_min, accel_mm_s2, junction_deviation_mm, origin, \
         dtr_on_open, power_command, air_assist, steps_per_mm, materials)"
    );
}

#[test]
fn unknown_operation_and_material_keys() {
    assert_eq!(
        one_problem(&with_line(BASE, 25, "passes = 1\nfocus_mm = 2")),
        "t.toml:26: materials.acrylic.engrave.focus_mm: unknown key \
         (expected one of: power_pct, speed_mm_min, passes, z_step_mm, air_assist)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 20, "kerf_mm = 0.2\ncolor = \"clear\"")),
        "t.toml:21: materials.acrylic.color: unknown key (expected one of: thickness_mm, kerf_mm, engrave, cut)"
    );
}

#[test]
fn missing_keys_name_the_table_line() {
    assert_eq!(one_problem(&with_line(BASE, 3, "")), "t.toml:1: baud: missing key");
    assert_eq!(one_problem(&with_line(BASE, 25, "")), "t.toml:22: materials.acrylic.engrave.passes: missing key");
    assert_eq!(one_problem(&with_line(BASE, 19, "")), "t.toml:18: materials.acrylic.thickness_mm: missing key");
    let no_cut = BASE.split("[materials.acrylic.cut]").next().unwrap();
    assert_eq!(one_problem(no_cut), "t.toml:18: materials.acrylic.cut: missing key");
    let no_materials = BASE.split("[materials.acrylic]").next().unwrap();
    assert_eq!(one_problem(no_materials), "t.toml:1: materials: missing key");
}

#[test]
fn power_over_100_percent() {
    assert_eq!(
        one_problem(&with_line(BASE, 28, "power_pct = 120")),
        "t.toml:28: materials.acrylic.cut.power_pct: 120 is out of range (expected more than 0 and at most 100)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 23, "power_pct = 0")),
        "t.toml:23: materials.acrylic.engrave.power_pct: 0 is out of range (expected more than 0 and at most 100)"
    );
}

#[test]
fn negative_speed() {
    assert_eq!(
        one_problem(&with_line(BASE, 24, "speed_mm_min = -300")),
        "t.toml:24: materials.acrylic.engrave.speed_mm_min: -300 is out of range (expected more than 0)"
    );
}

#[test]
fn speed_above_the_machines_max_rate() {
    // max_rate_mm_min = [6000, 5000]: a line in any direction may only go as fast as Y.
    assert_eq!(
        one_problem(&with_line(BASE, 24, "speed_mm_min = 5500")),
        "t.toml:24: materials.acrylic.engrave.speed_mm_min: 5500 mm/min is above the machine's max rate \
         5000 mm/min (the slower axis of max_rate_mm_min)"
    );
    assert!(problems(&with_line(BASE, 24, "speed_mm_min = 5000")).is_empty(), "the max rate itself is allowed");
}

#[test]
fn zero_buffer_and_other_machine_ranges() {
    assert_eq!(
        one_problem(&with_line(BASE, 4, "rx_buffer = 0")),
        "t.toml:4: rx_buffer: 0 is out of range (expected from 80 to 1048576)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 5, "planner_blocks = 0")),
        "t.toml:5: planner_blocks: 0 is out of range (expected from 1 to 1024)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 12, "junction_deviation_mm = 2.5")),
        "t.toml:12: junction_deviation_mm: 2.5 is out of range (expected from 0 to 1)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 30, "passes = 0")),
        "t.toml:30: materials.acrylic.cut.passes: 0 is out of range (expected from 1 to 100)"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 20, "kerf_mm = -0.1")),
        "t.toml:20: materials.acrylic.kerf_mm: -0.1 is out of range (expected from 0 to 5)"
    );
    assert_eq!(one_problem(&with_line(BASE, 7, "s_max = nan")), "t.toml:7: s_max: NaN is not a finite number");
}

#[test]
fn s_min_must_be_below_s_max() {
    assert_eq!(one_problem(&with_line(BASE, 8, "s_min = 1000")), "t.toml:8: s_min: 1000 must be below s_max 1000");
}

#[test]
fn wrong_types() {
    assert_eq!(
        one_problem(&with_line(BASE, 7, "s_max = \"1000\"")),
        "t.toml:7: s_max: expected a number, found string"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 25, "passes = 1.5")),
        "t.toml:25: materials.acrylic.engrave.passes: expected an integer, found float"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 6, "laser_mode = 1")),
        "t.toml:6: laser_mode: expected true or false, found integer"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 9, "work_area_mm = 300")),
        "t.toml:9: work_area_mm: expected an array [x, y], found integer"
    );
}

#[test]
fn choices_and_pairs() {
    assert_eq!(
        one_problem(&with_line(BASE, 2, "firmware = \"grbl-2\"")),
        "t.toml:2: firmware: \"grbl-2\" is not one of \"grbl-1.1\", \"grblhal\", \"fluidnc\""
    );
    assert_eq!(
        one_problem(&with_line(BASE, 16, "air_assist = \"M9\"")),
        "t.toml:16: air_assist: \"M9\" is not one of \"M8\", \"M7\", \"none\""
    );
    assert_eq!(
        one_problem(&with_line(BASE, 9, "work_area_mm = [300]")),
        "t.toml:9: work_area_mm: expected 2 values [x, y], found 1"
    );
    assert_eq!(
        one_problem(&with_line(BASE, 9, "work_area_mm = [300, -5]")),
        "t.toml:9: work_area_mm[1] (y): -5 is out of range (expected more than 0 and at most 10000)"
    );
}

#[test]
fn name_must_match_the_file() {
    let p: Vec<String> = check_text(BASE, Some("other")).iter().map(|p| p.display("other.toml")).collect();
    assert_eq!(p, vec!["other.toml:1: name: \"test\" does not match the file name \"other.toml\""]);
}

#[test]
fn air_assist_on_a_machine_without_it() {
    assert_eq!(
        one_problem(&with_line(BASE, 16, "air_assist = \"none\"")),
        "t.toml:31: materials.acrylic.cut.air_assist: true, but the machine has no air assist \
         (air_assist = \"none\" at the top)"
    );
}

#[test]
fn material_tables_and_names() {
    let empty = BASE.split("[materials.acrylic]").next().unwrap().to_string() + "[materials]\n";
    assert_eq!(
        one_problem(&empty),
        "t.toml:18: materials: no materials (at least one [materials.NAME] table is needed)"
    );
    let spaced = BASE.replace("materials.acrylic", "materials.\"acr ylic\"");
    assert_eq!(
        one_problem(&spaced),
        "t.toml:18: materials.acr ylic: a material name may only contain letters, digits, '-' and '_'"
    );
}

#[test]
fn syntax_error_names_the_line() {
    assert_eq!(
        one_problem(&with_line(BASE, 5, "planner_blocks = ")),
        "t.toml:5: TOML syntax error: string values must be quoted, expected literal string"
    );
}

#[test]
fn every_problem_is_listed_in_line_order() {
    let text = with_line(&with_line(&with_line(BASE, 28, "power_pct = 120"), 4, "rx_buffer = 0"), 17, "x = 1");
    let p = problems(&text);
    assert_eq!(p.len(), 3, "{p:#?}");
    assert!(p[0].starts_with("t.toml:4: rx_buffer:"));
    assert!(p[1].starts_with("t.toml:17: x: unknown key"));
    assert!(p[2].starts_with("t.toml:28: materials.acrylic.cut.power_pct: 120 is out of range"));
    let err = Profile::parse(&text, "t.toml", Some("test")).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert_eq!(err.message, p.join("\n"));
}

#[test]
fn unknown_material_lists_the_available_ones() {
    let p = Profile::parse(BASE, "t.toml", Some("test")).unwrap();
    let err = p.material("pmma").unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert_eq!(err.message, "profile test: no material named \"pmma\" (available: acrylic)");
}

#[test]
fn profile_dir_wins_over_folder_wins_over_embedded() {
    let user = tempfile::tempdir().unwrap();
    let folder = tempfile::tempdir().unwrap();
    let embedded: &[(&str, &str)] = &[("test", BASE), ("only-embedded", BASE)];
    let in_folder = BASE.replace("baud = 115200", "baud = 57600");
    let in_user = BASE.replace("baud = 115200", "baud = 250000");
    std::fs::write(folder.path().join("test.toml"), &in_folder).unwrap();

    let r = resolve_in("test", None, None, embedded).unwrap();
    assert_eq!((r.source, r.label()), (ProfileSource::Embedded, "<embedded>/test.toml".to_string()));
    let r = resolve_in("test", None, Some(folder.path()), embedded).unwrap();
    assert_eq!((r.source, r.parse().unwrap().baud), (ProfileSource::Folder, 57600));
    std::fs::write(user.path().join("test.toml"), &in_user).unwrap();
    let r = resolve_in("test", Some(user.path()), Some(folder.path()), embedded).unwrap();
    assert_eq!((r.source, r.parse().unwrap().baud), (ProfileSource::ProfileDir, 250000));

    let listed = list_in(Some(user.path()), Some(folder.path()), embedded).unwrap();
    let names: Vec<(&str, ProfileSource)> = listed.iter().map(|l| (l.name.as_str(), l.source)).collect();
    assert_eq!(names, vec![("only-embedded", ProfileSource::Embedded), ("test", ProfileSource::ProfileDir)]);
    // `only-embedded` has name = "test" inside: listed, but flagged.
    assert!(!listed[0].valid && listed[0].error.as_deref().unwrap().contains("does not match the file name"));
    assert!(listed[1].valid && listed[1].firmware.as_deref() == Some("grbl-1.1"));
}

#[test]
fn a_path_names_a_profile_too() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("test.toml");
    std::fs::write(&path, BASE).unwrap();
    let r = resolve_in(path.to_str().unwrap(), None, None, &[]).unwrap();
    assert_eq!(r.source, ProfileSource::Path);
    assert_eq!(Profile::load(path.to_str().unwrap(), None).unwrap().name, "test");
    let missing = dir.path().join("nope.toml");
    let err = Profile::load(missing.to_str().unwrap(), None).unwrap_err();
    assert!(err.message.starts_with(&format!("{}: cannot read profile:", missing.display())), "{}", err.message);
}

#[test]
fn unknown_profile_name_lists_the_available_ones() {
    let err = resolve_in("k40", None, None, &[("a", BASE), ("b", BASE)]).unwrap_err();
    assert_eq!(err.exit_code(), 2);
    assert_eq!(err.message, "no profile named \"k40\" (looked in the built-in profiles; available: a, b)");
}

#[test]
fn set_changes_only_the_edited_value_byte_for_byte() {
    let (_, original) = EMBEDDED.iter().find(|(n, _)| *n == DEFAULT_PROFILE).unwrap();
    let args = [
        parse_assignment("materials.acrylic-3mm-cast.cut.power_pct=72").unwrap(),
        parse_assignment("materials.acrylic-3mm-cast.cut.speed_mm_min=320").unwrap(),
    ];
    let (edited, changes) = set_values(original, &args, "co2.toml", Some(DEFAULT_PROFILE)).unwrap();
    // The expected text, built independently: the two value bytes swapped, everything else equal.
    let expected = original.replacen("power_pct = 75\n", "power_pct = 72\n", 1).replacen(
        "speed_mm_min = 300                # 5 mm/s",
        "speed_mm_min = 320                # 5 mm/s",
        1,
    );
    assert_ne!(&expected, original);
    assert_eq!(edited, expected);
    assert_eq!(changes[0], edit::Change { key: args[0].0.clone(), old: Some("75".into()), new: "72".into() });
    assert_eq!(changes[1].old.as_deref(), Some("300"));
    let p = Profile::parse(&edited, "co2.toml", Some(DEFAULT_PROFILE)).unwrap();
    assert_eq!(p.material(DEFAULT_MATERIAL).unwrap().cut.power_pct, 72.0);
}

#[test]
fn set_takes_bare_strings_arrays_and_new_optional_keys() {
    let args = [
        parse_assignment("origin=rear-left").unwrap(),
        parse_assignment("work_area_mm=[400, 400]").unwrap(),
        parse_assignment("materials.acrylic.cut.z_step_mm=0.5").unwrap(),
    ];
    let (edited, changes) = set_values(BASE, &args, "t.toml", Some("test")).unwrap();
    let p = Profile::parse(&edited, "t.toml", Some("test")).unwrap();
    assert_eq!(p.origin, Origin::RearLeft);
    assert_eq!(p.work_area_mm, [400.0, 400.0]);
    assert_eq!(p.material("acrylic").unwrap().cut.z_step_mm, Some(0.5));
    assert_eq!(changes[2].old, None);
    let expected = BASE
        .replace("origin = \"front-left\"", "origin = \"rear-left\"")
        .replace("work_area_mm = [300, 200]", "work_area_mm = [400, 400]")
        .replace("air_assist = true\n", "air_assist = true\nz_step_mm = 0.5\n");
    assert_eq!(edited, expected);
}

#[test]
fn set_refuses_invalid_results_unknown_keys_and_materials() {
    let set = |arg: &str| set_values(BASE, &[parse_assignment(arg).unwrap()], "t.toml", Some("test")).unwrap_err();
    let e = set("materials.acrylic.cut.power_pct=120");
    assert_eq!(e.exit_code(), 2);
    assert_eq!(
        e.message,
        "not written, the edited profile would be invalid:\nt.toml:28: materials.acrylic.cut.power_pct: 120 is out \
         of range (expected more than 0 and at most 100)"
    );
    assert_eq!(
        set("materials.acrylic.cut.powr=50").message,
        "t.toml: materials.acrylic.cut.powr: unknown key (expected one of [engrave] and [cut]: power_pct, \
         speed_mm_min, passes, z_step_mm, air_assist)"
    );
    assert_eq!(
        set("materials.pmma.cut.power_pct=50").message,
        "t.toml: materials.pmma.cut.power_pct: no material named \"pmma\" (available: acrylic)"
    );
    assert_eq!(
        set("speed=5").message,
        "t.toml: speed: unknown key (expected one of the machine keys: name, firmware, baud, rx_buffer, \
         planner_blocks, laser_mode, s_max, s_min, work_area_mm, max_rate_mm_min, accel_mm_s2, \
         junction_deviation_mm, origin, dtr_on_open, power_command, air_assist, steps_per_mm)"
    );
    assert_eq!(parse_assignment("power_pct").unwrap_err().message, "\"power_pct\": expected KEY=VALUE");
    let not_a_table =
        BASE.replace("[materials.acrylic.engrave]\npower_pct = 15\nspeed_mm_min = 1800\npasses = 1\n", "");
    let not_a_table = not_a_table.replacen("kerf_mm = 0.2\n", "kerf_mm = 0.2\nengrave = 5\n", 1);
    let e =
        set_values(&not_a_table, &[parse_assignment("materials.acrylic.engrave.passes=2").unwrap()], "t.toml", None)
            .unwrap_err();
    assert_eq!(
        e.message,
        "t.toml: materials.acrylic.engrave.passes: materials.acrylic.engrave is integer, not a table"
    );
}
