//! The job integration API end to end against the Modbus peripheral simulator (mock-device's
//! `modbus_sim`, the library behind `mock-modbus`), over real Modbus TCP on 127.0.0.1 and over
//! RTU on a pty: preflight refuses with the exact reason, start switches the relays, a lid
//! opening mid-job is a fault naming `lid_closed`, the exhaust runs on after the job.

use edgelit::device::modbus::client::{Client, ClientConfig};
use edgelit::device::modbus::transport::{Connection, SerialLink};
use edgelit::device::modbus::{Peripherals, PointValue};
use edgelit::profile::peripherals::{PeripheralLink, PeripheralsConfig, Point, PointKind};
use edgelit::ErrorKind;
use mock_device::modbus_sim::{SimConfig, SimFault, Simulator, COIL_AIR_ASSIST, COIL_EXHAUST};
use std::collections::BTreeMap;
use std::net::TcpListener;
use std::time::{Duration, Instant};

fn point(kind: PointKind, address: u16) -> Point {
    Point { kind, address, scale: None, min: None, max: None, required: None }
}

/// The example section, pointed at `port`.
fn config(port: u16, exhaust_after_s: f64) -> PeripheralsConfig {
    let mut points = BTreeMap::new();
    points.insert("air_assist".to_string(), point(PointKind::Coil, 0));
    points.insert("exhaust".to_string(), point(PointKind::Coil, 1));
    points.insert(
        "chiller_temp_c".to_string(),
        Point { scale: Some(0.1), max: Some(25.0), ..point(PointKind::InputRegister, 0) },
    );
    points.insert("water_flow_ok".to_string(), point(PointKind::DiscreteInput, 0));
    points.insert("lid_closed".to_string(), point(PointKind::DiscreteInput, 1));
    PeripheralsConfig {
        link: PeripheralLink::Tcp { host: "127.0.0.1".into(), port },
        unit: 1,
        exhaust_after_s,
        timeout_ms: 300,
        retries: 1,
        points,
    }
}

fn serve(sim_config: SimConfig) -> (Simulator, u16) {
    let sim = Simulator::new(&sim_config);
    let port = sim.serve_loopback().unwrap();
    (sim, port)
}

