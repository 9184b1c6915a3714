//! The job grammar for streaming: what a G-code job may contain before a single byte of it goes
//! to a machine. Pure: bytes in, parsed blocks or refusals out.
//!
//! Accepted by default (GRBL 1.1 words, upper or lower case, spaces anywhere):
//! - **motion**: `G0 G1 G2 G3 G80`, `G53` (machine coordinates for one block), axis words `X Y Z`,
//!   arc words `I J K R`, feed `F`;
//! - **laser**: `M3 M4 M5`, power `S`; air assist `M7 M8 M9`; program end `M2 M30`;
//! - **units and modes**: `G20 G21 G90 G91 G91.1 G17 G18 G19 G93 G94 G40 G49 G61`, work
//!   coordinate systems `G54`–`G59`, the temporary offset `G92`/`G92.1` (the work-area check
//!   follows them all: [`super::bounds`]);
//! - **dwell**: `G4 P…`; line numbers `N…`; comments `( … )` and `; …`; `%` delimiter lines.
//!
//! Refused always, anywhere in a line (comments included: a sender that passes comments through
//! hands them to the firmware's serial interrupt, which acts on these bytes the moment they
//! arrive): the realtime bytes `!` (feed hold), `~` (cycle start), `?` (status), `0x18` (soft
//! reset), every byte `0x80`–`0xFF` (GRBL's extended realtime commands, and not ASCII G-code
//! anyway) and control bytes other than tab and CR. Also always refused: `$C` (check mode is the
//! sender's `--check`), `M0`/`M1` (a pause that waits for a cycle start nobody sends), `G28`/`G30`
//! (moves through positions stored in the controller that no check can see), `G38.x` probing.
//!
//! `$` system commands (settings, homing, jogging, reports) are refused unless
//! [`Policy::allow_system_commands`] (`send --allow-system-commands`, for a technician's own
//! scripts); with it, `G10 L2/L20`, `G28.1`, `G30.1` (EEPROM offsets) pass too. Even then
//! `$RST=` needs [`Policy::allow_settings_reset`] and a `$N0=`/`$N1=` start-up block
//! [`Policy::allow_startup_blocks`], and `$32=0` in a job that turns the laser on is refused
//! (it would burn along every rapid move).

use crate::error::Error;

/// What a job may contain beyond the default grammar.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Policy {
    /// `$` system commands (settings, `$H`, `$X`, `$J=`, reports) and the EEPROM offset words
    /// `G10 L2/L20`, `G28.1`, `G30.1`.
    pub allow_system_commands: bool,
    /// `$RST=…` (wipes settings, offsets or everything); needs `allow_system_commands` too.
    pub allow_settings_reset: bool,
    /// `$N0=…`/`$N1=…` start-up blocks (run after every reset); needs `allow_system_commands` too.
    pub allow_startup_blocks: bool,
}

/// One line of the job that may not be streamed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Refusal {
    /// 1-based line number in the file.
    pub line: usize,
    /// 1-based column of the offending byte (of the line start for a refused command).
    pub column: usize,
    /// 0-based byte offset of the offending byte in the file.
    pub offset: usize,
    /// Why, naming the byte or command and the danger.
    pub reason: String,
}

impl Refusal {
    /// `line 3, byte 41 (column 9): …`.
    pub fn display(&self) -> String {
        format!("line {}, byte {} (column {}): {}", self.line, self.offset, self.column, self.reason)
    }
}

/// A word of a block: letter (upper case) and value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Word {
    /// `G`, `X`, `S`, …
    pub letter: u8,
    /// The number as written (in the job's units).
    pub value: f64,
}

impl Word {
    /// G/M code in tenths (`G91.1` → 911, `G1` → 10), for exact comparison.
    pub fn code(&self) -> i64 {
        (self.value * 10.0).round() as i64
    }
}

/// What one accepted line is.
#[derive(Debug, Clone, PartialEq)]
pub enum BlockKind {
    /// A G-code block (its words in order; empty for a comment-only line).
    Words(Vec<Word>),
    /// A `$` system command, compacted (`$H`, `$110=5000`), accepted by the policy.
    System(String),
}

