//! The sim-server's end of an instance: publishes observations, receives actions, serves control
//! requests.
//!
//! A lockstep sim-server loop built from these parts:
//!
//! ```no_run
//! use std::time::Duration;
//! use quadsim_ipc::{SimSide, WaitError, WaitMode};
//! use shared_types::wire::{Control, ControlKind, ControlResponse, Done, EpisodeStatsWire};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! const T: Duration = Duration::from_secs(5);
//! let mut sim = SimSide::create("w0")?;
//! let mut episode = 0;
//! let stats = EpisodeStatsWire::default();
//! loop {
//!     let call = sim.wait_control(Duration::from_secs(60), WaitMode::Event)?;
//!     let decoded = call.decode();
//!     let response = match &decoded {
//!         Ok(Control::Reset { .. }) => {
//!             episode += 1;
//!             ControlResponse::ok(ControlKind::Reset, episode, stats)
//!         }
//!         Ok(c @ (Control::Stats | Control::Shutdown)) => {
//!             ControlResponse::ok(c.kind(), episode, stats)
//!         }
//!         Err(e) => {
//!             ControlResponse::refused(call.request().kind, e.control_error(), episode, stats)
//!         }
//!     };
//!     sim.respond(call, &response)?;
//!     match decoded {
//!         Ok(Control::Shutdown) => return Ok(()),
//!         Ok(Control::Reset { horizon_steps, .. }) => {
//!             sim.publish_observation(|o| o.episode = episode)?;
//!             'episode: for step in 0..horizon_steps {
//!                 let action = loop {
//!                     match sim.wait_action(episode, step, T, WaitMode::Event) {
//!                         Ok(action) => break action,
//!                         Err(WaitError::Refused { .. }) => continue, // see sim.counters()
//!                         Err(WaitError::ControlPending { .. }) => break 'episode,
//!                         Err(e) => return Err(e.into()),
//!                     }
//!                 };
//!                 // ... apply action.q_target, step the world ...
//!                 let last = step + 1 == horizon_steps;
//!                 sim.publish_observation(|o| {
//!                     o.episode = episode;
//!                     o.step = step + 1;
//!                     o.done = if last { Done::Horizon } else { Done::Running }.code();
//!                     o.sensor.q_joint = action.q_target;
//!                 })?;
//!             }
//!         }
//!         _ => {}
//!     }
//! }
//! # }
//! ```

use std::time::Duration;

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{EventId, Node, PortFactory};

use crate::wake::{Direction, WakeSegment};
use crate::{
    create_node, event_id, poll_until, publish, receive_admitted, require_peer, serving_pid,
    tighten_permissions, wait_for, Counters, CreateError, DomainGuard, InstanceName, Ipc,
    PublishError, RespondError, ServiceKind, Services, WaitError, WaitFor, WaitMode, Waited,
    SIM_NODE_NAME,
};
use shared_types::wire::{
    ActionSample, Control, ControlRequest, ControlResponse, ObservationSample, SampleError,
};

/// A control request received by the sim, to be answered with [`SimSide::respond`]. Dropping it
/// without responding makes the client's request fail with `RequestError::Dropped`.
pub struct ControlCall {
    active: ActiveRequest<Ipc, ControlRequest, (), ControlResponse, ()>,
    request: ControlRequest,
}

impl ControlCall {
    /// The request as received (not validated).
    pub fn request(&self) -> &ControlRequest {
        &self.request
    }

    /// Validates and decodes the request.
    pub fn decode(&self) -> Result<Control, SampleError> {
        self.request.decode()
    }

    /// Whether the client still waits for the response.
    pub fn client_waiting(&self) -> bool {
        self.active.is_connected()
    }
}

/// The sim-server's ports: observation publisher, action subscriber, control server, and the
/// notifier/listener pair of the event services. Not `Send` (see the module docs).
pub struct SimSide {
    // Ports before services before the node: fields drop in declaration order.
    publisher: Publisher<Ipc, ObservationSample, ()>,
    subscriber: Subscriber<Ipc, ActionSample, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    server: Server<Ipc, ControlRequest, (), ControlResponse, ()>,
    services: Services,
    _node: Node<Ipc>,
    counters: Counters,
    _domain: DomainGuard,
    /// The futex words of [`WaitMode::Futex`] (removed when the side goes).
    wake: WakeSegment,
    // Last: released once everything of the instance is gone.
    _lock: crate::lock::ServeLock,
}

