//! A control-only client of an instance: sends reset / stats / shutdown requests to its
//! sim-server and waits for the responses, without observation or action ports.
//!
//! [`crate::PolicySide`] is built on one (it adds the observation subscriber and the action
//! publisher); a supervisor that only drives episodes (the trainer with `--via runtime`, a test
//! that kills and restarts a policy-runtime) uses one on its own, so that the policy process
//! stays the action service's only publisher and its death is seen by the sim.

use std::time::{Duration, Instant};

use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::prelude::{EventId, Node, PortFactory};

use crate::{
    create_node, event_id, peer_present, poll_until, require_peer, wait_for, CreateError,
    DomainGuard, InstanceName, Ipc, RequestError, ServiceKind, Services, WaitError, WaitFor,
    WaitMode, Waited,
};
use shared_types::wire::{ControlKind, ControlRequest, ControlResponse};

/// The control client's ports, services and node. Not `Send` (see the module docs of
/// [`super`]).
pub struct ControlClient {
    // Ports before services before the node: fields drop in declaration order.
    pub(crate) notifier: Notifier<Ipc>,
    pub(crate) listener: Listener<Ipc>,
    client: Client<Ipc, ControlRequest, (), ControlResponse, ()>,
    pub(crate) services: Services,
    _node: Node<Ipc>,
    _domain: DomainGuard,
}

impl ControlClient {
    /// Creates the node (cleaning up the resources of the instance's dead nodes), opens or
    /// creates the services (the sim-server need not exist yet) and creates the ports.
    pub fn create(instance: &str) -> Result<Self, CreateError> {
        let instance = InstanceName::new(instance)?;
        let mut domain = DomainGuard::new(&instance)?;
        let node = create_node(&instance, "quadsim-policy")?;
        domain.arm();
        let services = Services::open(&node, &instance)?;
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
        crate::tighten_permissions(&instance);
        Ok(Self {
            notifier,
            listener,
            client,
            services,
            _node: node,
            _domain: domain,
        })
    }

    /// The instance.
    pub fn instance(&self) -> &InstanceName {
        &self.services.instance
    }

    /// Whether a live control server (sim-server) exists; cleans up dead ones.
    pub fn server_present(&self) -> bool {
        peer_present(&self.services.control, |f| {
            f.dynamic_config().number_of_servers()
        })
    }

    /// Waits (polling every millisecond) until [`ControlClient::server_present`].
    pub fn wait_for_server(&self, timeout: Duration) -> Result<(), WaitError> {
        poll_until(self.instance(), Waited::Server, timeout, || {
            self.server_present()
        })
    }

    /// Sends `request` and waits for its response, all within `timeout`: first for a server
    /// ([`RequestError::NoServer`]), then for the response ([`RequestError::Timeout`]; a server
    /// that dies meanwhile gives `PeerGone`, one that drops the request gives
    /// [`RequestError::Dropped`]). A response with another layout version is refused.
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

        let services = &self.services;
        let receive_error = |source| WaitError::Receive {
            service: services.service_ref(ServiceKind::Control),
            source,
        };
        let waited = wait_for(
            WaitFor {
                instance: &services.instance,
                what: Waited::ControlResponse,
                listener_service: services.service_ref(ServiceKind::ObservationEvent),
            },
            &self.listener,
            None,
            timeout.saturating_sub(start.elapsed()),
            WaitMode::Event,
            || {
                let received = match pending.receive() {
                    Ok(Some(r)) => *r.payload(),
                    // The server dropped the request; a response sent just before counts.
                    Ok(None) if !pending.is_connected() => match pending.receive() {
                        Ok(Some(r)) => *r.payload(),
                        Ok(None) => return Ok(Some(Err(()))),
                        Err(source) => return Err(receive_error(source)),
                    },
                    Ok(None) => return Ok(None),
                    Err(source) => return Err(receive_error(source)),
                };
                received.validate().map_err(|source| WaitError::Refused {
                    service: services.service_ref(ServiceKind::Control),
                    source,
                })?;
                Ok(Some(Ok(received)))
            },
            || {
                require_peer(
                    &services.control,
                    |f| f.dynamic_config().number_of_servers(),
                    services,
                    ServiceKind::Control,
                    "server",
                )
            },
        );
        match waited {
            Ok(Ok(response)) => Ok(response),
            Ok(Err(())) => Err(RequestError::Dropped {
                service: services.service_ref(ServiceKind::Control),
            }),
            Err(WaitError::Timeout { .. }) => Err(RequestError::Timeout {
                instance: services.instance.clone(),
                kind,
                after: timeout,
            }),
            Err(e) => Err(e.into()),
        }
    }
}
