//! Child processes: finding the sibling binaries, starting children that die with this process,
//! keeping the tail of their stderr for messages, and stopping them cleanly.

use crate::ipc_link::REQUEST_TIMEOUT;
use quadsim_ipc::{PolicySide, WaitError};
use shared_types::wire::ControlRequest;
use std::collections::VecDeque;
use std::ffi::OsString;
use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, ChildStderr, Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Path of a sibling binary (`sim-server`, `policy-runtime`): next to this executable, or as
/// the environment variable `QUADSIM_<NAME>` (upper case, `-` → `_`) says.
pub fn sibling_binary(name: &str) -> PathBuf {
    let var = format!("QUADSIM_{}", name.to_uppercase().replace('-', "_"));
    if let Some(p) = std::env::var_os(&var) {
        return PathBuf::from(p);
    }
    let exe = std::env::current_exe().unwrap_or_default();
    let dir = exe.parent().map(PathBuf::from).unwrap_or_default();
    // Test binaries live in target/<profile>/deps; the binaries one level up.
    let candidates = [dir.join(name), dir.join("..").join(name)];
    candidates
        .iter()
        .find(|p| p.exists())
        .cloned()
        .unwrap_or_else(|| candidates[0].clone())
}

/// The last lines a child wrote to its stderr, kept for error messages.
#[derive(Clone, Default)]
pub struct StderrTail(Arc<Mutex<VecDeque<String>>>);

/// Lines of a child's stderr kept for messages.
const STDERR_LINES: usize = 40;

impl StderrTail {
    /// Reads `stderr` on a thread until it closes, keeping the last [`STDERR_LINES`] lines.
    fn capture(stderr: ChildStderr) -> Self {
        let tail = Self::default();
        let keep = tail.clone();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines() {
                let Ok(line) = line else { break };
                let Ok(mut q) = keep.0.lock() else { break };
                if q.len() == STDERR_LINES {
                    q.pop_front();
                }
                q.push_back(line);
            }
        });
        tail
    }

    /// The last kept line that starts with `prefix`, without it.
    pub fn last_starting_with(&self, prefix: &str) -> Option<String> {
        let q = match self.0.lock() {
            Ok(q) => q,
            Err(p) => p.into_inner(),
        };
        q.iter()
            .rev()
            .find_map(|l| l.strip_prefix(prefix).map(str::to_string))
    }

    /// The kept lines, each indented, after a newline; empty when there are none.
    pub fn text(&self) -> String {
        let q = match self.0.lock() {
            Ok(q) => q,
            Err(p) => p.into_inner(),
        };
        q.iter().map(|l| format!("\n    {l}")).collect()
    }
}

/// A child process (started by [`spawn_guarded`]), stopped and reaped on drop: SIGTERM, so
/// that it removes its shared memory, then SIGKILL if it has not exited within
/// [`TERMINATE_GRACE`].
pub struct ChildGuard {
    /// The process.
    pub child: Child,
    /// What it wrote to stderr.
    pub stderr: StderrTail,
}

/// How long a child may take to exit after SIGTERM before it is killed.
pub const TERMINATE_GRACE: Duration = Duration::from_secs(3);

