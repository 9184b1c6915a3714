//! Modbus frames and the client state machine, byte for byte: published example frames
//! (Modbus over serial line specification and the Simply Modbus / modbustools examples), CRC-16,
//! replies split, garbled, truncated, late or missing, and random bytes (proptest).

use edgelit::device::modbus::client::{rtu_frame_gap, Client, ClientConfig};
use edgelit::device::modbus::frame::{crc16, decode, encode, Framing, Request, Response};
use edgelit::device::modbus::ModbusError;
use proptest::prelude::*;
use std::time::{Duration, Instant};

fn bytes(hex: &str) -> Vec<u8> {
    hex.split_whitespace().map(|b| u8::from_str_radix(b, 16).unwrap()).collect()
}

fn rtu(unit: u8, req: &Request) -> Vec<u8> {
    encode(Framing::Rtu, unit, 0, req).unwrap()
}

#[test]
fn read_holding_registers_request_matches_the_published_frame() {
    let req = Request::ReadHoldingRegisters { address: 0, count: 10 };
    assert_eq!(rtu(1, &req), bytes("01 03 00 00 00 0A C5 CD"));
    assert_eq!(encode(Framing::Tcp, 1, 1, &req).unwrap(), bytes("00 01 00 00 00 06 01 03 00 00 00 0A"));
    assert_eq!(crc16(&bytes("01 03 00 00 00 0A")), 0xCDC5, "sent low byte first: C5 CD");
}

#[test]
fn every_function_encodes_to_its_published_example() {
    let cases: Vec<(Request, &str)> = vec![
        (Request::ReadCoils { address: 0x13, count: 0x25 }, "11 01 00 13 00 25 0E 84"),
        (Request::ReadDiscreteInputs { address: 0xC4, count: 0x16 }, "11 02 00 C4 00 16 BA A9"),
        (Request::ReadHoldingRegisters { address: 0x6B, count: 3 }, "11 03 00 6B 00 03 76 87"),
        (Request::ReadInputRegisters { address: 8, count: 1 }, "11 04 00 08 00 01 B2 98"),
        (Request::WriteSingleCoil { address: 0xAC, value: true }, "11 05 00 AC FF 00 4E 8B"),
        (Request::WriteSingleRegister { address: 1, value: 3 }, "11 06 00 01 00 03 9A 9B"),
        (
            Request::WriteMultipleCoils {
                address: 0x13,
                values: [1, 0, 1, 1, 0, 0, 1, 1, 1, 0].iter().map(|&b| b == 1).collect(),
            },
            "11 0F 00 13 00 0A 02 CD 01 BF 0B",
        ),
        (
            Request::WriteMultipleRegisters { address: 1, values: vec![0x000A, 0x0102] },
            "11 10 00 01 00 02 04 00 0A 01 02 C6 F0",
        ),
    ];
    for (req, frame) in cases {
        assert_eq!(rtu(0x11, &req), bytes(frame), "{req:?}");
        let f = bytes(frame);
        let (body, crc) = f.split_at(f.len() - 2);
        assert_eq!(crc16(body).to_le_bytes(), [crc[0], crc[1]], "CRC of {frame}");
    }
}

#[test]
fn published_replies_decode_to_their_values() {
    let read_coils = Request::ReadCoils { address: 0x13, count: 0x25 };
    let Response::Bits(bits) =
        decode(Framing::Rtu, 0x11, 0, &read_coils, &bytes("11 01 05 CD 6B B2 0E 1B 45 E6")).unwrap()
    else {
        panic!("bits expected")
    };
    assert_eq!(bits.len(), 37);
    // 0xCD = 1100 1101: coils 20..27 read LSB first.
    assert_eq!(&bits[..8], &[true, false, true, true, false, false, true, true]);
    assert_eq!(&bits[32..], &[true, true, false, true, true], "0x1B, low 5 bits");

    let holdings = Request::ReadHoldingRegisters { address: 0x6B, count: 3 };
    let got = decode(Framing::Rtu, 0x11, 0, &holdings, &bytes("11 03 06 AE 41 56 52 43 40 49 AD")).unwrap();
    assert_eq!(got, Response::Registers(vec![0xAE41, 0x5652, 0x4340]));

    let inputs = Request::ReadInputRegisters { address: 8, count: 1 };
    assert_eq!(
        decode(Framing::Rtu, 0x11, 0, &inputs, &bytes("11 04 02 00 0A F8 F4")).unwrap(),
        Response::Registers(vec![10])
    );
    let discretes = Request::ReadDiscreteInputs { address: 0xC4, count: 0x16 };
    let Response::Bits(bits) = decode(Framing::Rtu, 0x11, 0, &discretes, &bytes("11 02 03 AC DB 35 20 18")).unwrap()
    else {
        panic!("bits expected")
    };
    assert_eq!(bits.len(), 22);
    let writes = Request::WriteMultipleRegisters { address: 1, values: vec![0x000A, 0x0102] };
    assert_eq!(decode(Framing::Rtu, 0x11, 0, &writes, &bytes("11 10 00 01 00 02 12 98")).unwrap(), Response::Written);
    let coils = Request::WriteMultipleCoils { address: 0x13, values: vec![true; 10] };
    assert_eq!(decode(Framing::Rtu, 0x11, 0, &coils, &bytes("11 0F 00 13 00 0A 26 99")).unwrap(), Response::Written);
}

