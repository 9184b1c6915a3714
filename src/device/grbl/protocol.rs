//! Every line a GRBL 1.1 controller prints, parsed into a typed [`Message`], and the meaning of
//! each error and alarm code for the user (`grbl/report.c`, `doc/csv/*_codes_en_US.csv`).
//!
//! Lines are split by [`LineSplitter`]: GRBL ends every line with `\r\n`; the splitter treats `\r`
//! and `\n` each as a line end and drops empty lines, so a reply whose terminator was damaged on
//! the wire (one bit flipped in `\n`) still splits where it should. Other control bytes around a
//! line are trimmed.

/// The machine state word of a status report.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MachineState {
    /// Idle: nothing executing, planner empty.
    Idle,
    /// Running a program.
    Run,
    /// Feed hold: `Hold:0` complete (resumable with `~`), `Hold:1` decelerating.
    Hold(u8),
    /// Jogging.
    Jog,
    /// Alarm: locked until `$X` or `$H` (or a reset for critical alarms).
    Alarm,
    /// Safety door: `Door:0` closed and ready, `1` stopped and open, `2` opened while moving, `3` restoring.
    Door(u8),
    /// Check mode (`$C`).
    Check,
    /// Homing.
    Home,
    /// Sleep (`$SLP`).
    Sleep,
}

impl MachineState {
    /// Parses the state field (`Idle`, `Hold:0`, `Door:2`, ...).
    pub fn parse(text: &str) -> Option<MachineState> {
        let (word, sub) = match text.split_once(':') {
            Some((w, s)) => (w, Some(s.parse::<u8>().ok()?)),
            None => (text, None),
        };
        Some(match (word, sub) {
            ("Idle", None) => MachineState::Idle,
            ("Run", None) => MachineState::Run,
            ("Hold", s) => MachineState::Hold(s.unwrap_or(1)),
            ("Jog", None) => MachineState::Jog,
            ("Alarm", None) => MachineState::Alarm,
            ("Door", s) => MachineState::Door(s.unwrap_or(1)),
            ("Check", None) => MachineState::Check,
            ("Home", None) => MachineState::Home,
            ("Sleep", None) => MachineState::Sleep,
            _ => return None,
        })
    }

    /// The state as GRBL prints it (`Hold:0`).
    pub fn name(&self) -> String {
        match self {
            MachineState::Idle => "Idle".into(),
            MachineState::Run => "Run".into(),
            MachineState::Hold(n) => format!("Hold:{n}"),
            MachineState::Jog => "Jog".into(),
            MachineState::Alarm => "Alarm".into(),
            MachineState::Door(n) => format!("Door:{n}"),
            MachineState::Check => "Check".into(),
            MachineState::Home => "Home".into(),
            MachineState::Sleep => "Sleep".into(),
        }
    }

    /// True while the machine is (or may be) moving: Run, Jog, Home, a hold still decelerating.
    pub fn is_moving(&self) -> bool {
        matches!(self, MachineState::Run | MachineState::Jog | MachineState::Home | MachineState::Hold(1))
    }
}

/// A real-time status report `<State|MPos:...|...>`. Only the state and one position are
/// guaranteed; every other field is optional and may come in any order.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Status {
    /// The state word; `None` only if it did not parse (the report is then [`Message::Unknown`]).
    pub state: Option<MachineState>,
    /// Machine position, mm (`$10` bit 0 set).
    pub mpos: Option<[f64; 3]>,
    /// Work position, mm (`$10` bit 0 clear).
    pub wpos: Option<[f64; 3]>,
    /// `Bf:` planner blocks free and RX bytes free.
    pub buffer: Option<(u32, u32)>,
    /// `Ln:` line number being executed (USE_LINE_NUMBERS builds only).
    pub line_number: Option<u32>,
    /// `FS:` or `F:` realtime feed, mm/min.
    pub feed: Option<f64>,
    /// `FS:` spindle (laser) speed.
    pub speed: Option<f64>,
    /// `Pn:` triggered inputs (`XYZPDHRS`).
    pub pins: Option<String>,
    /// `WCO:` work coordinate offset, mm.
    pub wco: Option<[f64; 3]>,
    /// `Ov:` feed, rapid, spindle overrides, percent.
    pub overrides: Option<[u32; 3]>,
    /// `A:` accessory state (`S` CW, `C` CCW, `F` flood, `M` mist).
    pub accessories: Option<String>,
}