/// An accepted line: its 1-based number and content.
#[derive(Debug, Clone, PartialEq)]
pub struct Block {
    /// 1-based line number in the file.
    pub line: usize,
    /// What it holds.
    pub kind: BlockKind,
}

/// A job that passed the grammar.
#[derive(Debug, Clone, PartialEq)]
pub struct Program {
    /// Every non-empty line (comment-only and `%` lines are left out).
    pub blocks: Vec<Block>,
}

/// At most this many refusals are listed in an error message (the count of the rest follows).
pub const MAX_LISTED: usize = 20;

/// The name and danger of a realtime byte, or `None` for an ordinary byte.
fn realtime_byte(b: u8) -> Option<String> {
    let what = match b {
        b'!' => "'!' is GRBL's feed hold: the job would stop in Hold and wait for a cycle start that never comes",
        b'~' => "'~' is GRBL's cycle start: it would resume a hold or a safety-door stop behind the operator's back",
        b'?' => {
            "'?' is GRBL's status request: the firmware answers it mid-line with a report the sender did not ask for"
        }
        0x18 => "0x18 (Ctrl-X) is GRBL's soft reset: the job would be aborted at once and the position may be lost",
        0x84 => "0x84 is GRBL's safety-door command: the job would be parked mid-burn",
        0x85 => "0x85 is GRBL's jog cancel",
        0x90..=0x94 => "0x90-0x94 are GRBL's feed-rate overrides: every later burn would run at another speed",
        0x95..=0x97 => "0x95-0x97 are GRBL's rapid overrides",
        0x99..=0x9D => {
            "0x99-0x9D are GRBL's spindle (laser power) overrides: every later burn would run at another power"
        }
        0x9E => "0x9E is GRBL's spindle-stop toggle",
        0xA0 | 0xA1 => "0xA0/0xA1 are GRBL's coolant (air assist) toggles",
        0x80..=0xFF => {
            "bytes 0x80-0xFF are GRBL's extended realtime range (the firmware acts on or drops them wherever they \
             appear) and are not ASCII G-code"
        }
        _ => return None,
    };
    Some(format!("byte 0x{b:02X}: {what}"))
}

/// Why a control byte (other than tab, CR, LF) is refused.
fn control_byte(b: u8) -> Option<String> {
    ((b < 0x20 && b != b'\t' && b != b'\r') || b == 0x7F)
        .then(|| format!("byte 0x{b:02X}: a control character, not G-code (GRBL would take it as part of the line)"))
}

/// Reads `bytes` as a streamed job under `policy`: every accepted line as a [`Block`], or every
/// refused line (at most one refusal per line, the first offending byte or command).
pub fn parse_job(bytes: &[u8], policy: &Policy) -> Result<Program, Vec<Refusal>> {
    let mut blocks = Vec::new();
    let mut refusals = Vec::new();
    let mut offset = 0usize;
    // (line, on): every M3/M4 (on) and M5/M2/M30 (off), for the `$32=0` rule.
    let mut laser_events: Vec<(usize, bool)> = Vec::new();
    let mut laser_mode_off: Option<(usize, usize)> = None;
    for (i, raw) in bytes.split(|&b| b == b'\n').enumerate() {
        let line = i + 1;
        let start = offset;
        offset += raw.len() + 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let refuse = |col: usize, reason: String| Refusal { line, column: col + 1, offset: start + col, reason };
        if let Some((col, reason)) =
            raw.iter().enumerate().find_map(|(c, &b)| realtime_byte(b).or_else(|| control_byte(b)).map(|r| (c, r)))
        {
            refusals.push(refuse(col, reason));
            continue;
        }
        // Only ASCII from here on.
        let text = std::str::from_utf8(raw).expect("checked ASCII");
        let compact = match compact(text) {
            Ok(c) => c,
            Err(reason) => {
                refusals.push(refuse(0, reason));
                continue;
            }
        };
        if compact.is_empty() || compact == "%" {
            continue;
        }
        if compact.starts_with('$') {
            match system_command(&compact, policy) {
                Ok(()) => {
                    if setting_write(&compact).is_some_and(|(n, v)| n == 32 && v == 0.0) {
                        laser_mode_off.get_or_insert((line, start));
                    }
                    blocks.push(Block { line, kind: BlockKind::System(compact) });
                }
                Err(reason) => refusals.push(refuse(0, reason)),
            }
            continue;
        }
        match words(&compact).and_then(|w| check_words(&w, policy).map(|()| w)) {
            Ok(w) => {
                for w in w.iter().filter(|w| w.letter == b'M') {
                    match w.code() {
                        30 | 40 => laser_events.push((line, true)),
                        50 | 20 | 300 => laser_events.push((line, false)),
                        _ => {}
                    }
                }
                blocks.push(Block { line, kind: BlockKind::Words(w) });
            }
            Err(reason) => refusals.push(refuse(0, format!("{compact:?}: {reason}"))),
        }
    }
    // `$32=0` passed the policy (system commands allowed): still refused when the laser fires later.
    if let Some((line, offset)) = laser_mode_off {
        let armed_before = laser_events.iter().rev().find(|(l, _)| *l < line).filter(|(_, on)| *on);
        let fired_after = laser_events.iter().find(|(l, on)| *l > line && *on);
        if let Some((fire, _)) = armed_before.or(fired_after) {
            refusals.push(Refusal {
                line,
                column: 1,
                offset,
                reason: format!(
                    "$32=0 turns laser mode off while line {fire} has the laser on (M3/M4): without laser mode the \
                     machine would burn along every rapid move"
                ),
            });
            refusals.sort_by_key(|r| r.line);
        }
    }
    if refusals.is_empty() {
        Ok(Program { blocks })
    } else {
        Err(refusals)
    }
}

