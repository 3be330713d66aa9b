//! Sim side ↔ policy side over iceoryx2: lockstep in threads and processes, refusals, control
//! requests, stale resources after SIGKILL, dead peers and timeouts.

mod common;

use std::thread;
use std::time::{Duration, Instant};

use common::{
    assert_clean, assert_within, child_role, instance, leftovers, run_policy_lockstep,
    run_sim_lockstep, shm_files, ChildProc, T,
};
use iceoryx2::prelude::{CallbackProgression, Node, NodeState};
use quadsim_ipc::{
    config_for, CreateError, InstanceName, Ipc, PolicySide, RequestError, ServiceKind, SimSide,
    WaitError, WaitMode,
};
use shared_types::scenario::{BallLaunch, DynamicsRandomization, Scenario, Terrain};
use shared_types::wire::{
    Control, ControlErrorCode, ControlKind, ControlRequest, ControlResponse, Done,
    EpisodeStatsWire, SampleError, LAYOUT_VERSION,
};

/// Child roles, run when this test binary is re-executed with `QUADSIM_IPC_TEST_ROLE` set; a no-op
/// otherwise.
#[test]
fn child_process_entry() {
    let Some((role, instance)) = child_role() else {
        return;
    };
    match role.as_str() {
        "policy-lockstep" => {
            let mut policy = PolicySide::create(&instance).expect("policy side");
            println!("READY");
            run_policy_lockstep(&mut policy, 1000, WaitMode::Event);
        }
        "sim-hold" => {
            let _sim = SimSide::create(&instance).expect("sim side");
            println!("READY");
            thread::sleep(Duration::from_secs(60));
        }
        "policy-hold" => {
            let _policy = PolicySide::create(&instance).expect("policy side");
            println!("READY");
            thread::sleep(Duration::from_secs(60));
        }
        other => panic!("unknown child role {other}"),
    }
}

/// 1000 lockstep steps between a sim side (this thread, waiting in `sim_mode`) and a policy
/// side (a thread of its own, in `policy_mode`); the sim side is returned, still open.
fn lockstep_in_threads(
    name: &str,
    sim_mode: WaitMode,
    policy_mode: WaitMode,
) -> (SimSide, common::SimReport) {
    let mut sim = SimSide::create(name).expect("sim side");
    let policy = thread::spawn({
        let name = name.to_string();
        move || {
            let mut policy = PolicySide::create(&name).expect("policy side");
            run_policy_lockstep(&mut policy, 1000, policy_mode);
        }
    });
    let report = run_sim_lockstep(&mut sim, 1000, sim_mode);
    policy.join().expect("policy thread");
    (sim, report)
}

#[test]
fn lockstep_1000_steps_two_threads() {
    let name = instance("lockstep-threads");
    assert_clean(&name);
    let (sim, report) = lockstep_in_threads(&name, WaitMode::Event, WaitMode::Event);
    assert_eq!(report.actions, 1000);
    assert_eq!(
        report.scenarios,
        vec![Scenario::on(Terrain::Rough {
            max_height_m: 0.104
        })]
    );
    assert!(
        !shm_files(&name).is_empty(),
        "shared memory lives in /dev/shm"
    );
    drop(sim);
    assert_clean(&name);
}

#[test]
fn lockstep_1000_steps_spin_and_hybrid() {
    let name = instance("lockstep-spin");
    let hybrid = WaitMode::Hybrid(Duration::from_micros(50));
    let (sim, report) = lockstep_in_threads(&name, hybrid, WaitMode::Spin);
    assert_eq!(report.actions, 1000);
    drop(sim);
    assert_clean(&name);
}

#[test]
fn lockstep_1000_steps_two_processes() {
    let name = instance("lockstep-procs");
    let mut sim = SimSide::create(&name).expect("sim side");
    let mut child = ChildProc::ready("policy-lockstep", &name);
    let report = run_sim_lockstep(&mut sim, 1000, WaitMode::Event);
    child.wait_success();
    assert_eq!(report.actions, 1000);
    drop(sim);
    assert_clean(&name);
}

/// Asserts that `err` is the peer behind `port` gone.
fn assert_peer_gone(err: &WaitError, port: &str) {
    assert!(
        matches!(err, WaitError::PeerGone { port: p, .. } if *p == port),
        "{err:?}"
    );
}

