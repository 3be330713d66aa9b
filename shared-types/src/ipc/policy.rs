//! The policy side of an instance (trainer or policy-runtime): receives observations, publishes
//! actions, sends control requests.
//!
//! ```no_run
//! use std::time::Duration;
//! use shared_types::ipc::{PolicySide, WaitMode};
//! use shared_types::scenario::Scenario;
//! use shared_types::wire::ControlRequest;
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut policy = PolicySide::create("w0")?;
//! let reset = ControlRequest::reset(7, &Scenario::flat(), 5000);
//! let response = policy.request(&reset, Duration::from_secs(5))?;
//! assert!(response.is_ok());
//! loop {
//!     let obs = policy.wait_observation(Duration::from_secs(5), WaitMode::Event)?;
//!     if obs.validate()?.is_terminal() {
//!         break;
//!     }
//!     policy.publish_action(|a| {
//!         a.episode = obs.episode;
//!         a.step = obs.step;
//!         a.q_target = obs.sensor.q_joint; // a policy computes this
//!     })?;
//! }
//! # Ok(())
//! # }
//! ```

use std::time::{Duration, Instant};

use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::{EventId, Node, PortFactory};

use super::{
    create_node, event_id, peer_present, Counters, CreateError, Deadline, DomainGuard,
    InstanceName, Ipc, Pause, PublishError, RequestError, ServiceKind, Services, WaitError,
    WaitMode, Waited,
};
use crate::wire::{
    ActionSample, Admit, ControlKind, ControlRequest, ControlResponse, ObservationOrder,
    ObservationSample,
};

/// The policy side's ports: observation subscriber, action publisher, control client, and the
/// notifier/listener pair of the event services. Not `Send` (see the module docs).
pub struct PolicySide {
    // Ports before services before the node: fields drop in declaration order.
    subscriber: Subscriber<Ipc, ObservationSample, ()>,
    publisher: Publisher<Ipc, ActionSample, ()>,
    notifier: Notifier<Ipc>,
    listener: Listener<Ipc>,
    client: Client<Ipc, ControlRequest, (), ControlResponse, ()>,
    services: Services,
    _node: Node<Ipc>,
    order: ObservationOrder,
    counters: Counters,
    _domain: DomainGuard,
}

