//! A link's timing and which device it expects.

use serial_protocol::protocol::link_role;

/// Timing of a link, µs of the caller's clock.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkConfig {
    /// Give up a handshake after this long. Default 1 s.
    pub handshake_timeout_us: i64,
    /// `HELLO` repeat period while handshaking. Default 100 ms.
    pub hello_period_us: i64,
    /// Link lost when no valid frame arrived for this long. Default 500 ms (5 robot heartbeats).
    pub link_timeout_us: i64,
    /// Host heartbeat period. Default 100 ms.
    pub heartbeat_period_us: i64,
    /// A command not acknowledged within this long counts as an ack timeout. Default 200 ms.
    pub ack_timeout_us: i64,
    /// First reconnect delay; doubled after each failure up to `backoff_max_us`. Default 100 ms.
    pub backoff_initial_us: i64,
    /// Default 2 s.
    pub backoff_max_us: i64,
    /// Watchdog the host asks the robot to use, ms. Default 300.
    pub watchdog_ms: u16,
    /// Unsent bytes kept before the oldest queued frames are dropped. Default 2048.
    pub max_tx_backlog_bytes: usize,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            handshake_timeout_us: 1_000_000,
            hello_period_us: 100_000,
            link_timeout_us: 500_000,
            heartbeat_period_us: 100_000,
            ack_timeout_us: 200_000,
            backoff_initial_us: 100_000,
            backoff_max_us: 2_000_000,
            watchdog_ms: 300,
            max_tx_backlog_bytes: 2048,
        }
    }
}

/// Which device a link expects at the other end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The onboard controller (`link_role::CONTROLLER`).
    Controller,
    /// The obstacle-only link (`link_role::OBSTACLES`).
    Obstacles,
}

impl Role {
    pub(crate) fn code(self) -> u8 {
        match self {
            Role::Controller => link_role::CONTROLLER,
            Role::Obstacles => link_role::OBSTACLES,
        }
    }
    pub(crate) fn name(code: u8) -> &'static str {
        match code {
            link_role::CONTROLLER => "controller",
            link_role::OBSTACLES => "obstacle",
            _ => "unknown",
        }
    }
}
