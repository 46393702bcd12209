//! Looking at what iceoryx2 holds (for tests and tools): the services of a prefix, dead nodes.
//! Through the pinned configuration, like every node of the project.

use iceoryx2::prelude::*;

use super::{pinned_config, svc_err, IpcError, Svc};

/// Names of the services (of any messaging pattern) whose name starts with `prefix/`.
pub fn services_under(prefix: &str) -> Result<Vec<String>, IpcError> {
    set_log_level(LogLevel::Error);
    let mut names = Vec::new();
    let want = format!("{prefix}/");
    Svc::list(pinned_config(), |s| {
        let name = s.static_details.name().as_str().to_string();
        if name.starts_with(&want) {
            names.push(name);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| svc_err(prefix, "cannot list services", e))?;
    names.sort();
    names.dedup();
    Ok(names)
}

/// Nodes whose process has died without removing its resources.
pub fn dead_nodes() -> Result<usize, IpcError> {
    set_log_level(LogLevel::Error);
    let mut dead = 0;
    Node::<Svc>::list(pinned_config(), |n| {
        if let NodeState::Dead(_) = n {
            dead += 1;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| svc_err("<nodes>", "cannot list nodes", e))?;
    Ok(dead)
}

/// Remove the resources of every dead node (its ports leave every service, so a publisher
/// waiting on a dead subscriber's full buffer goes on). Returns how many were removed.
pub fn reclaim_dead_nodes() -> usize {
    let mut removed = 0;
    let _ = Node::<Svc>::list(pinned_config(), |n| {
        if let NodeState::Dead(dead) = n {
            removed += dead.try_remove_stale_resources().is_ok() as usize;
        }
        CallbackProgression::Continue
    });
    removed
}