#[test]
fn a_whole_job_lid_opens_mid_job_then_closes_and_the_exhaust_runs_on() {
    let (sim, port) = serve(SimConfig { faults: vec![SimFault::LidOpenAfter(0.4)], ..SimConfig::default() });
    let mut p = Peripherals::connect(&config(port, 0.3)).unwrap();

    let status = p.start_job().expect("everything in order before the lid opens");
    assert_eq!(status.points["lid_closed"], Some(PointValue::Bool(true)));
    assert_eq!(status.points["chiller_temp_c"], Some(PointValue::Number(20.0)));
    assert!(sim.coil(COIL_AIR_ASSIST) && sim.coil(COIL_EXHAUST), "start_job switches air assist and exhaust on");

    // Poll at 2 Hz as the job driver will, until the fault shows.
    let t0 = Instant::now();
    let fault = loop {
        match p.poll() {
            Ok(s) => assert!(s.ok()),
            Err(f) => break f,
        }
        assert!(t0.elapsed() < Duration::from_secs(3), "the lid never opened");
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(t0.elapsed() >= Duration::from_millis(300));
    assert_eq!(fault.point, "lid_closed");
    assert_eq!(fault.value, Some(PointValue::Bool(false)));
    assert_eq!(fault.to_string(), "lid_closed: reads false (discrete input 1 must read true for the laser to fire)");
    let err: edgelit::Error = fault.into();
    assert_eq!(err.kind, ErrorKind::Refused);

    // The operator closes the lid: the job may resume.
    sim.set_lid_closed(true);
    assert!(p.poll().expect("lid closed again").ok());

    let rundown = p.end_job().unwrap();
    assert!(!sim.coil(COIL_AIR_ASSIST), "air assist off at the end of the job");
    assert!(sim.coil(COIL_EXHAUST), "the exhaust runs on");
    let deadline = rundown.deadline;
    let handle = p.finish_rundown_in_background(rundown);
    std::thread::sleep(Duration::from_millis(100));
    assert!(sim.coil(COIL_EXHAUST), "still on before exhaust_after_s");
    let (_p, result) = handle.join().unwrap();
    result.unwrap();
    assert!(Instant::now() >= deadline);
    assert!(!sim.coil(COIL_EXHAUST), "off after exhaust_after_s");
}

#[test]
fn preflight_refuses_a_warm_chiller_with_the_exact_reason() {
    let (sim, port) = serve(SimConfig { temp_c: 27.3, ..SimConfig::default() });
    let mut p = Peripherals::connect(&config(port, 0.0)).unwrap();
    let fault = p.start_job().unwrap_err();
    assert_eq!(fault.to_string(), "chiller_temp_c: 27.3 is above max 25 (input register 0)");
    assert_eq!(fault.value, Some(PointValue::Number(27.3)));
    assert!(!sim.coil(COIL_AIR_ASSIST) && !sim.coil(COIL_EXHAUST), "a refused job switches nothing on");
}

#[test]
fn rising_temperature_and_lost_flow_become_faults_during_the_job() {
    let (sim, port) = serve(SimConfig {
        temp_c: 20.0,
        faults: vec![SimFault::TempRise { c_per_s: 40.0, after_s: 0.0 }],
        ..SimConfig::default()
    });
    let mut p = Peripherals::connect(&config(port, 0.0)).unwrap();
    p.start_job().unwrap();
    std::thread::sleep(Duration::from_millis(250));
    let fault = p.poll().unwrap_err();
    assert_eq!(fault.point, "chiller_temp_c");
    assert!(fault.to_string().contains("is above max 25 (input register 0)"), "{fault}");
    sim.set_temp_c(18.0);
    sim.set_water_flow(false);
    let fault = p.poll().unwrap_err();
    assert_eq!(fault.point, "water_flow_ok");
    // With every coil off at the end and no run-on, the exhaust goes off at once.
    let rundown = p.end_job().unwrap();
    assert!(!sim.coil(COIL_EXHAUST));
    p.finish_rundown(rundown).unwrap();
}

#[test]
fn an_optional_input_does_not_stop_the_job() {
    let (sim, port) = serve(SimConfig::default());
    let mut c = config(port, 0.0);
    c.points.get_mut("water_flow_ok").unwrap().required = Some(false);
    let mut p = Peripherals::connect(&c).unwrap();
    sim.set_water_flow(false);
    let status = p.preflight().unwrap();
    assert_eq!(status.points["water_flow_ok"], Some(PointValue::Bool(false)));
}

#[test]
fn a_silent_link_is_a_fault_not_a_pass() {
    let port = TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port();
    let mut p = Peripherals::connect(&config(port, 0.0)).unwrap();
    let fault = p.preflight().unwrap_err();
    assert_eq!(fault.point, "link");
    assert!(fault.reason.starts_with(&format!("tcp://127.0.0.1:{port}:")), "{fault}");
    let status = p.status();
    assert!(status.points.values().all(Option::is_none));
}

#[test]
fn an_unknown_address_is_a_fault_on_that_point() {
    let (_sim, port) = serve(SimConfig::default());
    let mut c = config(port, 0.0);
    c.points.insert("spare".into(), point(PointKind::HoldingRegister, 40));
    let mut p = Peripherals::connect(&c).unwrap();
    let status = p.status();
    assert_eq!(status.faults.len(), 1, "{:?}", status.faults);
    assert_eq!(
        status.faults[0].to_string(),
        "spare: cannot read holding register 40: device answered read holding registers with exception 0x02 \
         (illegal data address)"
    );
    assert_eq!(status.points["chiller_temp_c"], Some(PointValue::Number(20.0)), "the other points are still read");
}

#[test]
fn the_job_api_works_over_rtu_on_a_pty_too() {
    let sim = Simulator::new(&SimConfig { unit: 4, ..SimConfig::default() });
    let (sim_side, client_side) = serialport::TTYPort::pair().unwrap();
    sim.serve_rtu(Box::new(sim_side));
    let mut c = config(0, 0.0);
    c.unit = 4;
    c.link = PeripheralLink::Rtu {
        path: "pty".into(),
        baud: 9600,
        parity: edgelit::profile::peripherals::Parity::None,
        stop_bits: 2,
    };
    let client = Client::new(ClientConfig::rtu(4, 9600, 11, Duration::from_millis(300), 1));
    let conn = Connection::new(client, Box::new(SerialLink::from_port(Box::new(client_side), "rtu:pty")));
    let mut p = Peripherals::with_connection(c, conn);
    p.start_job().unwrap();
    assert!(sim.coil(COIL_AIR_ASSIST));
    sim.set_lid_closed(false);
    assert_eq!(p.poll().unwrap_err().point, "lid_closed");
}
