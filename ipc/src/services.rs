//! The five services of an instance, opened (or created) with the settings both sides agree on.

use std::fmt;
use std::time::Duration;

use iceoryx2::prelude::{CallbackProgression, Node, NodeState, PortFactory, ServiceName};
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::builder::request_response::{
    RequestResponseCreateError, RequestResponseOpenError, RequestResponseOpenOrCreateError,
};
use iceoryx2::service::port_factory::{event, publish_subscribe, request_response};
use shared_types::wire::{ActionSample, ControlRequest, ControlResponse, ObservationSample};

use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::{EventId, ZeroCopySend};

use crate::error::{CreateError, PublishError, WaitError};
use crate::names::{event_id, service_name, InstanceName, ServiceKind, ServiceRef};
use crate::Ipc;

/// Subscriber buffer of the observation and action services. Lockstep has one sample in
/// flight; the slack absorbs realtime jitter. Overflow drops the oldest sample (a publisher never
/// blocks on a slow reader).
pub const SUBSCRIBER_BUFFER: usize = 4;

pub(crate) type ObservationService = publish_subscribe::PortFactory<Ipc, ObservationSample, ()>;
pub(crate) type ActionService = publish_subscribe::PortFactory<Ipc, ActionSample, ()>;
pub(crate) type ControlService =
    request_response::PortFactory<Ipc, ControlRequest, (), ControlResponse, ()>;
pub(crate) type EventService = event::PortFactory<Ipc>;

/// The five services of one instance, opened (or created) with the same settings by both sides:
///
/// - observation / action: one publisher (a second sim-server or policy side of the same
///   instance fails to create its publisher), up to 4 subscribers, [`SUBSCRIBER_BUFFER`],
///   safe overflow, no history;
/// - control: one server, up to 4 clients, no fire-and-forget requests;
/// - events: up to 4 notifiers and 4 listeners, event ids up to [`event_id::MAX`].
pub(crate) struct Services {
    pub(crate) instance: InstanceName,
    pub(crate) observation: ObservationService,
    pub(crate) action: ActionService,
    pub(crate) control: ControlService,
    pub(crate) observation_event: EventService,
    pub(crate) action_event: EventService,
}

impl Services {
    pub(crate) fn open(node: &Node<Ipc>, instance: &InstanceName) -> Result<Self, CreateError> {
        let err = |service: ServiceKind| {
            let service = ServiceRef {
                instance: instance.clone(),
                service,
            };
            move |e: Box<dyn std::error::Error + Send + Sync>| CreateError::Service {
                service,
                source: e,
            }
        };
        let observation_name = service_name(instance, ServiceKind::Observation)?;
        let observation = open_stream::<ObservationSample>(node, &observation_name)
            .map_err(|e| err(ServiceKind::Observation)(Box::new(e)))?;
        let action_name = service_name(instance, ServiceKind::Action)?;
        let action = open_stream::<ActionSample>(node, &action_name)
            .map_err(|e| err(ServiceKind::Action)(Box::new(e)))?;
        let control_name = service_name(instance, ServiceKind::Control)?;
        let control = retry_creation_race(|| {
            node.service_builder(&control_name)
                .request_response::<ControlRequest, ControlResponse>()
                .max_servers(1)
                .max_clients(4)
                .enable_fire_and_forget_requests(false)
                .max_active_requests_per_client(2)
                .max_response_buffer_size(2)
                .max_nodes(8)
                .open_or_create()
        })
        .map_err(|e| err(ServiceKind::Control)(Box::new(e)))?;
        let event = |kind: ServiceKind| -> Result<EventService, CreateError> {
            let name = service_name(instance, kind)?;
            retry_creation_race(|| {
                node.service_builder(&name)
                    .event()
                    .max_notifiers(4)
                    .max_listeners(4)
                    .event_id_max_value(event_id::MAX)
                    .max_nodes(8)
                    .open_or_create()
            })
            .map_err(|e| err(kind)(Box::new(e)))
        };
        let observation_event = event(ServiceKind::ObservationEvent)?;
        let action_event = event(ServiceKind::ActionEvent)?;
        Ok(Self {
            instance: instance.clone(),
            observation,
            action,
            control,
            observation_event,
            action_event,
        })
    }

    pub(crate) fn service_ref(&self, service: ServiceKind) -> ServiceRef {
        ServiceRef {
            instance: self.instance.clone(),
            service,
        }
    }

    pub(crate) fn port_error<E: std::error::Error + Send + Sync + 'static>(
        &self,
        service: ServiceKind,
        port: &'static str,
    ) -> impl FnOnce(E) -> CreateError + '_ {
        move |e| CreateError::Port {
            service: self.service_ref(service),
            port,
            source: Box::new(e),
        }
    }
}

/// Opens (or creates) the publish-subscribe service `name` carrying `T`, with the settings
/// both sides must agree on (see [`Services`]).
fn open_stream<T: fmt::Debug + iceoryx2::prelude::ZeroCopySend + 'static>(
    node: &Node<Ipc>,
    name: &ServiceName,
) -> Result<publish_subscribe::PortFactory<Ipc, T, ()>, PublishSubscribeOpenOrCreateError> {
    retry_creation_race(|| {
        node.service_builder(name)
            .publish_subscribe::<T>()
            .max_publishers(1)
            .max_subscribers(4)
            .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
            .subscriber_max_borrowed_samples(2)
            .history_size(0)
            .enable_safe_overflow(true)
            .max_nodes(8)
            .open_or_create()
    })
}