/// One input error (exit 2) for the refusals of the job `label`: every refusal on its own line
/// (at most [`MAX_LISTED`], then how many more), and how to allow system commands when that helps.
pub fn refusal_error(label: &str, refusals: &[Refusal]) -> Error {
    let mut msg = format!(
        "{label}: refused before sending anything: {} line{} a laser job may not contain",
        refusals.len(),
        if refusals.len() == 1 { "" } else { "s" }
    );
    for r in refusals.iter().take(MAX_LISTED) {
        msg.push_str(&format!("\n  {label}: {}", r.display()));
    }
    if refusals.len() > MAX_LISTED {
        msg.push_str(&format!("\n  … and {} more", refusals.len() - MAX_LISTED));
    }
    Error::input(msg)
}

/// The line as GRBL's line filter sees it: comments and whitespace removed, upper case.
fn compact(text: &str) -> Result<String, String> {
    let mut out = String::with_capacity(text.len());
    let mut in_paren = false;
    for c in text.chars() {
        if in_paren {
            in_paren = c != ')';
            continue;
        }
        match c {
            '(' => in_paren = true,
            ';' => break,
            c if c.is_ascii_whitespace() => {}
            c => out.push(c.to_ascii_uppercase()),
        }
    }
    if in_paren {
        return Err("unclosed '(' comment".into());
    }
    Ok(out)
}

/// The words of a compacted G-code block; errors name the first thing that is not a word.
fn words(compact: &str) -> Result<Vec<Word>, String> {
    let b = compact.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        let letter = b[i];
        if !letter.is_ascii_uppercase() {
            return Err(format!("{:?} where a G-code word (letter and number) should start", letter as char));
        }
        let s = i + 1;
        let mut e = s;
        if e < b.len() && (b[e] == b'+' || b[e] == b'-') {
            e += 1;
        }
        while e < b.len() && (b[e].is_ascii_digit() || b[e] == b'.') {
            e += 1;
        }
        let num = &compact[s..e];
        let digits = num.trim_start_matches(['+', '-']);
        if digits.is_empty() || digits == "." || digits.matches('.').count() > 1 {
            return Err(format!("{} has no number", letter as char));
        }
        let value: f64 = num.parse().map_err(|_| format!("{}{num}: not a number", letter as char))?;
        out.push(Word { letter, value });
        i = e;
    }
    Ok(out)
}