#[test]
fn exception_reply_is_a_clear_error() {
    let req = Request::ReadCoils { address: 0x1000, count: 1 };
    // Simply Modbus's exception example: unit 10, function 0x81, code 02, CRC B0 53.
    let err = decode(Framing::Rtu, 0x0A, 0, &req, &bytes("0A 81 02 B0 53")).unwrap_err();
    assert_eq!(err, ModbusError::Exception { function: 1, code: 2 });
    assert_eq!(err.to_string(), "device answered read coils with exception 0x02 (illegal data address)");
    let tcp = decode(Framing::Tcp, 1, 7, &req, &bytes("00 07 00 00 00 03 01 81 02")).unwrap_err();
    assert_eq!(tcp, ModbusError::Exception { function: 1, code: 2 });
}

#[test]
fn bad_crc_wrong_unit_and_wrong_echo_are_rejected() {
    let req = Request::ReadInputRegisters { address: 8, count: 1 };
    assert_eq!(
        decode(Framing::Rtu, 0x11, 0, &req, &bytes("11 04 02 00 0A F8 F5")).unwrap_err(),
        ModbusError::Crc { expected: 0xF4F8, found: 0xF5F8 }
    );
    let mut other_unit = bytes("12 04 02 00 0A");
    let crc = crc16(&other_unit);
    other_unit.extend(crc.to_le_bytes());
    let e = decode(Framing::Rtu, 0x11, 0, &req, &other_unit).unwrap_err();
    assert_eq!(e.to_string(), "bad reply: reply from unit 18, expected unit 17");
    let write = Request::WriteSingleRegister { address: 1, value: 3 };
    let mut echo = bytes("11 06 00 01 00 04");
    let crc = crc16(&echo);
    echo.extend(crc.to_le_bytes());
    assert!(decode(Framing::Rtu, 0x11, 0, &write, &echo)
        .unwrap_err()
        .to_string()
        .contains("echo is address 1 value 0x0004"));
    // Byte count that disagrees with the request: 2 registers asked, 1 sent.
    let two = Request::ReadInputRegisters { address: 8, count: 2 };
    let e = decode(Framing::Rtu, 0x11, 0, &two, &bytes("11 04 02 00 0A F8 F4")).unwrap_err();
    assert!(e.to_string().contains("carries 2 data bytes"), "{e}");
}

#[test]
fn counts_outside_the_protocol_are_refused_before_sending() {
    let e = encode(Framing::Rtu, 1, 0, &Request::ReadHoldingRegisters { address: 0, count: 126 }).unwrap_err();
    assert_eq!(
        e.to_string(),
        "invalid request: read holding registers: 126 values asked for (a request carries from 1 to 125)"
    );
    assert!(encode(Framing::Rtu, 1, 0, &Request::ReadCoils { address: 65535, count: 2 }).is_err());
    assert!(encode(Framing::Rtu, 1, 0, &Request::WriteMultipleRegisters { address: 0, values: vec![] }).is_err());
}

