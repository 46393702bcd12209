//! The fingers of a running set, as a tool attaching to it finds them, in the order a hand
//! lists them.

/// The fingers of the set on `prefix`, from its services `<prefix>/<finger>/state`: the
/// five-finger hand's in anatomical order, then any others by name.
pub fn fingers_of(prefix: &str) -> Vec<String> {
    let head = format!("{prefix}/");
    let mut out: Vec<String> = shared::ipc::services_under(prefix)
        .unwrap_or_default()
        .iter()
        .filter_map(|s| s.strip_prefix(&head)?.strip_suffix("/state"))
        .map(str::to_string)
        .collect();
    rank_fingers(&mut out);
    out
}

/// Sort finger names: the five-finger hand's in anatomical order, then any others by name;
/// each once.
pub fn rank_fingers(fingers: &mut Vec<String>) {
    let rank = |f: &String| {
        let at = shared::model::HAND_PRESET.iter().position(|p| p == f);
        (at.unwrap_or(usize::MAX), f.clone())
    };
    fingers.sort_by_key(rank);
    fingers.dedup();
}
