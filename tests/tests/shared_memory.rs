//! `/dev/shm` shared with other users and other IPC roots, over real processes: another
//! user's files under this user's names are refused in one line and never waited on, no
//! segment is ever open to another user, half-made leftovers are cleaned or reported within a
//! bound, and a live instance is seen (and kept) from every IPC root.
//!
//! The second user is uid 65534 (`nobody`): the tests that need it run as root, which may
//! create files for it and start processes as it; as another user they say so and pass.

use quadsim_tests::{bin, listed_instance, run, wait_for, InstanceGuard, Proc, TempDir};
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// The second user.
const OTHER_UID: u32 = 65534;

/// An instance name with this process's pid, but not as its owner (the last part is not the
/// pid): the janitor leaves it alone, and nothing counts it alive because this test runs.
fn name(tag: &str) -> String {
    format!("shm-{}-{tag}", std::process::id())
}

fn is_root() -> bool {
    // SAFETY: getuid cannot fail.
    unsafe { libc::getuid() == 0 }
}

fn instance(name: &str) -> quadsim_ipc::InstanceName {
    quadsim_ipc::InstanceName::new(name).unwrap()
}

/// The global management segment's path for `name`: the file iceoryx2 opens first.
fn global_mgmt(name: &str) -> PathBuf {
    quadsim_ipc::shm::global_mgmt_path(&instance(name))
}

/// The tests that plant files under this user's prefix, or run `instances --clean`, one at a
/// time: a `--clean` would see (and report, or remove) another test's planted files.
fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    static PREFIX: std::sync::Mutex<()> = std::sync::Mutex::new(());
    PREFIX
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Files this test planted, removed on drop (as root: also those given to the other user).
struct Planted(Vec<PathBuf>);
impl Drop for Planted {
    fn drop(&mut self) {
        for p in &self.0 {
            let _ = std::fs::remove_file(p);
        }
    }
}

fn give_away(p: &Path) {
    let c = std::ffi::CString::new(p.as_os_str().as_encoded_bytes()).unwrap();
    // SAFETY: a path this test made; lchown does not follow a symlink.
    assert_eq!(unsafe { libc::lchown(c.as_ptr(), OTHER_UID, OTHER_UID) }, 0);
}

/// Runs `name args` and waits at most `t`; its exit code, stderr and how long it took.
fn run_within(name: &str, args: &[&str], t: Duration) -> (Option<i32>, String, Duration) {
    let mut p = Proc::spawn(name, args);
    let (code, took) = p
        .exit_within(t)
        .unwrap_or_else(|| panic!("{name} {args:?} still runs after {t:?}: it waits on a file"));
    (code, p.stderr(), took)
}

/// The probe that plays the other user: re-run as uid 65534 by
/// [`no_segment_is_ever_open_to_another_user`], it opens read-write every file under the
/// prefix in `QS_PROBE_PREFIX` for `QS_PROBE_MS` milliseconds and prints each one it could
/// open. Run as a test without that variable, it does nothing.
#[test]
fn probe_helper_opens_what_it_can() {
    let (Ok(prefix), Ok(ms)) = (
        std::env::var("QS_PROBE_PREFIX"),
        std::env::var("QS_PROBE_MS"),
    ) else {
        return;
    };
    let until = Instant::now() + Duration::from_millis(ms.parse().unwrap());
    let mut opened = std::collections::BTreeSet::new();
    let mut looks = 0_u64;
    while Instant::now() < until {
        for e in std::fs::read_dir("/dev/shm").unwrap().flatten() {
            let n = e.file_name().to_string_lossy().into_owned();
            if n.starts_with(&prefix)
                && std::fs::OpenOptions::new()
                    .read(true)
                    .write(true)
                    .open(e.path())
                    .is_ok()
            {
                opened.insert(n);
            }
        }
        looks += 1;
    }
    for n in &opened {
        println!("OPENED {n}");
    }
    println!("LOOKS {looks}");
}

