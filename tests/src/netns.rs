//! Private network namespaces for udpm tests (owned by the bus task).
//!
//! LCM multicast traffic in tests must never reach a real network. Every udpm test runs in a
//! fresh network namespace created by the test itself (`unshare -n`), whose only interface is a
//! loopback with multicast enabled and a `224.0.0.0/4` route, and every udpm URL carries
//! `ttl=0`.
//!
//! Two entry points:
//! - [`run_isolated`]: a `#[test]` body that needs udpm. Outside a namespace it re-executes the
//!   current test binary under `unshare -n` for just this test (`--exact <name>`), relays the
//!   child's output and asserts it passed; inside (marked by [`MARKER_ENV`]) it runs the body.
//! - [`shell`]: runs a shell script (Python peers, `lcm-logger`, the `shoal` binary, ...) in a
//!   fresh namespace and returns its output. Scripts mentioning a udpm URL without `ttl=0` are
//!   refused.
//!
//! ```no_run
//! #[test]
//! fn udpm_roundtrip() {
//!     shoal_tests::netns::run_isolated("udpm_roundtrip", || {
//!         let url = shoal_tests::netns::TEST_UDPM_URL; // ttl=0
//!         // ... bus::Lcm::new(url) ...
//!     });
//! }
//! ```

use std::fmt;
use std::path::Path;
use std::process::{Command, ExitStatus, Output};

/// Set (to `1`) in every process started inside a shoal namespace.
// channel-literal: an environment variable, not a channel
pub const MARKER_ENV: &str = "SHOAL_NETNS";

/// The udpm URL tests use: liblcm's default group and port, never leaving the host.
pub const TEST_UDPM_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Brings up multicast on the namespace's loopback.
pub const MULTICAST_SETUP: &str =
    "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo";

/// Why a namespace could not be used.
pub struct NetnsError(String);

impl fmt::Display for NetnsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for NetnsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for NetnsError {}

/// `Result` with [`NetnsError`].
pub type Result<T> = std::result::Result<T, NetnsError>;

/// True inside a namespace made by this module.
pub fn inside() -> bool {
    std::env::var_os(MARKER_ENV).is_some_and(|v| v == "1")
}

/// Checks that `url` is a udpm URL with `ttl=0` (other providers pass).
///
/// ```
/// use shoal_tests::netns::check_udpm_url;
/// assert!(check_udpm_url("udpm://239.255.76.67:7667?ttl=0").is_ok());
/// assert!(check_udpm_url("udpm://239.255.76.67:7667").is_err());
/// assert!(check_udpm_url("udpm://239.255.76.67:7667?ttl=1").is_err());
/// assert!(check_udpm_url("memq://").is_ok());
/// ```
pub fn check_udpm_url(url: &str) -> Result<()> {
    let Some(rest) = url.strip_prefix("udpm://") else {
        return Ok(());
    };
    let query = rest.split_once('?').map_or("", |(_, q)| q);
    let ttls: Vec<&str> = query
        .split('&')
        .filter_map(|kv| kv.strip_prefix("ttl="))
        .collect();
    if ttls == ["0"] {
        Ok(())
    } else {
        Err(NetnsError(format!(
            "refusing udpm URL `{url}`: tests must use ttl=0 (e.g. {TEST_UDPM_URL})"
        )))
    }
}

/// Every `udpm://...` URL in `text` (up to whitespace or a quote).
fn udpm_urls(text: &str) -> Vec<&str> {
    let mut out = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("udpm://") {
        let tail = &rest[i..];
        let end = tail
            .find(|c: char| c.is_whitespace() || "'\"`;)|<>".contains(c))
            .unwrap_or(tail.len());
        out.push(&tail[..end]);
        rest = &tail[end..];
    }
    out
}

/// The output of a command run in a namespace.
#[derive(Debug)]
pub struct ShellOutput {
    /// How the command exited.
    pub status: ExitStatus,
    /// Its standard output, lossily decoded as UTF-8.
    pub stdout: String,
    /// Its standard error, lossily decoded as UTF-8.
    pub stderr: String,
}

impl ShellOutput {
    fn from_output(o: Output) -> Self {
        Self {
            status: o.status,
            stdout: String::from_utf8_lossy(&o.stdout).into_owned(),
            stderr: String::from_utf8_lossy(&o.stderr).into_owned(),
        }
    }

    /// True if the command exited 0.
    pub fn success(&self) -> bool {
        self.status.success()
    }

    /// Panics with both streams unless the command exited 0 (for tests).
    pub fn assert_success(&self) -> &Self {
        assert!(
            self.success(),
            "namespace command failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
            self.status,
            self.stdout,
            self.stderr
        );
        self
    }
}

/// A command that runs `argv` in a fresh namespace after `setup`, with the marker set and
/// `LCM_DEFAULT_URL` pointing at [`TEST_UDPM_URL`]. `unshare -n` needs root; otherwise an
/// unprivileged user namespace (`unshare -r -n`) is used.
fn namespace_command(setup: &str, argv: &[&std::ffi::OsStr], envs: &[(&str, &str)]) -> Command {
    let privileged = is_root();
    let mut cmd = Command::new("unshare");
    if !privileged {
        cmd.arg("-r");
    }
    cmd.args(["-n", "--", "sh", "-c"])
        .arg(format!("{setup} && exec \"$@\""))
        .arg("sh")
        .args(argv)
        .env(MARKER_ENV, "1")
        .env("LCM_DEFAULT_URL", TEST_UDPM_URL);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd
}

fn is_root() -> bool {
    // /proc/self/status: "Uid:\t<real>\t<effective>..."
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            s.lines()
                .find_map(|l| l.strip_prefix("Uid:"))
                .and_then(|u| u.split_whitespace().nth(1).map(|e| e == "0"))
        })
        .unwrap_or(false)
}

