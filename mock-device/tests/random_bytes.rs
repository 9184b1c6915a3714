//! The state machine never panics, whatever bytes arrive and however time moves, and it stays
//! consistent: one reply at most per line, ASCII output, a banner after every reset.

use mock_device::{Grbl, GrblConfig, Settings};
use proptest::prelude::*;

const BANNER: &str = "\r\nGrbl 1.1h ['$' for help]\r\n";

/// Bytes that reach deep into the parser: G-code letters, digits, punctuation, `$` commands,
/// realtime bytes (0x18 is left out: it resets, tested separately).
fn gcode_byte() -> impl Strategy<Value = u8> {
    prop_oneof![
        8 => prop::sample::select(b"GMXYZFSIJKLNPRT0123456789.-$=#\n\n\n ".to_vec()),
        1 => prop::sample::select(vec![b'?', b'!', b'~', b'C', b'H', b'J', 0x84, 0x85, 0x90, 0x91, 0x92, 0x93, 0x94, 0x95, 0x96, 0x97, 0x99, 0x9A, 0x9B, 0x9E, 0xA0, 0xA1, 0xFF, b'\r', b'(', b')', b';', 0x7F, 0x00]),
    ]
}

/// Whole words and commands, so that many cases move, dwell, hold, jog and alarm.
fn token() -> impl Strategy<Value = Vec<u8>> {
    let words: Vec<&'static [u8]> = vec![
        b"G0",
        b"G1",
        b"G2",
        b"G3",
        b"G4P0.2",
        b"G17",
        b"G18",
        b"G19",
        b"G20",
        b"G21",
        b"G90",
        b"G91",
        b"G92X0",
        b"G10L20P1X0Y0",
        b"G28",
        b"G38.2Z-1",
        b"G53",
        b"G93",
        b"G94",
        b"M0",
        b"M2",
        b"M3",
        b"M4",
        b"M5",
        b"M8",
        b"M9",
        b"F600",
        b"F6000",
        b"S0",
        b"S300",
        b"S1000",
        b"I5",
        b"J-5",
        b"R10",
        b"$J=G91",
        b"$X",
        b"$H",
        b"$C",
        b"$$",
        b"$G",
        b"$#",
        b"$I",
        b"$N0=G21",
        b"$SLP",
        b"$20=1",
        b"$32=0",
        b"$10=3",
        b"?",
        b"!",
        b"~",
        b"\x85",
        b"\x84",
        b"\x91",
        b"\x96",
    ];
    prop_oneof![
        4 => prop::sample::select(words).prop_map(|w| w.to_vec()),
        3 => (prop::sample::select(vec!['X', 'Y', 'Z']), -300i32..300).prop_map(|(a, v)| format!("{a}{}", v as f64 / 7.0).into_bytes()),
        3 => Just(b"\n".to_vec()),
    ]
}

fn machine(homing: bool, soft: bool, rx: usize) -> Grbl {
    let mut settings = Settings::k40();
    if homing || soft {
        settings.set_raw(22, 1.0).unwrap();
    }
    if soft {
        settings.set_raw(20, 1.0).unwrap();
    }
    Grbl::new(GrblConfig {
        settings,
        rx_buffer: rx,
        faults: vec![],
    })
}

fn check_run(mut g: Grbl, chunks: Vec<(Vec<u8>, f64)>) -> Result<(), TestCaseError> {
    let mut out = g.take_output();
    for (bytes, dt) in chunks {
        g.on_bytes(&bytes);
        let before = g.now();
        g.advance_to(before + dt);
        prop_assert!(g.now() >= before);
        out.extend(g.take_output());
    }
    // Let everything scheduled happen (bounded), then reset: the machine must answer.
    for _ in 0..10_000 {
        match g.next_event() {
            Some(t) => g.advance_to(t),
            None => break,
        }
    }
    out.extend(g.take_output());
    let s = g.summary();
    prop_assert!(s.oks + s.errors <= s.lines, "{s:?}");
    prop_assert!(s.motion_seconds >= 0.0 && s.motion_seconds.is_finite());
    prop_assert!(out.iter().all(|b| b.is_ascii()));
    g.on_bytes(&[0x18]);
    let after = String::from_utf8(g.take_output()).unwrap();
    prop_assert!(after.contains(BANNER), "{after:?}");
    Ok(())
}

proptest! {
    // No regression files: integration tests have no lib.rs for proptest to put them beside.
    #![proptest_config(ProptestConfig {
        cases: 200,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn arbitrary_bytes_never_panic(
        chunks in prop::collection::vec((prop::collection::vec(any::<u8>(), 0..64), 0.0f64..2.0), 0..20),
        homing in any::<bool>(),
        soft in any::<bool>(),
        rx in 1usize..200,
    ) {
        check_run(machine(homing, soft, rx), chunks)?;
    }

    #[test]
    fn gcode_words_never_panic(
        chunks in prop::collection::vec((prop::collection::vec(token(), 0..40), 0.0f64..1.0), 0..25),
        homing in any::<bool>(),
        soft in any::<bool>(),
    ) {
        let chunks = chunks.into_iter().map(|(t, dt)| (t.concat(), dt)).collect();
        check_run(machine(homing, soft, 128), chunks)?;
    }

    #[test]
    fn gcode_like_bytes_never_panic(
        chunks in prop::collection::vec((prop::collection::vec(gcode_byte(), 0..120), 0.0f64..3.0), 0..25),
        homing in any::<bool>(),
        soft in any::<bool>(),
    ) {
        check_run(machine(homing, soft, 128), chunks)?;
    }
}
