//! A simulated Modbus peripheral set: a relay/IO module with a chiller behind it, served with
//! `rmodbus`'s server side over Modbus TCP and over RTU on a pseudo-terminal, with scripted faults
//! (the lid opening, the water flow stopping, the chiller temperature rising past its limit).
//!
//! The register map (the one the `[peripherals]` example in edgelit's profile docs uses):
//!
//! | table            | address | meaning                                   |
//! |------------------|---------|-------------------------------------------|
//! | coil             | 0       | air assist relay                          |
//! | coil             | 1       | exhaust fan relay                         |
//! | discrete input   | 0       | water flow OK (true while water flows)    |
//! | discrete input   | 1       | lid closed (true while the lid is closed) |
//! | input register   | 0       | chiller water temperature, 0.1 °C units   |
//! | holding register | 0       | chiller set point, 0.1 °C units           |
//!
//! 16 entries per table; addresses past them get exception 0x02 (illegal data address).
//! Time-based faults ([`SimFault`]) are applied when a request arrives or the state is read, so
//! the simulator needs no clock thread.

use rmodbus::server::storage::ModbusStorage;
use rmodbus::server::ModbusFrame;
use rmodbus::{guess_request_frame_len, ModbusProto};
use std::io::{Read, Write};
use std::net::TcpListener;
use std::str::FromStr;
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Coil: air assist relay.
pub const COIL_AIR_ASSIST: u16 = 0;
/// Coil: exhaust fan relay.
pub const COIL_EXHAUST: u16 = 1;
/// Discrete input: water flow OK.
pub const INPUT_WATER_FLOW_OK: u16 = 0;
/// Discrete input: lid closed.
pub const INPUT_LID_CLOSED: u16 = 1;
/// Input register: chiller water temperature in 0.1 °C.
pub const REGISTER_CHILLER_TEMP: u16 = 0;
/// Holding register: chiller set point in 0.1 °C.
pub const HOLDING_CHILLER_SETPOINT: u16 = 0;

/// Entries per table.
pub const TABLE_SIZE: usize = 16;

type Storage = ModbusStorage<TABLE_SIZE, TABLE_SIZE, TABLE_SIZE, TABLE_SIZE>;

/// A scripted fault, relative to the simulator's start.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SimFault {
    /// `lid-open-after:SECONDS`: the lid opens (lid closed input goes false).
    LidOpenAfter(f64),
    /// `lid-close-after:SECONDS`: the lid closes again.
    LidCloseAfter(f64),
    /// `flow-lost-after:SECONDS`: the water flow stops.
    FlowLostAfter(f64),
    /// `flow-back-after:SECONDS`: the water flows again.
    FlowBackAfter(f64),
    /// `temp-rise:C_PER_S` or `temp-rise:C_PER_S@SECONDS`: the water warms by this many °C a
    /// second, from the start or from SECONDS on.
    TempRise {
        /// °C per second.
        c_per_s: f64,
        /// When the rise starts, seconds after the start.
        after_s: f64,
    },
}

impl FromStr for SimFault {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let (name, arg) = s.split_once(':').ok_or_else(|| format!("fault \"{s}\": expected NAME:VALUE"))?;
        let number = |v: &str| -> Result<f64, String> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("fault \"{s}\": \"{v}\" is not a number of seconds or °C/s (0 or more)"))
        };
        Ok(match name {
            "lid-open-after" => SimFault::LidOpenAfter(number(arg)?),
            "lid-close-after" => SimFault::LidCloseAfter(number(arg)?),
            "flow-lost-after" => SimFault::FlowLostAfter(number(arg)?),
            "flow-back-after" => SimFault::FlowBackAfter(number(arg)?),
            "temp-rise" => {
                let (rate, after) = arg.split_once('@').unwrap_or((arg, "0"));
                SimFault::TempRise { c_per_s: number(rate)?, after_s: number(after)? }
            }
            _ => {
                return Err(format!(
                    "fault \"{s}\": unknown (expected lid-open-after:S, lid-close-after:S, flow-lost-after:S, \
                     flow-back-after:S, temp-rise:C_PER_S[@S])"
                ))
            }
        })
    }
}

/// How the simulator starts.
#[derive(Debug, Clone, PartialEq)]
pub struct SimConfig {
    /// The unit id it answers to.
    pub unit: u8,
    /// The chiller water temperature at the start, °C.
    pub temp_c: f64,
    /// Scripted faults.
    pub faults: Vec<SimFault>,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self { unit: 1, temp_c: 20.0, faults: Vec::new() }
    }
}

