//! Instance names and the names derived from them: service names, the iceoryx2 file prefix, and
//! the event ids of the two event services. This module is the only code that knows how an
//! instance's names are spelled.

use std::fmt;
use std::sync::Arc;

use iceoryx2::prelude::ServiceName;
use thiserror::Error;

/// First component of every service name.
pub const SERVICE_ROOT: &str = "quadsim";

/// Longest accepted instance name. iceoryx2 names a listener's Unix socket
/// `<root><prefix><30-digit id>.event` and `sun_path` holds 107 bytes and a NUL; with a root
/// of up to 24 bytes (`/dev/shm/quadsim-<uid>/`, `/run/user/<uid>/quadsim/`) and a uid of up
/// to 5 digits this bound keeps the prefix `qs_u<uid>_<instance>_` short enough
/// (a longer root is refused by [`crate::config_for`]).
pub const MAX_INSTANCE_LEN: usize = 34;

/// Event ids carried by the two event services.
pub mod event_id {
    /// On `observation-event`: an observation was published.
    pub const OBSERVATION: usize = 1;
    /// On `observation-event`: a control response was sent.
    pub const CONTROL_RESPONSE: usize = 2;
    /// On `action-event`: an action was published.
    pub const ACTION: usize = 1;
    /// On `action-event`: a control request was sent.
    pub const CONTROL_REQUEST: usize = 2;
    /// Largest id used (the event services' `event_id_max_value`).
    pub const MAX: usize = 2;
}

/// What every file name of every instance starts with (followed by `u<uid>_<instance>_`).
pub const FILE_PREFIX: &str = "qs_";

/// What every file name of this user's instances starts with: `qs_u<uid>_`. `/dev/shm` is
/// shared by every user; with the uid in every name, two users' instances of the same name
/// never meet, and one user cannot squat on the names another user's instance will take
/// without it being seen (the file carries the wrong owner).
pub fn user_prefix() -> String {
    // SAFETY: getuid cannot fail.
    let uid = unsafe { libc::getuid() };
    format!("{FILE_PREFIX}u{uid}_")
}

/// The instance name `<tag>-<pid>`, for an instance owned by process `pid`: the janitor
/// ([`owner_pid`]) can tell when its owner is gone and its files may be removed.
pub fn owned_instance(tag: &str, pid: u32) -> String {
    format!("{tag}-{pid}")
}

/// The owning process of an instance named by [`owned_instance`]: the number after the last
/// `-`. `None` for a name without one (named by hand).
pub fn owner_pid(instance: &str) -> Option<u32> {
    let (_, pid) = instance.rsplit_once('-')?;
    if pid.is_empty() || !pid.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    pid.parse().ok()
}

/// Why an instance name was refused.
#[derive(Clone, Debug, PartialEq, Eq, Error)]
pub enum InstanceNameError {
    /// The name is empty.
    #[error("the instance name is empty")]
    Empty,
    /// The name is longer than [`MAX_INSTANCE_LEN`].
    #[error("instance name `{name}` has {len} characters, at most {max} are allowed")]
    TooLong {
        /// The name.
        name: String,
        /// Its length.
        len: usize,
        /// [`MAX_INSTANCE_LEN`].
        max: usize,
    },
    /// The name has a character outside `[A-Za-z0-9_-]`.
    #[error(
        "instance name `{name}` has character {ch:?} at {index}; only [A-Za-z0-9_-] is allowed"
    )]
    InvalidChar {
        /// The name.
        name: String,
        /// The character.
        ch: char,
        /// Its character index.
        index: usize,
    },
    /// iceoryx2 refused a name derived from the instance name (should not happen once the
    /// checks above passed).
    #[error("iceoryx2 refuses the {what} derived from instance name `{name}`")]
    Iceoryx {
        /// The name.
        name: String,
        /// Which derived name (`file prefix`, `service name`).
        what: &'static str,
    },
}

/// A validated instance name: non-empty, at most [`MAX_INSTANCE_LEN`] characters of
/// `[A-Za-z0-9_-]`. Cheap to clone.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct InstanceName(Arc<str>);

impl InstanceName {
    /// Validates `name`.
    pub fn new(name: &str) -> Result<Self, InstanceNameError> {
        if name.is_empty() {
            return Err(InstanceNameError::Empty);
        }
        if let Some((index, ch)) = name
            .chars()
            .enumerate()
            .find(|(_, c)| !(c.is_ascii_alphanumeric() || *c == '_' || *c == '-'))
        {
            return Err(InstanceNameError::InvalidChar {
                name: name.to_owned(),
                ch,
                index,
            });
        }
        if name.len() > MAX_INSTANCE_LEN {
            return Err(InstanceNameError::TooLong {
                name: name.to_owned(),
                len: name.len(),
                max: MAX_INSTANCE_LEN,
            });
        }
        Ok(Self(Arc::from(name)))
    }

