//! The three rollout paths agree, parallel instances stay apart, and the faults of a real
//! deployment (a dead policy, a killed server, bad samples) are handled, over real processes.

use quadsim_ipc::{ControlClient, PolicySide, WaitError, WaitMode};
use quadsim_tests::{run_json, wait_until, InstanceGuard, Proc};
use shared_types::scenario::Scenario;
use shared_types::wire::{ControlRequest, ControlResponse, Done};
use std::time::{Duration, Instant};

fn instance(tag: &str) -> InstanceGuard {
    InstanceGuard::new(&format!("e2e-{tag}-{}", std::process::id()))
}

fn hash_via(via: &str, terrain: &str, seed: &str) -> String {
    hash_of_policy_via(None, via, terrain, seed)
}

/// State hash of a 300-step rollout of `policy` (θ = 0 when `None`).
fn hash_of_policy_via(policy: Option<&str>, via: &str, terrain: &str, seed: &str) -> String {
    let mut args = vec![
        "rollout",
        "--via",
        via,
        "--terrain",
        terrain,
        "--seed",
        seed,
        "--steps",
        "300",
        "--json",
    ];
    if let Some(p) = policy {
        args.extend(["--policy", p]);
    }
    let v = run_json("trainer", &args);
    v["state_hash"].as_str().unwrap().to_string()
}

#[test]
fn inproc_ipc_and_runtime_give_the_same_state_hash() {
    for terrain in ["flat", "rough:0.104"] {
        let a = hash_via("inproc", terrain, "3");
        let b = hash_via("ipc", terrain, "3");
        let c = hash_via("runtime", terrain, "3");
        assert_eq!(a, b, "{terrain}: inproc vs ipc");
        assert_eq!(a, c, "{terrain}: inproc vs runtime");
    }
}

#[test]
fn trained_closed_loop_policies_give_the_same_state_hash_on_every_path() {
    // With θ = 0 the observations never reach the actions; with a trained policy the sensor
    // samples, their transport, the normalizer and the policy file all feed the hash.
    let open_loop = hash_via("inproc", "rough:0.104", "5");
    for obs in ["imu", "imu-force", "imu-contacts"] {
        let policy = format!(
            "{}/../docs/reproduction/policies/{obs}.json",
            env!("CARGO_MANIFEST_DIR")
        );
        let a = hash_of_policy_via(Some(&policy), "inproc", "rough:0.104", "5");
        let b = hash_of_policy_via(Some(&policy), "ipc", "rough:0.104", "5");
        let c = hash_of_policy_via(Some(&policy), "runtime", "rough:0.104", "5");
        assert_ne!(a, open_loop, "{obs}: the policy must change the rollout");
        assert_eq!(a, b, "{obs}: inproc vs ipc");
        assert_eq!(a, c, "{obs}: inproc vs runtime");
    }
}

#[test]
fn two_instances_at_once_each_match_their_inproc_hash() {
    let run = |seed: &'static str| std::thread::spawn(move || hash_via("ipc", "rough:0.104", seed));
    let (a, b) = (run("11"), run("12"));
    let (a, b) = (a.join().unwrap(), b.join().unwrap());
    assert_ne!(a, b);
    assert_eq!(a, hash_via("inproc", "rough:0.104", "11"));
    assert_eq!(b, hash_via("inproc", "rough:0.104", "12"));
}

fn stats(client: &mut ControlClient) -> ControlResponse {
    client
        .request(&ControlRequest::stats(), Duration::from_secs(5))
        .expect("stats")
}

/// A control client of `name`'s sim-server, once it serves, that has started an episode on
/// flat ground (`seed`, `horizon_steps`; 0: until a fall).
fn client_with_episode(name: &str, seed: u64, horizon_steps: u64) -> ControlClient {
    let mut client = ControlClient::create(name).unwrap();
    client.wait_for_server(Duration::from_secs(20)).unwrap();
    let r = client
        .request(
            &ControlRequest::reset(seed, &Scenario::flat(), horizon_steps),
            Duration::from_secs(20),
        )
        .unwrap();
    assert!(r.is_ok(), "reset refused: {r:?}");
    client
}