#[derive(Debug)]
struct State {
    unit: u8,
    storage: Storage,
    started: Instant,
    /// One-shot faults still to fire: (seconds after start, input address, value).
    pending: Vec<(f64, u16, bool)>,
    /// Temperature: `base_c + rate × (now − rise_from)` once `now > rise_from`.
    base_c: f64,
    base_at: Instant,
    rise: Option<(f64, Instant)>,
    requests: u64,
}

impl State {
    fn update(&mut self, now: Instant) {
        let elapsed = now.saturating_duration_since(self.started).as_secs_f64();
        self.pending.sort_by(|a, b| a.0.total_cmp(&b.0));
        while let Some(&(at, address, value)) = self.pending.first() {
            if at > elapsed {
                break;
            }
            self.storage.discretes[usize::from(address)] = value;
            self.pending.remove(0);
        }
        let temp = self.temp_at(now);
        self.storage.inputs[usize::from(REGISTER_CHILLER_TEMP)] = (temp * 10.0).round().clamp(0.0, 65535.0) as u16;
    }

    fn temp_at(&self, now: Instant) -> f64 {
        match self.rise {
            Some((rate, from)) => {
                let from = from.max(self.base_at);
                self.base_c + rate * now.saturating_duration_since(from).as_secs_f64()
            }
            None => self.base_c,
        }
    }
}

/// The simulator; clones share one state (serve from several threads, script from another).
#[derive(Debug, Clone)]
pub struct Simulator {
    state: Arc<Mutex<State>>,
}

impl Simulator {
    /// A simulator starting now: lid closed, water flowing, relays off, set point 20.0 °C.
    pub fn new(config: &SimConfig) -> Simulator {
        let now = Instant::now();
        let mut storage = Storage::new();
        storage.discretes[usize::from(INPUT_LID_CLOSED)] = true;
        storage.discretes[usize::from(INPUT_WATER_FLOW_OK)] = true;
        storage.holdings[usize::from(HOLDING_CHILLER_SETPOINT)] = 200;
        let mut pending = Vec::new();
        let mut rise = None;
        for fault in &config.faults {
            match *fault {
                SimFault::LidOpenAfter(s) => pending.push((s, INPUT_LID_CLOSED, false)),
                SimFault::LidCloseAfter(s) => pending.push((s, INPUT_LID_CLOSED, true)),
                SimFault::FlowLostAfter(s) => pending.push((s, INPUT_WATER_FLOW_OK, false)),
                SimFault::FlowBackAfter(s) => pending.push((s, INPUT_WATER_FLOW_OK, true)),
                SimFault::TempRise { c_per_s, after_s } => {
                    rise = Some((c_per_s, now + Duration::from_secs_f64(after_s)))
                }
            }
        }
        let mut state = State {
            unit: config.unit,
            storage,
            started: now,
            pending,
            base_c: config.temp_c,
            base_at: now,
            rise,
            requests: 0,
        };
        state.update(now);
        Simulator { state: Arc::new(Mutex::new(state)) }
    }

    fn with<T>(&self, f: impl FnOnce(&mut State) -> T) -> T {
        let mut s = self.state.lock().unwrap_or_else(|e| e.into_inner());
        s.update(Instant::now());
        f(&mut s)
    }

    /// Opens (false) or closes (true) the lid now.
    pub fn set_lid_closed(&self, closed: bool) {
        self.with(|s| s.storage.discretes[usize::from(INPUT_LID_CLOSED)] = closed);
    }

    /// Starts (true) or stops (false) the water flow now.
    pub fn set_water_flow(&self, ok: bool) {
        self.with(|s| s.storage.discretes[usize::from(INPUT_WATER_FLOW_OK)] = ok);
    }

    /// Sets the water temperature now, °C (a scripted rise goes on from this value).
    pub fn set_temp_c(&self, temp_c: f64) {
        self.with(|s| {
            s.base_c = temp_c;
            s.base_at = Instant::now();
            s.update(s.base_at);
        });
    }

    /// The water temperature now, °C (as the register reports it, to 0.1 °C).
    pub fn temp_c(&self) -> f64 {
        self.with(|s| f64::from(s.storage.inputs[usize::from(REGISTER_CHILLER_TEMP)]) / 10.0)
    }

    /// A coil's state (the relays the controller switches).
    pub fn coil(&self, address: u16) -> bool {
        self.with(|s| s.storage.coils[usize::from(address)])
    }

    /// A discrete input's state.
    pub fn input(&self, address: u16) -> bool {
        self.with(|s| s.storage.discretes[usize::from(address)])
    }

