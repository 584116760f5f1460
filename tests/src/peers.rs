//! Locating and running the real interop peers: `lcm-gen` (C, Python and Java back ends), the
//! Python venv with the PyPI `lcm` package, `gcc`, `java`/`javac`.
//!
//! Every peer is required: a missing one is an error that says how to install it
//! (`scripts/setup.sh`), never a reason to skip a test. Generated code and binaries go to
//! temporary directories ([`scratch_dir`]) that are removed when dropped.
//!
//! ```no_run
//! let out = shoal_tests::peers::scratch_dir("c").unwrap();
//! shoal_tests::peers::lcm_gen_c(&shoal_tests::peers::shoal_schemas().unwrap(), out.path()).unwrap();
//! ```

use std::fmt;
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Output, Stdio};
use std::sync::{Arc, Mutex, OnceLock};
use std::thread::JoinHandle;

pub use tempfile::TempDir;

/// Why a peer could not be found or run. `Debug` prints the same help text as `Display` so a
/// test returning `Result<(), PeerError>` fails with a readable message.
pub struct PeerError(String);

impl PeerError {
    fn new(msg: impl Into<String>) -> Self {
        Self(msg.into())
    }
}

impl fmt::Display for PeerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl fmt::Debug for PeerError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for PeerError {}

impl From<String> for PeerError {
    fn from(msg: String) -> Self {
        Self(msg)
    }
}

/// Result of the helpers; the error is a readable message (for a missing peer, how to
/// install it).
pub type Result<T> = std::result::Result<T, PeerError>;

const SETUP_HINT: &str = "run scripts/setup.sh (from the workspace root) to install it";

/// The workspace root (the directory holding the root `Cargo.toml`).
pub fn workspace_root() -> PathBuf {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    here.parent().unwrap_or(here).to_path_buf()
}

/// `lcm-types/lcm/shoal`: shoal's own schemas.
pub fn shoal_schema_dir() -> PathBuf {
    workspace_root().join("lcm-types/lcm/shoal")
}

/// `lcm-types/tests/fixtures/lcm`: the corpus of tricky schemas.
pub fn corpus_schema_dir() -> PathBuf {
    workspace_root().join("lcm-types/tests/fixtures/lcm")
}

/// `tests/py`: the Python helper scripts.
pub fn py_script(name: &str) -> PathBuf {
    workspace_root().join("tests/py").join(name)
}

/// Every `.lcm` file under `dir` (recursively), sorted.
pub fn lcm_files(dir: &Path) -> Result<Vec<PathBuf>> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) -> Result<()> {
        let entries = std::fs::read_dir(dir)
            .map_err(|e| PeerError::new(format!("cannot list {}: {e}", dir.display())))?;
        for entry in entries {
            let path = entry
                .map_err(|e| PeerError::new(format!("cannot list {}: {e}", dir.display())))?
                .path();
            if path.is_dir() {
                walk(&path, out)?;
            } else if path.extension().is_some_and(|x| x == "lcm") {
                out.push(path);
            }
        }
        Ok(())
    }
    let mut out = Vec::new();
    walk(dir, &mut out)?;
    out.sort();
    if out.is_empty() {
        return Err(PeerError::new(format!(
            "no .lcm files under {}",
            dir.display()
        )));
    }
    Ok(out)
}

/// shoal's schema files.
pub fn shoal_schemas() -> Result<Vec<PathBuf>> {
    lcm_files(&shoal_schema_dir())
}

/// The corpus schema files.
pub fn corpus_schemas() -> Result<Vec<PathBuf>> {
    lcm_files(&corpus_schema_dir())
}

/// Finds `name` on `PATH`.
pub fn which(name: &str) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|candidate| candidate.is_file())
}

fn tool(name: &str, package: &str) -> Result<PathBuf> {
    which(name).ok_or_else(|| {
        PeerError::new(format!(
            "`{name}` not found on PATH (Debian package {package}); {SETUP_HINT}"
        ))
    })
}

/// `lcm-gen` (Debian liblcm-bin 1.3.1). `$LCM_GEN` overrides the lookup.
pub fn lcm_gen() -> Result<PathBuf> {
    if let Some(p) = std::env::var_os("LCM_GEN") {
        return Ok(PathBuf::from(p));
    }
    tool("lcm-gen", "liblcm-bin")
}

/// The C compiler.
pub fn gcc() -> Result<PathBuf> {
    tool("gcc", "gcc")
}

/// `java` (default-jdk-headless).
pub fn java() -> Result<PathBuf> {
    tool("java", "default-jdk-headless")
}

/// `javac` (default-jdk-headless).
pub fn javac() -> Result<PathBuf> {
    tool("javac", "default-jdk-headless")
}