    /// The name.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this instance for this user: `qs_u<uid>_<instance>_`.
    pub fn file_prefix(&self) -> String {
        format!("{}{}_", user_prefix(), self.0)
    }

    /// Full name of one of the instance's services, e.g. `quadsim/w3/observation`.
    pub fn service_name(&self, service: ServiceKind) -> String {
        format!("{SERVICE_ROOT}/{}/{}", self.0, service.suffix())
    }
}

impl fmt::Display for InstanceName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

/// The services of one instance.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum ServiceKind {
    /// `observation`: [`ObservationSample`]s, sim → policy.
    Observation,
    /// `action`: [`ActionSample`]s, policy → sim.
    Action,
    /// `control`: [`ControlRequest`] → [`ControlResponse`].
    Control,
    /// `observation-event`: wake-ups of the policy side.
    ObservationEvent,
    /// `action-event`: wake-ups of the sim side.
    ActionEvent,
}

impl ServiceKind {
    /// All services.
    pub const ALL: [ServiceKind; 5] = [
        ServiceKind::Observation,
        ServiceKind::Action,
        ServiceKind::Control,
        ServiceKind::ObservationEvent,
        ServiceKind::ActionEvent,
    ];

    /// Last component of the service name.
    pub const fn suffix(self) -> &'static str {
        match self {
            ServiceKind::Observation => "observation",
            ServiceKind::Action => "action",
            ServiceKind::Control => "control",
            ServiceKind::ObservationEvent => "observation-event",
            ServiceKind::ActionEvent => "action-event",
        }
    }
}

/// Displays `quadsim/<instance>/<service>` without allocating.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ServiceRef {
    /// The instance.
    pub instance: InstanceName,
    /// The service.
    pub service: ServiceKind,
}

impl fmt::Display for ServiceRef {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{SERVICE_ROOT}/{}/{}",
            self.instance,
            self.service.suffix()
        )
    }
}

pub(crate) fn service_name(
    instance: &InstanceName,
    service: ServiceKind,
) -> Result<ServiceName, InstanceNameError> {
    ServiceName::new(&instance.service_name(service)).map_err(|_| InstanceNameError::Iceoryx {
        name: instance.as_str().to_owned(),
        what: "service name",
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::root::config_for;

    #[test]
    fn instance_names_are_validated() {
        assert!(InstanceName::new("w-3_ab").is_ok());
        assert_eq!(InstanceName::new(""), Err(InstanceNameError::Empty));
        assert!(matches!(
            InstanceName::new("a/b"),
            Err(InstanceNameError::InvalidChar {
                ch: '/',
                index: 1,
                ..
            })
        ));
        assert!(matches!(
            InstanceName::new("w 1"),
            Err(InstanceNameError::InvalidChar { ch: ' ', .. })
        ));
        assert!(matches!(
            InstanceName::new("é"),
            Err(InstanceNameError::InvalidChar { ch: 'é', .. })
        ));
        let long = "x".repeat(MAX_INSTANCE_LEN + 1);
        assert!(matches!(
            InstanceName::new(&long),
            Err(InstanceNameError::TooLong {
                len: 35,
                max: 34,
                ..
            })
        ));
        assert!(InstanceName::new(&long[1..]).is_ok());
    }

    #[test]
    fn owners_are_read_from_instance_names() {
        assert_eq!(owner_pid(&owned_instance("t-w0", 1279)), Some(1279));
        assert_eq!(owner_pid("rollout-42"), Some(42));
        assert_eq!(owner_pid("e2e-kill9-10002"), Some(10002));
        assert_eq!(owner_pid("w0"), None);
        assert_eq!(owner_pid("w-"), None);
        assert_eq!(owner_pid("w-+1"), None);
    }

    #[test]
    fn service_names_carry_the_instance() {
        let i = InstanceName::new("w3").expect("valid name");
        assert_eq!(
            i.service_name(ServiceKind::Observation),
            "quadsim/w3/observation"
        );
        assert_eq!(i.service_name(ServiceKind::Action), "quadsim/w3/action");
        assert_eq!(i.service_name(ServiceKind::Control), "quadsim/w3/control");
        assert_eq!(
            i.service_name(ServiceKind::ObservationEvent),
            "quadsim/w3/observation-event"
        );
        assert_eq!(
            i.service_name(ServiceKind::ActionEvent),
            "quadsim/w3/action-event"
        );
        let r = ServiceRef {
            instance: i.clone(),
            service: ServiceKind::Control,
        };
        assert_eq!(r.to_string(), "quadsim/w3/control");
        for s in ServiceKind::ALL {
            assert!(service_name(&i, s).is_ok());
        }
        let config = config_for(&i).expect("config");
        assert_eq!(
            config.global.prefix.to_string(),
            format!("{}w3_", user_prefix())
        );
        assert!(user_prefix().starts_with(FILE_PREFIX));
        assert!(config.global.node.cleanup_dead_nodes_on_creation);
    }
}