    /// How many requests were answered.
    pub fn requests(&self) -> u64 {
        self.with(|s| s.requests)
    }

    /// One line of state: `air_assist=on exhaust=off water_flow_ok=true lid_closed=true temp_c=20.0`.
    pub fn describe(&self) -> String {
        self.with(|s| {
            let on = |b: bool| if b { "on" } else { "off" };
            format!(
                "air_assist={} exhaust={} water_flow_ok={} lid_closed={} temp_c={:.1}",
                on(s.storage.coils[usize::from(COIL_AIR_ASSIST)]),
                on(s.storage.coils[usize::from(COIL_EXHAUST)]),
                s.storage.discretes[usize::from(INPUT_WATER_FLOW_OK)],
                s.storage.discretes[usize::from(INPUT_LID_CLOSED)],
                f64::from(s.storage.inputs[usize::from(REGISTER_CHILLER_TEMP)]) / 10.0
            )
        })
    }

    /// Runs one script command: `lid open|closed`, `flow ok|lost`, `temp C`, `status`.
    /// Returns the state line after it, or why the command is not understood.
    pub fn command(&self, line: &str) -> Result<String, String> {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.as_slice() {
            ["lid", "open"] => self.set_lid_closed(false),
            ["lid", "closed"] | ["lid", "close"] => self.set_lid_closed(true),
            ["flow", "ok"] => self.set_water_flow(true),
            ["flow", "lost"] => self.set_water_flow(false),
            ["temp", c] => match c.parse::<f64>() {
                Ok(v) if v.is_finite() => self.set_temp_c(v),
                _ => return Err(format!("temp \"{c}\": not a number of °C")),
            },
            ["status"] => {}
            _ => return Err(format!("unknown command \"{line}\" (lid open|closed, flow ok|lost, temp C, status)")),
        }
        Ok(self.describe())
    }

    /// The reply to one complete request frame (`None` when the request gets no reply: another
    /// unit's, a broadcast, or a frame `rmodbus` cannot parse).
    pub fn respond(&self, proto: ModbusProto, request: &[u8]) -> Option<Vec<u8>> {
        if request.len() > 256 {
            return None;
        }
        let mut buf = [0u8; 256];
        buf[..request.len()].copy_from_slice(request);
        self.with(|s| {
            let mut response = Vec::new();
            let mut frame = ModbusFrame::new(s.unit, &buf, proto, &mut response);
            frame.parse().ok()?;
            if frame.processing_required {
                let result =
                    if frame.readonly { frame.process_read(&s.storage) } else { frame.process_write(&mut s.storage) };
                result.ok()?;
            }
            if !frame.response_required {
                return None;
            }
            frame.finalize_response().ok()?;
            s.requests += 1;
            Some(response)
        })
    }

    /// Serves Modbus TCP on a free loopback port (see [`Simulator::serve_tcp`]); returns the port.
    /// What a test or a single-machine setup needs: nothing else can reach it.
    pub fn serve_loopback(&self) -> std::io::Result<u16> {
        let listener = TcpListener::bind("127.0.0.1:0")?;
        let port = listener.local_addr()?.port();
        self.serve_tcp(listener);
        Ok(port)
    }

    /// Serves Modbus TCP on `listener` (one thread per connection) until the process ends.
    pub fn serve_tcp(&self, listener: TcpListener) -> JoinHandle<()> {
        let sim = self.clone();
        std::thread::spawn(move || {
            for stream in listener.incoming() {
                let Ok(mut stream) = stream else { continue };
                let sim = sim.clone();
                std::thread::spawn(move || {
                    let _ = stream.set_nodelay(true);
                    let mut pending = Vec::new();
                    let mut buf = [0u8; 512];
                    loop {
                        let n = match stream.read(&mut buf) {
                            Ok(0) | Err(_) => return,
                            Ok(n) => n,
                        };
                        pending.extend_from_slice(&buf[..n]);
                        while pending.len() >= 6 {
                            let Ok(len) = guess_request_frame_len(&pending, ModbusProto::TcpUdp) else {
                                return; // not Modbus TCP: drop the connection
                            };
                            let len = usize::from(len);
                            if pending.len() < len {
                                break;
                            }
                            let request: Vec<u8> = pending.drain(..len).collect();
                            if let Some(reply) = sim.respond(ModbusProto::TcpUdp, &request) {
                                if stream.write_all(&reply).is_err() {
                                    return;
                                }
                            }
                        }
                    }
                });
            }
        })
    }

