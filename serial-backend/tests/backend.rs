//! The serial backend against the firmware emulator on a real pseudo-terminal: handshake,
//! every hal trait, command checks, and the clear errors at open.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod serial_support;

use firmware_emu::emulator::{EmulatorConfig, PortSpec};
use firmware_emu::firmware::FirmwareConfig;
use hal::{
    Backend, DepthSensor, DeviceError, ErrorKind, Imu, ObstacleFeed, Servos, ThrusterFeedback,
    Thrusters,
};
use serial_backend::{MonotonicClock, SerialBackend, SerialConfig, SerialError};
use serial_protocol::port::PtyDevice;
use serial_support::{applied_only_what_was_sent, robot, robot_with, wait_for, Host};
use std::path::Path;
use std::time::Duration;

fn open_err(cfg: SerialConfig) -> SerialError {
    match SerialBackend::open(&cfg, &MonotonicClock::new()) {
        Ok(_) => panic!("open of {} should fail", cfg.device.display()),
        Err(e) => e,
    }
}

#[test]
fn every_trait_works_over_the_link() {
    let (emu, applied) = robot(EmulatorConfig::new(921_600));
    let mut host = Host::connect(emu.path(0).unwrap(), 921_600);
    let info = host.backend.device_info().unwrap();
    assert_eq!(info.robot_id, 5);
    assert_eq!(info.watchdog_ms, 300);
    assert!(host.backend.link().is_some_and(|l| l.link_up()));

    host.run_commanding(Duration::from_millis(600));
    let mut angles = [0.0; 8];
    angles[2] = 0.75;
    angles[5] = -0.25;
    host.backend
        .devices()
        .servos
        .set_angles_rad(angles)
        .unwrap();

    let mut imu = Vec::new();
    let mut obstacles = Vec::new();
    host.run_until(Duration::from_secs(10), |h| {
        let now = h.now();
        let d = h.backend.devices();
        if let Ok(Some(s)) = d.imu.read_sample(now) {
            assert!(s.utime <= now, "sample stamped after it was read");
            imu.push(s);
        }
        obstacles.extend(d.obstacles.poll_reports(now).unwrap());
        imu.len() >= 10 && !obstacles.is_empty()
    });
    assert!(imu.len() >= 10, "got {} IMU samples", imu.len());
    assert!(imu.windows(2).all(|w| w[0].utime < w[1].utime));
    assert!((imu[0].position_in_world_m.z + 1.5).abs() < 1e-6);
    let o = obstacles[0];
    assert_eq!((o.obstacle_id, o.radius_m), (7, 0.5));
    assert_eq!(o.position_in_world_m, nalgebra::Vector2::new(3.0, -2.0));
    assert_eq!(host.backend.imu().read_depth_m().unwrap(), 1.5);
    let fb = host.backend.thrusters().read_feedback().unwrap();
    assert!(fb.current_a.iter().all(|c| c.is_finite() && *c >= 0.0));

    assert!(wait_for(Duration::from_secs(5), || applied
        .lock()
        .unwrap()
        .servos
        .last()
        == Some(&angles)));
    let a = applied.lock().unwrap().clone();
    assert!(
        a.thrust.len() >= 20,
        "{} thrust commands applied",
        a.thrust.len()
    );
    assert!(applied_only_what_was_sent(&a, &host.sent_thrust));
    // The last command sent is the one the robot holds.
    let last_sent = host.sent_thrust.last().unwrap().map(f64::from);
    assert!(wait_for(Duration::from_secs(5), || applied
        .lock()
        .unwrap()
        .thrust
        .last()
        == Some(&last_sent)));

    assert_eq!(host.counter("serial_crc_errors"), 0);
    assert_eq!(host.counter("serial_nacks"), 0);
    assert_eq!(host.counter("serial_reconnects"), 0);
    assert!(host.counter("serial_frames_ok") > 20);
    let st = emu.status();
    assert_eq!(st.firmware[0].crc_errors, 0);
    assert_eq!(st.firmware[0].sessions, 1);
}

#[test]
fn nan_and_out_of_range_commands_never_leave_the_host() {
    let (emu, applied) = robot(EmulatorConfig::new(921_600));
    let mut host = Host::connect(emu.path(0).unwrap(), 921_600);
    let d = host.backend.devices();
    for bad in [
        [f64::NAN, 0.0, 0.0, 0.0],
        [0.0, f64::INFINITY, 0.0, 0.0],
        [4.01, 0.0, 0.0, 0.0],
    ] {
        let e = d.thrusters.set_thrusts_n(bad).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange, "{e}");
    }
    let mut a = [0.0; 8];
    a[1] = 1.6; // beyond the robot's ±90° elevation
    assert_eq!(
        d.servos.set_angles_rad(a).unwrap_err().kind(),
        ErrorKind::OutOfRange
    );
    a[1] = f64::NAN;
    assert_eq!(
        d.servos.set_angles_rad(a).unwrap_err().kind(),
        ErrorKind::OutOfRange
    );
    host.run_until(Duration::from_millis(300), |_| false);
    assert_eq!(host.counter("serial_refused_commands"), 5);
    let got = applied.lock().unwrap().clone();
    assert!(
        got.thrust.iter().all(|t| *t == [0.0; 4]),
        "{:?}",
        got.thrust
    );
    assert!(got.servos.is_empty());
    assert_eq!(emu.status().firmware[0].nacks_sent, 0);
}

