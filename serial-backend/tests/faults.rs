//! Every injected fault is survived, and the counters show it. The robot is the firmware
//! emulator on a real pty; the host is the serial backend. Fault rates are per byte.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod serial_support;

use firmware_emu::emulator::{EmulatorConfig, FaultAction, PortSpec, UnplugMode};
use firmware_emu::firmware::FirmwareConfig;
use firmware_emu::wire::WireFaults;
use serial_support::{applied_only_what_was_sent, robot, robot_with, wait_for, Host};
use std::time::Duration;

fn noisy(faults: WireFaults, seed: u64) -> EmulatorConfig {
    let mut cfg = EmulatorConfig::new(921_600);
    cfg.faults_to_host = faults;
    cfg.faults_to_robot = faults;
    cfg.seed = seed;
    cfg
}

/// Runs a host against a robot with `faults` and checks the common outcome.
fn survive(faults: WireFaults, seed: u64) -> Host {
    let (emu, applied) = robot(noisy(faults, seed));
    // The handshake itself may lose a frame or two; it retries HELLO every 100 ms.
    let mut host = Host::connect(emu.path(0).unwrap(), 921_600);
    // Command until enough got through (the limit is a hang guard: how many commands pass in
    // a given wall time depends on the machine's load, so that is never what is asserted).
    let through = host.run_commanding_until(Duration::from_secs(60), |h| {
        applied.lock().unwrap().thrust.len() > 30 && h.counter("serial_frames_ok") > 100
    });
    let st = emu.status();
    let a = applied.lock().unwrap().clone();
    assert!(
        applied_only_what_was_sent(&a, &host.sent_thrust),
        "a thrust the host never sent reached the robot"
    );
    assert!(
        through,
        "only {} commands and {} frames got through",
        a.thrust.len(),
        host.counter("serial_frames_ok")
    );
    // Recovered: the link is up and new commands still arrive.
    assert!(host.run_until(Duration::from_secs(5), |h| {
        hal::backend::LinkCounters::link_up(&h.backend)
    }));
    let before = applied.lock().unwrap().thrust.len();
    host.run_commanding(Duration::from_millis(300));
    assert!(wait_for(Duration::from_secs(5), || applied
        .lock()
        .unwrap()
        .thrust
        .len()
        > before));
    // The robot's side saw damage too, and told the host in its heartbeat.
    let fw = st.firmware[0];
    assert!(
        fw.crc_errors + fw.framing_errors + fw.malformed > 0,
        "{fw:?}"
    );
    host
}

#[test]
fn bit_flips_are_counted_and_resynced() {
    let host = survive(
        WireFaults {
            bit_flip_rate: 0.003,
            ..Default::default()
        },
        11,
    );
    let crc = host.counter("serial_crc_errors");
    let framing = host.counter("serial_framing_errors");
    assert!(crc > 0, "no CRC error seen");
    assert_eq!(host.counter("serial_resyncs"), crc + framing);
    assert!(host.counter("serial_device_rx_crc_errors") > 0);
}

#[test]
fn dropped_bytes_are_counted_and_resynced() {
    let host = survive(
        WireFaults {
            drop_rate: 0.003,
            ..Default::default()
        },
        12,
    );
    assert!(host.counter("serial_resyncs") > 0);
    assert!(
        host.counter("serial_seq_lost") > 0,
        "lost frames show as sequence gaps"
    );
}

#[test]
fn duplicated_bytes_are_counted_and_resynced() {
    let host = survive(
        WireFaults {
            dup_rate: 0.003,
            ..Default::default()
        },
        13,
    );
    assert!(host.counter("serial_resyncs") > 0);
    assert!(host.counter("serial_seq_lost") > 0);
}