/// Runs `f` with a sim side and a policy side, both in this process, of a fresh instance
/// `tag`; then checks that closing them left no file behind.
fn with_both_sides(tag: &str, f: impl FnOnce(&str, &mut SimSide, &mut PolicySide)) {
    let name = instance(tag);
    {
        let mut sim = SimSide::create(&name).expect("sim side");
        let mut policy = PolicySide::create(&name).expect("policy side");
        f(&name, &mut sim, &mut policy);
    }
    assert_clean(&name);
}

#[test]
fn layout_version_mismatch_refused() {
    with_both_sides("layout", |name, sim, policy| {
        policy
            .publish_action(|a| {
                a.layout_version = LAYOUT_VERSION + 1;
                a.episode = 1;
            })
            .expect("publish");
        match sim.wait_action(1, 0, T, WaitMode::Event) {
            Err(WaitError::Refused {
                service,
                source: SampleError::LayoutVersion { got, want },
            }) => {
                assert_eq!((got, want), (LAYOUT_VERSION + 1, LAYOUT_VERSION));
                assert_eq!(service.service, ServiceKind::Action);
                assert_eq!(service.to_string(), format!("quadsim/{name}/action"));
            }
            other => panic!("expected a layout refusal, got {other:?}"),
        }
        assert_eq!(sim.counters().refused_samples, 1);
        policy.publish_action(|a| a.episode = 1).expect("publish");
        let ok = sim
            .wait_action(1, 0, T, WaitMode::Event)
            .expect("valid action");
        assert_eq!(ok.layout_version, LAYOUT_VERSION);

        sim.publish_observation(|o| o.layout_version = 0)
            .expect("publish");
        let err = policy
            .wait_observation(T, WaitMode::Event)
            .expect_err("refused");
        assert!(
            matches!(
                err,
                WaitError::Refused {
                    source: SampleError::LayoutVersion { got: 0, .. },
                    ..
                }
            ),
            "{err:?}"
        );
        let msg = err.to_string();
        assert!(
            msg.contains(&format!("quadsim/{name}/observation")),
            "{msg}"
        );
        assert_eq!(policy.counters().refused_samples, 1);
    });
}

#[test]
fn nan_target_refused() {
    with_both_sides("nan", |_, sim, policy| {
        for (joint, value) in [(4, f64::NAN), (11, f64::INFINITY), (0, f64::NEG_INFINITY)] {
            policy
                .publish_action(|a| {
                    a.episode = 2;
                    a.step = 5;
                    a.q_target[joint] = value;
                })
                .expect("publish");
            match sim.wait_action(2, 5, T, WaitMode::Event) {
                Err(WaitError::Refused {
                    source: SampleError::NonFiniteTarget { joint: j, value: v },
                    ..
                }) => {
                    assert_eq!(j, joint);
                    assert_eq!(v.to_bits(), value.to_bits());
                }
                other => panic!("expected a non-finite refusal, got {other:?}"),
            }
        }
        assert_eq!(sim.counters().refused_samples, 3);
    });
}

#[test]
fn out_of_order_step_refused() {
    with_both_sides("order", |_, sim, policy| {
        // An action for the wrong step of the current episode is refused.
        policy
            .publish_action(|a| {
                a.episode = 3;
                a.step = 8;
            })
            .expect("publish");
        assert!(matches!(
            sim.wait_action(3, 7, T, WaitMode::Event),
            Err(WaitError::Refused {
                source: SampleError::StepOutOfOrder { got: 8, want: 7 },
                ..
            })
        ));
        // One of a later episode is refused, one of an earlier episode dropped as stale.
        policy.publish_action(|a| a.episode = 4).expect("publish");
        assert!(matches!(
            sim.wait_action(3, 7, T, WaitMode::Event),
            Err(WaitError::Refused {
                source: SampleError::EpisodeMismatch { got: 4, want: 3 },
                ..
            })
        ));
        policy.publish_action(|a| a.episode = 2).expect("publish");
        policy
            .publish_action(|a| {
                a.episode = 3;
                a.step = 7;
            })
            .expect("publish");
        let ok = sim
            .wait_action(3, 7, T, WaitMode::Event)
            .expect("fresh action");
        assert_eq!((ok.episode, ok.step), (3, 7));
        assert_eq!(sim.counters().refused_samples, 2);
        assert_eq!(sim.counters().stale_samples, 1);

        // Observations must advance within an episode.
        for step in [0, 1, 1] {
            sim.publish_observation(|o| {
                o.episode = 1;
                o.step = step;
            })
            .expect("publish");
        }
        assert_eq!(
            policy
                .wait_observation(T, WaitMode::Event)
                .expect("step 0")
                .step,
            0
        );
        assert_eq!(
            policy
                .wait_observation(T, WaitMode::Event)
                .expect("step 1")
                .step,
            1
        );
        assert!(matches!(
            policy.wait_observation(T, WaitMode::Event),
            Err(WaitError::Refused {
                source: SampleError::StepOutOfOrder { got: 1, want: 2 },
                ..
            })
        ));
        sim.publish_observation(|o| {
            o.episode = 1;
            o.step = 2;
            o.done = 99;
        })
        .expect("publish");
        assert!(matches!(
            policy.wait_observation(T, WaitMode::Event),
            Err(WaitError::Refused {
                source: SampleError::UnknownDone(99),
                ..
            })
        ));
    });
}