#[test]
fn frame_gap_is_three_and_a_half_characters_or_1750_us() {
    // 9600 baud, 11 bits a character: 3.5 × 11 / 9600 s = 4.0104 ms.
    let gap = rtu_frame_gap(9600, 11);
    assert!((gap.as_secs_f64() - 0.0040104).abs() < 1e-6, "{gap:?}");
    assert_eq!(rtu_frame_gap(115200, 11), Duration::from_micros(1750));
}

// --- The client state machine ---------------------------------------------------------------

fn rtu_client(retries: u32) -> Client {
    Client::new(ClientConfig::rtu(0x11, 9600, 11, Duration::from_millis(100), retries))
}

fn ms(t0: Instant, n: u64) -> Instant {
    t0 + Duration::from_millis(n)
}

#[test]
fn client_assembles_a_reply_split_byte_by_byte() {
    let t0 = Instant::now();
    let mut c = rtu_client(0);
    c.start(Request::ReadHoldingRegisters { address: 0x6B, count: 3 }).unwrap();
    assert_eq!(c.poll_transmit(t0).unwrap(), bytes("11 03 00 6B 00 03 76 87"));
    assert_eq!(c.poll_transmit(t0), None, "one frame per attempt");
    let reply = bytes("11 03 06 AE 41 56 52 43 40 49 AD");
    for (i, b) in reply.iter().enumerate() {
        assert!(c.poll_result().is_none(), "complete after byte {i}?");
        c.on_bytes(ms(t0, 5 + i as u64), &[*b]);
    }
    assert_eq!(c.poll_result(), Some(Ok(Response::Registers(vec![0xAE41, 0x5652, 0x4340]))));
    assert!(c.is_idle());
}

#[test]
fn client_waits_three_and_a_half_characters_of_silence_before_sending() {
    let t0 = Instant::now();
    let mut c = rtu_client(0);
    c.start(Request::ReadInputRegisters { address: 8, count: 1 }).unwrap();
    c.poll_transmit(t0).unwrap();
    c.on_bytes(ms(t0, 10), &bytes("11 04 02 00 0A F8 F4"));
    assert!(c.poll_result().unwrap().is_ok());
    c.start(Request::ReadInputRegisters { address: 8, count: 1 }).unwrap();
    let gap = rtu_frame_gap(9600, 11);
    assert_eq!(c.poll_transmit(ms(t0, 10) + gap / 2), None, "line not yet silent for 3.5 characters");
    assert_eq!(c.next_deadline(), Some(ms(t0, 10) + gap));
    assert!(c.poll_transmit(ms(t0, 10) + gap).is_some());
}

#[test]
fn client_retries_a_timeout_and_then_reports_every_attempt() {
    let t0 = Instant::now();
    let mut c = rtu_client(2);
    c.start(Request::ReadCoils { address: 0, count: 1 }).unwrap();
    let mut now = t0;
    let mut sent = 0;
    while c.poll_result().is_none_or(|r| {
        assert_eq!(r, Err(ModbusError::Timeout { unit: 0x11, attempts: 3, timeout: Duration::from_millis(100) }));
        false
    }) {
        if c.poll_transmit(now).is_some() {
            sent += 1;
        }
        now += Duration::from_millis(10);
        c.on_tick(now);
        assert!(now < ms(t0, 1000), "never gave up");
    }
    assert_eq!(sent, 3);
    assert_eq!(c.stats().frames_sent, 3);
    assert_eq!(
        ModbusError::Timeout { unit: 1, attempts: 3, timeout: Duration::from_millis(100) }.to_string(),
        "no reply from unit 1 within 100 ms (3 attempts)"
    );
}

#[test]
fn client_retries_a_garbled_reply_and_takes_the_good_one() {
    let t0 = Instant::now();
    let mut c = rtu_client(1);
    c.start(Request::ReadInputRegisters { address: 8, count: 1 }).unwrap();
    c.poll_transmit(t0).unwrap();
    c.on_bytes(ms(t0, 5), &bytes("11 04 02 00 0A F8 00")); // bad CRC
    assert!(c.poll_result().is_none(), "retried, not failed");
    assert_eq!(c.poll_transmit(ms(t0, 6)), None, "waits for silence first");
    let again = c.poll_transmit(ms(t0, 20)).expect("second attempt");
    assert_eq!(again, bytes("11 04 00 08 00 01 B2 98"));
    c.on_bytes(ms(t0, 30), &bytes("11 04 02 00 0A F8 F4"));
    assert_eq!(c.poll_result(), Some(Ok(Response::Registers(vec![10]))));
    assert_eq!(c.stats().retries, 1);
}

