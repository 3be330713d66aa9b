//! Helpers for the end-to-end tests: locate (and if needed build) the workspace binaries, run
//! them, and parse their JSON.
//!
//! The binaries are built by invoking the same cargo, with the same profile, that is running
//! the tests: `cargo test` alone then suffices, and a stale binary is never tested. The build
//! is `cargo test --workspace --no-run`, the build `cargo test --workspace` has just made:
//! there it is a no-op, where `cargo build -p …` of the three binaries would resolve the
//! dependencies' features anew and rebuild most of the stack (276 units, minutes of CI).

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

/// The target directory's profile folder that holds this test binary (`target/<profile>`).
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test binary path");
    // target/<profile>/deps/<test-binary>
    exe.parent()
        .and_then(Path::parent)
        .expect("test binary lives in target/<profile>/deps")
        .to_path_buf()
}

fn build_binaries() -> Result<(), String> {
    let dir = profile_dir();
    let profile = dir
        .file_name()
        .and_then(|s| s.to_str())
        .unwrap_or("debug")
        .to_string();
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let mut cmd = Command::new(cargo);
    cmd.args([
        "test",
        "--workspace",
        "--no-run",
        "--quiet",
        "--manifest-path",
        manifest,
    ]);
    match profile.as_str() {
        "debug" => {}
        "release" => {
            cmd.arg("--release");
        }
        other => {
            cmd.args(["--profile", other]);
        }
    }
    if let Some(target_dir) = dir.parent() {
        cmd.arg("--target-dir").arg(target_dir);
    }
    let out = cmd.output().map_err(|e| format!("cannot run cargo: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "building the binaries failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        ))
    }
}

/// Path of a workspace binary (`sim-server`, `policy-runtime`, `trainer`), built once per test
/// process.
pub fn bin(name: &str) -> PathBuf {
    static BUILT: OnceLock<Result<(), String>> = OnceLock::new();
    if let Err(e) = BUILT.get_or_init(build_binaries) {
        panic!("{e}");
    }
    profile_dir().join(name)
}

/// Runs a binary to completion with arguments.
pub fn run(name: &str, args: &[&str]) -> Output {
    Command::new(bin(name))
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("cannot start {name}: {e}"))
}