/// Checks every word of a block against the grammar and `policy`.
fn check_words(words: &[Word], policy: &Policy) -> Result<(), String> {
    let system = |what: &str| {
        if policy.allow_system_commands {
            Ok(())
        } else {
            Err(format!("{what}; refused unless --allow-system-commands"))
        }
    };
    for w in words {
        match w.letter {
            b'G' => match w.code() {
                0 | 10 | 20 | 30 | 40 | 170 | 180 | 190 | 200 | 210 | 400 | 490 | 530 | 540 | 550 | 560 | 570
                | 580 | 590 | 610 | 800 | 900 | 910 | 911 | 920 | 921 | 930 | 940 => {}
                100 => system("G10 stores a work offset in the controller's EEPROM: it stays after this job and shifts every later one")?,
                281 | 301 => system("G28.1/G30.1 store a position in the controller's EEPROM")?,
                280 | 300 => {
                    return Err("G28/G30 move through a position stored in the controller, which the work-area check \
                                cannot see"
                        .into())
                }
                382..=385 => return Err("G38 probing is not part of a laser job".into()),
                _ => return Err(format!("G{} is not a word of a streamed laser job", fmt_code(w.code()))),
            },
            b'M' => match w.code() {
                20 | 30 | 40 | 50 | 70 | 80 | 90 | 300 => {}
                0 | 10 => {
                    return Err("M0/M1 pause the program until a cycle start that the sender never sends: the job \
                                would wait forever with the laser armed"
                        .into())
                }
                _ => return Err(format!("M{} is not a word of a streamed laser job", fmt_code(w.code()))),
            },
            b'X' | b'Y' | b'Z' | b'I' | b'J' | b'K' | b'R' | b'F' | b'S' | b'P' | b'L' | b'N' => {}
            other => {
                return Err(format!(
                    "word {}{} is not part of a streamed laser job (motion, laser, units/modes, dwell, comments)",
                    other as char, w.value
                ))
            }
        }
    }
    Ok(())
}

/// `911` → `91.1`, `10` → `1`.
fn fmt_code(tenths: i64) -> String {
    if tenths % 10 == 0 {
        format!("{}", tenths / 10)
    } else {
        format!("{}.{}", tenths / 10, (tenths % 10).abs())
    }
}

/// `$N=value` as (N, value), for numbered setting writes.
fn setting_write(compact: &str) -> Option<(u32, f64)> {
    let (n, v) = compact.strip_prefix('$')?.split_once('=')?;
    Some((n.parse().ok()?, v.parse().ok()?))
}

/// What a numbered setting changes, in a customer's words.
fn setting_danger(n: u32, value: &str) -> String {
    match n {
        32 if value.parse::<f64>().is_ok_and(|v| v == 0.0) => {
            "turns laser mode off: under an M3/M4 job the machine would burn along every rapid move".into()
        }
        32 => "changes laser mode, which the pre-flight check verified".into(),
        30 | 31 => "rescales every S word: every burn would run at another power".into(),
        20 | 21 => "turns soft or hard limits on or off: the machine's own guard against leaving its travel".into(),
        22..=27 => "changes homing, which sets where the machine thinks it is".into(),
        100..=102 => "changes steps per mm: every move would land at another size and place".into(),
        110..=112 | 120..=122 => {
            "changes a rate or acceleration limit the job and its time estimate were planned for".into()
        }
        130..=132 => "changes the travel the pre-flight work-area check was made against".into(),
        10 => "changes the status report the sender reads positions from".into(),
        _ => "writes a controller setting into its EEPROM: it changes this and every later job".into(),
    }
}