impl SimSide {
    /// Creates the node (cleaning up the resources of the instance's dead nodes), opens or
    /// creates the services and creates the ports; the control server comes last, so a client
    /// that sees the server also finds the publisher. Fails if another live sim side of the same
    /// instance exists (each service allows one publisher and one server).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        let instance = InstanceName::new(instance)?;
        // Before anything of the instance is touched: a refused second server must not remove
        // the first one's files when it exits.
        let lock = match crate::lock::ServeLock::acquire(&instance) {
            Ok(l) => l,
            Err(crate::lock::LockError::Held { pid }) => {
                return Err(CreateError::AlreadyServed {
                    instance,
                    pid: pid.unwrap_or(0),
                })
            }
            Err(crate::lock::LockError::File(e)) => return Err(e.into()),
        };
        let mut domain = DomainGuard::new(&instance)?;
        let node = create_node(&instance, SIM_NODE_NAME)?;
        domain.arm();
        // Say who serves the instance rather than which port limit a second server hits.
        if let Some(pid) = serving_pid(&instance) {
            return Err(CreateError::AlreadyServed { instance, pid });
        }
        let services = Services::open(&node, &instance)?;
        let publisher = match services
            .observation
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
        {
            Ok(p) => p,
            // A server that started between the check above and here.
            Err(e) => match serving_pid(&instance) {
                Some(pid) => return Err(CreateError::AlreadyServed { instance, pid }),
                None => {
                    return Err(services.port_error(ServiceKind::Observation, "publisher")(
                        e,
                    ))
                }
            },
        };
        let subscriber = services
            .action
            .subscriber_builder()
            .create()
            .map_err(services.port_error(ServiceKind::Action, "subscriber"))?;
        let notifier = services
            .observation_event
            .notifier_builder()
            .default_event_id(EventId::new(event_id::OBSERVATION))
            .create()
            .map_err(services.port_error(ServiceKind::ObservationEvent, "notifier"))?;
        let listener = services
            .action_event
            .listener_builder()
            .create()
            .map_err(services.port_error(ServiceKind::ActionEvent, "listener"))?;
        let server = services
            .control
            .server_builder()
            .create()
            .map_err(services.port_error(ServiceKind::Control, "server"))?;
        let wake = WakeSegment::create(&instance)?;
        tighten_permissions(&instance);
        Ok(Self {
            publisher,
            subscriber,
            notifier,
            listener,
            server,
            services,
            _domain: domain,
            _node: node,
            counters: Counters::default(),
            wake,
            _lock: lock,
        })
    }

    /// The instance.
    pub fn instance(&self) -> &InstanceName {
        &self.services.instance
    }

    /// Received samples that were refused or stale, since creation.
    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Whether a policy side is attached: someone subscribes to observations and publishes
    /// actions.
    pub fn policy_connected(&self) -> bool {
        self.services
            .observation
            .dynamic_config()
            .number_of_subscribers()
            > 0
            && self.services.action.dynamic_config().number_of_publishers() > 0
    }

    /// Waits (polling every millisecond) until [`SimSide::policy_connected`].
    pub fn wait_policy(&self, timeout: Duration) -> Result<(), WaitError> {
        poll_until(self.instance(), Waited::Policy, timeout, || {
            self.policy_connected()
        })
    }

    /// Loans an observation in shared memory, pre-fills it with [`ObservationSample::default`]
    /// (current layout version, running, zero sensors), lets `fill` write it in place, sends it
    /// and wakes the policy side. Returns the number of subscribers it reached. No validation:
    /// the receiver validates.
    pub fn publish_observation(
        &mut self,
        fill: impl FnOnce(&mut ObservationSample),
    ) -> Result<usize, PublishError> {
        publish(
            &self.publisher,
            &self.notifier,
            Some(self.wake.slot(Direction::ToPolicy)),
            &self.services,
            (
                ServiceKind::Observation,
                ServiceKind::ObservationEvent,
                event_id::OBSERVATION,
            ),
            fill,
        )
    }

    /// Waits for the action answering observation `(want_episode, want_step)`.
    ///
    /// Actions of earlier episodes are dropped and counted as stale. Any other mismatch (layout
    /// version, later episode, other step, non-finite target) consumes the sample, counts it and
    /// returns [`WaitError::Refused`]; call again to keep waiting. A pending control request ends
    /// the wait with [`WaitError::ControlPending`] (checked after the action). With nothing to
    /// receive, every [`crate::LIVENESS_INTERVAL`] the action publisher's presence is checked
    /// ([`WaitError::PeerGone`]); after `timeout`, [`WaitError::Timeout`].
    pub fn wait_action(
        &mut self,
        want_episode: u64,
        want_step: u64,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<ActionSample, WaitError> {
        let services = &self.services;
        let (subscriber, counters, server) = (&self.subscriber, &mut self.counters, &self.server);
        wait_for(
            WaitFor {
                instance: &services.instance,
                what: Waited::Action {
                    episode: want_episode,
                    step: want_step,
                },
                listener_service: services.service_ref(ServiceKind::ActionEvent),
            },
            &self.listener,
            Some(self.wake.slot(Direction::ToSim)),
            timeout,
            mode,
            || {
                let action = receive_admitted(
                    subscriber,
                    counters,
                    || services.service_ref(ServiceKind::Action),
                    |a: &ActionSample| a.admit(want_episode, want_step),
                )?;
                if action.is_some() {
                    return Ok(action);
                }
                match server.has_requests() {
                    Ok(false) => Ok(None),
                    Ok(true) => Err(WaitError::ControlPending {
                        instance: services.instance.clone(),
                    }),
                    Err(e) => Err(WaitError::Receive {
                        service: services.service_ref(ServiceKind::Control),
                        source: e.into(),
                    }),
                }
            },
            || {
                require_peer(
                    &services.action,
                    |f| f.dynamic_config().number_of_publishers(),
                    services,
                    ServiceKind::Action,
                    "publisher",
                )
            },
        )
    }

    /// Takes the next control request, if one is pending.
    pub fn poll_control(&mut self) -> Result<Option<ControlCall>, WaitError> {
        take_control(&self.server, &self.services)
    }

    /// Waits for the next control request. Never reports `PeerGone` (a sim-server waits for its
    /// clients); actions arriving meanwhile stay queued.
    pub fn wait_control(
        &mut self,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<ControlCall, WaitError> {
        let (server, services) = (&self.server, &self.services);
        // Control clients wake the sim side through iceoryx2's event only: between episodes a
        // futex-mode side blocks on the listener (and says so, so actions notify it too).
        let mode = if mode.is_futex() {
            WaitMode::Event
        } else {
            mode
        };
        wait_for(
            WaitFor {
                instance: &services.instance,
                what: Waited::ControlRequest,
                listener_service: services.service_ref(ServiceKind::ActionEvent),
            },
            &self.listener,
            Some(self.wake.slot(Direction::ToSim)),
            timeout,
            mode,
            || take_control(server, services),
            // Waiting for a request needs no peer: any client may send one.
            || Ok(()),
        )
    }

    /// Sends `response` to the client of `call`, closes the call and wakes the client.
    pub fn respond(
        &mut self,
        call: ControlCall,
        response: &ControlResponse,
    ) -> Result<(), RespondError> {
        let loaned = call
            .active
            .loan_uninit()
            .map_err(|source| RespondError::Loan {
                service: self.services.service_ref(ServiceKind::Control),
                source,
            })?;
        loaned
            .write_payload(*response)
            .send()
            .map_err(|source| RespondError::Send {
                service: self.services.service_ref(ServiceKind::Control),
                source,
            })?;
        drop(call);
        self.notifier
            .notify_with_custom_event_id(EventId::new(event_id::CONTROL_RESPONSE))
            .map_err(|source| RespondError::Notify {
                service: self.services.service_ref(ServiceKind::ObservationEvent),
                source,
            })?;
        Ok(())
    }
}

/// Takes the next control request from `server`, if one is pending.
fn take_control(
    server: &Server<Ipc, ControlRequest, (), ControlResponse, ()>,
    services: &Services,
) -> Result<Option<ControlCall>, WaitError> {
    match server.receive() {
        Ok(Some(active)) => {
            let request = *active.payload();
            Ok(Some(ControlCall { active, request }))
        }
        Ok(None) => Ok(None),
        Err(source) => Err(WaitError::Receive {
            service: services.service_ref(ServiceKind::Control),
            source,
        }),
    }
}