/// What the control server thread saw.
#[derive(Debug, Default)]
struct Served {
    resets: Vec<(u64, Scenario, u64)>,
    control_pending: u32,
    refused: Vec<ControlErrorCode>,
}

fn serve_control(name: &str) -> Served {
    let mut sim = SimSide::create(name).expect("sim side");
    let mut served = Served::default();
    let mut episode = 0;
    let mut pending = None;
    loop {
        let call = match pending.take() {
            Some(call) => call,
            None => sim
                .wait_control(T, WaitMode::Event)
                .expect("control request"),
        };
        let kind = call.request().kind;
        match call.decode() {
            Ok(Control::Reset {
                seed,
                scenario,
                horizon_steps,
            }) => {
                let ended = EpisodeStatsWire {
                    episode,
                    done: Done::Aborted.code(),
                    ..Default::default()
                };
                episode += 1;
                served.resets.push((seed, scenario, horizon_steps));
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Reset, episode, ended),
                )
                .expect("respond");
                sim.publish_observation(|o| o.episode = episode)
                    .expect("publish step 0");
                // Wait for the first action; a control request may come first.
                match sim.wait_action(episode, 0, T, WaitMode::Event) {
                    Ok(_) => {}
                    Err(WaitError::ControlPending { .. }) => {
                        served.control_pending += 1;
                        pending = sim.poll_control().expect("poll");
                        assert!(pending.is_some());
                    }
                    Err(e) => panic!("unexpected {e}"),
                }
            }
            Ok(Control::Stats) => {
                let stats = EpisodeStatsWire {
                    episode,
                    steps: 42,
                    total_reward: 1.5,
                    ..Default::default()
                };
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Stats, episode, stats),
                )
                .expect("respond");
            }
            Ok(Control::Shutdown) => {
                sim.respond(
                    call,
                    &ControlResponse::ok(ControlKind::Shutdown, episode, Default::default()),
                )
                .expect("respond");
                return served;
            }
            Err(e) => {
                served.refused.push(e.control_error());
                sim.respond(
                    call,
                    &ControlResponse::refused(kind, e.control_error(), episode, Default::default()),
                )
                .expect("respond");
            }
        }
    }
}