/// The venv interpreter, checked once to import the PyPI `lcm` package.
pub fn venv_python() -> Result<PathBuf> {
    static CHECKED: OnceLock<std::result::Result<PathBuf, String>> = OnceLock::new();
    CHECKED
        .get_or_init(|| {
            let python = workspace_root().join(".venv/bin/python");
            if !python.is_file() {
                return Err(format!(
                    "Python venv not found at {}; {SETUP_HINT}",
                    python.display()
                ));
            }
            let out = Command::new(&python)
                .args(["-c", "import lcm, sys; sys.stdout.write(lcm.__file__)"])
                .output()
                .map_err(|e| format!("cannot run {}: {e}; {SETUP_HINT}", python.display()))?;
            if !out.status.success() {
                return Err(format!(
                    "{} cannot import the `lcm` package ({}); {SETUP_HINT}",
                    python.display(),
                    String::from_utf8_lossy(&out.stderr).trim()
                ));
            }
            Ok(python)
        })
        .clone()
        .map_err(PeerError::new)
}

/// A fresh temporary directory, removed when the returned handle drops.
pub fn scratch_dir(label: &str) -> Result<TempDir> {
    tempfile::Builder::new()
        .prefix(&format!("shoal-interop-{label}-"))
        .tempdir()
        .map_err(|e| PeerError::new(format!("cannot create a temporary directory: {e}")))
}

fn describe(cmd: &Command) -> String {
    let mut s = cmd.get_program().to_string_lossy().into_owned();
    for a in cmd.get_args() {
        s.push(' ');
        s.push_str(&a.to_string_lossy());
    }
    s
}