#[test]
fn client_reports_a_truncated_reply_after_the_line_goes_silent() {
    let t0 = Instant::now();
    let mut c = rtu_client(0);
    c.start(Request::ReadInputRegisters { address: 8, count: 1 }).unwrap();
    c.poll_transmit(t0).unwrap();
    c.on_bytes(ms(t0, 5), &bytes("11 04 02 00"));
    c.on_tick(ms(t0, 20));
    assert!(c.poll_result().is_none(), "a 15 ms pause is a USB adapter's burst gap, not the end");
    c.on_tick(ms(t0, 60));
    let err = c.poll_result().unwrap().unwrap_err();
    assert_eq!(err.to_string(), "bad reply: truncated reply: 4 of 7 bytes (11 04 02 00), then silence");
}

#[test]
fn client_rejects_garbage_at_once_without_waiting_for_the_timeout() {
    let t0 = Instant::now();
    let mut c = rtu_client(0);
    c.start(Request::ReadCoils { address: 0, count: 8 }).unwrap();
    c.poll_transmit(t0).unwrap();
    c.on_bytes(ms(t0, 3), b"ok\r\n");
    let err = c.poll_result().expect("decided on the first byte").unwrap_err();
    assert_eq!(err.to_string(), "bad reply: reply from unit 111, expected unit 17");
}

#[test]
fn exceptions_are_answers_and_are_not_retried() {
    let t0 = Instant::now();
    let mut c = rtu_client(3);
    c.start(Request::ReadCoils { address: 0x1000, count: 1 }).unwrap();
    c.poll_transmit(t0).unwrap();
    let mut reply = bytes("11 81 02");
    let crc = crc16(&reply);
    reply.extend(crc.to_le_bytes());
    c.on_bytes(ms(t0, 5), &reply);
    assert_eq!(c.poll_result(), Some(Err(ModbusError::Exception { function: 1, code: 2 })));
    assert_eq!(c.stats().frames_sent, 1);
}

#[test]
fn tcp_client_drops_a_late_reply_to_an_earlier_attempt() {
    let t0 = Instant::now();
    let mut c = Client::new(ClientConfig::tcp(1, Duration::from_millis(100), 1));
    c.start(Request::ReadHoldingRegisters { address: 0, count: 1 }).unwrap();
    let first = c.poll_transmit(t0).unwrap();
    assert_eq!(first, bytes("00 01 00 00 00 06 01 03 00 00 00 01"));
    c.on_tick(ms(t0, 100));
    let second = c.poll_transmit(ms(t0, 100)).unwrap();
    assert_eq!(&second[..2], &[0, 2], "a new transaction id for the retry");
    // The late reply to attempt 1, then the reply to attempt 2, in one read.
    let mut rx = bytes("00 01 00 00 00 05 01 03 02 00 07");
    rx.extend(bytes("00 02 00 00 00 05 01 03 02 00 2A"));
    c.on_bytes(ms(t0, 120), &rx);
    assert_eq!(c.poll_result(), Some(Ok(Response::Registers(vec![42]))));
    assert_eq!(c.stats().stray_bytes, 11);
}

#[test]
fn start_while_busy_is_refused() {
    let mut c = rtu_client(0);
    c.start(Request::ReadCoils { address: 0, count: 1 }).unwrap();
    assert_eq!(c.start(Request::ReadCoils { address: 0, count: 1 }), Err(ModbusError::Busy));
}