    /// Serves Modbus RTU on an open serial port (the master side of a pty) until it fails.
    /// A request is complete when its length (from its header) has arrived; a partial request
    /// followed by 20 ms of silence is dropped, as a bus member drops a broken frame.
    pub fn serve_rtu(&self, mut port: Box<dyn serialport::SerialPort>) -> JoinHandle<()> {
        let sim = self.clone();
        std::thread::spawn(move || {
            let _ = port.set_timeout(Duration::from_millis(20));
            let mut pending: Vec<u8> = Vec::new();
            let mut buf = [0u8; 512];
            loop {
                match port.read(&mut buf) {
                    Ok(0) => {}
                    Ok(n) => pending.extend_from_slice(&buf[..n]),
                    Err(e) if e.kind() == std::io::ErrorKind::TimedOut => {
                        pending.clear();
                        continue;
                    }
                    Err(_) => {
                        // No one has the pty's other side open yet (or any more): wait.
                        std::thread::sleep(Duration::from_millis(20));
                        continue;
                    }
                }
                while pending.len() >= 2 {
                    let len = match guess_request_frame_len(&pending, ModbusProto::Rtu) {
                        Ok(len) => usize::from(len),
                        Err(_) if pending.len() < 7 => break,
                        Err(_) => {
                            pending.clear();
                            break;
                        }
                    };
                    if pending.len() < len {
                        break;
                    }
                    let request: Vec<u8> = pending.drain(..len).collect();
                    if let Some(reply) = sim.respond(ModbusProto::Rtu, &request) {
                        if port.write_all(&reply).and_then(|_| port.flush()).is_err() {
                            return;
                        }
                    }
                }
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rmodbus::client::ModbusRequest;

    fn read_discretes(sim: &Simulator) -> Vec<bool> {
        let mut req = ModbusRequest::new(1, ModbusProto::Rtu);
        let mut frame = Vec::new();
        req.generate_get_discretes(0, 2, &mut frame).unwrap();
        let reply = sim.respond(ModbusProto::Rtu, &frame).unwrap();
        let mut bits = Vec::new();
        req.parse_bool(&reply, &mut bits).unwrap();
        bits
    }

    #[test]
    fn faults_parse_from_their_command_line_spelling() {
        assert_eq!("lid-open-after:2.5".parse(), Ok(SimFault::LidOpenAfter(2.5)));
        assert_eq!("temp-rise:0.5".parse(), Ok(SimFault::TempRise { c_per_s: 0.5, after_s: 0.0 }));
        assert_eq!("temp-rise:2@10".parse(), Ok(SimFault::TempRise { c_per_s: 2.0, after_s: 10.0 }));
        assert!("lid-open-after:soon".parse::<SimFault>().unwrap_err().contains("\"soon\" is not a number"));
        assert!("explode:1".parse::<SimFault>().unwrap_err().contains("unknown"));
    }

    #[test]
    fn lid_opens_on_schedule_and_closes_on_command() {
        let sim = Simulator::new(&SimConfig { faults: vec![SimFault::LidOpenAfter(0.05)], ..SimConfig::default() });
        assert_eq!(read_discretes(&sim), vec![true, true]);
        std::thread::sleep(Duration::from_millis(60));
        assert_eq!(read_discretes(&sim), vec![true, false], "water flowing, lid open");
        sim.command("lid closed").unwrap();
        assert_eq!(read_discretes(&sim), vec![true, true], "a fired fault does not fire again");
    }

    #[test]
    fn temperature_rises_at_the_scripted_rate() {
        let sim = Simulator::new(&SimConfig {
            temp_c: 20.0,
            faults: vec![SimFault::TempRise { c_per_s: 100.0, after_s: 0.0 }],
            ..SimConfig::default()
        });
        std::thread::sleep(Duration::from_millis(50));
        let t = sim.temp_c();
        assert!((24.9..=40.0).contains(&t), "20 °C + 100 °C/s × ≥ 50 ms = ≥ 25 °C, got {t}");
    }

    #[test]
    fn other_units_get_no_reply_and_unknown_addresses_an_exception() {
        let sim = Simulator::new(&SimConfig::default());
        let mut frame = Vec::new();
        ModbusRequest::new(2, ModbusProto::Rtu).generate_get_coils(0, 1, &mut frame).unwrap();
        assert_eq!(sim.respond(ModbusProto::Rtu, &frame), None);
        let mut req = ModbusRequest::new(1, ModbusProto::Rtu);
        req.generate_get_holdings(40, 1, &mut frame).unwrap();
        let reply = sim.respond(ModbusProto::Rtu, &frame).unwrap();
        assert_eq!(&reply[..3], &[1, 0x83, 0x02]);
    }
}