/// An open-or-create failure that comes from a peer creating or removing the same service at
/// that moment, not from the service itself.
trait CreationRace {
    fn is_creation_race(&self) -> bool;
}

/// The same three cases for each pattern's open-or-create error: iceoryx2 0.10 names them
/// alike but gives every pattern its own enums.
macro_rules! creation_race {
    ($either:ident: $open:ident($open_error:ident), $create:ident($create_error:ident)) => {
        impl CreationRace for $either {
            fn is_creation_race(&self) -> bool {
                matches!(
                    self,
                    Self::SystemInFlux
                        | Self::$open($open_error::HangsInCreation)
                        | Self::$create(
                            $create_error::IsBeingCreatedByAnotherInstance
                                | $create_error::AlreadyExists
                        )
                )
            }
        }
    };
}

creation_race!(PublishSubscribeOpenOrCreateError:
    PublishSubscribeOpenError(PublishSubscribeOpenError),
    PublishSubscribeCreateError(PublishSubscribeCreateError));
creation_race!(RequestResponseOpenOrCreateError:
    RequestResponseOpenError(RequestResponseOpenError),
    RequestResponseCreateError(RequestResponseCreateError));
creation_race!(EventOpenOrCreateError:
    EventOpenError(EventOpenError),
    EventCreateError(EventCreateError));

/// Attempts of [`retry_creation_race`].
const CREATION_RACE_ATTEMPTS: u32 = 5;

/// Runs `open_or_create` again while it fails with a [`CreationRace`], up to
/// [`CREATION_RACE_ATTEMPTS`] times.
///
/// A policy side opening the services while its sim-server removes them on exit can open a
/// service's static record that is being unlinked: iceoryx2 0.10 waits `creation_timeout` (1 s)
/// for it to be finalized and reports `HangsInCreation`. By the next attempt the record is gone
/// and the service is created afresh, so the caller goes on to wait for a server instead of
/// failing.
fn retry_creation_race<T, E: CreationRace>(
    mut open_or_create: impl FnMut() -> Result<T, E>,
) -> Result<T, E> {
    let mut attempt = 1;
    loop {
        match open_or_create() {
            Err(e) if e.is_creation_race() && attempt < CREATION_RACE_ATTEMPTS => {
                attempt += 1;
                std::thread::sleep(Duration::from_millis(10));
            }
            result => return result,
        }
    }
}

/// Removes the resources of dead nodes attached to `factory`'s service; returns whether the
/// service still has at least one `port` of the peer (`count` reads it from the dynamic config).
pub(crate) fn peer_present<F: PortFactory>(factory: &F, count: impl Fn(&F) -> usize) -> bool {
    if count(factory) == 0 {
        return false;
    }
    let mut dead = false;
    let listed = factory.nodes(|state| {
        if matches!(state, NodeState::Dead(_)) {
            dead = true;
            CallbackProgression::Stop
        } else {
            CallbackProgression::Continue
        }
    });
    if dead || listed.is_err() {
        factory.try_cleanup_dead_nodes();
    }
    count(factory) > 0
}

/// `Ok` while `factory`'s service has a live `port` of the peer ([`peer_present`]); else
/// [`WaitError::PeerGone`] naming the service and the port: the liveness check of a wait.
pub(crate) fn require_peer<F: PortFactory>(
    factory: &F,
    count: impl Fn(&F) -> usize,
    services: &Services,
    kind: ServiceKind,
    port: &'static str,
) -> Result<(), WaitError> {
    if peer_present(factory, count) {
        Ok(())
    } else {
        Err(WaitError::PeerGone {
            service: services.service_ref(kind),
            port,
        })
    }
}

/// The one publish path of both sides: loans a sample of `kind`'s service in shared memory,
/// pre-fills it with `T::default()` (current layout version), lets `fill` write it in place,
/// sends it, and wakes the peer: through the futex `slot` when the instance's wake segment is
/// open, and on `event_kind` with `event` unless the peer waits on the futex only. Returns the
/// number of subscribers reached. No validation: the receiver validates.
pub(crate) fn publish<T: Copy + Default + fmt::Debug + ZeroCopySend + 'static>(
    publisher: &Publisher<Ipc, T, ()>,
    notifier: &Notifier<Ipc>,
    slot: Option<&crate::wake::Slot>,
    services: &Services,
    (kind, event_kind, event): (ServiceKind, ServiceKind, usize),
    fill: impl FnOnce(&mut T),
) -> Result<usize, PublishError> {
    let sample = publisher
        .loan_uninit()
        .map_err(|source| PublishError::Loan {
            service: services.service_ref(kind),
            source,
        })?;
    let mut sample = sample.write_payload(T::default());
    fill(sample.payload_mut());
    let reached = sample.send().map_err(|source| PublishError::Send {
        service: services.service_ref(kind),
        source,
    })?;
    if !slot.is_none_or(crate::wake::Slot::notify) {
        return Ok(reached);
    }
    notifier
        .notify_with_custom_event_id(EventId::new(event))
        .map_err(|source| PublishError::Notify {
            service: services.service_ref(event_kind),
            source,
        })?;
    Ok(reached)
}
