//! The sim-server's end of an instance: publishes observations, receives actions, serves control
//! requests.
//!
//! A lockstep sim-server loop built from these parts:
//!
//! ```no_run
//! use std::time::Duration;
//! use shared_types::ipc::{SimSide, WaitError, WaitMode};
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

use std::time::{Duration, Instant};

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{EventId, Node, PortFactory};

use super::{
    create_node, event_id, peer_present, receive_admitted, serving_pid, tighten_permissions,
    Counters, CreateError, Deadline, DomainGuard, InstanceName, Ipc, Pause, PublishError,
    RespondError, ServiceKind, Services, WaitError, WaitMode, Waited, SIM_NODE_NAME,
};
use crate::wire::{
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
}

impl SimSide {
    /// Creates the node (cleaning up the resources of the instance's dead nodes), opens or
    /// creates the services and creates the ports; the control server comes last, so a client
    /// that sees the server also finds the publisher. Fails if another live sim side of the same
    /// instance exists (each service allows one publisher and one server).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        let instance = InstanceName::new(instance)?;
        let domain = DomainGuard::new(&instance)?;
        let node = create_node(&instance, SIM_NODE_NAME)?;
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
        let start = Instant::now();
        while !self.policy_connected() {
            if let Some(signal) = super::stop::stop_signal() {
                return Err(WaitError::Stopped {
                    instance: self.instance().clone(),
                    what: Waited::Policy,
                    signal,
                });
            }
            if start.elapsed() >= timeout {
                return Err(WaitError::Timeout {
                    instance: self.instance().clone(),
                    what: Waited::Policy,
                    after: timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(1).min(timeout));
        }
        Ok(())
    }

    /// Loans an observation in shared memory, pre-fills it with [`ObservationSample::default`]
    /// (current layout version, running, zero sensors), lets `fill` write it in place, sends it
    /// and wakes the policy side. Returns the number of subscribers it reached. No validation:
    /// the receiver validates.
    pub fn publish_observation(
        &mut self,
        fill: impl FnOnce(&mut ObservationSample),
    ) -> Result<usize, PublishError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| PublishError::Loan {
                service: self.services.service_ref(ServiceKind::Observation),
                source,
            })?;
        let mut sample = sample.write_payload(ObservationSample::default());
        fill(sample.payload_mut());
        let reached = sample.send().map_err(|source| PublishError::Send {
            service: self.services.service_ref(ServiceKind::Observation),
            source,
        })?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(event_id::OBSERVATION))
            .map_err(|source| PublishError::Notify {
                service: self.services.service_ref(ServiceKind::ObservationEvent),
                source,
            })?;
        Ok(reached)
    }

    /// Waits for the action answering observation `(want_episode, want_step)`.
    ///
    /// Actions of earlier episodes are dropped and counted as stale. Any other mismatch (layout
    /// version, later episode, other step, non-finite target) consumes the sample, counts it and
    /// returns [`WaitError::Refused`]; call again to keep waiting. A pending control request ends
    /// the wait with [`WaitError::ControlPending`] (checked after the action). With nothing to
    /// receive, every [`super::LIVENESS_INTERVAL`] the action publisher's presence is checked
    /// ([`WaitError::PeerGone`]); after `timeout`, [`WaitError::Timeout`].
    pub fn wait_action(
        &mut self,
        want_episode: u64,
        want_step: u64,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<ActionSample, WaitError> {
        let mut deadline = Deadline::new(timeout, mode);
        loop {
            let services = &self.services;
            if let Some(action) = receive_admitted(
                &self.subscriber,
                &mut self.counters,
                || services.service_ref(ServiceKind::Action),
                |a: &ActionSample| a.admit(want_episode, want_step),
            )? {
                return Ok(action);
            }
            match self.server.has_requests() {
                Ok(false) => {}
                Ok(true) => {
                    return Err(WaitError::ControlPending {
                        instance: self.instance().clone(),
                    })
                }
                Err(e) => {
                    return Err(WaitError::Receive {
                        service: self.services.service_ref(ServiceKind::Control),
                        source: e.into(),
                    })
                }
            }
            match deadline.pause(&self.listener) {
                Ok(Pause::Again) => {}
                Ok(Pause::Stopped(signal)) => {
                    return Err(WaitError::Stopped {
                        instance: self.instance().clone(),
                        what: Waited::Action {
                            episode: want_episode,
                            step: want_step,
                        },
                        signal,
                    })
                }
                Ok(Pause::Expired) => {
                    return Err(WaitError::Timeout {
                        instance: self.instance().clone(),
                        what: Waited::Action {
                            episode: want_episode,
                            step: want_step,
                        },
                        after: timeout,
                    })
                }
                Ok(Pause::Liveness) => {
                    if !peer_present(&self.services.action, |f| {
                        f.dynamic_config().number_of_publishers()
                    }) {
                        return Err(WaitError::PeerGone {
                            service: self.services.service_ref(ServiceKind::Action),
                            port: "publisher",
                        });
                    }
                }
                Err(source) => {
                    return Err(WaitError::Listener {
                        service: self.services.service_ref(ServiceKind::ActionEvent),
                        source,
                    })
                }
            }
        }
    }

    /// Takes the next control request, if one is pending.
    pub fn poll_control(&mut self) -> Result<Option<ControlCall>, WaitError> {
        match self.server.receive() {
            Ok(Some(active)) => {
                let request = *active.payload();
                Ok(Some(ControlCall { active, request }))
            }
            Ok(None) => Ok(None),
            Err(source) => Err(WaitError::Receive {
                service: self.services.service_ref(ServiceKind::Control),
                source,
            }),
        }
    }

    /// Waits for the next control request. Never reports `PeerGone` (a sim-server waits for its
    /// clients); actions arriving meanwhile stay queued.
    pub fn wait_control(
        &mut self,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<ControlCall, WaitError> {
        let mut deadline = Deadline::new(timeout, mode);
        loop {
            if let Some(call) = self.poll_control()? {
                return Ok(call);
            }
            match deadline.pause(&self.listener) {
                Ok(Pause::Again | Pause::Liveness) => {}
                Ok(Pause::Stopped(signal)) => {
                    return Err(WaitError::Stopped {
                        instance: self.instance().clone(),
                        what: Waited::ControlRequest,
                        signal,
                    })
                }
                Ok(Pause::Expired) => {
                    return Err(WaitError::Timeout {
                        instance: self.instance().clone(),
                        what: Waited::ControlRequest,
                        after: timeout,
                    })
                }
                Err(source) => {
                    return Err(WaitError::Listener {
                        service: self.services.service_ref(ServiceKind::ActionEvent),
                        source,
                    })
                }
            }
        }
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
