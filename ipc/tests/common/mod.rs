//! Helpers of the IPC tests: unique instance names, leftover checks, child processes and the
//! lockstep loops both sides run.
#![allow(dead_code)]

use std::io::{BufRead, BufReader};
use std::process::{Child, ChildStdout, Command, Stdio};
use std::time::Duration;

use quadsim_ipc::{PolicySide, SimSide, WaitMode};
use shared_types::scenario::Scenario;
use shared_types::wire::{Control, ControlKind, ControlRequest, ControlResponse, Done};

/// Environment variable that turns the `child_process_entry` test into a child role.
pub const CHILD_ROLE: &str = "QUADSIM_IPC_TEST_ROLE";
/// Environment variable carrying the child's instance name.
pub const CHILD_INSTANCE: &str = "QUADSIM_IPC_TEST_INSTANCE";

/// The role and instance name of this test binary when it was re-executed as a child
/// ([`ChildProc::spawn`]); `None` in a normal test run.
pub fn child_role() -> Option<(String, String)> {
    let role = std::env::var(CHILD_ROLE).ok()?;
    let instance = std::env::var(CHILD_INSTANCE).expect("instance name");
    Some((role, instance))
}

pub const T: Duration = Duration::from_secs(10);

/// A unique instance name for a test: `<tag>-<pid>`.
pub fn instance(tag: &str) -> String {
    let name = format!("{tag}-{}", std::process::id());
    assert!(
        name.len() <= quadsim_ipc::MAX_INSTANCE_LEN,
        "{name} too long"
    );
    name
}

/// Files of exactly `instance` on this machine (shared memory, records, sockets).
pub fn leftovers(instance: &str) -> Vec<String> {
    quadsim_ipc::instances::files_of(instance)
        .expect("the IPC root")
        .iter()
        .map(|p| p.display().to_string())
        .collect()
}

/// Files of `instance` in `/dev/shm` only.
pub fn shm_files(instance: &str) -> Vec<String> {
    let mut files = leftovers(instance);
    files.retain(|f| f.starts_with("/dev/shm/") && !f[9..].contains('/'));
    files
}

/// Asserts that less than `bound` passed since `start`: a peer's death was seen well before
/// the wait's own timeout.
pub fn assert_within(start: std::time::Instant, bound: Duration) {
    let took = start.elapsed();
    assert!(took < bound, "took {took:?}, more than {bound:?}");
}

pub fn assert_clean(instance: &str) {
    let left = leftovers(instance);
    assert!(left.is_empty(), "leftovers of {instance}: {left:#?}");
}

/// A child process re-executing this test binary in `role`; its stdout is piped.
pub struct ChildProc {
    pub child: Child,
    pub stdout: BufReader<ChildStdout>,
}