#[test]
fn no_segment_is_ever_open_to_another_user() {
    if !is_root() {
        eprintln!("skipped: only root can start a process as another user");
        return;
    }
    let inst = name("window");
    let _c = InstanceGuard::files_only(&inst);
    let prefix = instance(&inst).file_prefix();
    // The other user runs a copy of this test binary from a folder anyone may enter: the
    // checkout (a fresh clone under a 0700 temporary folder, say) may be closed to it.
    let probe_dir = std::env::temp_dir().join(format!("quadsim-probe-{}", std::process::id()));
    std::fs::create_dir_all(&probe_dir).unwrap();
    std::fs::set_permissions(&probe_dir, std::fs::Permissions::from_mode(0o755)).unwrap();
    let probe_exe = probe_dir.join("probe");
    std::fs::copy(std::env::current_exe().unwrap(), &probe_exe).unwrap();
    std::fs::set_permissions(&probe_exe, std::fs::Permissions::from_mode(0o755)).unwrap();
    struct RemoveDir(PathBuf);
    impl Drop for RemoveDir {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
    let _probe_dir = RemoveDir(probe_dir);
    let probe = Command::new(&probe_exe)
        .args([
            "--exact",
            "probe_helper_opens_what_it_can",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("QS_PROBE_PREFIX", &prefix)
        .env("QS_PROBE_MS", "4000")
        .uid(OTHER_UID)
        .gid(OTHER_UID)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("start the probe as uid 65534");
    std::thread::sleep(Duration::from_millis(300));
    // Every creation of the instance's first node makes the global management segment anew
    // (the last node's exit removes it): each is a window in which iceoryx2 would leave it
    // 0666 (it did before the segment was made here first).
    let started = Instant::now();
    let mut rounds = 0;
    while started.elapsed() < Duration::from_millis(3000) {
        let side = quadsim_ipc::SimSide::create(&inst).expect("create the sim side");
        for f in quadsim_ipc::instances::files_of(&inst).unwrap() {
            let mode = std::fs::symlink_metadata(&f).unwrap().mode();
            assert_eq!(mode & 0o077, 0, "{} has mode {:o}", f.display(), mode);
        }
        drop(side);
        rounds += 1;
    }
    let out = probe.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("LOOKS"), "the probe did not run: {text}");
    assert!(rounds >= 5, "only {rounds} creations");
    assert!(
        !text.contains("OPENED"),
        "uid {OTHER_UID} opened a segment read-write in {rounds} creations:\n{text}"
    );
}

#[test]
fn another_users_files_under_a_served_name_are_refused_in_one_line() {
    let _one = one_at_a_time();
    if !is_root() {
        eprintln!("skipped: only root can make files owned by another user");
        return;
    }
    type Plant = fn(&Path);
    let cases: [(&str, Plant); 3] = [
        ("empty", |p| std::fs::write(p, b"").unwrap()),
        ("zeros", |p| std::fs::write(p, [0_u8; 16]).unwrap()),
        ("symlink", |p| {
            std::os::unix::fs::symlink("/etc/passwd", p).unwrap();
        }),
    ];
    for (tag, plant) in cases {
        let inst = name(&format!("foreign-{tag}"));
        let _c = InstanceGuard::files_only(&inst);
        let path = global_mgmt(&inst);
        let _p = Planted(vec![path.clone()]);
        plant(&path);
        give_away(&path);
        // Measured: ~30 ms; before, `serve` waited for ever (empty) or failed with
        // `UnableToGenerateUniqueNodeId` (zeros).
        let (code, err, took) = run_within(
            "sim-server",
            &["serve", "--instance", &inst],
            Duration::from_secs(20),
        );
        assert_eq!(code, Some(1), "{tag}: {err}");
        assert!(err.contains(&path.display().to_string()), "{tag}: {err}");
        let why = if tag == "symlink" {
            "is a symlink, not a regular file".to_string()
        } else {
            format!("owned by uid {OTHER_UID}")
        };
        assert!(err.contains(&why), "{tag}: {err}");
        assert!(!err.contains("UnableTo"), "{tag}: {err}");
        assert!(took < Duration::from_secs(5), "{tag}: took {took:?}");
        assert!(
            path.symlink_metadata().is_ok(),
            "another user's file is left alone"
        );
    }
}

#[test]
fn a_trainers_own_instance_names_step_around_another_users_files() {
    let _one = one_at_a_time();
    if !is_root() {
        eprintln!("skipped: only root can make files owned by another user");
        return;
    }
    let pid = std::process::id();
    let blocked = quadsim_ipc::owned_instance("probe", pid);
    let path = global_mgmt(&blocked);
    let _p = Planted(vec![path.clone()]);
    std::fs::write(&path, b"").unwrap();
    give_away(&path);
    let claimed = quadsim_ipc::shm::claim_owned_instance("probe", pid);
    assert_eq!(claimed, quadsim_ipc::owned_instance("probe_1", pid));
    assert_eq!(quadsim_ipc::owner_pid(&claimed), Some(pid));
    assert_eq!(
        quadsim_ipc::shm::claim_owned_instance("free", pid),
        quadsim_ipc::owned_instance("free", pid)
    );
}

#[test]
fn other_users_leftovers_cost_a_rollout_nothing() {
    let _one = one_at_a_time();
    if !is_root() {
        eprintln!("skipped: only root can make files owned by another user");
        return;
    }
    // The names the next trainers will take (`rollout-<pid>`, `t-w0-<pid>`), squatted by the
    // other user, and 300 files of the other user's own instances.
    let last: u32 = std::fs::read_to_string("/proc/sys/kernel/ns_last_pid")
        .ok()
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    let mut planted = Planted(Vec::new());
    for p in last + 1..last + 200 {
        let path = global_mgmt(&quadsim_ipc::owned_instance("rollout", p));
        if std::fs::write(&path, b"").is_ok() {
            give_away(&path);
            planted.0.push(path);
        }
    }
    for k in 0..300 {
        let p = PathBuf::from(format!(
            "/dev/shm/{}u{OTHER_UID}_theirs-{k}_9204dd183d1c4d8e1ff592a30766ffa6765aa8b5_node.0_10_0.global_mgmt",
            quadsim_ipc::FILE_PREFIX
        ));
        std::fs::write(&p, b"").unwrap();
        give_away(&p);
        planted.0.push(p);
    }
    let args = ["rollout", "--via", "ipc", "--steps", "50", "--json"];
    let (code, err, took) = run_within("trainer", &args, Duration::from_secs(60));
    assert_eq!(code, Some(0), "{err}");
    assert!(
        err.lines().filter(|l| l.contains("is not usable")).count() <= 1,
        "{err}"
    );
    assert!(
        !err.contains("removed"),
        "another user's files were touched: {err}"
    );
    // Measured: ~0.5 s; each leftover used to cost ~1 s at start.
    assert!(took < Duration::from_secs(20), "took {took:?}");
    for p in &planted.0 {
        assert!(p.exists(), "{} was removed", p.display());
    }
}

#[test]
fn a_half_made_segment_of_a_dead_creator_is_removed_with_one_line() {
    let _one = one_at_a_time();
    let inst = name("halfdead");
    let _c = InstanceGuard::files_only(&inst);
    let path = global_mgmt(&inst);
    let _p = Planted(vec![path.clone()]);
    std::fs::write(&path, b"").unwrap();
    // Older than the grace: its creator is gone, nothing to wait for.
    let old = std::fs::File::options().write(true).open(&path).unwrap();
    old.set_modified(std::time::SystemTime::now() - Duration::from_secs(30))
        .unwrap();
    drop(old);
    let (code, err, took) = run_within(
        "sim-server",
        &[
            "serve",
            "--instance",
            &inst,
            "--episodes",
            "1",
            "--attach-timeout-s",
            "0.5",
        ],
        Duration::from_secs(30),
    );
    // It served (and gave up on a policy side): the leftover did not stop it.
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("no policy side attached"), "{err}");
    assert_eq!(
        err.lines().filter(|l| l.contains("half-made")).count(),
        1,
        "{err}"
    );
    assert!(err.contains(&path.display().to_string()), "{err}");
    assert!(took < Duration::from_secs(10), "took {took:?}");
}

#[test]
fn a_half_made_segment_of_a_live_process_is_reported_after_a_bounded_wait() {
    let _one = one_at_a_time();
    let inst = name("halflive");
    let _c = InstanceGuard::files_only(&inst);
    // This process holds the instance (as a server starting up would) ...
    let lock = quadsim_ipc::lock::ServeLock::acquire(&instance(&inst)).unwrap();
    // ... and its segment is half-made.
    let path = global_mgmt(&inst);
    let _p = Planted(vec![path.clone()]);
    std::fs::write(&path, [0_u8; 16]).unwrap();
    let (code, err, took) = run_within(
        "policy-runtime",
        &["run", "--instance", &inst, "--policy", "zero"],
        Duration::from_secs(30),
    );
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("still half-made"), "{err}");
    assert!(
        err.contains(&format!("process {}", std::process::id())),
        "{err}"
    );
    assert!(took < Duration::from_secs(10), "took {took:?}");
    assert!(path.exists(), "a live process's segment is not removed");
    drop(lock);
}