/// Runs `script` with `sh -c` in a fresh namespace with multicast on loopback.
pub fn shell(script: &str) -> Result<ShellOutput> {
    shell_with(script, &[], None)
}

/// [`shell`] with extra environment variables and an optional working directory.
pub fn shell_with(script: &str, envs: &[(&str, &str)], dir: Option<&Path>) -> Result<ShellOutput> {
    for url in udpm_urls(script) {
        check_udpm_url(url)?;
    }
    for (_, v) in envs {
        for url in udpm_urls(v) {
            check_udpm_url(url)?;
        }
    }
    let argv = ["sh".as_ref(), "-c".as_ref(), script.as_ref()];
    let mut cmd = namespace_command(MULTICAST_SETUP, &argv, envs);
    if let Some(d) = dir {
        cmd.current_dir(d);
    }
    cmd.output()
        .map(ShellOutput::from_output)
        .map_err(|e| NetnsError(format!("could not run unshare (install util-linux): {e}")))
}

/// Runs `body` inside a private namespace with multicast on loopback. See the module docs.
///
/// `test_name` is the test's path inside its binary (`my_test`, or `module::my_test`), as
/// `cargo test -- --exact` expects. Panics (failing the test) if the child does not run exactly
/// that one test successfully.
pub fn run_isolated(test_name: &str, body: impl FnOnce()) {
    run_isolated_with_setup(test_name, MULTICAST_SETUP, body);
}

/// [`run_isolated`] with a custom namespace setup script (e.g. `ip link set lo up` only, to
/// test what happens without a multicast route).
pub fn run_isolated_with_setup(test_name: &str, setup: &str, body: impl FnOnce()) {
    if inside() {
        body();
        return;
    }
    // libtest names each test thread after the test: catch a wrong `test_name` early.
    if let Some(current) = std::thread::current().name() {
        assert!(
            current == "main" || current == test_name,
            "run_isolated called with `{test_name}` from test `{current}`"
        );
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => panic!("cannot find the test binary to re-execute: {e}"),
    };
    let argv = [
        exe.as_os_str(),
        test_name.as_ref(),
        "--exact".as_ref(),
        "--nocapture".as_ref(),
        "--test-threads=1".as_ref(),
    ];
    let out = match namespace_command(setup, &argv, &[]).output() {
        Ok(o) => ShellOutput::from_output(o),
        Err(e) => panic!("could not run unshare (install util-linux): {e}"),
    };
    // Relay the child's output so it shows with the parent's test result.
    print!("{}", out.stdout);
    eprint!("{}", out.stderr);
    assert!(
        out.success(),
        "`{test_name}` failed inside its network namespace ({})",
        out.status
    );
    assert!(
        out.stdout.contains("test result: ok. 1 passed"),
        "`{test_name}` did not run inside the namespace (wrong name?)"
    );
}

/// Datagrams this network namespace's kernel dropped on receive so far (`/proc/net/snmp`,
/// `Udp: InErrors`, which includes `RcvbufErrors`: a full socket buffer). A test over udpm
/// that compares what a peer received with what was sent may only accept a shortfall the
/// kernel accounts for; 0 when the counters cannot be read.
pub fn udp_receive_drops() -> u64 {
    let Ok(text) = std::fs::read_to_string("/proc/net/snmp") else {
        return 0;
    };
    let mut udp = text.lines().filter(|l| l.starts_with("Udp:"));
    let (Some(names), Some(values)) = (udp.next(), udp.next()) else {
        return 0;
    };
    names
        .split_whitespace()
        .zip(values.split_whitespace())
        .find(|(n, _)| *n == "InErrors")
        .and_then(|(_, v)| v.parse().ok())
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_udpm_urls_in_scripts() {
        let s = "python peer.py 'udpm://239.255.76.67:7667?ttl=0' && lcm-logger --lcm-url=udpm://239.255.1.1:7000?ttl=0&recv_buf_size=1 x";
        assert_eq!(
            udpm_urls(s),
            [
                "udpm://239.255.76.67:7667?ttl=0",
                "udpm://239.255.1.1:7000?ttl=0&recv_buf_size=1"
            ]
        );
        assert!(udpm_urls(s).iter().all(|u| check_udpm_url(u).is_ok()));
        assert!(check_udpm_url("udpm://239.255.1.1:7000?ttl=0&ttl=1").is_err());
        assert!(check_udpm_url("udpm://").is_err());
    }

    #[test]
    fn shell_refuses_ttl_other_than_zero() {
        let err = shell("echo udpm://239.255.76.67:7667?ttl=1").unwrap_err();
        assert!(err.to_string().contains("ttl=0"));
        let err = shell_with(
            "true",
            &[("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667")],
            None,
        )
        .unwrap_err();
        assert!(err.to_string().contains("refusing"));
    }

    #[test]
    fn shell_runs_in_a_private_namespace() {
        let out = shell(
            "ip route show; ip -o link show; echo \"marker=$SHOAL_NETNS url=$LCM_DEFAULT_URL\"",
        )
        .unwrap();
        out.assert_success();
        assert!(out.stdout.contains("224.0.0.0/4 dev lo"), "{}", out.stdout);
        // Only loopback exists in the new namespace.
        let links: Vec<&str> = out.stdout.lines().filter(|l| l.contains(": <")).collect();
        assert_eq!(links.len(), 1, "{links:?}");
        assert!(links[0].contains("lo:") && links[0].contains("MULTICAST"));
        assert!(out
            .stdout
            .contains(&format!("marker=1 url={TEST_UDPM_URL}")));
    }
}
