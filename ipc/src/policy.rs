//! The policy side of an instance (trainer or policy-runtime): receives observations, publishes
//! actions, sends control requests.
//!
//! ```no_run
//! use std::time::Duration;
//! use quadsim_ipc::{PolicySide, WaitMode};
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
//!     if obs.done.is_terminal() {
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

use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::PortFactory;

use crate::wake::{Direction, WakeSegment};
use crate::{
    event_id, publish, receive_admitted, require_peer, wait_for, ControlClient, Counters,
    CreateError, InstanceName, Ipc, PublishError, RequestError, ServiceKind, WaitError, WaitFor,
    WaitMode, Waited,
};
use shared_types::wire::{
    ActionSample, ControlKind, ControlRequest, ControlResponse, ObservationOrder,
    ObservationSample, Observed,
};

/// The policy side's ports: observation subscriber, action publisher, control client, and the
/// notifier/listener pair of the event services. Not `Send` (see the module docs).
pub struct PolicySide {
    // Ports before the control client, which holds the services and the node: fields drop in
    // declaration order.
    subscriber: Subscriber<Ipc, ObservationSample, ()>,
    publisher: Publisher<Ipc, ActionSample, ()>,
    control: ControlClient,
    order: ObservationOrder,
    counters: Counters,
    /// The controller's robot fingerprint; 0 accepts any sim.
    robot_fingerprint: u64,
    /// The sim side's futex words, once it has made them.
    wake: Option<WakeSegment>,
}

impl PolicySide {
    /// Creates the node (cleaning up the resources of the instance's dead nodes), opens or
    /// creates the services (the sim-server need not exist yet) and creates the ports. Fails if
    /// another live policy side of the same instance exists (the action service allows one
    /// publisher).
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        let control = ControlClient::create(instance)?;
        let services = &control.services;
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
        Ok(Self {
            subscriber,
            publisher,
            control,
            order: ObservationOrder::new(),
            counters: Counters::default(),
            robot_fingerprint: 0,
            wake: None,
        })
    }

    /// From now on, an observation from a sim whose robot and config fingerprint
    /// (`shared_types::kinematics::controller_fingerprint`) is not `fingerprint` ends the wait
    /// with [`WaitError::RobotMismatch`]. 0 (the default) accepts any sim, and a sim that states
    /// none (0) is accepted.
    pub fn expect_robot(&mut self, fingerprint: u64) {
        self.robot_fingerprint = fingerprint;
    }

    /// The instance.
    pub fn instance(&self) -> &InstanceName {
        self.control.instance()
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
        self.control.server_present()
    }

    /// Waits (polling every millisecond) until [`PolicySide::server_present`].
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), WaitError> {
        self.control.wait_for_server(timeout)
    }

    /// Sends `request` and waits for its response (see [`ControlClient::request`]). After a
    /// successful reset, observations of earlier episodes count as stale.
    pub fn request(
        &mut self,
        request: &ControlRequest,
        timeout: Duration,
    ) -> Result<ControlResponse, RequestError> {
        let response = self.control.request(request, timeout)?;
        if response.is_ok() && request.kind == ControlKind::Reset.code() {
            self.order.expect_episode(response.episode);
        }
        Ok(response)
    }

    /// Waits for the next observation.
    ///
    /// Observations of episodes before the current one (see [`ObservationOrder`]) are dropped
    /// and counted as stale. One with another layout version, an unknown done code, or a step
    /// that does not advance its episode is consumed, counted and returned as
    /// [`WaitError::Refused`]; call again to keep waiting. With nothing to receive, every
    /// [`crate::LIVENESS_INTERVAL`] the observation publisher's presence is checked
    /// ([`WaitError::PeerGone`]); after `timeout`, [`WaitError::Timeout`].
    pub fn wait_observation(
        &mut self,
        timeout: Duration,
        mode: WaitMode,
    ) -> Result<Observed, WaitError> {
        if self.wake.is_none() {
            self.wake = WakeSegment::open(&self.control.services.instance);
        }
        let services = &self.control.services;
        let order = &mut self.order;
        let (subscriber, counters) = (&self.subscriber, &mut self.counters);
        let obs = wait_for(
            WaitFor {
                instance: &services.instance,
                what: Waited::Observation,
                listener_service: services.service_ref(ServiceKind::ObservationEvent),
            },
            &self.control.listener,
            self.wake.as_ref().map(|w| w.slot(Direction::ToPolicy)),
            timeout,
            mode,
            || {
                receive_admitted(
                    subscriber,
                    counters,
                    || services.service_ref(ServiceKind::Observation),
                    |o: &ObservationSample| order.admit(o),
                )
            },
            || {
                require_peer(
                    &services.observation,
                    |f| f.dynamic_config().number_of_publishers(),
                    services,
                    ServiceKind::Observation,
                    "publisher",
                )
            },
        )?;
        let (sim, policy) = (obs.robot_fingerprint, self.robot_fingerprint);
        if sim != 0 && policy != 0 && sim != policy {
            return Err(WaitError::RobotMismatch {
                instance: services.instance.clone(),
                sim,
                policy,
            });
        }
        // Admitted observations passed the same checks; decoding cannot refuse them.
        obs.decode().map_err(|source| WaitError::Refused {
            service: services.service_ref(ServiceKind::Observation),
            source,
        })
    }

    /// Loans an action in shared memory, pre-fills it with [`ActionSample::default`] (current
    /// layout version, zero targets), lets `fill` write it in place, sends it and wakes the sim.
    /// Returns the number of subscribers it reached. No validation: the sim validates.
    pub fn publish_action(
        &mut self,
        fill: impl FnOnce(&mut ActionSample),
    ) -> Result<usize, PublishError> {
        publish(
            &self.publisher,
            &self.control.notifier,
            self.wake.as_ref().map(|w| w.slot(Direction::ToSim)),
            &self.control.services,
            (
                ServiceKind::Action,
                ServiceKind::ActionEvent,
                event_id::ACTION,
            ),
            fill,
        )
    }
}