impl Status {
    /// Machine position from `MPos`, or from `WPos + WCO` when both are known.
    pub fn machine_position(&self, last_wco: Option<[f64; 3]>) -> Option<[f64; 3]> {
        if let Some(p) = self.mpos {
            return Some(p);
        }
        let w = self.wpos?;
        let o = self.wco.or(last_wco)?;
        Some([w[0] + o[0], w[1] + o[1], w[2] + o[2]])
    }
}

/// One parsed reply line.
#[derive(Debug, Clone, PartialEq)]
pub enum Message {
    /// `ok`: one line was executed (or queued).
    Ok,
    /// `error:N`: one line was rejected and not executed.
    Error(u8),
    /// `ALARM:N`.
    Alarm(u8),
    /// `<...>` status report.
    Status(Status),
    /// `[MSG:text]` feedback.
    Feedback(String),
    /// `[GC:...]` parser state (`$G`), the words without the brackets.
    ParserState(String),
    /// `[OPT:codes,blocks,rx_bytes]` from `$I`.
    Options {
        /// Build option letters (`V` variable spindle, `N` line numbers, ...).
        codes: String,
        /// Usable planner blocks.
        blocks: u32,
        /// RX buffer bytes.
        rx_bytes: u32,
    },
    /// `[VER:version:info]` from `$I`.
    Version {
        /// `1.1h.20190830`.
        version: String,
        /// The user build-info string.
        info: String,
    },
    /// `[HLP:...]` from `$`.
    Help(String),
    /// Any other bracketed line (`[G54:...]`, `[PRB:...]`, `[TLO:...]`, `[echo:...]`): tag and body.
    Bracket(String, String),
    /// `$N=value` from `$$`.
    Setting(u32, f64),
    /// `$N0=line` / `$N1=line` startup lines from `$N`.
    StartupLineSetting(u8, String),
    /// `>line:ok` or `>line:error:N`: a startup line was run (not a stream response).
    StartupLineRun(String, Option<u8>),
    /// `Grbl 1.1h ['$' for help]`: the controller (re)started; the text is the version.
    Welcome(String),
    /// Anything else (noise, a damaged line), as received.
    Unknown(String),
}

/// Parses one line (without its terminator). Never fails: unreadable text is [`Message::Unknown`].
pub fn parse_line(line: &str) -> Message {
    let t = line.trim_matches(|c: char| c.is_ascii_control() || c == ' ');
    let unknown = || Message::Unknown(t.to_string());
    if t == "ok" {
        return Message::Ok;
    }
    if let Some(n) = t.strip_prefix("error:") {
        return n.parse().map(Message::Error).unwrap_or_else(|_| unknown());
    }
    if let Some(n) = t.strip_prefix("ALARM:") {
        return n.parse().map(Message::Alarm).unwrap_or_else(|_| unknown());
    }
    if let Some(body) = t.strip_prefix('<').and_then(|b| b.strip_suffix('>')) {
        return parse_status(body).map(Message::Status).unwrap_or_else(unknown);
    }
    if let Some(body) = t.strip_prefix('[').and_then(|b| b.strip_suffix(']')) {
        let (tag, rest) = body.split_once(':').unwrap_or((body, ""));
        return match tag {
            "MSG" => Message::Feedback(rest.to_string()),
            "GC" => Message::ParserState(rest.to_string()),
            "HLP" => Message::Help(rest.to_string()),
            "VER" => {
                let (version, info) = rest.split_once(':').unwrap_or((rest, ""));
                Message::Version { version: version.to_string(), info: info.to_string() }
            }
            "OPT" => {
                let parts: Vec<&str> = rest.split(',').collect();
                match parts.as_slice() {
                    [codes, blocks, rx] => match (blocks.parse(), rx.parse()) {
                        (Ok(blocks), Ok(rx_bytes)) => Message::Options { codes: codes.to_string(), blocks, rx_bytes },
                        _ => unknown(),
                    },
                    _ => unknown(),
                }
            }
            _ => Message::Bracket(tag.to_string(), rest.to_string()),
        };
    }
    if let Some(rest) = t.strip_prefix("Grbl ") {
        if let Some(version) = rest.split_whitespace().next() {
            if rest.contains("help") {
                return Message::Welcome(version.to_string());
            }
        }
        return unknown();
    }
    if let Some(rest) = t.strip_prefix('>') {
        // `>G54G20:ok` / `>G54G20:error:20`: the line itself may not contain ':'.
        if let Some(line) = rest.strip_suffix(":ok") {
            return Message::StartupLineRun(line.to_string(), None);
        }
        if let Some((line, code)) = rest.rsplit_once(":error:") {
            if let Ok(c) = code.parse() {
                return Message::StartupLineRun(line.to_string(), Some(c));
            }
        }
        return unknown();
    }
    if let Some(rest) = t.strip_prefix("$N") {
        if let Some((n, line)) = rest.split_once('=') {
            if let Ok(i) = n.parse() {
                return Message::StartupLineSetting(i, line.to_string());
            }
        }
        return unknown();
    }
    if let Some(rest) = t.strip_prefix('$') {
        if let Some((n, v)) = rest.split_once('=') {
            if let (Ok(n), Ok(v)) = (n.parse(), v.parse()) {
                return Message::Setting(n, v);
            }
        }
        return unknown();
    }
    unknown()
}

