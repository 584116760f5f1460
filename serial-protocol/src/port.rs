//! The operating-system edge: a termios serial port, and pseudo-terminals for the emulator.
//!
//! Ports are opened non-blocking, raw (no echo, no line discipline, 8N1, no flow control);
//! reads and writes never block. [`SerialPort::wait_readable`] is the one call that waits,
//! with an OS timeout (`poll`), for the handshake at open and for the emulator's loop.

use crate::error::{SerialError, SerialResult};
use nix::errno::Errno;
use nix::fcntl::{self, OFlag};
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::stat::Mode;
use nix::sys::termios::{self, BaudRate, ControlFlags, FlushArg, SetArg, SpecialCharacterIndices};
use std::fs::File;
use std::io::{ErrorKind as IoKind, Read, Write};
use std::os::fd::{AsFd, OwnedFd};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The termios constant for a baud rate, if it is a standard one.
pub fn baud_rate(baud: u32) -> Option<BaudRate> {
    use BaudRate::*;
    Some(match baud {
        300 => B300,
        600 => B600,
        1200 => B1200,
        2400 => B2400,
        4800 => B4800,
        9600 => B9600,
        19_200 => B19200,
        38_400 => B38400,
        57_600 => B57600,
        115_200 => B115200,
        230_400 => B230400,
        460_800 => B460800,
        500_000 => B500000,
        576_000 => B576000,
        921_600 => B921600,
        1_000_000 => B1000000,
        1_152_000 => B1152000,
        1_500_000 => B1500000,
        2_000_000 => B2000000,
        2_500_000 => B2500000,
        3_000_000 => B3000000,
        3_500_000 => B3500000,
        4_000_000 => B4000000,
        _ => return None,
    })
}

/// The numeric rate of a termios constant (inverse of [`baud_rate`]).
pub fn baud_value(rate: BaudRate) -> Option<u32> {
    [
        300, 600, 1200, 2400, 4800, 9600, 19_200, 38_400, 57_600, 115_200, 230_400, 460_800,
        500_000, 576_000, 921_600, 1_000_000, 1_152_000, 1_500_000, 2_000_000, 2_500_000,
        3_000_000, 3_500_000, 4_000_000,
    ]
    .into_iter()
    .find(|b| baud_rate(*b) == Some(rate))
}

/// Puts a tty in raw 8N1 mode at `baud`. VMIN = 1, VTIME = 0: with `O_NONBLOCK` a read
/// then fails with `EAGAIN` when nothing is there and returns 0 only at a hang-up
/// (VMIN = 0 would return 0 for both).
fn make_raw(fd: impl AsFd, baud: BaudRate) -> nix::Result<()> {
    let mut t = termios::tcgetattr(&fd)?;
    termios::cfmakeraw(&mut t);
    t.control_flags |= ControlFlags::CLOCAL | ControlFlags::CREAD | ControlFlags::CS8;
    t.control_flags &= !(ControlFlags::CSTOPB | ControlFlags::PARENB | ControlFlags::CRTSCTS);
    t.control_chars[SpecialCharacterIndices::VMIN as usize] = 1;
    t.control_chars[SpecialCharacterIndices::VTIME as usize] = 0;
    termios::cfsetspeed(&mut t, baud)?;
    termios::tcsetattr(&fd, SetArg::TCSANOW, &t)
}

fn poll_readable(fd: impl AsFd, timeout: Duration) -> nix::Result<bool> {
    let ms = u16::try_from(timeout.as_millis()).unwrap_or(u16::MAX);
    let mut fds = [PollFd::new(fd.as_fd(), PollFlags::POLLIN)];
    match nix::poll::poll(&mut fds, PollTimeout::from(ms)) {
        Ok(0) => Ok(false),
        Ok(_) => Ok(true),
        Err(Errno::EINTR) => Ok(false),
        Err(e) => Err(e),
    }
}

/// A host-side serial port.
#[derive(Debug)]
pub struct SerialPort {
    file: File,
    path: PathBuf,
    baud: u32,
}

