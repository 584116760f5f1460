//! The hal robot driver over `serial://` to `shoal firmware-emu` (the simulator's physics
//! behind a real pty) reaches a waypoint like the same driver on `sim://` does — also
//! through bit flips and an unplug/replug. The emulator runs in real time, so the serial
//! runs are stepped with a monotonic clock (the edge); nothing here asserts how long
//! anything took.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)] // test code: a failure is the report

use driver::{DriverConfig, RobotDriver};
use hal::backend::{Backend, DynBackend};
use lcm_types::shoal::{RobotStatus, Setpoint};
use nalgebra::Vector3;
use shoal_tests::shoal_bin::shoal_bin;
use std::io::{BufRead, BufReader, Read};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const TARGET: [f64; 3] = [2.0, 1.0, -1.0];

/// A `shoal firmware-emu` process, killed on drop.
struct Emu {
    child: Child,
    lines: Vec<String>,
}

impl Emu {
    fn spawn(args: &[&str], robots: usize) -> Self {
        let mut child = Command::new(shoal_bin())
            .arg("firmware-emu")
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start shoal firmware-emu");
        let mut out = BufReader::new(child.stdout.take().unwrap());
        let mut lines = Vec::new();
        for _ in 0..robots {
            let mut l = String::new();
            if out.read_line(&mut l).unwrap_or(0) == 0 {
                let mut err = String::new();
                let _ = child.stderr.take().unwrap().read_to_string(&mut err);
                panic!("firmware-emu printed no device: {err}");
            }
            lines.push(l.trim().to_string());
        }
        Self { child, lines }
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn setpoint(utime: i64) -> Setpoint {
    Setpoint {
        utime,
        robot_id: 0,
        mode: Setpoint::POSITION,
        position_in_world_m: TARGET,
        heading_rad: 0.5,
        max_speed_m_s: 0.3,
        ..Default::default()
    }
}

/// What one flight did (in the driver's pose estimate).
struct Flight {
    final_position: Vector3<f64>,
    /// Mean position estimate over the last [`SETTLE_WINDOW_US`] of driver time.
    settled_position: Vector3<f64>,
    final_heading_rad: f64,
    /// Closest approach to the target, m.
    min_distance_m: f64,
    /// Fastest horizontal speed over any 0.4-0.5 s of driver time, m/s.
    max_speed_m_s: f64,
    last_status: Option<RobotStatus>,
    /// Control ticks in which the driver commanded thrust while its link was down.
    pushed_while_down: u64,
    link_down_ticks: u64,
}

/// The end of a flight judged for where the robot settled, µs of driver time. A single final
/// sample of a wall-clock-paced run moves with scheduling jitter on a loaded machine (0.104 m
/// seen once); the mean over the last seconds is what "it holds the waypoint" means.
const SETTLE_WINDOW_US: i64 = 3_000_000;

/// How much longer than asked a flight may go on while it has not settled within
/// [`SETTLED_M`] of the target, µs of driver time. A real-time run on a busy machine is slowed
/// by scheduling (a clean-clone CI with one core kept busy saw 0.168 m after 25 s); the
/// assertions judge where the robot ends up, not how fast the machine got it there.
const MAX_EXTRA_US: i64 = 30_000_000;
/// The settled mean must be this close to the target, m.
const SETTLED_M: f64 = 0.1;

/// Flies `driver` toward [`TARGET`] for `duration_us` of driver time. `now` yields the
/// driver's clock; `pause` is called between steps (a sleep for the real-time runs).
fn fly(
    driver: &mut RobotDriver<DynBackend>,
    duration_us: i64,
    mut now: impl FnMut() -> i64,
    mut pause: impl FnMut(),
) -> Flight {
    let start = now();
    let mut next_sp = start;
    let mut f = Flight {
        final_position: Vector3::zeros(),
        settled_position: Vector3::zeros(),
        final_heading_rad: 0.0,
        min_distance_m: f64::INFINITY,
        max_speed_m_s: 0.0,
        last_status: None,
        pushed_while_down: 0,
        link_down_ticks: 0,
    };
    let target = Vector3::from(TARGET);
    let mut history = std::collections::VecDeque::new();
    let mut t = start;
    let mut window: std::collections::VecDeque<(i64, Vector3<f64>)> =
        std::collections::VecDeque::new();
    let settled = |w: &std::collections::VecDeque<(i64, Vector3<f64>)>| {
        let n = w.len().max(1) as f64;
        let mean = w.iter().fold(Vector3::zeros(), |a, (_, p)| a + p) / n;
        !w.is_empty() && (mean - target).norm() < SETTLED_M
    };
    while t - start < duration_us || (t - start < duration_us + MAX_EXTRA_US && !settled(&window)) {
        t = now();
        if t >= next_sp {
            let _ = driver.handle_setpoint(&setpoint(t));
            next_sp = t + 100_000;
        }
        for m in driver.step(t) {
            match m {
                driver::Outgoing::Status(s) => f.last_status = Some(s),
                driver::Outgoing::Thrust(_)
                    if driver.backend().link().is_some_and(|l| !l.link_up()) =>
                {
                    f.link_down_ticks += 1;
                    if driver.last_thrust_n() != [0.0; 4] {
                        f.pushed_while_down += 1;
                    }
                }
                _ => {}
            }
        }
        if let Some(p) = driver.pose() {
            f.final_position = p.position_in_world_m;
            f.final_heading_rad = p.heading_rad;
            window.push_back((t, p.position_in_world_m));
            while window
                .front()
                .is_some_and(|(t0, _)| t - t0 > SETTLE_WINDOW_US)
            {
                window.pop_front();
            }
            f.min_distance_m = f
                .min_distance_m
                .min((p.position_in_world_m - target).norm());
            // The setpoint's speed cap is horizontal (the vertical one is the controller's own
            // 0.2 m/s), and it caps how fast the robot goes, not the noise of an instantaneous
            // estimate: the horizontal displacement over the last 0.5 s of driver time.
            // Windows never span the link being down or a jump of the estimate (a re-sync
            // after the unplug: more than 5 cm between two steps is not motion).
            let jumped = history.back().is_some_and(|(_, q): &(i64, Vector3<f64>)| {
                (p.position_in_world_m - q).norm() > 0.05
            });
            if jumped || driver.backend().link().is_some_and(|l| !l.link_up()) {
                history.clear();
            }
            history.push_back((t, p.position_in_world_m));
            while history.front().is_some_and(|(t0, _)| t - t0 > 500_000) {
                history.pop_front();
            }
            if let Some((t0, p0)) = history.front() {
                if t - t0 >= 400_000 {
                    let d = p.position_in_world_m - p0;
                    let speed = d.x.hypot(d.y) / ((t - t0) as f64 * 1e-6);
                    f.max_speed_m_s = f.max_speed_m_s.max(speed);
                }
            }
        }
        pause();
    }
    if !window.is_empty() {
        f.settled_position =
            window.iter().fold(Vector3::zeros(), |a, (_, p)| a + p) / window.len() as f64;
    }
    f
}

fn sim_flight() -> Flight {
    let backend = hal::backend::boxed(
        sim_backend::SimUrl::parse("sim://?robot=0&advance=self")
            .unwrap()
            .open()
            .unwrap(),
    );
    let mut driver = RobotDriver::new(backend, DriverConfig::new(0)).unwrap();
    let mut t = 0;
    fly(
        &mut driver,
        25_000_000,
        || {
            t += 10_000;
            t
        },
        || {},
    )
}

fn serial_flight(url: &str) -> (Flight, RobotDriver<DynBackend>) {
    let parsed = hal::backend_url::BackendUrl::parse(url).unwrap();
    let hal::backend_url::BackendUrl::Serial {
        device,
        baud,
        obstacles,
    } = parsed
    else {
        panic!("{url} is not serial");
    };
    let backend = serial_backend::open(&device, baud, obstacles.as_deref()).expect("connect");
    let mut driver = RobotDriver::new(backend, DriverConfig::new(0)).unwrap();
    let t0 = Instant::now();
    let f = fly(
        &mut driver,
        25_000_000,
        || i64::try_from(t0.elapsed().as_micros()).unwrap_or(i64::MAX),
        || std::thread::sleep(Duration::from_millis(10)),
    );
    (f, driver)
}

fn counter(s: &RobotStatus, name: &str) -> i64 {
    s.counter_names
        .iter()
        .position(|n| n == name)
        .and_then(|i| s.counter_values.get(i).copied())
        .unwrap_or_else(|| panic!("no counter {name} in {:?}", s.counter_names))
}

fn assert_like_sim(serial: &Flight, sim: &Flight) {
    let target = Vector3::from(TARGET);
    println!(
        "max horizontal speed: sim {:.3} m/s, serial {:.3} m/s",
        sim.max_speed_m_s, serial.max_speed_m_s
    );
    for (name, f) in [("sim", sim), ("serial", serial)] {
        let d = (f.settled_position - target).norm();
        assert!(d < SETTLED_M, "{name}: settled {d:.3} m from the waypoint");
        let d = (f.final_position - target).norm();
        assert!(d < 0.2, "{name}: ended {d:.3} m from the waypoint");
        assert!(f.max_speed_m_s < 0.45, "{name}: {:.2} m/s", f.max_speed_m_s);
        assert!(
            (f.final_heading_rad - 0.5).abs() < 0.1,
            "{name}: heading {}",
            f.final_heading_rad
        );
    }
    // The serial run is paced by the wall clock (the emulator runs in real time), so scheduling
    // jitter on a loaded machine shifts it a little against the lockstep sim run: 0.124 m seen
    // between final samples with other builds running. Both must still settle within 0.1 m of
    // the waypoint (above), so where they settled is compared.
    let gap = (serial.settled_position - sim.settled_position).norm();
    assert!(
        gap < 0.15,
        "serial settled {gap:.3} m from where sim:// settled"
    );
}

#[test]
fn driver_over_serial_reaches_the_waypoint_like_sim() {
    let sim = sim_flight();
    let emu = Emu::spawn(&["--baud", "921600", "--print", "url"], 1);
    let (serial, driver) = serial_flight(&emu.lines[0]);
    assert_like_sim(&serial, &sim);
    let s = serial.last_status.expect("status published");
    assert_eq!(s.backend, "serial");
    assert_eq!(counter(&s, "serial_crc_errors"), 0);
    assert_eq!(counter(&s, "serial_reconnects"), 0);
    assert!(counter(&s, "serial_frames_ok") > 1000);
    assert!(driver.counters().imu_samples > 500);
}

#[test]
fn driver_over_serial_survives_bit_flips_and_an_unplug() {
    let sim = sim_flight();
    let dir = tempfile::tempdir().unwrap();
    let link_dir = dir.path().to_str().unwrap().to_string();
    let emu = Emu::spawn(
        &[
            "--baud",
            "921600",
            "--print",
            "url",
            "--link-dir",
            &link_dir,
            "--bit-flip-rate",
            "0.001",
            "--seed",
            "3",
            "--unplug",
            "4:1.5",
        ],
        1,
    );
    assert!(
        emu.lines[0].contains("/ttySUR0?baud=921600"),
        "{}",
        emu.lines[0]
    );
    let (serial, driver) = serial_flight(&emu.lines[0]);
    assert_like_sim(&serial, &sim);
    let s = serial.last_status.expect("status published");
    assert!(counter(&s, "serial_crc_errors") > 0);
    assert!(counter(&s, "serial_resyncs") >= counter(&s, "serial_crc_errors"));
    assert!(counter(&s, "serial_disconnects") >= 1);
    assert!(counter(&s, "serial_reconnects") >= 1);
    assert!(counter(&s, "serial_device_watchdog_trips") >= 1);
    // Host failsafe: while the link was down, no control tick commanded thrust.
    assert!(
        serial.link_down_ticks > 10,
        "{} ticks down",
        serial.link_down_ticks
    );
    assert_eq!(serial.pushed_while_down, 0);
    assert!(driver.counters().imu_samples > 500);
}

#[test]
fn wrong_baud_and_missing_robot_fail_clearly() {
    let emu = Emu::spawn(&["--baud", "921600"], 1);
    let e = serial_backend::open(emu.lines[0].as_ref(), 115_200, None)
        .err()
        .expect("115200 against a 921600 robot")
        .to_string();
    assert!(
        e.contains("no valid frame") && e.contains("wrong baud rate"),
        "{e}"
    );
    drop(emu);
    let out = Command::new(shoal_bin())
        .args(["firmware-emu", "--robot-id", "7"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(
        String::from_utf8_lossy(&out.stderr).contains("--robot-id 7 but the world has 3 robot(s)")
    );
}

fn running_as_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("Uid:"))
                .map(|l| l.split_whitespace().nth(1) == Some("0"))
        })
        .unwrap_or(false)
}

#[test]
fn no_permission_on_the_port_is_explained() {
    use std::os::unix::fs::PermissionsExt;
    let pty = serial_protocol::port::PtyDevice::open(115_200).unwrap();
    let root = running_as_root();
    // Root ignores file modes: then the port is root's alone and shoal runs as `nobody`.
    let mode = if root { 0o600 } else { 0o000 };
    std::fs::set_permissions(pty.path(), std::fs::Permissions::from_mode(mode)).unwrap();
    let mut cmd = if root {
        let mut c = Command::new("setpriv");
        c.args(["--reuid", "65534", "--regid", "65534", "--clear-groups"])
            .arg(shoal_bin());
        c
    } else {
        Command::new(shoal_bin())
    };
    let url = format!("serial://{}?baud=115200", pty.path().display());
    let out = cmd
        .args([
            "robot",
            "--id",
            "0",
            "--backend",
            &url,
            "--lcm-url",
            "memq://",
            "--duration-s",
            "0",
        ])
        .output()
        .expect("run shoal robot");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains(&format!(
            "permission denied opening {}",
            pty.path().display()
        )) && err.contains("dialout"),
        "{err}"
    );
}