#[test]
fn lockstep_server_survives_a_dead_policy_and_serves_the_next_one() {
    let name = instance("deadpolicy");
    let _server = Proc::spawn_quiet(
        "sim-server",
        &["serve", "--instance", &*name, "--peer-timeout-s", "1"],
    );
    let mut policy = Proc::spawn_quiet("policy-runtime", &["run", "--instance", &*name]);
    let mut client = client_with_episode(&name, 1, 0);
    wait_until("steps", Duration::from_secs(20), || {
        stats(&mut client).stats.steps > 50
    });
    policy.kill9();
    let killed_at = Instant::now();
    wait_until("peer lost", Duration::from_secs(30), || {
        stats(&mut client).stats.done == Done::PeerLost.code()
    });
    // Noticed after the 1 s peer timeout, not at some later wake-up: the bound is the timeout
    // plus 9 s of margin for a 2-core machine under full load (it takes ~1.1 s when quiet).
    assert!(
        killed_at.elapsed() < Duration::from_secs(10),
        "noticed after {:?}",
        killed_at.elapsed()
    );
    // A restarted peer and a new reset work.
    let _policy2 = Proc::spawn_quiet("policy-runtime", &["run", "--instance", &*name]);
    let r = client
        .request(
            &ControlRequest::reset(2, &Scenario::flat(), 100),
            Duration::from_secs(20),
        )
        .unwrap();
    assert!(r.is_ok(), "reset after peer loss");
    wait_until("second episode to finish", Duration::from_secs(20), || {
        let s = stats(&mut client).stats;
        s.done == Done::Horizon.code() && s.steps == 100
    });
    let _ = client.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

/// A realtime sim-server (at `rate_hz`, or its default) with a policy-runtime attached, and an
/// endless episode on flat ground started and running (more than `steps` steps taken).
fn realtime_episode(name: &str, rate_hz: Option<&str>, steps: u64) -> (Proc, Proc, ControlClient) {
    let mut args = vec!["serve", "--instance", name, "--mode", "realtime"];
    if let Some(r) = rate_hz {
        args.extend(["--rate-hz", r]);
    }
    let server = Proc::spawn_quiet("sim-server", &args);
    let policy = Proc::spawn_quiet("policy-runtime", &["run", "--instance", name]);
    let mut client = client_with_episode(name, 1, 0);
    wait_until("steps", Duration::from_secs(10), || {
        stats(&mut client).stats.steps > steps
    });
    (server, policy, client)
}

#[test]
fn realtime_server_holds_a_safe_stance_when_the_policy_dies() {
    let name = instance("realtime");
    let (_server, mut policy, mut client) = realtime_episode(&name, None, 50);
    policy.kill9();
    let at_kill = stats(&mut client).stats;
    // Waits for 50 more misses to be counted (how long that takes depends on the machine's
    // load), then checks that the episode went on stepping on the held and then the standing
    // targets: a step per miss, but for the one whose miss may be counted and its step not yet
    // taken when the stats are read.
    wait_until("50 deadline misses", Duration::from_secs(60), || {
        stats(&mut client).stats.deadline_misses >= at_kill.deadline_misses + 50
    });
    let s = stats(&mut client).stats;
    assert_eq!(s.done, Done::Running.code(), "realtime keeps running");
    assert!(
        s.steps + 1 >= at_kill.steps + 50,
        "stepped on without a policy: {} → {}",
        at_kill.steps,
        s.steps
    );
    assert!(
        s.base_pos_f_world[2] > 0.12,
        "still standing: base z {}",
        s.base_pos_f_world[2]
    );
    let _ = client.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

#[test]
fn a_killed_server_leaves_nothing_that_stops_the_next_one() {
    let name = instance("kill9");
    let mut first = Proc::spawn_quiet("sim-server", &["serve", "--instance", &*name]);
    let mut client = ControlClient::create(&name).unwrap();
    client.wait_for_server(Duration::from_secs(20)).unwrap();
    let _ = stats(&mut client);
    first.kill9();
    // A client waiting on the dead server gets an error, not a hang.
    let start = Instant::now();
    let e = client.request(&ControlRequest::stats(), Duration::from_secs(3));
    assert!(e.is_err(), "request to a dead server must fail");
    assert!(start.elapsed() < Duration::from_secs(5));
    drop(client);
    let _second = Proc::spawn_quiet("sim-server", &["serve", "--instance", &*name]);
    let _policy = Proc::spawn_quiet("policy-runtime", &["run", "--instance", &*name]);
    let mut client = client_with_episode(&name, 1, 20);
    wait_until("episode on the new server", Duration::from_secs(20), || {
        stats(&mut client).stats.done == Done::Horizon.code()
    });
    let _ = client.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

#[test]
fn policy_runtime_exits_when_its_server_is_killed() {
    let name = instance("orphan");
    let mut server = Proc::spawn_quiet("sim-server", &["serve", "--instance", &*name]);
    let mut policy = Proc::spawn_quiet("policy-runtime", &["run", "--instance", &*name]);
    let mut client = client_with_episode(&name, 1, 0);
    wait_until("steps", Duration::from_secs(10), || {
        stats(&mut client).stats.steps > 20
    });
    server.kill9();
    assert!(
        policy.exited_within(Duration::from_secs(5)),
        "policy-runtime must not hang"
    );
}

#[test]
fn bad_actions_are_refused_and_counted_by_a_real_server() {
    let name = instance("badaction");
    let (_server, mut side) = server_and_side(&name, &[], 1, 10);
    let obs = side
        .wait_observation(Duration::from_secs(10), WaitMode::Event)
        .unwrap();
    assert_eq!(obs.step, 0);
    let episode = obs.episode;
    let good = obs.sensor.q_joint;
    // NaN target, a step from the future, another layout version: each refused.
    side.publish_action(|a| {
        a.episode = episode;
        a.step = 0;
        a.q_target = good;
        a.q_target[3] = f64::NAN;
    })
    .unwrap();
    side.publish_action(|a| {
        a.episode = episode;
        a.step = 5;
        a.q_target = good;
    })
    .unwrap();
    side.publish_action(|a| {
        a.layout_version = 999;
        a.episode = episode;
        a.step = 0;
        a.q_target = good;
    })
    .unwrap();
    // The valid action still goes through.
    side.publish_action(|a| {
        a.episode = episode;
        a.step = 0;
        a.q_target = good;
    })
    .unwrap();
    let next = loop {
        match side.wait_observation(Duration::from_secs(10), WaitMode::Event) {
            Ok(o) => break o,
            Err(WaitError::Refused { .. }) => continue,
            Err(e) => panic!("{e}"),
        }
    };
    assert_eq!(next.step, 1);
    let s = side
        .request(&ControlRequest::stats(), Duration::from_secs(5))
        .unwrap();
    assert_eq!(s.stats.refused_samples, 3, "{:?}", s.stats);
    let _ = side.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

/// Realtime episodes are paced by the wall clock: never faster than `--rate-hz`, whatever the
/// policy's speed (a loop that stepped as soon as an action arrived would run at thousands of
/// steps per second here). The upper bound holds under any load, which only slows the loop; the
/// lower bound (a quarter of the rate) leaves room for a loaded 2-core machine.
#[test]
fn realtime_episodes_are_paced_at_the_rate() {
    let name = instance("pacing");
    let (_server, _policy, mut client) = realtime_episode(&name, Some("50"), 5);
    let (steps0, t0) = (stats(&mut client).stats.steps, Instant::now());
    std::thread::sleep(Duration::from_millis(1000));
    let steps1 = stats(&mut client).stats.steps;
    let elapsed = t0.elapsed().as_secs_f64();
    let ran = (steps1 - steps0) as f64;
    // The two stats requests bracket the interval: allow one period at each end.
    assert!(
        ran <= 50.0 * elapsed + 2.0,
        "{ran} steps in {elapsed:.3} s at 50 Hz: faster than the wall clock"
    );
    assert!(
        ran >= 0.25 * 50.0 * elapsed,
        "{ran} steps in {elapsed:.3} s at 50 Hz"
    );
    let _ = client.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

/// A `sim-server serve` (with `server_args`) and this process as its policy side, with an
/// episode on flat ground (`seed`, `horizon_steps`; 0: until a fall) reset and accepted.
fn server_and_side(
    name: &str,
    server_args: &[&str],
    seed: u64,
    horizon_steps: u64,
) -> (Proc, PolicySide) {
    let mut args = vec!["serve", "--instance", name];
    args.extend_from_slice(server_args);
    let server = Proc::spawn_quiet("sim-server", &args);
    let mut side = PolicySide::create(name).unwrap();
    side.wait_for_server(Duration::from_secs(20)).unwrap();
    let r = side
        .request(
            &ControlRequest::reset(seed, &Scenario::flat(), horizon_steps),
            Duration::from_secs(20),
        )
        .unwrap();
    assert!(r.is_ok());
    (server, side)
}

/// A lockstep server whose policy side is alive (its ports open) but never answers ends the
/// episode as `peer lost` after the peer timeout, without a step; the side that stayed is told
/// with a final observation.
#[test]
fn a_silent_but_alive_policy_is_a_lost_peer() {
    let name = instance("silent");
    let (_server, mut side) = server_and_side(&name, &["--peer-timeout-s", "1"], 4, 100);
    let first = side
        .wait_observation(Duration::from_secs(20), WaitMode::Event)
        .unwrap();
    assert_eq!((first.step, first.done), (0, Done::Running));
    // Never answer: the next observation is the server giving up on us.
    let last = side
        .wait_observation(Duration::from_secs(30), WaitMode::Event)
        .unwrap();
    assert_eq!((last.step, last.done), (0, Done::PeerLost));
    let st = side
        .request(&ControlRequest::stats(), Duration::from_secs(5))
        .unwrap()
        .stats;
    assert_eq!((st.done, st.steps), (Done::PeerLost.code(), 0));
    let _ = side.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}

/// Realtime with a policy that is late but alive: it answers only every other observation,
/// and then too late for its period. Each late step holds the last action, so the joints
/// follow the policy's targets, not the standing pose (the misses never reach 25 in a row).
///
/// Ignored in `cargo test`: on a loaded 2-core machine this process can be descheduled for
/// 25 periods (250 ms), after which the standing pose is the right answer and the test fails
/// (seen once in a fresh-clone CI run beside a release build and cargo-mutants). The rule
/// itself is held by `sim-server`'s `HeldTarget` unit test; run this one by hand with
/// `cargo test -p quadsim-tests --test ipc_paths -- --ignored`.
#[test]
#[ignore = "load-sensitive realtime timing; the rule is unit-tested (HeldTarget)"]
fn realtime_holds_a_late_policys_last_action() {
    let name = instance("late");
    let (_server, mut side) = server_and_side(&name, &["--mode", "realtime"], 1, 0);
    // The standing pose with every hip turned out by 0.3 rad: a target no other rule gives.
    let stand = [0.0, -0.944_112_886_868_106_7, 1.584_751_017_532_221_3];
    let mut target = [0.0; 12];
    for leg in 0..4 {
        target[3 * leg..3 * leg + 3].copy_from_slice(&stand);
        target[3 * leg] = if leg % 2 == 0 { 0.3 } else { -0.3 };
    }
    let mut last = None;
    let mut answered = 0;
    while answered < 60 {
        let obs = match side.wait_observation(Duration::from_secs(20), WaitMode::Event) {
            Ok(o) => o,
            Err(WaitError::Refused { .. }) => continue,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(obs.done, Done::Running, "realtime keeps running");
        if obs.step % 2 == 1 {
            continue;
        }
        // Late: past the 10 ms period of this step (the action lands in the next one).
        std::thread::sleep(Duration::from_millis(12));
        side.publish_action(|a| {
            a.episode = obs.episode;
            a.step = obs.step;
            a.q_target = target;
        })
        .unwrap();
        answered += 1;
        last = Some(obs);
    }
    let st = side
        .request(&ControlRequest::stats(), Duration::from_secs(5))
        .unwrap()
        .stats;
    // At least the 59 odd steps between the 60 answered ones missed (the late answers miss
    // too, unless the server itself ran late enough under load to find them in time).
    assert!(st.deadline_misses >= 59, "misses: {}", st.deadline_misses);
    let q = last.unwrap().sensor.q_joint;
    for leg in 0..4 {
        let hip = q[3 * leg];
        assert!(
            (hip - target[3 * leg]).abs() < 0.1,
            "leg {leg}: hip at {hip} rad, the held target is {} (stand: 0)",
            target[3 * leg]
        );
    }
    let _ = side.request(&ControlRequest::shutdown(), Duration::from_secs(5));
}