impl SerialPort {
    /// Opens `path` raw at `baud`, discarding anything already buffered.
    pub fn open(path: &Path, baud: u32) -> SerialResult<Self> {
        let rate = baud_rate(baud).ok_or(SerialError::UnsupportedBaud { baud })?;
        let flags = OFlag::O_RDWR | OFlag::O_NOCTTY | OFlag::O_NONBLOCK | OFlag::O_CLOEXEC;
        let fd: OwnedFd = fcntl::open(path, flags, Mode::empty()).map_err(|e| {
            let path = path.to_path_buf();
            match e {
                Errno::ENOENT | Errno::ENXIO | Errno::ENODEV => SerialError::NoSuchDevice { path },
                Errno::EACCES | Errno::EPERM => SerialError::PermissionDenied { path },
                Errno::EBUSY => SerialError::Busy { path },
                other => SerialError::Io {
                    path,
                    what: "open",
                    source: std::io::Error::from(other),
                },
            }
        })?;
        make_raw(&fd, rate).map_err(|e| match e {
            Errno::ENOTTY | Errno::EINVAL => SerialError::NotATty {
                path: path.to_path_buf(),
            },
            other => SerialError::Io {
                path: path.to_path_buf(),
                what: "configure (termios)",
                source: std::io::Error::from(other),
            },
        })?;
        let _ = termios::tcflush(&fd, FlushArg::TCIOFLUSH);
        Ok(Self {
            file: File::from(fd),
            path: path.to_path_buf(),
            baud,
        })
    }

    /// The device path the port was opened with (as given, not resolved).
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The baud rate the port was opened at.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// Appends every byte that is available now to `buf`; returns how many.
    /// End of file or `EIO` (the device went away) is [`SerialError::LinkDown`].
    pub fn read_available(&mut self, buf: &mut Vec<u8>) -> SerialResult<usize> {
        read_available(&mut self.file, &self.path, buf)
    }

    /// Writes as much of `data` as the driver takes now; returns how many bytes.
    pub fn write_some(&mut self, data: &[u8]) -> SerialResult<usize> {
        write_some(&mut self.file, &self.path, data)
    }

    /// Waits up to `timeout` for bytes to read (an OS timeout, at the edge).
    pub fn wait_readable(&self, timeout: Duration) -> SerialResult<bool> {
        poll_readable(&self.file, timeout).map_err(|e| SerialError::Io {
            path: self.path.clone(),
            what: "poll",
            source: e.into(),
        })
    }
}

fn read_available(file: &mut File, path: &Path, buf: &mut Vec<u8>) -> SerialResult<usize> {
    let mut chunk = [0u8; 1024];
    let mut total = 0;
    loop {
        match file.read(&mut chunk) {
            Ok(0) => {
                if total > 0 {
                    return Ok(total);
                }
                return Err(SerialError::LinkDown {
                    path: path.to_path_buf(),
                    reason: "end of file (device closed)".into(),
                });
            }
            Ok(n) => {
                buf.extend_from_slice(chunk.get(..n).unwrap_or(&[]));
                total += n;
                if n < chunk.len() {
                    return Ok(total);
                }
            }
            Err(e) if e.kind() == IoKind::WouldBlock => return Ok(total),
            Err(e) if e.kind() == IoKind::Interrupted => {}
            Err(e) => {
                return Err(SerialError::LinkDown {
                    path: path.to_path_buf(),
                    reason: format!("read: {e}"),
                })
            }
        }
    }
}

fn write_some(file: &mut File, path: &Path, data: &[u8]) -> SerialResult<usize> {
    let mut done = 0;
    while let Some(rest) = data.get(done..).filter(|r| !r.is_empty()) {
        match file.write(rest) {
            Ok(0) => break,
            Ok(n) => done += n,
            Err(e) if e.kind() == IoKind::WouldBlock => break,
            Err(e) if e.kind() == IoKind::Interrupted => {}
            Err(e) => {
                return Err(SerialError::LinkDown {
                    path: path.to_path_buf(),
                    reason: format!("write: {e}"),
                })
            }
        }
    }
    Ok(done)
}

/// The robot side of a pseudo-terminal pair, for the firmware emulator.
///
/// The host opens [`PtyDevice::path`] like any serial port. The emulator keeps the slave
/// end open itself so that the master never sees a hang-up while no host is attached
/// (bytes written then wait in the tty buffer, and are flushed by the host's open).
/// A pty carries bytes as fast as they are written whatever the baud rate: pacing to the
/// baud rate is the emulator's job.
#[derive(Debug)]
pub struct PtyDevice {
    master: File,
    _slave: OwnedFd,
    path: PathBuf,
    baud: u32,
}

