//! The `[peripherals]` profile section: the issue's exact syntax parses into typed points, and
//! every mistake is reported with file, line and dotted key.

use edgelit::profile::peripherals::{Parity, PeripheralLink, PointKind};
use edgelit::profile::{check_text, Profile};

/// A valid machine (lines 1-29) followed by the issue's `[peripherals]` example (from line 31).
const MACHINE: &str = r#"name = "test"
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
"#;

const PERIPHERALS: &str = r#"
[peripherals]
link = "tcp://127.0.0.1:1502"      # or "rtu:/dev/ttyUSB1?baud=9600&parity=N"
unit = 1
exhaust_after_s = 30

[peripherals.points]
air_assist = { kind = "coil", address = 0 }
exhaust = { kind = "coil", address = 1 }
chiller_temp_c = { kind = "input_register", address = 0, scale = 0.1, max = 25.0 }
water_flow_ok = { kind = "discrete_input", address = 0 }
lid_closed = { kind = "discrete_input", address = 1 }
"#;

/// Line of the first peripherals line (`[peripherals]`).
const FIRST: usize = 32;

fn text_with(replace: &[(&str, &str)]) -> String {
    let mut p = PERIPHERALS.to_string();
    for (from, to) in replace {
        assert!(p.contains(from), "{from} not in the example");
        p = p.replacen(from, to, 1);
    }
    format!("{MACHINE}{p}")
}

fn problems(text: &str) -> Vec<String> {
    check_text(text, Some("test")).iter().map(|p| p.display("t.toml")).collect()
}

fn one_problem(text: &str) -> String {
    let p = problems(text);
    assert_eq!(p.len(), 1, "expected exactly one problem, got {p:#?}");
    p[0].clone()
}

#[test]
fn issue_example_parses_into_typed_points() {
    let text = text_with(&[]);
    assert_eq!(text.lines().nth(FIRST - 1), Some("[peripherals]"));
    let p = Profile::parse(&text, "t.toml", Some("test")).unwrap();
    let per = p.peripherals.expect("a [peripherals] section");
    assert_eq!(per.link, PeripheralLink::Tcp { host: "127.0.0.1".into(), port: 1502 });
    assert_eq!(per.unit, 1);
    assert_eq!(per.exhaust_after_s, 30.0);
    assert_eq!(per.timeout_ms, 500);
    assert_eq!(per.retries, 2);
    assert_eq!(per.points.len(), 5);
    let t = &per.points["chiller_temp_c"];
    assert_eq!((t.kind, t.address, t.scale(), t.max, t.min), (PointKind::InputRegister, 0, 0.1, Some(25.0), None));
    assert_eq!(per.points["lid_closed"].kind, PointKind::DiscreteInput);
    assert!(per.points["lid_closed"].is_interlock(), "discrete inputs are required by default");
    assert_eq!(per.points["exhaust"].address, 1);
}

#[test]
fn a_profile_without_the_section_has_no_peripherals() {
    let p = Profile::parse(MACHINE, "t.toml", Some("test")).unwrap();
    assert!(p.peripherals.is_none());
    assert!(!p.to_toml_string().contains("peripherals"));
}

#[test]
fn round_trip_keeps_the_peripherals() {
    let text = text_with(&[("link = \"tcp://127.0.0.1:1502\"", "link = \"rtu:/dev/ttyUSB1?baud=19200&parity=E\"")]);
    let p = Profile::parse(&text, "t.toml", Some("test")).unwrap();
    let per = p.peripherals.as_ref().unwrap();
    assert_eq!(
        per.link,
        PeripheralLink::Rtu { path: "/dev/ttyUSB1".into(), baud: 19200, parity: Parity::Even, stop_bits: 1 }
    );
    let again = Profile::parse(&p.to_toml_string(), "again.toml", Some("test")).unwrap();
    assert_eq!(again, p);
}

#[test]
fn optional_keys_and_required_false() {
    let text = text_with(&[
        ("unit = 1", "unit = 1\ntimeout_ms = 80\nretries = 0"),
        ("\"discrete_input\", address = 1 }", "\"discrete_input\", address = 1, required = false }"),
    ]);
    let per = Profile::parse(&text, "t.toml", Some("test")).unwrap().peripherals.unwrap();
    assert_eq!((per.timeout_ms, per.retries), (80, 0));
    assert!(!per.points["lid_closed"].is_interlock());
}