/// Waits until `inst` is served (its lock is held).
fn wait_locked(inst: &str) -> u32 {
    let lock = quadsim_ipc::lock::lock_path(&instance(inst));
    wait_for(
        &format!("{inst} to be served"),
        Duration::from_secs(60),
        || quadsim_ipc::lock::holder(&lock),
    )
}

#[test]
fn a_live_instance_is_kept_and_its_name_refused_from_another_ipc_root() {
    let _one = one_at_a_time();
    let inst = name("roots");
    let _c = InstanceGuard::files_only(&inst);
    let other = TempDir::new("other-root");
    let root = other.join("ipc");
    let mut s = Proc::spawn("sim-server", &["serve", "--instance", &inst]);
    let pid = wait_locked(&inst);
    assert_eq!(pid, s.0.id());
    // The lock comes first, the ports after it: wait until the files stop changing.
    let mut before = quadsim_ipc::instances::files_of(&inst).unwrap();
    loop {
        std::thread::sleep(Duration::from_millis(300));
        let now = quadsim_ipc::instances::files_of(&inst).unwrap();
        if now == before && quadsim_ipc::serving_pid(&instance(&inst)).is_some() {
            break;
        }
        before = now;
    }
    let under_other = |args: &[&str]| {
        Command::new(bin("sim-server"))
            .args(args)
            .env(quadsim_ipc::IPC_ROOT_ENV, &root)
            .output()
            .unwrap()
    };
    let me = listed_instance(&under_other(&["instances", "--json"]), &inst);
    assert_eq!(me["alive"], true, "{me}");
    assert_eq!(me["server_pid"], pid, "{me}");
    let clean = under_other(&["instances", "--clean"]);
    assert!(
        clean.status.success(),
        "{}",
        String::from_utf8_lossy(&clean.stderr)
    );
    let after = quadsim_ipc::instances::files_of(&inst).unwrap();
    assert_eq!(before, after, "--clean under another root removed files");
    let second = under_other(&["serve", "--instance", &inst]);
    let err = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!("already served by sim-server pid {pid}")),
        "{err}"
    );
    assert_eq!(
        quadsim_ipc::instances::files_of(&inst).unwrap(),
        before,
        "the refused server removed files"
    );
    s.signal(libc::SIGTERM);
    assert_eq!(s.exit_within(Duration::from_secs(10)).unwrap().0, Some(0));
    assert_eq!(
        quadsim_ipc::instances::files_of(&inst).unwrap(),
        Vec::<PathBuf>::new()
    );
}