#[test]
fn control_reset_stats_shutdown() {
    let name = instance("control");
    let server = thread::spawn({
        let name = name.clone();
        move || serve_control(&name)
    });
    let mut policy = PolicySide::create(&name).expect("policy side");
    let pushed = Scenario {
        terrain: Terrain::Incline {
            slope_rad: 8f64.to_radians(),
        },
        ball: Some(BallLaunch::default()),
        dynamics: Some(DynamicsRandomization::default()),
    };

    let r1 = policy
        .request(&ControlRequest::reset(7, &pushed, 5000), T)
        .expect("reset 1");
    assert!(r1.is_ok());
    assert_eq!(r1.kind, ControlKind::Reset.code());
    assert_eq!(r1.episode, 1);

    // A second reset while the sim waits for episode 1's first action.
    let r2 = policy
        .request(&ControlRequest::reset(8, &Scenario::flat(), 100), T)
        .expect("reset 2");
    assert_eq!(r2.episode, 2);
    assert_eq!(r2.stats.episode, 1);
    assert_eq!(r2.stats.done, Done::Aborted.code());
    // Episode 1's unread step-0 observation is stale now.
    let obs = policy
        .wait_observation(T, WaitMode::Event)
        .expect("observation");
    assert_eq!((obs.episode, obs.step), (2, 0));
    assert_eq!(policy.counters().stale_samples, 1);
    policy
        .publish_action(|a| a.episode = 2)
        .expect("answer step 0");

    let stats = policy.request(&ControlRequest::stats(), T).expect("stats");
    assert!(stats.is_ok());
    assert_eq!(stats.error(), ControlErrorCode::None);
    assert_eq!((stats.stats.episode, stats.stats.steps), (2, 42));
    assert_eq!(stats.stats.total_reward, 1.5);

    let mut bad_kind = ControlRequest::stats();
    bad_kind.kind = 9;
    let refused = policy.request(&bad_kind, T).expect("answered");
    assert!(!refused.is_ok());
    assert_eq!(refused.kind, 9);
    assert_eq!(refused.error(), ControlErrorCode::UnknownKind);

    let mut bad_layout = ControlRequest::stats();
    bad_layout.layout_version = 77;
    let refused = policy.request(&bad_layout, T).expect("answered");
    assert_eq!(refused.error(), ControlErrorCode::LayoutVersion);

    let bye = policy
        .request(&ControlRequest::shutdown(), T)
        .expect("shutdown");
    assert!(bye.is_ok());
    assert_eq!(bye.kind, ControlKind::Shutdown.code());

    let served = server.join().expect("server thread");
    assert_eq!(
        served.resets,
        vec![(7, pushed, 5000), (8, Scenario::flat(), 100)]
    );
    assert_eq!(served.control_pending, 1);
    assert_eq!(
        served.refused,
        vec![
            ControlErrorCode::UnknownKind,
            ControlErrorCode::LayoutVersion
        ]
    );
    drop(policy);
    assert_clean(&name);
}

#[test]
fn dropped_call_fails_the_request() {
    let name = instance("dropped-call");
    let server = thread::spawn({
        let name = name.clone();
        move || {
            let mut sim = SimSide::create(&name).expect("sim side");
            let call = sim.wait_control(T, WaitMode::Event).expect("request");
            assert!(call.client_waiting());
            drop(call);
            let call = sim.wait_control(T, WaitMode::Event).expect("request");
            assert_eq!(call.decode(), Ok(Control::Shutdown));
            let bye = ControlResponse::ok(ControlKind::Shutdown, 0, Default::default());
            sim.respond(call, &bye).expect("respond");
        }
    });
    {
        let mut policy = PolicySide::create(&name).expect("policy side");
        let err = policy
            .request(&ControlRequest::stats(), T)
            .expect_err("dropped");
        assert!(matches!(err, RequestError::Dropped { .. }), "{err:?}");
        let bye = policy
            .request(&ControlRequest::shutdown(), T)
            .expect("shutdown");
        assert!(bye.is_ok());
        server.join().expect("server thread");
    }
    assert_clean(&name);
}