impl PtyDevice {
    /// A new pty pair in raw mode at `baud` (the rate the host must also set).
    pub fn open(baud: u32) -> SerialResult<Self> {
        let rate = baud_rate(baud).ok_or(SerialError::UnsupportedBaud { baud })?;
        let pair =
            nix::pty::openpty(None, None).map_err(|e| SerialError::Pty(format!("openpty: {e}")))?;
        make_raw(&pair.slave, rate).map_err(|e| SerialError::Pty(format!("raw mode: {e}")))?;
        let path = nix::unistd::ttyname(&pair.slave)
            .map_err(|e| SerialError::Pty(format!("ttyname: {e}")))?;
        let flags = fcntl::fcntl(&pair.master, fcntl::FcntlArg::F_GETFL)
            .map_err(|e| SerialError::Pty(format!("F_GETFL: {e}")))?;
        let flags = OFlag::from_bits_truncate(flags) | OFlag::O_NONBLOCK;
        fcntl::fcntl(&pair.master, fcntl::FcntlArg::F_SETFL(flags))
            .map_err(|e| SerialError::Pty(format!("F_SETFL: {e}")))?;
        Ok(Self {
            master: File::from(pair.master),
            _slave: pair.slave,
            path,
            baud,
        })
    }

    /// The slave device path (`/dev/pts/N`) the host opens.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The baud rate the emulated robot runs at.
    pub fn baud(&self) -> u32 {
        self.baud
    }

    /// The baud rate the host last configured on its end (a pty pair shares one termios),
    /// if it is a standard one.
    pub fn host_baud(&self) -> Option<u32> {
        let t = termios::tcgetattr(&self.master).ok()?;
        baud_value(termios::cfgetospeed(&t))
    }

    /// Bytes the host wrote, appended to `buf`.
    pub fn read_available(&mut self, buf: &mut Vec<u8>) -> SerialResult<usize> {
        match read_available(&mut self.master, &self.path, buf) {
            // With our own slave fd open the master cannot hang up; treat EIO as "nothing".
            Err(SerialError::LinkDown { .. }) => Ok(0),
            other => other,
        }
    }

    /// Writes what the tty buffer takes now (the rest is lost, like a UART nobody reads).
    pub fn write_some(&mut self, data: &[u8]) -> SerialResult<usize> {
        write_some(&mut self.master, &self.path, data)
    }

    /// Waits up to `timeout` for host bytes.
    pub fn wait_readable(&self, timeout: Duration) -> SerialResult<bool> {
        poll_readable(&self.master, timeout).map_err(|e| SerialError::Pty(format!("poll: {e}")))
    }
}

impl AsFd for PtyDevice {
    fn as_fd(&self) -> std::os::fd::BorrowedFd<'_> {
        self.master.as_fd()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn baud_table_round_trips() {
        for b in [9600, 115_200, 921_600, 4_000_000] {
            assert_eq!(baud_rate(b).and_then(baud_value), Some(b));
        }
        assert_eq!(baud_rate(123_456), None);
    }

    #[test]
    fn open_errors_are_clear() {
        let e = SerialPort::open(Path::new("/dev/does-not-exist-shoal"), 115_200).unwrap_err();
        assert!(matches!(e, SerialError::NoSuchDevice { .. }), "{e}");
        let e = SerialPort::open(Path::new("/dev/null"), 115_200).unwrap_err();
        assert!(matches!(e, SerialError::NotATty { .. }), "{e}");
        let e = SerialPort::open(Path::new("/dev/null"), 12_345).unwrap_err();
        assert!(
            matches!(e, SerialError::UnsupportedBaud { baud: 12_345 }),
            "{e}"
        );
    }

    #[test]
    fn pty_carries_bytes_both_ways_and_shares_the_baud() {
        let mut dev = PtyDevice::open(921_600).unwrap();
        let mut host = SerialPort::open(dev.path(), 115_200).unwrap();
        assert_eq!(dev.host_baud(), Some(115_200));
        assert_eq!(host.write_some(&[1, 0, 2, 0xFF]).unwrap(), 4);
        assert!(dev.wait_readable(Duration::from_secs(5)).unwrap());
        let mut got = Vec::new();
        while got.len() < 4 && dev.wait_readable(Duration::from_secs(5)).unwrap() {
            dev.read_available(&mut got).unwrap();
        }
        assert_eq!(got, vec![1, 0, 2, 0xFF]);
        dev.write_some(&[9, 8, 7]).unwrap();
        let mut back = Vec::new();
        while back.len() < 3 && host.wait_readable(Duration::from_secs(5)).unwrap() {
            host.read_available(&mut back).unwrap();
        }
        assert_eq!(back, vec![9, 8, 7]);
    }
}
