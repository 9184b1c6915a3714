//! The state machine driven byte by byte, with the exact bytes it answers.

use mock_device::{Fault, Grbl, GrblConfig, Settings, State};

const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";

fn grbl() -> Grbl {
    Grbl::new(GrblConfig::default())
}

fn homing_grbl() -> Grbl {
    let mut settings = Settings::k40();
    settings.set_raw(22, 1.0).unwrap();
    Grbl::new(GrblConfig { settings, ..GrblConfig::default() })
}

fn out(g: &mut Grbl) -> String {
    String::from_utf8(g.take_output()).unwrap()
}

fn send(g: &mut Grbl, s: &str) -> String {
    g.on_bytes(s.as_bytes());
    out(g)
}

/// Runs the simulated clock until nothing is scheduled.
fn finish(g: &mut Grbl) {
    while let Some(t) = g.next_event() {
        g.advance_to(t);
    }
}

#[test]
fn boots_with_the_banner() {
    let mut g = grbl();
    assert_eq!(out(&mut g), BANNER);
    assert_eq!(g.state(), State::Idle);
}

#[test]
fn homing_boot_is_locked_and_gcode_gets_error_9() {
    let mut g = homing_grbl();
    assert_eq!(out(&mut g), format!("{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"));
    assert_eq!(send(&mut g, "G0X1\n"), "error:9\r\n");
    assert_eq!(send(&mut g, "$H\n"), "ok\r\n");
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:-1.000,-1.000,-1.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
}

#[test]
fn powered_at_a_position_reports_it_and_moves_from_it() {
    // A machine that kept its position (edgelit serve's `mock` between jobs).
    let mut g = Grbl::powered_at(GrblConfig::default(), [12.5, 7.25, 0.0]);
    assert_eq!(out(&mut g), BANNER);
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:12.500,7.250,0.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
    assert_eq!(send(&mut g, "G91G0X1\n"), "ok\r\n");
    finish(&mut g);
    let p = g.position();
    assert!((p[0] - 13.5).abs() < 0.01 && (p[1] - 7.25).abs() < 0.01, "a relative move from the kept position: {p:?}");
}

#[test]
fn crlf_gives_two_responses_and_empty_lines_get_ok() {
    let mut g = grbl();
    out(&mut g);
    assert_eq!(send(&mut g, "G21\r\n"), "ok\r\nok\r\n");
    assert_eq!(send(&mut g, "\n(comment only)\n"), "ok\r\nok\r\n");
    assert_eq!(g.summary().lines, 4);
}

#[test]
fn line_overflow_is_error_11_and_not_executed() {
    let mut g = grbl();
    out(&mut g);
    let long = format!("G0X{}\n", "1".repeat(77));
    assert_eq!(send(&mut g, &long), "error:11\r\n");
    let fits = format!("G4P0{}\n", " ".repeat(100));
    assert_eq!(send(&mut g, &fits), "ok\r\n", "spaces are not significant");
}

#[test]
fn dollar_commands() {
    let mut g = grbl();
    out(&mut g);
    assert_eq!(send(&mut g, "$I\n"), "[VER:1.1h.20190830:]\r\n[OPT:V,15,128]\r\nok\r\n");
    assert_eq!(send(&mut g, "$G\n"), "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F0 S0]\r\nok\r\n");
    assert_eq!(
        send(&mut g, "$\n"),
        "[HLP:$$ $# $G $I $N $x=val $Nx=line $J=line $SLP $C $X $H ~ ! ? ctrl-x]\r\nok\r\n"
    );
    assert_eq!(send(&mut g, "$H\n"), "error:5\r\n");
    assert_eq!(send(&mut g, "$Q\n"), "error:2\r\n");
    assert_eq!(send(&mut g, "$GG\n"), "error:3\r\n");
    assert_eq!(send(&mut g, "$120=1500\n"), "ok\r\n");
    assert!(send(&mut g, "$$\n").contains("$120=1500.000\r\n$121=3000.000\r\n"));
    assert_eq!(send(&mut g, "$20=1\n"), "error:10\r\n");
    let params = send(&mut g, "G10L2P2X5\n$#\n");
    assert!(params.starts_with("ok\r\n[G54:0.000,0.000,0.000]\r\n[G55:5.000,0.000,0.000]\r\n"));
    assert!(params.ends_with("[G92:0.000,0.000,0.000]\r\n[TLO:0.000]\r\n[PRB:0.000,0.000,0.000:0]\r\nok\r\n"));
}