fn dead_nodes(name: &str) -> usize {
    let config = config_for(&InstanceName::new(name).expect("name")).expect("config");
    let mut dead = 0;
    Node::<Ipc>::list(&config, |state| {
        if matches!(state, NodeState::Dead(_)) {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .expect("list nodes");
    dead
}

#[test]
fn stale_segments_after_sigkill_are_cleaned() {
    let name = instance("stale");
    assert_clean(&name);
    let mut child = ChildProc::ready("sim-hold", &name);
    let before = shm_files(&name);
    assert!(!before.is_empty(), "the child's shared memory exists");
    child.kill9();
    assert_eq!(
        shm_files(&name),
        before,
        "SIGKILL leaves the segments behind"
    );
    assert_eq!(dead_nodes(&name), 1, "the killed sim is a dead node");

    {
        // A new sim side of the same instance starts cleanly (the dead one's publisher and
        // server would otherwise exhaust the one-publisher, one-server limits).
        let mut sim = SimSide::create(&name).expect("new sim side after SIGKILL");
        assert_eq!(dead_nodes(&name), 0, "creation cleaned up the dead node");
        let mut policy = PolicySide::create(&name).expect("policy side");
        sim.publish_observation(|o| o.episode = 1).expect("publish");
        let obs = policy
            .wait_observation(T, WaitMode::Event)
            .expect("observation");
        assert_eq!(obs.episode, 1);
        policy.publish_action(|a| a.episode = 1).expect("publish");
        sim.wait_action(1, 0, T, WaitMode::Event).expect("action");
    }
    assert_clean(&name);
}

#[test]
fn remove_stale_resources_by_hand() {
    let name = instance("stale-hand");
    let mut child = ChildProc::ready("policy-hold", &name);
    child.kill9();
    assert!(!leftovers(&name).is_empty());
    // Reaped, the child is dead; its node is listed as dead once its monitor lock is seen
    // released (once, under load in CI, the cleanup below found it not yet dead).
    let start = Instant::now();
    while dead_nodes(&name) != 1 {
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "the killed policy's node is not listed as dead after 5 s"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let (cleaned, failed) = quadsim_ipc::remove_stale_resources(&name).expect("cleanup node");
    assert_eq!((cleaned, failed), (1, 0));
    assert_clean(&name);
}

#[test]
fn client_times_out_without_server() {
    let name = instance("no-server");
    {
        let mut policy = PolicySide::create(&name).expect("policy side");
        let start = Instant::now();
        let err = policy
            .request(&ControlRequest::stats(), Duration::from_millis(200))
            .expect_err("no server");
        let took = start.elapsed();
        assert!(matches!(err, RequestError::NoServer { .. }), "{err:?}");
        // At least the timeout; at most the timeout plus a margin for a 2-core machine under
        // full load (~200 ms when quiet).
        assert!(
            took >= Duration::from_millis(200) && took < Duration::from_secs(10),
            "{took:?}"
        );
        assert!(err.to_string().contains(&name), "{err}");

        assert!(matches!(
            policy.wait_for_server(Duration::from_millis(50)),
            Err(WaitError::Timeout { .. })
        ));
        // No publisher at all: the wait ends at the first liveness check, not at the timeout.
        let start = Instant::now();
        let err = policy
            .wait_observation(Duration::from_secs(30), WaitMode::Event)
            .expect_err("no sim");
        assert_peer_gone(&err, "publisher");
        // Far below the 30 s timeout (the liveness interval plus load margin).
        assert_within(start, Duration::from_secs(10));
    }
    {
        // With a sim that publishes nothing, the wait times out.
        let _sim = SimSide::create(&name).expect("sim side");
        let mut policy = PolicySide::create(&name).expect("policy side");
        let start = Instant::now();
        let err = policy
            .wait_observation(Duration::from_millis(100), WaitMode::Event)
            .expect_err("nothing published");
        assert!(matches!(err, WaitError::Timeout { .. }), "{err:?}");
        assert!(start.elapsed() >= Duration::from_millis(100));
        let msg = err.to_string();
        assert!(msg.contains("waiting for an observation"), "{msg}");
    }
    assert_clean(&name);
}

/// A policy side of `name` attached to a `sim-hold` child that is killed 100 ms from now;
/// join the handle once the death was seen.
fn policy_of_a_dying_server(name: &str) -> (PolicySide, thread::JoinHandle<()>) {
    let child = ChildProc::ready("sim-hold", name);
    let policy = PolicySide::create(name).expect("policy side");
    policy.wait_for_server(T).expect("server up");
    (policy, child.kill_after(Duration::from_millis(100)))
}

#[test]
fn policy_detects_killed_server() {
    let name = instance("dead-server");
    {
        let (mut policy, killer) = policy_of_a_dying_server(&name);
        let start = Instant::now();
        let err = policy
            .wait_observation(Duration::from_secs(30), WaitMode::Event)
            .expect_err("server died");
        killer.join().expect("killer");
        assert!(matches!(err, WaitError::PeerGone { .. }), "{err:?}");
        assert_within(start, Duration::from_secs(5));
        assert!(!policy.server_present());
        let err = policy
            .request(&ControlRequest::stats(), Duration::from_millis(100))
            .expect_err("no server");
        assert!(matches!(err, RequestError::NoServer { .. }), "{err:?}");
    }
    assert_clean(&name);
}

#[test]
fn request_to_killed_server_fails_fast() {
    let name = instance("dead-server-req");
    {
        let (mut policy, killer) = policy_of_a_dying_server(&name);
        // The child never serves requests; it dies while this one is pending.
        let start = Instant::now();
        let err = policy
            .request(&ControlRequest::stats(), Duration::from_secs(30))
            .expect_err("server died");
        killer.join().expect("killer");
        assert!(
            matches!(
                err,
                RequestError::Wait(WaitError::PeerGone { port: "server", .. })
            ),
            "{err:?}"
        );
        // PeerGone, not Timeout, already shows the death was seen before the 30 s timeout; the
        // bound (a few liveness intervals when quiet) leaves margin for a loaded 2-core machine.
        assert_within(start, Duration::from_secs(15));
    }
    assert_clean(&name);
}

#[test]
fn sim_detects_killed_policy() {
    let name = instance("dead-policy");
    {
        let mut sim = SimSide::create(&name).expect("sim side");
        let child = ChildProc::ready("policy-hold", &name);
        sim.wait_policy(T).expect("policy attached");
        let killer = child.kill_after(Duration::from_millis(100));
        let start = Instant::now();
        let err = sim
            .wait_action(1, 0, Duration::from_secs(30), WaitMode::Event)
            .expect_err("policy died");
        killer.join().expect("killer");
        assert_peer_gone(&err, "publisher");
        // As above: PeerGone before the 30 s timeout, with margin for load.
        assert_within(start, Duration::from_secs(15));
        assert!(!sim.policy_connected());
    }
    assert_clean(&name);
}

#[test]
fn second_live_sim_of_an_instance_is_refused() {
    let name = instance("twin");
    {
        let _sim = SimSide::create(&name).expect("first sim side");
        // The serving lock refuses it first, naming the server (here: this process).
        match SimSide::create(&name) {
            Err(CreateError::AlreadyServed { pid, .. }) => {
                assert_eq!(pid, std::process::id());
            }
            Err(e) => panic!("unexpected error {e}"),
            Ok(_) => panic!("a second live sim side was created"),
        }
        let _policy = PolicySide::create(&name).expect("first policy side");
        assert!(PolicySide::create(&name).is_err());
    }
    assert_clean(&name);
}

#[test]
fn parallel_instances_do_not_cross_talk() {
    let a = instance("par-a");
    let b = instance("par-b");
    {
        let mut sim_a = SimSide::create(&a).expect("sim a");
        let mut sim_b = SimSide::create(&b).expect("sim b");
        let mut pol_a = PolicySide::create(&a).expect("policy a");
        let mut pol_b = PolicySide::create(&b).expect("policy b");
        sim_a
            .publish_observation(|o| o.episode = 10)
            .expect("publish a");
        assert!(matches!(
            pol_b.wait_observation(Duration::from_millis(50), WaitMode::Event),
            Err(WaitError::Timeout { .. })
        ));
        assert_eq!(
            pol_a
                .wait_observation(T, WaitMode::Event)
                .expect("a")
                .episode,
            10
        );
        sim_b
            .publish_observation(|o| o.episode = 20)
            .expect("publish b");
        assert_eq!(
            pol_b
                .wait_observation(T, WaitMode::Event)
                .expect("b")
                .episode,
            20
        );
        pol_a.publish_action(|a| a.episode = 10).expect("action a");
        assert!(matches!(
            sim_b.wait_action(20, 0, Duration::from_millis(50), WaitMode::Spin),
            Err(WaitError::Timeout { .. })
        ));
        assert_eq!(
            sim_a
                .wait_action(10, 0, T, WaitMode::Spin)
                .expect("a")
                .episode,
            10
        );
    }
    assert_clean(&a);
    assert_clean(&b);
}

#[test]
fn invalid_instance_names_are_refused() {
    assert!(matches!(
        SimSide::create(""),
        Err(CreateError::InstanceName(_))
    ));
    let err = PolicySide::create("a/b").err().expect("refused");
    assert!(err.to_string().contains("a/b"), "{err}");
    let long = "y".repeat(quadsim_ipc::MAX_INSTANCE_LEN);
    {
        // The longest allowed name works (socket paths stay within sun_path).
        let mut sim = SimSide::create(&long).expect("longest name");
        let mut policy = PolicySide::create(&long).expect("longest name");
        sim.publish_observation(|o| o.episode = 1).expect("publish");
        policy
            .wait_observation(T, WaitMode::Event)
            .expect("observation");
    }
    assert_clean(&long);
}