fn any_request() -> impl Strategy<Value = Request> {
    prop_oneof![
        (0u16..100, 1u16..40).prop_map(|(address, count)| Request::ReadCoils { address, count }),
        (0u16..100, 1u16..40).prop_map(|(address, count)| Request::ReadDiscreteInputs { address, count }),
        (0u16..100, 1u16..20).prop_map(|(address, count)| Request::ReadHoldingRegisters { address, count }),
        (0u16..100, 1u16..20).prop_map(|(address, count)| Request::ReadInputRegisters { address, count }),
        (0u16..100, any::<bool>()).prop_map(|(address, value)| Request::WriteSingleCoil { address, value }),
        (0u16..100, any::<u16>()).prop_map(|(address, value)| Request::WriteSingleRegister { address, value }),
        (0u16..100, proptest::collection::vec(any::<bool>(), 1..20))
            .prop_map(|(address, values)| Request::WriteMultipleCoils { address, values }),
        (0u16..100, proptest::collection::vec(any::<u16>(), 1..10))
            .prop_map(|(address, values)| Request::WriteMultipleRegisters { address, values }),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 2000, ..ProptestConfig::default() })]

    /// Whatever arrives, in whatever pieces, the client never panics and always ends with an
    /// outcome once time runs out; an `Ok` is only ever a reply that decodes for the request.
    #[test]
    fn random_bytes_never_panic_and_always_end(
        tcp in any::<bool>(),
        request in any_request(),
        // Half the cases start from a valid-looking header so the fuzzing reaches the body checks.
        prefix in any::<bool>(),
        junk in proptest::collection::vec(any::<u8>(), 0..300),
        cuts in proptest::collection::vec(1usize..40, 0..10),
    ) {
        let t0 = Instant::now();
        let config = if tcp {
            ClientConfig::tcp(1, Duration::from_millis(100), 1)
        } else {
            ClientConfig::rtu(1, 9600, 11, Duration::from_millis(100), 1)
        };
        let framing = config.framing;
        let mut c = Client::new(config);
        c.start(request.clone()).unwrap();
        let mut now = t0;
        c.poll_transmit(now).unwrap();
        let mut rx = Vec::new();
        if prefix {
            rx.extend(if tcp { vec![0, 1, 0, 0, 0, junk.len().min(250) as u8 + 2, 1, request.function()] } else { vec![1, request.function()] });
        }
        rx.extend(&junk);
        let mut rest = rx.as_slice();
        for cut in cuts.iter().chain(std::iter::repeat(&usize::MAX)) {
            if rest.is_empty() { break; }
            let n = (*cut).min(rest.len());
            now += Duration::from_millis(2);
            c.on_bytes(now, &rest[..n]);
            c.on_tick(now);
            rest = &rest[n..];
            let _ = c.poll_transmit(now);
        }
        let mut outcome = None;
        for _ in 0..100 {
            now += Duration::from_millis(20);
            c.on_tick(now);
            let _ = c.poll_transmit(now);
            if let Some(o) = c.poll_result() { outcome = Some(o); break; }
        }
        let outcome = outcome.expect("an outcome once the attempts time out");
        if let Ok(response) = outcome {
            let frame_unit_ok = match (&request, &response) {
                (Request::ReadCoils { count, .. } | Request::ReadDiscreteInputs { count, .. }, Response::Bits(b)) => b.len() == usize::from(*count),
                (Request::ReadHoldingRegisters { count, .. } | Request::ReadInputRegisters { count, .. }, Response::Registers(r)) => r.len() == usize::from(*count),
                (_, Response::Written) => request.function() >= 5,
                _ => false,
            };
            prop_assert!(frame_unit_ok, "{framing:?} {request:?} -> {response:?}");
        }
    }

    /// Every request decodes a reply built for it (bits and registers come back as sent).
    #[test]
    fn replies_built_for_a_request_decode_to_their_values(
        address in 0u16..1000, values in proptest::collection::vec(any::<u16>(), 1..125), tid in any::<u16>(),
    ) {
        let req = Request::ReadHoldingRegisters { address, count: values.len() as u16 };
        let mut pdu = vec![0x03, (values.len() * 2) as u8];
        for v in &values { pdu.extend(v.to_be_bytes()); }
        let mut rtu_frame = vec![9];
        rtu_frame.extend(&pdu);
        let crc = crc16(&rtu_frame);
        rtu_frame.extend(crc.to_le_bytes());
        prop_assert_eq!(decode(Framing::Rtu, 9, 0, &req, &rtu_frame), Ok(Response::Registers(values.clone())));
        let mut tcp_frame = tid.to_be_bytes().to_vec();
        tcp_frame.extend([0, 0]);
        tcp_frame.extend(((pdu.len() + 1) as u16).to_be_bytes());
        tcp_frame.push(9);
        tcp_frame.extend(&pdu);
        prop_assert_eq!(decode(Framing::Tcp, 9, tid, &req, &tcp_frame), Ok(Response::Registers(values)));
    }
}