#[test]
fn a_stall_longer_than_the_link_timeout_is_a_timeout_then_a_reconnect() {
    let (emu, applied) = robot(EmulatorConfig::new(115_200));
    let mut host = Host::connect(emu.path(0).unwrap(), 115_200);
    host.run_commanding(Duration::from_millis(300));
    emu.inject(FaultAction::Stall { for_us: 1_200_000 });
    assert!(host.run_until(Duration::from_secs(10), |h| {
        h.thrust([0.5; 4]);
        h.counter("serial_timeouts") >= 1
    }));
    // Link lost: re-handshaking, commands refused (the host zeroed thrust, best effort).
    assert!(!host.thrust([0.5; 4]));
    assert!(
        host.run_until(Duration::from_secs(10), |h| h.counter("serial_reconnects")
            >= 1)
    );
    assert_eq!(emu.status().stalls, 1);
    // Back in business.
    let before = applied.lock().unwrap().thrust.len();
    host.run_commanding(Duration::from_millis(300));
    assert!(wait_for(Duration::from_secs(5), || applied
        .lock()
        .unwrap()
        .thrust
        .len()
        > before));
    assert!(applied_only_what_was_sent(
        &applied.lock().unwrap(),
        &host.sent_thrust
    ));
}

#[test]
fn unplug_and_replug_reconnects_with_backoff() {
    let dir = tempfile::tempdir().unwrap();
    let link = dir.path().join("ttySUR0");
    let (emu, applied) = robot_with(
        EmulatorConfig::new(115_200),
        vec![PortSpec {
            firmware: FirmwareConfig::controller(0),
            symlink: Some(link.clone()),
        }],
    );
    let first_pty = emu.status().pty_paths[0].clone();
    let mut host = Host::connect(&link, 115_200);
    host.run_commanding(Duration::from_millis(300));
    emu.inject(FaultAction::Unplug {
        for_us: 1_000_000,
        mode: UnplugMode::Close,
    });
    assert!(
        host.run_until(Duration::from_secs(10), |h| h.counter("serial_disconnects")
            >= 1)
    );
    // While unplugged: commands are refused, nothing is sent, the host is in failsafe.
    assert!(!host.thrust([1.0; 4]));
    assert!(
        host.run_until(Duration::from_secs(15), |h| h.counter("serial_reconnects")
            >= 1)
    );
    let st = emu.status();
    assert_eq!((st.unplugs, st.replugs), (1, 1));
    assert!(
        st.firmware[0].watchdog_trips >= 1,
        "the robot's watchdog zeroed thrust while unplugged"
    );
    // The first thrust after reconnecting is zero (host failsafe), then commands resume.
    let before = applied.lock().unwrap().thrust.len();
    assert!(host.run_commanding_until(Duration::from_secs(30), |_| {
        applied.lock().unwrap().thrust.len() > before + 5
    }));
    let a = applied.lock().unwrap().clone();
    assert!(applied_only_what_was_sent(&a, &host.sent_thrust));
    assert!(host.counter("serial_device_watchdog_trips") >= 1);
    // The replugged robot may have come back on another pty; the symlink followed it.
    assert_eq!(
        std::fs::read_link(&link).unwrap(),
        emu.status().pty_paths[0]
    );
    let _ = first_pty;
}

#[test]
fn a_silent_link_times_out_and_comes_back() {
    let (emu, applied) = robot(EmulatorConfig::new(921_600));
    let mut host = Host::connect(emu.path(0).unwrap(), 921_600);
    host.run_commanding(Duration::from_millis(300));
    emu.inject(FaultAction::Unplug {
        for_us: 1_500_000,
        mode: UnplugMode::Silent,
    });
    assert!(
        host.run_until(Duration::from_secs(10), |h| h.counter("serial_timeouts")
            >= 1)
    );
    assert!(
        host.run_until(Duration::from_secs(15), |h| h.counter("serial_reconnects")
            >= 1)
    );
    assert!(emu.status().firmware[0].watchdog_trips >= 1);
    host.run_commanding(Duration::from_millis(300));
    assert!(applied_only_what_was_sent(
        &applied.lock().unwrap(),
        &host.sent_thrust
    ));
}