#[test]
fn obstacles_on_a_second_port() {
    let ports = vec![
        PortSpec {
            firmware: FirmwareConfig::controller(2),
            symlink: None,
        },
        PortSpec {
            firmware: FirmwareConfig::obstacle_link(2),
            symlink: None,
        },
    ];
    let (emu, _) = robot_with(EmulatorConfig::new(115_200), ports);
    let mut cfg = SerialConfig::new(emu.path(0).unwrap(), 115_200);
    cfg.obstacles = Some(emu.path(1).unwrap().to_path_buf());
    let mut host = Host::connect_with(cfg);
    let mut reports = Vec::new();
    host.run_until(Duration::from_secs(10), |h| {
        let now = h.now();
        reports.extend(h.backend.devices().obstacles.poll_reports(now).unwrap());
        reports.len() >= 3
    });
    assert!(reports.len() >= 3);
    let st = emu.status();
    assert_eq!(
        st.firmware[0].obstacles_sent, 0,
        "the controller port carries none"
    );
    assert!(st.firmware[1].obstacles_sent >= 3);
    assert!(host.counter("serial_obstacle_link_frames_ok") >= 3);
}

#[test]
fn clear_errors_at_open() {
    let e = open_err(SerialConfig::new("/dev/shoal-missing-tty", 115_200));
    assert!(matches!(e, SerialError::NoSuchDevice { .. }));
    assert!(
        e.to_string()
            .contains("/dev/shoal-missing-tty does not exist"),
        "{e}"
    );
    assert_eq!(e.kind(), ErrorKind::Disconnected);

    let e = open_err(SerialConfig::new("/dev/null", 115_200));
    assert!(e.to_string().contains("not a serial port"), "{e}");

    // A port nobody answers on.
    let silent = PtyDevice::open(115_200).unwrap();
    let e = open_err(SerialConfig::new(silent.path(), 115_200));
    assert!(matches!(e, SerialError::HandshakeTimeout { .. }), "{e}");
    assert!(e.to_string().contains("handshake timeout"), "{e}");
    assert_eq!(e.kind(), ErrorKind::Timeout);

    // The robot at 921600, the host at 115200: only garbage arrives.
    let (emu, _) = robot(EmulatorConfig::new(921_600));
    let e = open_err(SerialConfig::new(emu.path(0).unwrap(), 115_200));
    assert!(matches!(e, SerialError::NoValidFrame { .. }), "{e}");
    assert!(e.to_string().contains("wrong baud rate"), "{e}");
    assert!(emu.status().baud_mismatch_bytes > 0);
    drop(emu);

    // A robot from the future.
    let mut fw = FirmwareConfig::controller(1);
    fw.version_major = 2;
    let (emu, _) = robot_with(
        EmulatorConfig::new(115_200),
        vec![PortSpec {
            firmware: fw,
            symlink: None,
        }],
    );
    let e = open_err(SerialConfig::new(emu.path(0).unwrap(), 115_200));
    assert!(
        e.to_string().contains("protocol v2.0, this host v1.x"),
        "{e}"
    );
    drop(emu);

    // The obstacle link plugged in where the controller was expected.
    let (emu, _) = robot_with(
        EmulatorConfig::new(115_200),
        vec![PortSpec {
            firmware: FirmwareConfig::obstacle_link(1),
            symlink: None,
        }],
    );
    let e = open_err(SerialConfig::new(emu.path(0).unwrap(), 115_200));
    assert!(e.to_string().contains("expected a controller link"), "{e}");

    // A loopback: whatever the host sends comes straight back.
    let mut echo = PtyDevice::open(115_200).unwrap();
    let path = echo.path().to_path_buf();
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let stop2 = stop.clone();
    let echoer = std::thread::spawn(move || {
        let mut buf = Vec::new();
        while !stop2.load(std::sync::atomic::Ordering::Relaxed) {
            if echo
                .wait_readable(Duration::from_millis(20))
                .unwrap_or(false)
            {
                buf.clear();
                let _ = echo.read_available(&mut buf);
                let _ = echo.write_some(&buf);
            }
        }
    });
    let e = open_err(SerialConfig::new(&path, 115_200));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    echoer.join().unwrap();
    assert!(matches!(e, SerialError::Echo { .. }), "{e}");
    assert!(e.to_string().contains("loopback plug"), "{e}");

    let e = open_err(SerialConfig::new(Path::new("/dev/null"), 123_456));
    assert!(
        matches!(e, SerialError::UnsupportedBaud { baud: 123_456 }),
        "{e}"
    );
}

#[test]
fn the_url_factory_entry_point_opens_a_boxed_backend() {
    let (emu, _) = robot(EmulatorConfig::new(115_200));
    let mut b = serial_backend::open(emu.path(0).unwrap(), 115_200, None).unwrap();
    assert_eq!(b.scheme(), "serial");
    assert!(b.link().is_some_and(|l| l.link_up()));
    let names: Vec<String> = b
        .link()
        .unwrap()
        .link_counters()
        .into_iter()
        .map(|(n, _)| n)
        .collect();
    for want in [
        "serial_crc_errors",
        "serial_frames_ok",
        "serial_resyncs",
        "serial_reconnects",
        "serial_timeouts",
        "serial_nacks",
    ] {
        assert!(
            names.iter().any(|n| n == want),
            "missing {want} in {names:?}"
        );
    }
    b.advance_to(1_000_000).unwrap();
    b.devices().thrusters.set_thrusts_n([0.1; 4]).unwrap();
}