/// Runs `cmd` to completion; a spawn failure or non-zero exit is an error carrying the command
/// line and its stderr.
pub fn run(cmd: &mut Command) -> Result<Output> {
    let line = describe(cmd);
    let out = cmd
        .stdin(Stdio::null())
        .output()
        .map_err(|e| PeerError::new(format!("cannot run `{line}`: {e}")))?;
    if !out.status.success() {
        return Err(PeerError::new(format!(
            "`{line}` failed with {}\n--- stdout ---\n{}\n--- stderr ---\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        )));
    }
    Ok(out)
}

/// Runs lcm-gen once per schema file with the given back-end arguments. One file at a time
/// because lcm-gen 1.3.1 carries the package of one file over to the next file of the same
/// invocation when that one has no `package` line (`nopkg_t` would become `lcmtest2.nopkg_t`).
fn lcm_gen_each(schemas: &[PathBuf], args: &[&std::ffi::OsStr]) -> Result<()> {
    let lcm_gen = lcm_gen()?;
    for schema in schemas {
        run(Command::new(&lcm_gen).args(args).arg(schema))?;
    }
    Ok(())
}

/// `lcm-gen -c --c-no-pubsub` into `out` (.c and .h side by side). Without pub/sub the code
/// needs only the liblcm headers, not `-llcm`.
pub fn lcm_gen_c(schemas: &[PathBuf], out: &Path) -> Result<()> {
    lcm_gen_each(
        schemas,
        &[
            "-c".as_ref(),
            "--c-no-pubsub".as_ref(),
            "--c-cpath".as_ref(),
            out.as_os_str(),
            "--c-hpath".as_ref(),
            out.as_os_str(),
        ],
    )
}

/// `lcm-gen --python` into `out` (one package directory per LCM package).
pub fn lcm_gen_python(schemas: &[PathBuf], out: &Path) -> Result<()> {
    lcm_gen_each(
        schemas,
        &["--python".as_ref(), "--ppath".as_ref(), out.as_os_str()],
    )
}

/// `lcm-gen --java` into `out`.
pub fn lcm_gen_java(schemas: &[PathBuf], out: &Path) -> Result<()> {
    lcm_gen_each(
        schemas,
        &["--java".as_ref(), "--jpath".as_ref(), out.as_os_str()],
    )
}

fn gcc_command(include_dirs: &[&Path]) -> Result<Command> {
    if !Path::new("/usr/include/lcm/lcm_coretypes.h").is_file() {
        return Err(PeerError::new(format!(
            "liblcm headers (lcm/lcm_coretypes.h) not installed (Debian package liblcm-dev); {SETUP_HINT}"
        )));
    }
    let mut cmd = Command::new(gcc()?);
    cmd.args(["-std=gnu99", "-O1", "-Wall"]);
    for dir in include_dirs {
        cmd.arg("-I").arg(dir);
    }
    Ok(cmd)
}

/// Compiles one C file into the object `obj` (`gcc -c`), with the given include directories
/// (liblcm's headers are found on the default path).
pub fn compile_c_object(source: &Path, include_dirs: &[&Path], obj: &Path) -> Result<()> {
    let mut cmd = gcc_command(include_dirs)?;
    cmd.arg("-c").arg(source).arg("-o").arg(obj);
    run(&mut cmd).map(drop)
}

/// Compiles and links C sources and objects into the executable `exe`.
pub fn compile_c(inputs: &[PathBuf], include_dirs: &[&Path], exe: &Path) -> Result<()> {
    let mut cmd = gcc_command(include_dirs)?;
    cmd.arg("-o").arg(exe).args(inputs);
    run(&mut cmd).map(drop)
}

/// A long-lived helper process talking one line of text per request and per reply over
/// stdin/stdout (the Python scripts under `tests/py`). Stderr is collected so that a crash
/// reports the traceback.
pub struct LineProcess {
    name: String,
    child: Child,
    stdin: Option<ChildStdin>,
    stdout: BufReader<ChildStdout>,
    stderr: Arc<Mutex<String>>,
    stderr_thread: Option<JoinHandle<()>>,
}

impl LineProcess {
    /// Spawns `cmd` with piped stdio.
    pub fn spawn(mut cmd: Command) -> Result<Self> {
        let name = describe(&cmd);
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| PeerError::new(format!("cannot start `{name}`: {e}")))?;
        let stdin = child.stdin.take();
        let stdout = child
            .stdout
            .take()
            .map(BufReader::new)
            .ok_or_else(|| PeerError::new(format!("`{name}` has no stdout")))?;
        let stderr = Arc::new(Mutex::new(String::new()));
        let stderr_thread = child.stderr.take().map(|mut pipe| {
            let sink = Arc::clone(&stderr);
            std::thread::spawn(move || {
                let mut buf = String::new();
                let _ = pipe.read_to_string(&mut buf);
                if let Ok(mut s) = sink.lock() {
                    s.push_str(&buf);
                }
            })
        });
        Ok(Self {
            name,
            child,
            stdin,
            stdout,
            stderr,
            stderr_thread,
        })
    }

    /// Spawns `python script args...` with the venv interpreter.
    pub fn python(script: &Path, args: &[&std::ffi::OsStr]) -> Result<Self> {
        let mut cmd = Command::new(venv_python()?);
        cmd.arg("-u").arg(script).args(args);
        Self::spawn(cmd)
    }

    fn died(&mut self, what: &str) -> PeerError {
        // Closing stdin lets a healthy process exit; then collect its stderr.
        self.stdin.take();
        let status = self.child.wait().ok();
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
        let stderr = self.stderr.lock().map(|s| s.clone()).unwrap_or_default();
        PeerError::new(format!(
            "`{}` {what} (exit status {status:?})\n--- stderr ---\n{stderr}",
            self.name
        ))
    }

    /// Sends one line (a newline is appended) and reads one line back (without the newline).
    pub fn request(&mut self, line: &str) -> Result<String> {
        debug_assert!(!line.contains('\n'));
        let sent = match self.stdin.as_mut() {
            Some(stdin) => stdin
                .write_all(line.as_bytes())
                .and_then(|()| stdin.write_all(b"\n"))
                .and_then(|()| stdin.flush())
                .is_ok(),
            None => false,
        };
        if !sent {
            return Err(self.died("stopped reading requests"));
        }
        let mut reply = String::new();
        match self.stdout.read_line(&mut reply) {
            Ok(n) if n > 0 => {
                if reply.ends_with('\n') {
                    reply.pop();
                }
                Ok(reply)
            }
            _ => Err(self.died("closed its output without replying")),
        }
    }
}

impl Drop for LineProcess {
    fn drop(&mut self) {
        self.stdin.take();
        if self.child.try_wait().ok().flatten().is_none() {
            // Give it the chance to exit on EOF; kill only our own child if it hangs.
            let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
            while std::time::Instant::now() < deadline {
                if self.child.try_wait().ok().flatten().is_some() {
                    break;
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            if self.child.try_wait().ok().flatten().is_none() {
                let _ = self.child.kill();
                let _ = self.child.wait();
            }
        }
        if let Some(t) = self.stderr_thread.take() {
            let _ = t.join();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn workspace_root_holds_the_schemas() {
        assert!(workspace_root().join("Cargo.toml").is_file());
        let files = shoal_schemas().unwrap();
        assert!(files.iter().any(|f| f.ends_with("pose_t.lcm")));
    }

    #[test]
    fn run_reports_failures_with_the_command_line() {
        let err = run(Command::new("sh").args(["-c", "echo oops >&2; exit 3"])).unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("sh -c"), "{msg}");
        assert!(msg.contains("oops"), "{msg}");
    }

    #[test]
    fn line_process_round_trips_and_reports_death() {
        let mut cat = LineProcess::spawn(Command::new("cat")).unwrap();
        assert_eq!(cat.request("hello").unwrap(), "hello");
        let mut cmd = Command::new("sh");
        cmd.args(["-c", "read x; echo broken >&2; exit 2"]);
        let mut dead = LineProcess::spawn(cmd).unwrap();
        let msg = dead.request("x").unwrap_err().to_string();
        assert!(msg.contains("broken"), "{msg}");
    }
}