#[test]
fn planner_full_withholds_ok_until_a_block_ends() {
    let mut g = grbl();
    out(&mut g);
    let mut oks = 0;
    for i in 1..=17 {
        oks += send(&mut g, &format!("G1X{}F6000\n", i * 10)).matches("ok").count();
    }
    // 15 blocks fit; the 16th line waits in the parser, the 17th in the RX buffer.
    assert_eq!(oks, 15);
    assert!(g.is_blocked());
    assert_eq!(send(&mut g, "?"), "<Run|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
    let first_end = g.next_event().unwrap();
    g.advance_to(first_end);
    assert_eq!(out(&mut g), "ok\r\n");
    finish(&mut g);
    assert_eq!(out(&mut g), "ok\r\n");
    assert_eq!(g.state(), State::Idle);
    assert_eq!(g.position(), [170.0, 0.0, 0.0]);
}

#[test]
fn rx_overflow_drops_bytes_while_the_parser_is_blocked() {
    let mut g = grbl();
    out(&mut g);
    // 30 lines of 12 bytes, sent at once; the planner is full after 15.
    let blast: String = (1..=30).map(|i| format!("G1X{:03}F6000\n", i)).collect();
    assert_eq!(blast.len(), 30 * 12);
    g.on_bytes(blast.as_bytes());
    // 15 blocks + 1 line blocked + 128 bytes buffered; the rest is dropped.
    let dropped = 30 * 12 - 16 * 12 - 128;
    assert_eq!(g.summary().bytes_dropped, dropped as u64);
    assert_eq!(out(&mut g).matches("ok").count(), 15);
    finish(&mut g);
    let rest = out(&mut g);
    // The blocked line and the 10 whole lines in the buffer; the 8 bytes "G1X027F6" that fitted
    // of line 27 wait for a terminator that was dropped.
    assert_eq!(rest.matches("ok").count(), 11, "{rest}");
    assert_eq!(g.summary().lines, 26);
}

#[test]
fn soft_limit_alarm_silences_everything_until_reset() {
    let mut g = homing_grbl();
    out(&mut g);
    assert_eq!(send(&mut g, "$H\n$20=1\n"), "ok\r\nok\r\n");
    assert_eq!(send(&mut g, "G0X10\n"), "ALARM:2\r\n[MSG:Reset to continue]\r\n");
    assert_eq!(send(&mut g, "?"), "");
    assert_eq!(send(&mut g, "$X\n"), "");
    assert_eq!(send(&mut g, "?"), "");
    assert_eq!(send(&mut g, "\x18"), format!("ok\r\n{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"));
    assert_eq!(g.state(), State::Alarm);
    // The bytes sent during the lock were flushed: no reply to the `$X` above.
    assert_eq!(send(&mut g, "?"), "<Alarm|MPos:-1.000,-1.000,-1.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
    assert_eq!(g.summary().alarms, 1);
}

#[test]
fn jog_past_travel_is_error_15_without_alarm() {
    let mut g = homing_grbl();
    out(&mut g);
    send(&mut g, "$H\n$20=1\n");
    assert_eq!(send(&mut g, "$J=G91X10F1000\n"), "error:15\r\n");
    assert_eq!(send(&mut g, "$J=G91X-10F1000\n"), "ok\r\n");
    assert_eq!(g.state(), State::Jog);
    assert_eq!(send(&mut g, "G0X-5\n"), "error:9\r\n");
    g.on_bytes(&[0x85]);
    finish(&mut g);
    assert_eq!(g.state(), State::Idle);
}

#[test]
fn check_mode_parses_without_moving_and_resets_on_exit() {
    let mut g = grbl();
    out(&mut g);
    assert_eq!(send(&mut g, "$C\n"), "[MSG:Enabled]\r\nok\r\n");
    assert_eq!(send(&mut g, "G1X10\n"), "error:22\r\n");
    assert_eq!(send(&mut g, "G1X10F100M4S500\nG4P5\n"), "ok\r\nok\r\n");
    assert_eq!(g.next_event(), None, "no motion, no dwell");
    assert_eq!(send(&mut g, "M2\n"), "[MSG:Pgm End]\r\nok\r\n");
    assert_eq!(send(&mut g, "?"), "<Check|MPos:0.000,0.000,0.000|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
    assert_eq!(send(&mut g, "$C\n"), format!("[MSG:Disabled]\r\nok\r\n{BANNER}"));
    assert_eq!(g.state(), State::Idle);
    assert!(g.take_burns().is_empty());
    assert_eq!(g.summary().motion_seconds, 0.0);
}

#[test]
fn feed_hold_decelerates_then_resumes() {
    let mut g = grbl();
    out(&mut g);
    send(&mut g, "G1X100F6000\n");
    g.advance_to(0.5);
    send(&mut g, "!");
    assert!(send(&mut g, "?").starts_with("<Hold:1|MPos:48.333,0.000,0.000|FS:6000,0"));
    finish(&mut g);
    assert!(send(&mut g, "?").starts_with("<Hold:0|MPos:50.000,0.000,0.000|FS:0,0"));
    send(&mut g, "~");
    assert_eq!(g.state(), State::Cycle);
    finish(&mut g);
    assert_eq!(g.state(), State::Idle);
    assert_eq!(g.position(), [100.0, 0.0, 0.0]);
}

#[test]
fn reset_during_motion_is_alarm_3_and_keeps_position() {
    let mut g = grbl();
    out(&mut g);
    send(&mut g, "G1X100F6000\n");
    g.advance_to(0.5);
    assert_eq!(send(&mut g, "\x18"), format!("ALARM:3\r\n{BANNER}[MSG:'$H'|'$X' to unlock]\r\n"));
    assert_eq!(g.state(), State::Alarm);
    assert!((g.position()[0] - 48.3333).abs() < 1e-3);
    // Reset from a completed hold: no alarm.
    send(&mut g, "$X\nG1X0F6000\n");
    g.advance_to(g.now() + 0.1);
    send(&mut g, "!");
    finish(&mut g);
    assert_eq!(send(&mut g, "\x18"), BANNER);
}

#[test]
fn m0_pauses_until_cycle_start() {
    let mut g = grbl();
    out(&mut g);
    assert_eq!(send(&mut g, "G0X5\nM0\nG0X10\n"), "ok\r\n");
    finish(&mut g);
    assert_eq!(out(&mut g), "ok\r\nok\r\n");
    assert!(send(&mut g, "?").starts_with("<Hold:0|MPos:5.000"));
    send(&mut g, "~");
    finish(&mut g);
    assert_eq!(g.position(), [10.0, 0.0, 0.0]);
}

#[test]
fn faults_counted_in_lines() {
    let mut g = Grbl::new(GrblConfig { faults: vec![Fault::AlarmAfter(2)], ..GrblConfig::default() });
    out(&mut g);
    assert_eq!(send(&mut g, "G21\nG90\nG0X1\n"), "ok\r\nok\r\nALARM:1\r\n[MSG:Reset to continue]\r\n");
    let mut g = Grbl::new(GrblConfig { faults: vec![Fault::ResetAfter(1)], ..GrblConfig::default() });
    out(&mut g);
    assert_eq!(send(&mut g, "G0X5\n"), format!("ok\r\n{BANNER}"));
    assert_eq!(g.position(), [0.0; 3], "a hardware reset loses the position");
    let mut g = Grbl::new(GrblConfig { faults: vec![Fault::StallOk(500)], ..GrblConfig::default() });
    out(&mut g);
    assert_eq!(send(&mut g, "G21\n"), "");
    assert_eq!(g.next_event(), Some(0.5));
    g.advance_to(0.5);
    assert_eq!(out(&mut g), "ok\r\n");
}

#[test]
fn status_report_fields_follow_the_counters() {
    let mut g = grbl();
    out(&mut g);
    send(&mut g, "$10=3\n");
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:0.000,0.000,0.000|Bf:15,128|FS:0,0|WCO:0.000,0.000,0.000>\r\n");
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:0.000,0.000,0.000|Bf:15,128|FS:0,0|Ov:100,100,100>\r\n");
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:0.000,0.000,0.000|Bf:15,128|FS:0,0>\r\n");
    send(&mut g, "M4S300\n");
    g.on_bytes(&[0x91]);
    assert_eq!(send(&mut g, "?"), "<Idle|MPos:0.000,0.000,0.000|Bf:15,128|FS:0,0|Ov:110,100,100|A:C>\r\n");
}
