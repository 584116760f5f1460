//! The driver node on a live (in-process memq://) bus, stepped by SHOAL_CLOCK messages:
//! setpoints in, thrust/status out, failsafe after the setpoints stop.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

mod common;

use bus::node::spawn_node;
use bus::Lcm;
use common::{fake_backend, position_setpoint, Plant};
use driver::node::{DriverNode, TimeSource};
use driver::{DriverConfig, RobotDriver};
use lcm_types::channels;
use lcm_types::shoal::{RobotStatus, SimClock, ThrusterCommand};
use nalgebra::Vector3;
use std::sync::Arc;
use std::time::Duration;

#[test]
fn driver_node_on_memq_bus() {
    let lcm = Arc::new(Lcm::new("memq://").unwrap());
    let thrust = lcm
        .subscribe::<ThrusterCommand>(&channels::THRUST.name(5), 1024)
        .unwrap();
    let status = lcm
        .subscribe::<RobotStatus>(&channels::STATUS.name(5), 1024)
        .unwrap();
    let mut backend = fake_backend();
    let plant = Plant::new(Vector3::zeros(), 0.0);
    for k in 0..=150 {
        backend.imu.queue.push_back(plant.imu(k * 10_000));
    }
    let driver = RobotDriver::new(backend, DriverConfig::new(5)).unwrap();
    let node = spawn_node(
        Arc::clone(&lcm),
        Box::new(DriverNode::new(driver, TimeSource::BusClock)),
    )
    .unwrap();
    // Setpoints at 10 Hz for the first 0.5 s, clock at 100 Hz for 1.5 s.
    for k in 0..=150i64 {
        let t = k * 10_000;
        if k % 10 == 0 && t <= 500_000 {
            lcm.publish(
                &channels::SETPOINT.name(5),
                &position_setpoint(5, t, [9.0, 0.0, 0.0], 0.0, 0.3),
            )
            .unwrap();
        }
        let clock = SimClock {
            utime: t,
            step: k,
            dt_us: 10_000,
            seed: 0,
        };
        lcm.publish(channels::CLOCK.name(), &clock).unwrap();
    }
    let mut commands = Vec::new();
    while commands.len() < 76 {
        match thrust.recv_timeout(Duration::from_secs(10)) {
            Ok(m) => commands.push(m.msg),
            Err(e) => panic!("only {} thrust commands arrived: {e}", commands.len()),
        }
    }
    let mut statuses = Vec::new();
    while statuses.len() < 8 {
        statuses.push(status.recv_timeout(Duration::from_secs(10)).unwrap().msg);
    }
    let stats = node.stop().unwrap();
    assert_eq!(stats.handled, 151 + 6);
    // The last setpoint (stamped 0.5 s) is published before the 0.5 s clock, so the driver
    // receives it at its time then, 0.49 s. Driving while fresh (timeout 0.3 s), zero after:
    // the first control tick more than 0.3 s after 0.49 s is 0.8 s.
    assert!(commands
        .iter()
        .filter(|c| c.utime <= 780_000)
        .all(|c| c.thrust_n.iter().any(|x| *x != 0.0)));
    assert!(commands
        .iter()
        .filter(|c| c.utime >= 800_000)
        .all(|c| c.thrust_n == [0.0; 4]));
    assert!(commands.iter().all(|c| c.robot_id == 5));
    let last = statuses.last().unwrap();
    assert!(last.failsafe);
    assert_eq!(last.last_setpoint_utime, 500_000);
    assert!(statuses.first().is_some_and(|s| !s.failsafe));
}