impl ChildProc {
    pub fn spawn(role: &str, instance: &str) -> Self {
        let exe = std::env::current_exe().expect("current test binary");
        let mut child = Command::new(exe)
            .args([
                "child_process_entry",
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD_ROLE, role)
            .env(CHILD_INSTANCE, instance)
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("spawn child test process");
        let stdout = BufReader::new(child.stdout.take().expect("piped stdout"));
        Self { child, stdout }
    }

    /// [`ChildProc::spawn`], then [`ChildProc::wait_ready`].
    pub fn ready(role: &str, instance: &str) -> Self {
        let mut child = Self::spawn(role, instance);
        child.wait_ready();
        child
    }

    /// Kills the child (SIGKILL) `after` from now, from a thread of its own, so that the test
    /// can be waiting on it when it dies; join the handle once the death was seen.
    pub fn kill_after(mut self, after: Duration) -> std::thread::JoinHandle<()> {
        std::thread::spawn(move || {
            std::thread::sleep(after);
            self.kill9();
        })
    }

    /// Reads stdout lines until `READY` (libtest prints its own lines first).
    pub fn wait_ready(&mut self) {
        let mut line = String::new();
        loop {
            line.clear();
            let n = self.stdout.read_line(&mut line).expect("read child stdout");
            assert!(n > 0, "child exited before READY");
            if line.trim_end().ends_with("READY") {
                return;
            }
        }
    }

    /// SIGKILL (what `Child::kill` sends on Unix) and reap.
    pub fn kill9(&mut self) {
        self.child.kill().expect("kill child");
        self.child.wait().expect("reap child");
    }

    pub fn wait_success(&mut self) {
        let status = self.child.wait().expect("wait child");
        assert!(status.success(), "child failed: {status}");
    }
}

/// What the sim side of a lockstep run saw.
#[derive(Debug, Default)]
pub struct SimReport {
    pub actions: u64,
    pub scenarios: Vec<Scenario>,
}

fn target_for(step: u64) -> [f64; 12] {
    let mut q = [0.0; 12];
    for (j, v) in q.iter_mut().enumerate() {
        *v = step as f64 * 0.001 + j as f64;
    }
    q
}

/// The sim of a lockstep run: serves one reset, runs `steps` steps checking every action's
/// episode, step and targets, then serves stats and shutdown.
pub fn run_sim_lockstep(sim: &mut SimSide, steps: u64, mode: WaitMode) -> SimReport {
    let mut report = SimReport::default();
    let mut episode = 0;
    loop {
        let call = sim
            .wait_control(T, WaitMode::Event)
            .expect("control request");
        match call.decode().expect("valid request") {
            Control::Reset {
                scenario,
                horizon_steps,
                ..
            } => {
                assert_eq!(horizon_steps, steps);
                report.scenarios.push(scenario);
                episode += 1;
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Reset, episode, Default::default()),
                )
                .expect("respond reset");
                sim.publish_observation(|o| {
                    o.episode = episode;
                    o.step = 0;
                })
                .expect("publish step 0");
                for step in 0..steps {
                    let action = sim.wait_action(episode, step, T, mode).expect("action");
                    assert_eq!((action.episode, action.step), (episode, step));
                    assert_eq!(action.q_target, target_for(step));
                    report.actions += 1;
                    let done = if step + 1 == steps {
                        Done::Horizon
                    } else {
                        Done::Running
                    };
                    sim.publish_observation(|o| {
                        o.episode = episode;
                        o.step = step + 1;
                        o.done = done.code();
                        o.sensor.step = step + 1;
                        o.sensor.q_joint = action.q_target;
                    })
                    .expect("publish observation");
                }
            }
            Control::Stats => {
                let mut stats = shared_types::wire::EpisodeStatsWire {
                    episode,
                    steps: report.actions,
                    ..Default::default()
                };
                stats.refused_samples = sim.counters().refused_samples;
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Stats, episode, stats),
                )
                .expect("respond stats");
            }
            Control::Shutdown => {
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Shutdown, episode, Default::default()),
                )
                .expect("respond shutdown");
                return report;
            }
        }
    }
}

/// The policy of a lockstep run: reset, `steps` actions with the step numbers checked, stats,
/// shutdown.
pub fn run_policy_lockstep(policy: &mut PolicySide, steps: u64, mode: WaitMode) {
    let scenario = Scenario::on(shared_types::scenario::Terrain::Rough {
        max_height_m: 0.104,
    });
    let resp = policy
        .request(&ControlRequest::reset(11, &scenario, steps), T)
        .expect("reset");
    assert!(resp.is_ok());
    assert_eq!(resp.episode, 1);
    for step in 0..=steps {
        let obs = policy.wait_observation(T, mode).expect("observation");
        assert_eq!((obs.episode, obs.step), (1, step));
        let done = obs.done;
        if step == steps {
            assert_eq!(done, Done::Horizon);
            break;
        }
        assert_eq!(done, Done::Running);
        if step > 0 {
            assert_eq!(obs.sensor.q_joint, target_for(step - 1));
        }
        policy
            .publish_action(|a| {
                a.episode = obs.episode;
                a.step = obs.step;
                a.q_target = target_for(step);
            })
            .expect("publish action");
    }
    let stats = policy.request(&ControlRequest::stats(), T).expect("stats");
    assert!(stats.is_ok());
    assert_eq!(stats.stats.steps, steps);
    assert_eq!(stats.stats.refused_samples, 0);
    let bye = policy
        .request(&ControlRequest::shutdown(), T)
        .expect("shutdown");
    assert!(bye.is_ok());
    assert_eq!(policy.counters(), Default::default());
}