/// Runs a binary that must succeed and print one JSON object on stdout.
pub fn run_json(name: &str, args: &[&str]) -> serde_json::Value {
    let out = run(name, args);
    assert!(
        out.status.success(),
        "{name} {args:?} failed ({}):\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    serde_json::from_str(text.trim())
        .unwrap_or_else(|e| panic!("{name} {args:?}: not JSON ({e}): {text}"))
}

/// Runs a binary that must fail; returns its stderr.
pub fn run_failing(name: &str, args: &[&str]) -> String {
    let out = run(name, args);
    assert!(
        !out.status.success(),
        "{name} {args:?} should have failed but printed:\n{}",
        String::from_utf8_lossy(&out.stdout)
    );
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// A scratch directory under the system temp dir, removed on drop.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// A new empty directory named after `tag` and this process.
    pub fn new(tag: &str) -> Self {
        let p = std::env::temp_dir().join(format!("quadsim-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).expect("create temp dir");
        Self(p)
    }

    /// A path inside it.
    pub fn join(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A child process of a test, killed (SIGKILL) and reaped on drop, so a failing test leaves no
/// servers behind. The child is public for what a test needs of it (`id`, its pipes).
pub struct Proc(pub Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

impl Proc {
    /// Starts a workspace binary with its stdout and stderr piped (read them with
    /// [`Proc::stdout`] / [`Proc::stderr`] once it exited: a chatty child whose pipe is never
    /// read would block).
    pub fn spawn(name: &str, args: &[&str]) -> Self {
        Self::start(name, args, Stdio::piped)
    }

    /// Starts a workspace binary with its stdout and stderr discarded.
    pub fn spawn_quiet(name: &str, args: &[&str]) -> Self {
        Self::start(name, args, Stdio::null)
    }

    fn start(name: &str, args: &[&str], out: fn() -> Stdio) -> Self {
        Proc(
            Command::new(bin(name))
                .args(args)
                .stdin(Stdio::null())
                .stdout(out())
                .stderr(out())
                .spawn()
                .unwrap_or_else(|e| panic!("start {name}: {e}")),
        )
    }

    /// Sends `sig` to the child.
    pub fn signal(&self, sig: i32) {
        // SAFETY: a pid this process started and has not reaped, so it is not reused.
        unsafe { libc::kill(self.0.id() as i32, sig) };
    }

    /// Kills the child now (SIGKILL) and reaps it.
    pub fn kill9(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }

    /// Waits up to `t` for the child to exit; its exit code (`None`: killed by a signal) and
    /// how long it took, or `None` if it is still running.
    pub fn exit_within(&mut self, t: Duration) -> Option<(Option<i32>, Duration)> {
        let start = Instant::now();
        while start.elapsed() < t {
            if let Ok(Some(s)) = self.0.try_wait() {
                return Some((s.code(), start.elapsed()));
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        None
    }

    /// Whether the child exits within `t`.
    pub fn exited_within(&mut self, t: Duration) -> bool {
        self.exit_within(t).is_some()
    }

    /// Everything the child wrote to its (piped) stderr.
    pub fn stderr(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.0.stderr.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }

    /// Everything the child wrote to its (piped) stdout.
    pub fn stdout(&mut self) -> String {
        let mut s = String::new();
        if let Some(mut e) = self.0.stdout.take() {
            let _ = e.read_to_string(&mut s);
        }
        s
    }
}

/// Polls `f` every 20 ms until it returns a value; panics naming `what` after `t`.
pub fn wait_for<T>(what: &str, t: Duration, mut f: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = f() {
            return v;
        }
        assert!(
            start.elapsed() < t,
            "timed out after {t:?} waiting for {what}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Polls `f` every 20 ms until it holds; panics naming `what` after `t`.
pub fn wait_until(what: &str, t: Duration, mut f: impl FnMut() -> bool) {
    wait_for(what, t, || f().then_some(()))
}

/// Waits (up to 60 s) until `instance` is served: its sim-server's node is alive. Returns the
/// server's pid.
pub fn wait_served(instance: &str) -> u32 {
    let name = quadsim_ipc::InstanceName::new(instance).expect("instance name");
    wait_for(
        &format!("{instance} to be served"),
        Duration::from_secs(60),
        || quadsim_ipc::serving_pid(&name),
    )
}

/// Waits (up to 60 s) until the episode `instance` serves has run 50 steps (read through a
/// control client of our own), then stops `runtime` with SIGSTOP for `stopped` and continues
/// it: the deadline misses a realtime episode must ride out.
pub fn stop_runtime_mid_episode(instance: &str, runtime: &Proc, stopped: Duration) {
    let mut client = quadsim_ipc::ControlClient::create(instance).expect("control client");
    wait_until("50 steps", Duration::from_secs(60), || {
        let st = client
            .request(
                &shared_types::wire::ControlRequest::stats(),
                Duration::from_secs(10),
            )
            .expect("stats");
        st.stats.steps >= 50
    });
    drop(client);
    runtime.signal(libc::SIGSTOP);
    std::thread::sleep(stopped);
    runtime.signal(libc::SIGCONT);
}

/// The entry for `instance` in the output of `sim-server instances --json` (panics, with the
/// output, when it is not listed).
pub fn listed_instance(list: &Output, instance: &str) -> serde_json::Value {
    let v: serde_json::Value = serde_json::from_slice(&list.stdout).unwrap_or_else(|e| {
        panic!(
            "instances --json is not JSON ({e}): {}",
            String::from_utf8_lossy(&list.stdout)
        )
    });
    v.as_array()
        .expect("instances --json is an array")
        .iter()
        .find(|i| i["name"] == instance)
        .unwrap_or_else(|| panic!("{instance} not listed: {v}"))
        .clone()
}

/// An instance name of a test, whose leftovers are removed on drop: the shared memory of dead
/// nodes, and every file of a dead instance of that name. Declare it before the processes
/// that serve it, so that it drops after them.
pub struct InstanceGuard {
    name: String,
    nodes: bool,
}

impl InstanceGuard {
    /// Guards `name`.
    pub fn new(name: &str) -> Self {
        Self {
            name: name.to_string(),
            nodes: true,
        }
    }

    /// Guards `name`'s files only, without creating a node to clean dead nodes' resources
    /// (for instances whose files a node of this user must not touch).
    pub fn files_only(name: &str) -> Self {
        Self {
            name: name.to_string(),
            nodes: false,
        }
    }
}

impl std::ops::Deref for InstanceGuard {
    type Target = str;
    fn deref(&self) -> &str {
        &self.name
    }
}

impl Drop for InstanceGuard {
    fn drop(&mut self) {
        if self.nodes {
            let _ = quadsim_ipc::remove_stale_resources(&self.name);
        }
        for i in quadsim_ipc::instances::list().unwrap_or_default() {
            if i.name == self.name && !i.alive() {
                quadsim_ipc::instances::clean(&i);
            }
        }
    }
}

/// The colour of a figure's first series (`evaluation::plot`'s palette), RGB.
pub const FIRST_SERIES_RGB: [u8; 3] = [31, 119, 180];

/// Checks that `stem.png` and `stem.svg` in `dir` are real figures: the PNG decodes, is at
/// least 200 × 150 pixels, and at least `min_series_px` of its pixels have the first series'
/// colour (a line drawn across the plot area; the legend's swatch alone is far fewer); the SVG
/// is an SVG document that draws in that colour. `what` names the command in failure messages.
pub fn check_figure(dir: &std::path::Path, stem: &str, min_series_px: usize, what: &str) {
    let png_path = dir.join(format!("{stem}.png"));
    let file = std::fs::File::open(&png_path).unwrap_or_else(|e| {
        panic!(
            "{what}: {} missing ({e}); is a TTF font installed?",
            png_path.display()
        )
    });
    let mut reader = png::Decoder::new(std::io::BufReader::new(file))
        .read_info()
        .unwrap_or_else(|e| panic!("{what}: {} does not decode: {e}", png_path.display()));
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader
        .next_frame(&mut buf)
        .unwrap_or_else(|e| panic!("{what}: {}: {e}", png_path.display()));
    assert!(
        info.width >= 200 && info.height >= 150,
        "{what}: {} is {}×{}",
        png_path.display(),
        info.width,
        info.height
    );
    let px = info.color_type.samples();
    assert!(px >= 3, "{what}: {} is not RGB", png_path.display());
    let series_px = buf[..info.buffer_size()]
        .chunks(px)
        .filter(|p| p[..3] == FIRST_SERIES_RGB)
        .count();
    assert!(
        series_px >= min_series_px,
        "{what}: {} has {series_px} pixels of the series colour, expected a line of at least {min_series_px}",
        png_path.display()
    );
    let svg_path = dir.join(format!("{stem}.svg"));
    let svg = std::fs::read_to_string(&svg_path)
        .unwrap_or_else(|e| panic!("{what}: {} missing ({e})", svg_path.display()));
    assert!(
        svg.contains("<svg"),
        "{what}: {} is not SVG",
        svg_path.display()
    );
    let [r, g, b] = FIRST_SERIES_RGB;
    assert!(
        svg.contains(&format!("#{r:02X}{g:02X}{b:02X}"))
            || svg.contains(&format!("rgb({r},{g},{b})")),
        "{what}: {} never draws in the series colour",
        svg_path.display()
    );
}
