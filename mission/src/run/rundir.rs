//! Run directories (`shoal run --out`, `shoal eval --out`): never mixed, never followed.
//!
//! - A directory that holds anything (other than a stale lock file) is refused unless `force`:
//!   a new run never silently overwrites, or mixes with, an earlier one.
//! - With `force`, the new run is written into a temporary sibling (`.<name>.tmp-XXXXXX`) and
//!   renamed into place at the end, replacing the old directory whole; until then the old one
//!   stays as it was (a forced run that fails leaves it untouched).
//! - `<dir>/.shoal.lock` is held with `flock` for the whole run, so a second writer into the
//!   same directory fails at once; the lock dies with its process, so a killed run leaves no
//!   lock that blocks anything (the file itself is ignored by the emptiness check).
//! - Every file of the run is created with `O_CREAT | O_EXCL` ([`RunDir::create_file`]): a
//!   symlink (or anything else) planted in the directory is never followed nor overwritten.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

use crate::Context;
use nix::fcntl::{Flock, FlockArg};

/// The lock file inside a run directory.
pub const LOCK_FILE: &str = ".shoal.lock";

/// A run directory being written.
#[derive(Debug)]
pub struct RunDir {
    /// Where the run ends up (`--out`).
    target: PathBuf,
    /// With `force`: the temporary sibling written instead, renamed to `target` at the end.
    staging: Option<tempfile::TempDir>,
    /// The lock on `target/.shoal.lock` (released when dropped).
    lock: Option<Flock<File>>,
}

impl RunDir {
    /// Creates (or, with `force`, prepares to replace) the run directory `target` and locks it.
    pub fn create(target: &Path, force: bool) -> crate::Result<Self> {
        let Some(name) = target.file_name().and_then(|n| n.to_str()) else {
            fail!(
                RunDir,
                "{}: not usable as a run directory (give a directory name)",
                target.display()
            );
        };
        if std::fs::symlink_metadata(target).is_ok() && !target.is_dir() {
            fail!(
                RunDir,
                "{}: exists and is not a directory",
                target.display()
            );
        }
        std::fs::create_dir_all(target)
            .with_context(|| format!("creating run directory {}", target.display()))?;
        let lock = lock(target)?;
        let staging = if force {
            let parent = match target.parent() {
                Some(p) if !p.as_os_str().is_empty() => p,
                _ => Path::new("."),
            };
            let tmp = tempfile::Builder::new()
                .prefix(&format!(".{name}.tmp-"))
                .tempdir_in(parent)
                .with_context(|| {
                    format!("creating a temporary directory in {}", parent.display())
                })?;
            // tempfile makes it private (0700); a run directory is an ordinary directory.
            std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o755))
                .with_context(|| format!("setting permissions of {}", tmp.path().display()))?;
            Some(tmp)
        } else {
            let mut entries = std::fs::read_dir(target)
                .with_context(|| format!("reading run directory {}", target.display()))?;
            let other = entries.find_map(|e| {
                e.ok()
                    .map(|e| e.file_name())
                    .filter(|n| n.as_os_str() != LOCK_FILE)
            });
            if let Some(other) = other {
                fail!(
                    RunDir,
                    "{} is not empty (it holds {} from an earlier run?): give --force to \
                     replace it whole, or another --out",
                    target.display(),
                    Path::new(&other).display()
                );
            }
            None
        };
        Ok(Self {
            target: target.to_path_buf(),
            staging,
            lock: Some(lock),
        })
    }

    /// Where the run's files are written now.
    pub fn path(&self) -> &Path {
        self.staging.as_ref().map_or(&self.target, |t| t.path())
    }

    /// Where the run ends up.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Creates `name` in the directory; fails if anything (a file, a symlink) is there.
    pub fn create_file(&self, name: &str) -> crate::Result<File> {
        let path = self.path().join(name);
        OpenOptions::new()
            .write(true)
            .create_new(true)
            .custom_flags(nix::libc::O_NOFOLLOW | nix::libc::O_CLOEXEC)
            .open(&path)
            .with_context(|| format!("creating {}", self.target.join(name).display()))
    }

    /// Writes `bytes` to a new file `name` (see [`Self::create_file`]).
    pub fn write(&self, name: &str, bytes: &[u8]) -> crate::Result<PathBuf> {
        let mut f = self.create_file(name)?;
        f.write_all(bytes)
            .and_then(|()| f.flush())
            .with_context(|| format!("writing {}", self.target.join(name).display()))?;
        Ok(self.target.join(name))
    }

    /// Ends the run: unlocks, and with `force` puts the new directory in place of the old.
    pub fn finish(mut self) -> crate::Result<PathBuf> {
        match self.staging.take() {
            None => {
                let _ = std::fs::remove_file(self.target.join(LOCK_FILE));
                self.lock = None;
            }
            Some(staging) => {
                let parent = staging.path().parent().unwrap_or(Path::new("."));
                let name = self
                    .target
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                // The old directory (with our lock in it) goes into a reserved trash directory,
                // removed at the end of this function.
                let trash = tempfile::Builder::new()
                    .prefix(&format!(".{name}.old-"))
                    .tempdir_in(parent)
                    .with_context(|| {
                        format!("creating a temporary directory in {}", parent.display())
                    })?;
                std::fs::rename(&self.target, trash.path().join("old")).with_context(|| {
                    format!("moving the old {} out of the way", self.target.display())
                })?;
                let new = staging.keep();
                std::fs::rename(&new, &self.target).with_context(|| {
                    format!(
                        "renaming {} to {} (the old run is in {})",
                        new.display(),
                        self.target.display(),
                        trash.path().join("old").display()
                    )
                })?;
                self.lock = None;
                trash
                    .close()
                    .with_context(|| format!("removing the old {}", self.target.display()))?;
            }
        }
        Ok(self.target.clone())
    }
}

