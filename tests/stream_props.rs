//! Property tests of the pure streamer and the reply parser: random line lengths and random
//! reply timing never put more than the RX buffer in flight; every byte written is counted;
//! replies split anywhere parse the same.

use edgelit::device::grbl::protocol::{parse_line, LineSplitter};
use edgelit::device::grbl::{prepare_lines, Mode, StreamConfig, Streamer};
use proptest::prelude::*;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn streamer_never_exceeds_rx_window(
        lens in prop::collection::vec(1usize..79, 1..200),
        rx in 81usize..300,
        replies in prop::collection::vec(0usize..4, 1..400),
        ack_mode in any::<bool>(),
    ) {
        // Lines of the drawn lengths ("G" + digits), some with spaces and comments the streamer strips.
        let text: String = lens.iter().enumerate().map(|(i, &n)| {
            let body = format!("G{}", "1".repeat(n - 1));
            if i % 3 == 0 { format!("{} ; c\n", body) } else { format!("{body}\n") }
        }).collect();
        let lines = prepare_lines(&text).unwrap();
        let cfg = StreamConfig { rx_buffer: rx, mode: if ack_mode { Mode::SendResponse } else { Mode::CharacterCounting }, ..StreamConfig::default() };
        let mut s = Streamer::new(cfg, lines.clone());
        let mut written = Vec::new();
        let mut pending_oks = 0usize; // lines the "controller" has received and not answered
        let mut k = 0;
        while !s.all_acked() {
            let out = s.take_output();
            prop_assert!(!out.contains(&b'\r'), "only \\n terminators");
            pending_oks += out.iter().filter(|&&b| b == b'\n').count();
            written.extend_from_slice(&out);
            prop_assert!(s.in_flight_bytes() <= rx);
            let n = replies[k % replies.len()].min(pending_oks).max(usize::from(pending_oks > 0 && k % 7 == 0));
            k += 1;
            for _ in 0..n {
                s.on_bytes(b"ok\r\n");
                pending_oks -= 1;
            }
        }
        prop_assert!(s.max_in_flight() <= rx);
        prop_assert_eq!(s.bytes_sent() as usize, written.len());
        let expected: Vec<u8> = lines.iter().flat_map(|l| format!("{}\n", l.send).into_bytes()).collect();
        prop_assert_eq!(written, expected);
    }

    #[test]
    fn replies_split_anywhere_parse_the_same(cut in prop::collection::vec(1usize..12, 1..40)) {
        let stream = b"\r\nGrbl 1.1h ['$' for help]\r\n[MSG:'$H'|'$X' to unlock]\r\nok\r\nerror:20\r\n<Run|MPos:1.000,2.000,0.000|FS:500,100>\r\nALARM:1\r\n$32=1\r\n[OPT:V,15,128]\r\n";
        let whole: Vec<_> = LineSplitter::new().push(stream).iter().map(|l| parse_line(l)).collect();
        let mut sp = LineSplitter::new();
        let mut parts = Vec::new();
        let mut i = 0;
        let mut c = 0;
        while i < stream.len() {
            let n = cut[c % cut.len()].min(stream.len() - i);
            parts.extend(sp.push(&stream[i..i + n]).iter().map(|l| parse_line(l)));
            i += n;
            c += 1;
        }
        prop_assert_eq!(whole.len(), 8);
        prop_assert_eq!(parts, whole);
    }
}