impl PolicySide {
    /// Creates the node (cleaning up the resources of the instance's dead nodes), opens or
    /// creates the services (the sim-server need not exist yet) and creates the ports. Fails if
    /// another live policy side of the same instance exists (the action service allows one
    /// publisher).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        let instance = InstanceName::new(instance)?;
        let domain = DomainGuard::new(&instance)?;
        let node = create_node(&instance, "quadsim-policy")?;
        let services = Services::open(&node, &instance)?;
        let subscriber = services
            .observation
            .subscriber_builder()
            .create()
            .map_err(services.port_error(ServiceKind::Observation, "subscriber"))?;
        let publisher = services
            .action
            .publisher_builder()
            .max_loaned_samples(1)
            .create()
            .map_err(services.port_error(ServiceKind::Action, "publisher"))?;
        let notifier = services
            .action_event
            .notifier_builder()
            .default_event_id(EventId::new(event_id::ACTION))
            .create()
            .map_err(services.port_error(ServiceKind::ActionEvent, "notifier"))?;
        let listener = services
            .observation_event
            .listener_builder()
            .create()
            .map_err(services.port_error(ServiceKind::ObservationEvent, "listener"))?;
        let client = services
            .control
            .client_builder()
            .create()
            .map_err(services.port_error(ServiceKind::Control, "client"))?;
        Ok(Self {
            subscriber,
            publisher,
            notifier,
            listener,
            client,
            services,
            _domain: domain,
            _node: node,
            order: ObservationOrder::new(),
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

    /// The observation sequence seen so far.
    pub fn order(&self) -> &ObservationOrder {
        &self.order
    }

    /// Whether a live control server (sim-server) exists; cleans up dead ones.
    pub fn server_present(&self) -> bool {
        peer_present(&self.services.control, |f| {
            f.dynamic_config().number_of_servers()
        })
    }

    /// Waits (polling every millisecond) until [`PolicySide::server_present`].
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), WaitError> {
        let start = Instant::now();
        while !self.server_present() {
            if start.elapsed() >= timeout {
                return Err(WaitError::Timeout {
                    instance: self.instance().clone(),
                    what: Waited::Server,
                    after: timeout,
                });
            }
            std::thread::sleep(Duration::from_millis(1).min(timeout));
        }
        Ok(())
    }

    /// Sends `request` and waits for its response, all within `timeout`: first for a server
    /// ([`RequestError::NoServer`]), then for the response ([`RequestError::Timeout`]; a server
    /// that dies meanwhile gives `PeerGone`, one that drops the request gives
    /// [`RequestError::Dropped`]). A response with another layout version is refused. After a
    /// successful reset, observations of earlier episodes count as stale.
    ///
    /// Control requests are rare; this path may allocate.
    pub fn request(
        &mut self,
        request: &ControlRequest,
        timeout: Duration,
    ) -> Result<ControlResponse, RequestError> {
        let kind = match ControlKind::from_code(request.kind) {
            Ok(ControlKind::Reset) => "reset",
            Ok(ControlKind::Stats) => "stats",
            Ok(ControlKind::Shutdown) => "shutdown",
            Err(_) => "unknown",
        };
        let no_server = || RequestError::NoServer {
            instance: self.instance().clone(),
            after: timeout,
        };
        let start = Instant::now();
        match self.wait_for_server(timeout) {
            Ok(()) => {}
            Err(WaitError::Timeout { .. }) => return Err(no_server()),
            Err(e) => return Err(e.into()),
        }
        let send_error = |source| RequestError::Send {
            service: self.services.service_ref(ServiceKind::Control),
            source,
        };
        let pending = self
            .client
            .loan_uninit()
            .map_err(|e| send_error(e.into()))?
            .write_payload(*request)
            .send()
            .map_err(send_error)?;
        if pending.number_of_server_connections() == 0 {
            return Err(no_server());
        }
        self.notifier
            .notify_with_custom_event_id(EventId::new(event_id::CONTROL_REQUEST))
            .map_err(|source| RequestError::Notify {
                service: self.services.service_ref(ServiceKind::ActionEvent),
                source,
            })?;

        let mut deadline = Deadline::new(timeout.saturating_sub(start.elapsed()), WaitMode::Event);
        loop {
            let received = match pending.receive() {
                Ok(Some(r)) => Some(*r.payload()),
                Ok(None) if !pending.is_connected() => match pending.receive() {
                    Ok(Some(r)) => Some(*r.payload()),
                    Ok(None) => {
                        return Err(RequestError::Dropped {
                            service: self.services.service_ref(ServiceKind::Control),
                        })
                    }
                    Err(source) => return Err(self.receive_error(source)),
                },
                Ok(None) => None,
                Err(source) => return Err(self.receive_error(source)),
            };
            if let Some(response) = received {
                response.validate().map_err(|source| WaitError::Refused {
                    service: self.services.service_ref(ServiceKind::Control),
                    source,
                })?;
                if response.is_ok() && request.kind == ControlKind::Reset.code() {
                    self.order.expect_episode(response.episode);
                }
                return Ok(response);
            }
            match deadline.pause(&self.listener) {
                Ok(Pause::Again) => {}
                Ok(Pause::Expired) => {
                    return Err(RequestError::Timeout {
                        instance: self.instance().clone(),
                        kind,
                        after: timeout,
                    })
                }
                Ok(Pause::Liveness) => {
                    if !self.server_present() {
                        return Err(WaitError::PeerGone {
                            service: self.services.service_ref(ServiceKind::Control),
                            port: "server",
                        }
                        .into());
                    }
                }
                Err(source) => {
                    return Err(WaitError::Listener {
                        service: self.services.service_ref(ServiceKind::ObservationEvent),
                        source,
                    }
                    .into())
                }
            }
        }
    }

    fn receive_error(&self, source: iceoryx2::port::ReceiveError) -> RequestError {
        WaitError::Receive {
            service: self.services.service_ref(ServiceKind::Control),
            source,
        }
        .into()
    }

    /// Waits for the next observation.
    ///
    /// Observations of episodes before the current one (see [`ObservationOrder`]) are dropped
    /// and counted as stale. One with another layout version, an unknown done code, or a step
    /// that does not advance its episode is consumed, counted and returned as
    /// [`WaitError::Refused`]; call again to keep waiting. With nothing to receive, every
    /// [`super::LIVENESS_INTERVAL`] the observation publisher's presence is checked
    /// ([`WaitError::PeerGone`]); after `timeout`, [`WaitError::Timeout`].
    pub fn wait_observation(
        &mut self,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<ObservationSample, WaitError> {
        let mut deadline = Deadline::new(timeout, mode);
        loop {
            match self.subscriber.receive() {
                Ok(Some(sample)) => {
                    let obs = *sample.payload();
                    drop(sample);
                    match self.order.admit(&obs) {
                        Ok(Admit::Fresh) => return Ok(obs),
                        Ok(Admit::Stale) => {
                            self.counters.stale_samples += 1;
                            continue;
                        }
                        Err(source) => {
                            self.counters.refused_samples += 1;
                            return Err(WaitError::Refused {
                                service: self.services.service_ref(ServiceKind::Observation),
                                source,
                            });
                        }
                    }
                }
                Ok(None) => {}
                Err(source) => {
                    return Err(WaitError::Receive {
                        service: self.services.service_ref(ServiceKind::Observation),
                        source,
                    })
                }
            }
            match deadline.pause(&self.listener) {
                Ok(Pause::Again) => {}
                Ok(Pause::Expired) => {
                    return Err(WaitError::Timeout {
                        instance: self.instance().clone(),
                        what: Waited::Observation,
                        after: timeout,
                    })
                }
                Ok(Pause::Liveness) => {
                    if !peer_present(&self.services.observation, |f| {
                        f.dynamic_config().number_of_publishers()
                    }) {
                        return Err(WaitError::PeerGone {
                            service: self.services.service_ref(ServiceKind::Observation),
                            port: "publisher",
                        });
                    }
                }
                Err(source) => {
                    return Err(WaitError::Listener {
                        service: self.services.service_ref(ServiceKind::ObservationEvent),
                        source,
                    })
                }
            }
        }
    }

    /// Loans an action in shared memory, pre-fills it with [`ActionSample::default`] (current
    /// layout version, zero targets), lets `fill` write it in place, sends it and wakes the sim.
    /// Returns the number of subscribers it reached. No validation: the sim validates.
    pub fn publish_action(
        &mut self,
        fill: impl FnOnce(&mut ActionSample),
    ) -> Result<usize, PublishError> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|source| PublishError::Loan {
                service: self.services.service_ref(ServiceKind::Action),
                source,
            })?;
        let mut sample = sample.write_payload(ActionSample::default());
        fill(sample.payload_mut());
        let reached = sample.send().map_err(|source| PublishError::Send {
            service: self.services.service_ref(ServiceKind::Action),
            source,
        })?;
        self.notifier
            .notify_with_custom_event_id(EventId::new(event_id::ACTION))
            .map_err(|source| PublishError::Notify {
                service: self.services.service_ref(ServiceKind::ActionEvent),
                source,
            })?;
        Ok(reached)
    }
}
