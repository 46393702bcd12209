//! A set's recorder takes samples only from the set's own processes, and finds a stream
//! published by any other (see `shared::ipc`'s trust: a process of the same user can take a
//! publisher slot while the supervisor restarts its member).

use super::Recorder;

impl Recorder {
    /// Record only samples published by these processes (the set's members, past and
    /// present); the others are dropped and counted.
    pub fn trust_only(&mut self, pids: &[u32]) {
        if let Some(i) = self.inlets.as_mut() {
            i.refs.trust_only(pids);
            i.states.trust_only(pids);
            i.cmds.trust_only(pids);
            if let Some(s) = i.servo.as_mut() {
                s.trust_only(pids);
            }
        }
    }

    /// Samples dropped for coming from a process outside the set.
    pub fn foreign(&self) -> u64 {
        self.inlets.as_ref().map_or(0, |i| {
            i.refs.foreign()
                + i.states.foreign()
                + i.cmds.foreign()
                + i.servo.as_ref().map_or(0, |s| s.foreign())
        })
    }

    /// A stream with a publisher outside `members`: its service name and that PID.
    pub fn foreign_publisher(&self, members: &[u32]) -> Option<(String, u32)> {
        let i = self.inlets.as_ref()?;
        let outside = |name: &str, pids: Vec<u32>| {
            let pid = pids.into_iter().find(|p| !members.contains(p))?;
            Some((name.to_string(), pid))
        };
        outside(i.refs.name(), i.refs.publisher_pids())
            .or_else(|| outside(i.states.name(), i.states.publisher_pids()))
            .or_else(|| outside(i.cmds.name(), i.cmds.publisher_pids()))
            .or_else(|| {
                let s = i.servo.as_ref()?;
                outside(s.name(), s.publisher_pids())
            })
    }
}