fn parse_triple(s: &str) -> Option<[f64; 3]> {
    let mut it = s.split(',').map(|v| v.parse::<f64>());
    let a = it.next()?.ok()?;
    let b = it.next()?.ok()?;
    let c = it.next()?.ok()?;
    // More axes (grblHAL with A/B/C) are allowed; the first three are XYZ.
    Some([a, b, c])
}

/// Parses the body of `<...>`: the state first, then `Key:value` fields in any order.
fn parse_status(body: &str) -> Option<Status> {
    let mut fields = body.split('|');
    let mut s = Status { state: Some(MachineState::parse(fields.next()?)?), ..Status::default() };
    for f in fields {
        let (key, value) = f.split_once(':')?;
        match key {
            "MPos" => s.mpos = Some(parse_triple(value)?),
            "WPos" => s.wpos = Some(parse_triple(value)?),
            "WCO" => s.wco = Some(parse_triple(value)?),
            "Bf" | "Buf" => {
                let (a, b) = value.split_once(',')?;
                s.buffer = Some((a.parse().ok()?, b.parse().ok()?));
            }
            "Ln" => s.line_number = Some(value.parse().ok()?),
            "FS" => {
                let (a, b) = value.split_once(',')?;
                s.feed = Some(a.parse().ok()?);
                s.speed = Some(b.parse().ok()?);
            }
            "F" => s.feed = Some(value.parse().ok()?),
            "Pn" => s.pins = Some(value.to_string()),
            "Ov" => {
                let v: Vec<u32> = value.split(',').map(|x| x.parse().ok()).collect::<Option<_>>()?;
                if v.len() != 3 {
                    return None;
                }
                s.overrides = Some([v[0], v[1], v[2]]);
            }
            "A" => s.accessories = Some(value.to_string()),
            // Unknown fields (other firmwares) are skipped, not fatal.
            _ => {}
        }
    }
    if s.mpos.is_none() && s.wpos.is_none() {
        return None;
    }
    Some(s)
}

/// Splits a byte stream into lines at `\r` or `\n`, dropping empty lines. Bytes that are not
/// UTF-8 become U+FFFD, so a damaged line is still a line.
#[derive(Debug, Default, Clone)]
pub struct LineSplitter {
    partial: Vec<u8>,
}

/// Longest line kept; anything longer is cut into pieces (a controller never prints one).
const MAX_REPLY_LINE: usize = 1024;

impl LineSplitter {
    /// An empty splitter.
    pub fn new() -> Self {
        Self::default()
    }

    /// Feeds bytes; returns every line completed by them.
    pub fn push(&mut self, bytes: &[u8]) -> Vec<String> {
        let mut lines = Vec::new();
        for &b in bytes {
            if b == b'\n' || b == b'\r' {
                self.flush_into(&mut lines);
            } else {
                self.partial.push(b);
                if self.partial.len() >= MAX_REPLY_LINE {
                    self.flush_into(&mut lines);
                }
            }
        }
        lines
    }

    /// True while part of a line is waiting for its end.
    pub fn has_partial(&self) -> bool {
        !self.partial.is_empty()
    }

    /// Forgets a partial line (after a reset).
    pub fn clear(&mut self) {
        self.partial.clear();
    }

    fn flush_into(&mut self, lines: &mut Vec<String>) {
        let text = String::from_utf8_lossy(&self.partial);
        let t = text.trim_matches(|c: char| c.is_ascii_control() || c == ' ');
        if !t.is_empty() {
            lines.push(t.to_string());
        }
        self.partial.clear();
    }
}