/// Checks a compacted `$` line against `policy`.
fn system_command(compact: &str, policy: &Policy) -> Result<(), String> {
    let rest = &compact[1..];
    if rest == "C" {
        return Err("$C toggles check mode, which is the sender's (send --check): a $C in the job would leave the \
                    controller checking instead of burning and the sender waiting"
            .into());
    }
    if rest.starts_with("RST=") {
        if policy.allow_system_commands && policy.allow_settings_reset {
            return Ok(());
        }
        return Err(format!(
            "{compact} wipes the controller's settings or offsets back to the firmware's defaults (steps per mm, \
             travel, laser mode); refused unless --allow-system-commands --allow-settings-reset"
        ));
    }
    if rest.starts_with('N') && rest.contains('=') {
        if policy.allow_system_commands && policy.allow_startup_blocks {
            return Ok(());
        }
        return Err(format!(
            "{compact} stores a start-up block that the controller runs after every reset and power-up (a $N0=M3S1000 \
             would come up with the laser armed); refused unless --allow-system-commands --allow-startup-blocks"
        ));
    }
    if policy.allow_system_commands {
        return Ok(());
    }
    let danger = if let Some((n, v)) = rest.split_once('=').filter(|(n, _)| n.parse::<u32>().is_ok()) {
        format!("${n}={v} {}", setting_danger(n.parse().expect("checked"), v))
    } else if rest == "H" {
        "$H homes the machine: a motion to its limit switches in the middle of a job".into()
    } else if rest == "X" {
        "$X unlocks an alarm without homing: the machine may not be where it thinks".into()
    } else if rest.starts_with("J=") {
        format!("{compact} jogs: a motion outside the job's moves")
    } else if rest == "SLP" {
        "$SLP puts the controller to sleep mid-job (steppers off, position lost)".into()
    } else {
        format!("{compact} is a controller command, not part of a laser job")
    };
    Err(format!("{danger}; refused unless --allow-system-commands"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refused(text: &[u8], policy: Policy) -> Vec<Refusal> {
        parse_job(text, &policy).expect_err("refused")
    }

    #[test]
    fn writer_style_jobs_pass_with_their_words() {
        let job = b"; edgelit laser job (GRBL 1.1 laser mode $32=1)\nG21 G90\nM4 S0\nM8\nG0 X1.000 Y2.000\n\
                    G1 X3 Y4 S150 F1800\ng2 x5 y4 i1 j0\nG91\nG0 Z-0.500\nG90\nG4 P0.5\nN10 G92 X0 Y0\n%\nM5 S0\nM9\n";
        let p = parse_job(job, &Policy::default()).unwrap();
        assert_eq!(p.blocks.len(), 13);
        assert_eq!(p.blocks[0].line, 2);
        let BlockKind::Words(w) = &p.blocks[5].kind else { panic!() };
        assert_eq!(w.iter().map(|w| w.letter as char).collect::<String>(), "GXYIJ");
        assert_eq!(w[0].code(), 20);
    }

    #[test]
    fn realtime_bytes_are_refused_anywhere_naming_line_column_and_offset() {
        for (byte, name) in [(b'!', "feed hold"), (b'~', "cycle start"), (b'?', "status"), (0x18, "soft reset")] {
            let mut job = b"G21\nG1 X1".to_vec();
            job.push(byte);
            job.extend_from_slice(b"0 F100\n");
            let r = refused(&job, Policy::default());
            assert_eq!(r.len(), 1);
            assert_eq!((r[0].line, r[0].column, r[0].offset), (2, 6, 9), "{r:?}");
            assert!(r[0].reason.contains(name), "{}", r[0].reason);
        }
        // Inside a comment too, and whatever the policy.
        let all = Policy { allow_system_commands: true, allow_settings_reset: true, allow_startup_blocks: true };
        let r = refused(b"G1 X1 (done!)\n", all);
        assert_eq!((r[0].line, r[0].column), (1, 12));
    }

    #[test]
    fn extended_and_non_ascii_bytes_are_refused_by_offset() {
        let r = refused(b"G0 X1\nG1 X2 \x9a\n(caf\xc3\xa9)\n", Policy::default());
        assert_eq!(r.len(), 2);
        assert_eq!((r[0].line, r[0].offset), (2, 12));
        assert!(r[0].reason.contains("0x9A") && r[0].reason.contains("power"), "{}", r[0].reason);
        assert_eq!((r[1].line, r[1].offset, r[1].column), (3, 18, 5));
        assert!(r[1].reason.contains("0xC3"));
    }

    #[test]
    fn system_commands_are_refused_by_default_with_the_danger() {
        let r = refused(b"G21\n$32=0\nM4 S1000\nG0 X10\n$130=5000\n$H\n", Policy::default());
        assert_eq!(r.iter().map(|r| r.line).collect::<Vec<_>>(), vec![2, 5, 6]);
        assert!(r[0].reason.contains("would burn along every rapid move"), "{}", r[0].reason);
        assert!(r[1].reason.contains("travel"));
        assert!(r.iter().all(|r| r.reason.contains("--allow-system-commands")));
    }

    #[test]
    fn allowed_system_commands_still_need_their_own_flags_for_reset_and_startup_blocks() {
        let sys = Policy { allow_system_commands: true, ..Policy::default() };
        let p = parse_job(b"$H\n$110=5000\n$J=G91X1F100\nG10 L20 P1 X0\n", &sys).unwrap();
        assert_eq!(p.blocks[0].kind, BlockKind::System("$H".into()));
        let r = refused(b"$RST=*\n$N0=M3S1000\n$C\n", sys);
        assert_eq!(r.len(), 3);
        assert!(r[0].reason.contains("--allow-settings-reset"));
        assert!(r[1].reason.contains("laser armed") && r[1].reason.contains("--allow-startup-blocks"));
        assert!(r[2].reason.contains("check mode"));
        let all = Policy { allow_system_commands: true, allow_settings_reset: true, allow_startup_blocks: true };
        assert!(parse_job(b"$RST=*\n$N0=G21\n", &all).is_ok());
        // Their own flags without the general one do nothing.
        let own = Policy { allow_settings_reset: true, allow_startup_blocks: true, ..Policy::default() };
        assert_eq!(refused(b"$RST=*\n$N0=G21\n", own).len(), 2);
    }

    #[test]
    fn laser_mode_off_before_the_laser_fires_is_refused_even_when_allowed() {
        let sys = Policy { allow_system_commands: true, ..Policy::default() };
        let r = refused(b"$32=0\nG0 X1\nM4 S500\nG1 X2 F100\n", sys);
        assert_eq!(r.len(), 1);
        assert!(r[0].reason.contains("line 3") && r[0].reason.contains("every rapid move"), "{}", r[0].reason);
        assert!(parse_job(b"M4 S500\nG1 X2 F100\nM5\n$32=0\n", &sys).is_ok());
    }

    #[test]
    fn words_outside_the_grammar_are_refused() {
        for (line, what) in [
            ("M0", "cycle start"),
            ("G28", "stored"),
            ("G38.2 Z-5", "probing"),
            ("T1 M6", "T1"),
            ("G1 X1E3", "E3"),
            ("G1 X", "no number"),
            ("G1 X1 (open", "unclosed"),
            ("M56", "M56"),
            ("G10 L2 P1 X5", "EEPROM"),
        ] {
            let r = refused(format!("{line}\n").as_bytes(), Policy::default());
            assert!(r[0].reason.contains(what), "{line}: {}", r[0].reason);
        }
    }

    proptest::proptest! {
        /// Any bytes: no panic, and whatever is accepted holds no realtime, control or non-ASCII
        /// byte and no `$` line unless allowed; every refusal points into the input.
        #[test]
        fn any_bytes_are_parsed_or_refused_without_panic(
            bytes in proptest::collection::vec(
                proptest::prop_oneof![
                    proptest::sample::select(b"G0123456789XYZIJKRFSMP.- \n$=!?~();%".to_vec()),
                    proptest::num::u8::ANY
                ],
                0..200,
            ),
            allow in proptest::bool::ANY,
        ) {
            let policy = Policy { allow_system_commands: allow, ..Policy::default() };
            match parse_job(&bytes, &policy) {
                Ok(p) => {
                    let bad = |b: &u8| matches!(b, b'!' | b'?' | b'~' | 0x18 | 0x80..=0xFF)
                        || (*b < 0x20 && !matches!(b, b'\t' | b'\r' | b'\n'));
                    proptest::prop_assert!(!bytes.iter().any(bad));
                    let system = p.blocks.iter().any(|b| matches!(b.kind, BlockKind::System(_)));
                    proptest::prop_assert!(allow || !system);
                }
                Err(refusals) => {
                    proptest::prop_assert!(!refusals.is_empty());
                    for r in refusals {
                        proptest::prop_assert!(r.offset <= bytes.len());
                    }
                }
            }
        }
    }

    #[test]
    fn the_error_lists_refusals_and_caps_the_list() {
        let job: String = (0..30).map(|_| "$H\n").collect();
        let r = refused(job.as_bytes(), Policy::default());
        let e = refusal_error("job.gcode", &r);
        assert_eq!(e.exit_code(), 2);
        assert!(e.message.contains("30 lines") && e.message.contains("and 10 more"), "{}", e.message);
        assert!(e.message.contains("job.gcode: line 1, byte 0 (column 1): $H homes"));
    }
}