#[test]
fn bad_link_names_line_and_key() {
    let text = text_with(&[("tcp://127.0.0.1:1502", "serial:/dev/ttyUSB1")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.link: \"serial:/dev/ttyUSB1\" is not a Modbus link (expected \
             \"tcp://HOST:PORT\" or \"rtu:/dev/PATH?baud=9600&parity=N\")",
            FIRST + 1
        )
    );
    let text = text_with(&[("tcp://127.0.0.1:1502", "rtu:/dev/ttyUSB1?baud=9600&parity=X")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.link: \"rtu:/dev/ttyUSB1?baud=9600&parity=X\": parity \"X\" is not one of N, E, O",
            FIRST + 1
        )
    );
}

#[test]
fn unit_range_depends_on_the_link() {
    let text = text_with(&[("unit = 1", "unit = 300")]);
    assert_eq!(
        one_problem(&text),
        format!("t.toml:{}: peripherals.unit: 300 is out of range (expected from 0 to 255 on a TCP link)", FIRST + 2)
    );
    let text = text_with(&[("tcp://127.0.0.1:1502", "rtu:/dev/ttyUSB1"), ("unit = 1", "unit = 0")]);
    assert_eq!(
        one_problem(&text),
        format!("t.toml:{}: peripherals.unit: 0 is out of range (expected from 1 to 247 on an RTU link)", FIRST + 2)
    );
}

#[test]
fn missing_and_unknown_keys() {
    let text = text_with(&[("unit = 1\n", ""), ("exhaust_after_s = 30", "exhaust_after = 30")]);
    let p = problems(&text);
    assert_eq!(
        p,
        vec![
            format!("t.toml:{FIRST}: peripherals.unit: missing key"),
            format!(
                "t.toml:{}: peripherals.exhaust_after: unknown key (expected one of: link, unit, exhaust_after_s, \
                 timeout_ms, retries, points)",
                FIRST + 2
            ),
        ]
    );
}

#[test]
fn point_problems_name_the_point_key() {
    let line = |name: &str| {
        let text = text_with(&[]);
        text.lines().position(|l| l.starts_with(&format!("{name} = {{"))).unwrap() + 1
    };
    let text = text_with(&[("kind = \"coil\", address = 0", "kind = \"relay\", address = 0")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.air_assist.kind: \"relay\" is not one of \"coil\", \"discrete_input\", \
             \"input_register\", \"holding_register\"",
            line("air_assist")
        )
    );
    let text = text_with(&[("address = 0, scale = 0.1", "address = 70000, scale = 0.1")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.chiller_temp_c.address: 70000 is out of range (expected from 0 to 65535)",
            line("chiller_temp_c")
        )
    );
    let text = text_with(&[("kind = \"coil\", address = 1 }", "kind = \"coil\", address = 1, max = 3 }")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.exhaust.max: only input_register and holding_register points take max \
             (this one is a coil)",
            line("exhaust")
        )
    );
    let text = text_with(&[("address = 0 }\nlid", "address = 0, required = \"yes\" }\nlid")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.water_flow_ok.required: expected true or false, found string",
            line("water_flow_ok")
        )
    );
    let text = text_with(&[("scale = 0.1, max = 25.0", "scale = 0.1, min = 30, max = 25.0")]);
    assert_eq!(
        one_problem(&text),
        format!("t.toml:{}: peripherals.points.chiller_temp_c.min: 30 must be below max 25", line("chiller_temp_c"))
    );
    let text = text_with(&[("scale = 0.1", "scale = 0")]);
    assert!(one_problem(&text)
        .ends_with("peripherals.points.chiller_temp_c.scale: 0 is not a scale (every reading would be 0)"));
    let text = text_with(&[("\"discrete_input\", address = 1 }", "\"discrete_input\", address = 0 }")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.lid_closed.address: discrete input 0 is also the point \"water_flow_ok\"",
            line("lid_closed")
        )
    );
    let text = text_with(&[("address = 1 }\nchiller", "address = 1, colour = 2 }\nchiller")]);
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points.exhaust.colour: unknown key (expected one of: kind, address, scale, min, \
             max, required)",
            line("exhaust")
        )
    );
}

#[test]
fn empty_points_and_wrong_section_type() {
    let text = format!("{MACHINE}\n[peripherals]\nlink = \"tcp://h\"\nunit = 1\n[peripherals.points]\n");
    assert_eq!(
        one_problem(&text),
        format!(
            "t.toml:{}: peripherals.points: no points (at least one NAME = {{ kind = ..., address = ... }} is needed)",
            FIRST + 3
        )
    );
    let text = MACHINE.replace("air_assist = \"M8\"", "air_assist = \"M8\"\nperipherals = 3");
    assert_eq!(one_problem(&text), "t.toml:17: peripherals: expected a table, found integer");
}