/// True for a damaged line that can only have been `ok`: two characters, at most one of them
/// wrong. No other GRBL message is two characters long, so this cannot swallow an `error:N`.
pub fn is_damaged_ok(line: &str) -> bool {
    let b: Vec<char> = line.chars().collect();
    b.len() == 2 && (b[0] == 'o') as u8 + (b[1] == 'k') as u8 == 1
}

/// Whether `ALARM:code` is critical: GRBL then blocks everything but a reset, status reports
/// included (hard limit, soft limit).
pub fn is_critical_alarm(code: u8) -> bool {
    matches!(code, 1 | 2)
}

/// What `error:code` means, for the user (`doc/csv/error_codes_en_US.csv`, 1.1h).
pub fn error_meaning(code: u8) -> &'static str {
    match code {
        1 => "expected command letter: a G-code word is a letter and a value",
        2 => "bad number format or missing value",
        3 => "invalid statement: the '$' command is not recognised",
        4 => "negative value where a positive one is expected",
        5 => "setting disabled: homing is not enabled ($22=0)",
        6 => "step pulse time must be at least 3 µs",
        7 => "EEPROM read failed: settings restored to defaults",
        8 => "'$' command needs the machine idle (not allowed during a job)",
        9 => "G-code locked out during alarm or jog state (unlock with $X or home with $H)",
        10 => "soft limits need homing enabled",
        11 => "line overflow: more than 79 characters",
        12 => "step rate above 30 kHz",
        13 => "safety door opened",
        14 => "build info or startup line too long for EEPROM",
        15 => "jog target exceeds machine travel (jog ignored)",
        16 => "invalid jog command ('=' missing or a prohibited G-code)",
        17 => "laser mode needs PWM output (VARIABLE_SPINDLE)",
        20 => "unsupported or invalid G-code command",
        21 => "modal group violation: two commands of the same group in one block",
        22 => "feed rate not set",
        23 => "the command needs an integer value",
        24 => "two commands in one block both need the axis words",
        25 => "a word is repeated in the block",
        26 => "no axis words where the command needs them",
        27 => "invalid line number (N must be 1 to 9,999,999)",
        28 => "a required P or L value word is missing",
        29 => "G59.1, G59.2 and G59.3 are not supported",
        30 => "G53 is only allowed with G0 and G1",
        31 => "axis words present but no command or modal state uses them",
        32 => "G2/G3 arc needs at least one in-plane axis word",
        33 => "invalid motion target (impossible arc, or probe target at the current position)",
        34 => "arc radius error",
        35 => "G2/G3 offset form needs at least one in-plane IJK word",
        36 => "unused value words in the block",
        37 => "G43.1 dynamic tool length offset on an axis that is not configured",
        38 => "tool number above the maximum",
        _ => "unknown error code",
    }
}