impl Drop for RunDir {
    fn drop(&mut self) {
        // An unfinished run: the staging directory (if any) goes with its TempDir; a direct
        // run keeps what it wrote, and the lock file goes.
        if self.lock.is_some() && self.staging.is_none() {
            let _ = std::fs::remove_file(self.target.join(LOCK_FILE));
        }
    }
}

/// Locks `dir/.shoal.lock` (created if needed, never through a symlink), without waiting.
fn lock(dir: &Path) -> crate::Result<Flock<File>> {
    let path = dir.join(LOCK_FILE);
    let file = OpenOptions::new()
        .read(true)
        .write(true)
        .create(true)
        .truncate(false)
        .custom_flags(nix::libc::O_NOFOLLOW | nix::libc::O_CLOEXEC)
        .open(&path)
        .with_context(|| format!("opening the lock file {}", path.display()))?;
    match Flock::lock(file, FlockArg::LockExclusiveNonblock) {
        Ok(l) => Ok(l),
        Err((_, nix::errno::Errno::EWOULDBLOCK)) => fail!(
            RunDir,
            "{}: another shoal is writing into this directory (it holds {}); wait for it or \
             give another --out",
            dir.display(),
            path.display()
        ),
        Err((_, e)) => fail!(RunDir, "locking {}: {e}", path.display()),
    }
}

/// Writes `bytes` to `path` (created or truncated), refusing to follow a symlink there.
pub fn write_file(path: &Path, bytes: &[u8]) -> crate::Result<()> {
    let mut f = OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .custom_flags(nix::libc::O_NOFOLLOW | nix::libc::O_CLOEXEC)
        .open(path)
        .with_context(|| format!("writing {}", path.display()))?;
    f.write_all(bytes)
        .and_then(|()| f.flush())
        .with_context(|| format!("writing {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_non_empty_directory_is_refused_and_forced_replaced_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("r");
        std::fs::create_dir(&out).unwrap();
        std::fs::write(out.join("old.txt"), "old").unwrap();
        let e = RunDir::create(&out, false).unwrap_err().to_string();
        assert!(e.contains("not empty") && e.contains("--force"), "{e}");
        assert!(out.join("old.txt").exists());
        let d = RunDir::create(&out, true).unwrap();
        assert_ne!(d.path(), out.as_path());
        d.write("new.txt", b"new").unwrap();
        assert!(out.join("old.txt").exists(), "old run kept until the end");
        d.finish().unwrap();
        assert!(!out.join("old.txt").exists());
        assert_eq!(std::fs::read(out.join("new.txt")).unwrap(), b"new");
        let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "no temporary sibling left: {left:?}");
    }

    #[test]
    fn a_second_writer_fails_and_a_stale_lock_file_does_not_block() {
        let tmp = tempfile::tempdir().unwrap();
        let out = tmp.path().join("r");
        let first = RunDir::create(&out, false).unwrap();
        for force in [false, true] {
            let e = RunDir::create(&out, force).unwrap_err().to_string();
            assert!(e.contains("another shoal"), "{e}");
        }
        drop(first);
        // A lock file nobody holds (a killed run) neither blocks nor counts as content.
        std::fs::write(out.join(LOCK_FILE), "").unwrap();
        let d = RunDir::create(&out, false).unwrap();
        assert_eq!(d.path(), out.as_path());
        d.finish().unwrap();
        assert!(!out.join(LOCK_FILE).exists());
    }

    #[test]
    fn planted_symlinks_are_not_followed() {
        let tmp = tempfile::tempdir().unwrap();
        let target = tmp.path().join("target.txt");
        std::fs::write(&target, "precious").unwrap();
        let out = tmp.path().join("r");
        let d = RunDir::create(&out, false).unwrap();
        std::os::unix::fs::symlink(&target, out.join("run.lcmlog")).unwrap();
        assert!(d.create_file("run.lcmlog").is_err());
        assert!(write_file(&out.join("run.lcmlog"), b"x").is_err());
        assert_eq!(std::fs::read(&target).unwrap(), b"precious");
    }
}
