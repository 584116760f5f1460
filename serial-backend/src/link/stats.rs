//! A link's counters.

/// Counters of one link (published in `robot_status_t`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// Bytes read from the port.
    pub bytes_rx: u64,
    /// Bytes written to the port.
    pub bytes_tx: u64,
    /// Frames received that passed COBS, length and CRC checks.
    pub frames_ok: u64,
    /// Frames received whose CRC did not match.
    pub crc_errors: u64,
    /// Received segments that were not valid COBS, too short or too long.
    pub framing_errors: u64,
    /// Times received bytes were thrown away up to the next delimiter
    /// (`crc_errors + framing_errors`).
    pub resyncs: u64,
    /// CRC-valid frames that were still unusable (unknown type, wrong length, a host → robot
    /// type coming back). Values out of range are counted by the backend, not here.
    pub malformed: u64,
    /// Robot frames missing according to sequence numbers.
    pub seq_lost: u64,
    /// Robot frames dropped because their `seq` was a repeat.
    pub duplicates: u64,
    /// Frames queued for sending, any type (those later counted in `tx_dropped` included).
    pub frames_tx: u64,
    /// Queued frames dropped because the port did not take them.
    pub tx_dropped: u64,
    /// Link timeouts: no valid frame for `link_timeout_us`.
    pub timeouts: u64,
    /// Handshakes that failed: no matching `HELLO_ACK` within `handshake_timeout_us`, another
    /// major version, or the wrong link role.
    pub handshake_failures: u64,
    /// Commands neither ACKed nor NACKed within `ack_timeout_us` (never resent).
    pub ack_timeouts: u64,
    /// `NACK`s received: commands the robot refused.
    pub nacks: u64,
    /// Port closed after an I/O error or end of file.
    pub disconnects: u64,
    /// Returns to Up after a loss.
    pub reconnects: u64,
    /// `ERROR_REPORT`s received.
    pub error_reports: u64,
    /// The robot's watchdog trips, from the increases of its heartbeat's counter.
    pub device_watchdog_trips: u64,
    /// CRC errors the robot found in what the host sent, from the increases of its
    /// heartbeat's counter.
    pub device_rx_crc_errors: u64,
}

impl LinkStats {
    /// (name, value) pairs, each name prefixed with `prefix`.
    pub fn named(&self, prefix: &str) -> Vec<(String, u64)> {
        [
            ("frames_ok", self.frames_ok),
            ("crc_errors", self.crc_errors),
            ("framing_errors", self.framing_errors),
            ("resyncs", self.resyncs),
            ("malformed", self.malformed),
            ("seq_lost", self.seq_lost),
            ("duplicates", self.duplicates),
            ("timeouts", self.timeouts),
            ("handshake_failures", self.handshake_failures),
            ("ack_timeouts", self.ack_timeouts),
            ("nacks", self.nacks),
            ("disconnects", self.disconnects),
            ("reconnects", self.reconnects),
            ("tx_dropped", self.tx_dropped),
            ("error_reports", self.error_reports),
            ("device_watchdog_trips", self.device_watchdog_trips),
            ("device_rx_crc_errors", self.device_rx_crc_errors),
            ("bytes_rx", self.bytes_rx),
            ("bytes_tx", self.bytes_tx),
        ]
        .into_iter()
        .map(|(n, v)| (format!("{prefix}{n}"), v))
        .collect()
    }
}