/// What `ALARM:code` means, for the user (`doc/csv/alarm_codes_en_US.csv`, 1.1h).
pub fn alarm_meaning(code: u8) -> &'static str {
    match code {
        1 => "hard limit triggered: position is likely lost; reset, then re-home ($H)",
        2 => "soft limit: a G-code target exceeds the machine travel; position retained; reset, then unlock ($X)",
        3 => "reset while in motion: position is likely lost; re-home ($H) or unlock ($X)",
        4 => "probe fail: the probe is not in the expected initial state",
        5 => "probe fail: no contact within the programmed travel",
        6 => "homing fail: reset during the homing cycle",
        7 => "homing fail: safety door opened during homing",
        8 => "homing fail: pull-off did not clear the limit switch",
        9 => "homing fail: limit switch not found within the search distance",
        10 => "homing fail: the second switch of a dual axis was not found",
        _ => "unknown alarm code",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_responses_and_pushes() {
        assert_eq!(parse_line("ok"), Message::Ok);
        assert_eq!(parse_line("error:24"), Message::Error(24));
        assert_eq!(parse_line("ALARM:1"), Message::Alarm(1));
        assert_eq!(parse_line("[MSG:'$H'|'$X' to unlock]"), Message::Feedback("'$H'|'$X' to unlock".into()));
        assert_eq!(
            parse_line("[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]"),
            Message::ParserState("G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0".into())
        );
        assert_eq!(parse_line("[OPT:V,15,128]"), Message::Options { codes: "V".into(), blocks: 15, rx_bytes: 128 });
        assert_eq!(
            parse_line("[VER:1.1h.20190830:K40]"),
            Message::Version { version: "1.1h.20190830".into(), info: "K40".into() }
        );
        assert_eq!(parse_line("$32=1"), Message::Setting(32, 1.0));
        assert_eq!(parse_line("$130=300.000"), Message::Setting(130, 300.0));
        assert_eq!(parse_line("$N0=G54"), Message::StartupLineSetting(0, "G54".into()));
        assert_eq!(parse_line(">G54G20:ok"), Message::StartupLineRun("G54G20".into(), None));
        assert_eq!(parse_line(">G5:error:20"), Message::StartupLineRun("G5".into(), Some(20)));
        assert_eq!(parse_line("Grbl 1.1h ['$' for help]"), Message::Welcome("1.1h".into()));
        assert_eq!(parse_line("[G54:0.000,0.000,0.000]"), Message::Bracket("G54".into(), "0.000,0.000,0.000".into()));
        assert!(matches!(parse_line("[HLP:$$ $# $G]"), Message::Help(_)));
        assert_eq!(parse_line("nk"), Message::Unknown("nk".into()));
        assert_eq!(parse_line("error:x"), Message::Unknown("error:x".into()));
    }

    #[test]
    fn status_fields_in_any_order() {
        let a = parse_line("<Run|MPos:1.000,2.500,0.000|Bf:15,128|FS:1800,150|Ov:100,100,100|A:C>");
        let b = parse_line("<Run|A:C|Ov:100,100,100|FS:1800,150|Bf:15,128|MPos:1.000,2.500,0.000>");
        assert_eq!(a, b);
        let Message::Status(s) = a else { panic!("{a:?}") };
        assert_eq!(s.state, Some(MachineState::Run));
        assert_eq!(s.mpos, Some([1.0, 2.5, 0.0]));
        assert_eq!(s.buffer, Some((15, 128)));
        assert_eq!(s.feed, Some(1800.0));
        assert_eq!(s.speed, Some(150.0));
        assert_eq!(s.overrides, Some([100, 100, 100]));
        assert_eq!(s.accessories.as_deref(), Some("C"));
        let Message::Status(h) = parse_line("<Hold:0|WPos:1,2,3|WCO:1,1,1|Pn:D|F:0|Ln:42>") else { panic!() };
        assert_eq!(h.state, Some(MachineState::Hold(0)));
        assert_eq!(h.machine_position(None), Some([2.0, 3.0, 4.0]));
        assert_eq!(h.pins.as_deref(), Some("D"));
        assert_eq!(h.line_number, Some(42));
        assert_eq!(h.feed, Some(0.0));
        assert!(matches!(
            parse_line("<Door:2|MPos:0,0,0>"),
            Message::Status(Status { state: Some(MachineState::Door(2)), .. })
        ));
        // A bare `Hold` (pre-1.1) is treated as still decelerating, never as resumable.
        assert_eq!(MachineState::parse("Hold"), Some(MachineState::Hold(1)));
        assert!(matches!(parse_line("<Idle>"), Message::Unknown(_)), "no position");
        assert!(matches!(parse_line("<Hdle|MPos:0,0,0>"), Message::Unknown(_)));
        assert!(matches!(parse_line("<Idle|MPos:0,0>"), Message::Unknown(_)));
    }

    #[test]
    fn splitter_handles_split_and_damaged_terminators() {
        let mut s = LineSplitter::new();
        let mut got = Vec::new();
        for b in b"\r\nGrbl 1.1h ['$' for help]\r\nok\r\x0bok\x0c\nerror:2".iter() {
            got.extend(s.push(&[*b]));
        }
        assert_eq!(got, vec!["Grbl 1.1h ['$' for help]", "ok", "ok"]);
        assert!(s.has_partial());
        assert_eq!(s.push(b"0\r\n"), vec!["error:20"]);
        assert_eq!(s.push(b"o\xffk\r\n"), vec!["o\u{fffd}k"]);
    }

    #[test]
    fn damaged_ok_is_recognised_only_at_one_wrong_character() {
        assert!(is_damaged_ok("nk"));
        assert!(is_damaged_ok("oj"));
        assert!(!is_damaged_ok("ok"), "an intact ok is not damaged");
        assert!(!is_damaged_ok("nj"));
        assert!(!is_damaged_ok("ok0"));
    }

    #[test]
    fn every_code_has_a_meaning() {
        for c in (1..=17).chain(20..=38) {
            assert_ne!(error_meaning(c), "unknown error code", "error:{c}");
        }
        for c in 1..=10 {
            assert_ne!(alarm_meaning(c), "unknown alarm code", "ALARM:{c}");
        }
        assert!(is_critical_alarm(1) && is_critical_alarm(2) && !is_critical_alarm(3));
    }
}
