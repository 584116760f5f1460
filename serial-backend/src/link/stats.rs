//! A link's counters.

/// Counters of one link (published in `robot_status_t`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    pub bytes_rx: u64,
    pub bytes_tx: u64,
    pub frames_ok: u64,
    pub crc_errors: u64,
    pub framing_errors: u64,
    pub resyncs: u64,
    /// CRC-valid frames that were still unusable (unknown type, wrong length, bad values,
    /// wrong direction).
    pub malformed: u64,
    /// Robot frames missing according to sequence numbers.
    pub seq_lost: u64,
    pub duplicates: u64,
    pub frames_tx: u64,
    /// Queued frames dropped because the port did not take them.
    pub tx_dropped: u64,
    /// Link timeouts: no valid frame for `link_timeout_us`.
    pub timeouts: u64,
    pub handshake_failures: u64,
    pub ack_timeouts: u64,
    pub nacks: u64,
    /// Port closed after an I/O error or end of file.
    pub disconnects: u64,
    /// Returns to Up after a loss.
    pub reconnects: u64,
    pub error_reports: u64,
    /// From the robot's heartbeat: its watchdog trips and the CRC errors it saw.
    pub device_watchdog_trips: u64,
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