#[test]
fn clean_exits_non_zero_when_it_cannot_remove_a_file() {
    let _one = one_at_a_time();
    if !is_root() {
        eprintln!("skipped: only root can make files owned by another user");
        return;
    }
    let inst = name("stuck");
    // A dead instance one of whose files is another user's.
    let path = PathBuf::from(format!(
        "/dev/shm/{}0354a209029e7d094a819e2d4030ea331e6caaf0_1.data",
        instance(&inst).file_prefix()
    ));
    let _p = Planted(vec![path.clone()]);
    std::fs::write(&path, b"x").unwrap();
    give_away(&path);
    let out = run("sim-server", &["instances", "--clean"]);
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{text}\n{err}");
    assert!(text.contains(&path.display().to_string()), "{text}");
    assert!(
        text.contains(&format!("owned by uid {OTHER_UID}")),
        "{text}"
    );
    assert!(err.contains("could not be removed"), "{err}");
    assert!(path.exists());
}

#[test]
fn an_ipc_root_too_long_for_socket_names_is_refused_with_a_sentence() {
    let long = TempDir::new(&"r".repeat(60));
    let root = long.join(&"x".repeat(60));
    let out = Command::new(bin("sim-server"))
        .args(["serve", "--instance", &name("longroot")])
        .env(quadsim_ipc::IPC_ROOT_ENV, &root)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains("more than the 107 a Unix socket path holds"),
        "{err}"
    );
    assert!(!err.contains("ResourceCreationFailed"), "{err}");
}
