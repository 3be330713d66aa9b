//! The shared-memory janitor: removes what the instances of dead trainers left behind.

use std::path::Path;

/// Removes what the instances of dead processes left in shared memory: a trainer killed with
/// `kill -9` takes its sim-servers with it (`PR_SET_PDEATHSIG`), and their instance names,
/// which carry its process id, are never reused. Lists the quadsim instances
/// ([`quadsim_ipc::instances`]) and cleans those whose name carries the pid of a dead
/// process and that no live process uses; returns how many were cleaned. Instances named by
/// hand are left to `sim-server instances --clean`.
pub fn remove_orphaned_instances() -> usize {
    use quadsim_ipc::instances;
    let Ok(list) = instances::list() else {
        return 0;
    };
    let mut cleaned = 0;
    // A best-effort janitor: what it cannot remove (a segment left half-written by a process
    // killed mid-creation) it leaves, silently, rather than warn on every start.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Fatal);
    for info in list {
        let Some(pid) = quadsim_ipc::owner_pid(&info.name) else {
            continue;
        };
        if info.alive() || pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists()
        {
            continue;
        }
        if instances::clean(&info).left.is_empty() {
            cleaned += 1;
        }
    }
    iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Error);
    cleaned
}