impl ChildGuard {
    /// Waits up to `timeout` for the process to exit by itself; returns whether it did.
    pub fn wait_timeout(&mut self, timeout: Duration) -> bool {
        let start = std::time::Instant::now();
        loop {
            if let Ok(Some(_)) = self.child.try_wait() {
                return true;
            }
            if start.elapsed() >= timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// The exit status, if the process has exited.
    pub fn exited(&mut self) -> Option<std::process::ExitStatus> {
        self.child.try_wait().ok().flatten()
    }

    /// Kills the process now (SIGKILL) and reaps it.
    pub fn kill(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }

    /// Asks the process to stop (SIGTERM), waits up to `grace`, then kills it.
    pub fn terminate(&mut self, grace: Duration) {
        if self.exited().is_some() {
            return;
        }
        // SAFETY: kill with a pid we started and have not reaped (so it is not reused).
        unsafe { libc::kill(self.child.id() as libc::pid_t, libc::SIGTERM) };
        if !self.wait_timeout(grace) {
            self.kill();
        }
    }
}

impl Drop for ChildGuard {
    fn drop(&mut self) {
        self.terminate(TERMINATE_GRACE);
    }
}

/// Starts `sim-server serve --instance NAME` with extra arguments (`--urdf`, `--config`).
pub fn spawn_sim_server(instance: &str, sim_args: &[OsString]) -> std::io::Result<ChildGuard> {
    // Serve options (`--wait`, `--cpu`) follow the subcommand; `--urdf`/`--config` are global.
    let (global, serve): (Vec<&OsString>, Vec<&OsString>) = {
        let mut g = Vec::new();
        let mut s = Vec::new();
        let mut it = sim_args.iter();
        while let Some(a) = it.next() {
            let target = if a == "--wait" || a == "--cpu" {
                &mut s
            } else {
                &mut g
            };
            target.push(a);
            if let Some(v) = it.next() {
                target.push(v);
            }
        }
        (g, s)
    };
    let mut cmd = Command::new(sibling_binary("sim-server"));
    cmd.args(global)
        .args(["serve", "--instance", instance])
        .args(serve);
    spawn_guarded(cmd)
}

/// Starts a child that dies with this process (`PR_SET_PDEATHSIG`), in its own process group,
/// with no stdin or stdout and its stderr captured ([`ChildGuard::stderr`]).
///
/// Its own process group: a Ctrl-C in the terminal signals the foreground group, and this
/// process, not each of its children, decides how the work stops (children get SIGTERM when
/// their guard drops).
pub fn spawn_guarded(mut cmd: Command) -> std::io::Result<ChildGuard> {
    // SAFETY: prctl and setpgid are async-signal-safe and touch no memory of the parent.
    unsafe {
        use std::os::unix::process::CommandExt;
        cmd.pre_exec(|| {
            if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            if libc::setpgid(0, 0) != 0 {
                return Err(std::io::Error::last_os_error());
            }
            Ok(())
        });
    }
    // The OS's error alone ("No such file or directory") does not say which program.
    let program = std::path::PathBuf::from(cmd.get_program());
    let mut child = cmd
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            std::io::Error::new(
                e.kind(),
                format!(
                    "cannot start {}: {e} (build it beside this binary, or point QUADSIM_{} at it)",
                    program.display(),
                    program
                        .file_name()
                        .map(|n| n.to_string_lossy().to_uppercase().replace('-', "_"))
                        .unwrap_or_default()
                ),
            )
        })?;
    let stderr = child
        .stderr
        .take()
        .map(StderrTail::capture)
        .unwrap_or_default();
    Ok(ChildGuard { child, stderr })
}

/// Waits until `instance`'s server is present, the child exits (an error naming its status and
/// stderr), a stop is requested, or `timeout` passes.
pub fn wait_for_child_server(
    side: &PolicySide,
    process: &mut ChildGuard,
    what: &str,
    timeout: Duration,
) -> Result<(), String> {
    let start = std::time::Instant::now();
    loop {
        match side.wait_for_server(Duration::from_millis(50)) {
            Ok(()) => return Ok(()),
            Err(WaitError::Timeout { .. }) => {}
            Err(e) => return Err(e.to_string()),
        }
        if let Some(status) = process.exited() {
            // Let the reader thread take the last lines.
            std::thread::sleep(Duration::from_millis(20));
            return Err(format!(
                "{what} exited with {} before serving instance `{}`{}",
                describe_status(status),
                side.instance(),
                process.stderr.text()
            ));
        }
        if start.elapsed() >= timeout {
            return Err(format!(
                "{what} did not serve instance `{}` within {timeout:?}{}",
                side.instance(),
                process.stderr.text()
            ));
        }
    }
}

/// `status 1` or `signal 9 (SIGKILL)`.
pub fn describe_status(status: std::process::ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (status.code(), status.signal()) {
        (Some(c), _) => format!("status {c}"),
        (None, Some(libc::SIGKILL)) => "signal 9 (SIGKILL)".into(),
        (None, Some(s)) => format!("signal {s}"),
        _ => status.to_string(),
    }
}

/// A sim-server process and our policy side of its instance.
pub struct SimWorker {
    /// The process.
    pub process: ChildGuard,
    /// Our end.
    pub side: PolicySide,
}

impl SimWorker {
    /// Starts the process and connects to it.
    pub fn start(instance: &str, sim_args: &[OsString]) -> Result<Self, String> {
        quadsim_ipc::quiet_logging();
        let bin = sibling_binary("sim-server");
        if !bin.exists() {
            return Err(format!(
                "{} not found: build it (`cargo build --release` builds all three binaries), set \
                 QUADSIM_SIM_SERVER to its path, or run the rollouts in process with --via inproc",
                bin.display()
            ));
        }
        let mut process = spawn_sim_server(instance, sim_args)
            .map_err(|e| format!("cannot start {}: {e}", bin.display()))?;
        let side = PolicySide::create(instance).map_err(|e| e.to_string())?;
        wait_for_child_server(&side, &mut process, "sim-server", REQUEST_TIMEOUT)?;
        Ok(Self { process, side })
    }

    /// Asks the server to shut down and reaps it (killing it if it does not exit in 5 s).
    pub fn shutdown(self) {
        let SimWorker {
            mut process,
            mut side,
        } = self;
        // After a stop request every wait ends at once: skip the request, SIGTERM does it.
        if !quadsim_ipc::stop::stop_requested() {
            let _ = side.request(&ControlRequest::shutdown(), Duration::from_secs(2));
        }
        drop(side);
        if !process.wait_timeout(Duration::from_secs(5)) {
            process.terminate(TERMINATE_GRACE);
        }
    }
}
