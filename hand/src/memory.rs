//! Memory of a process set over a run: the resident set of `hand` and of every child, once the
//! set is warm and again at the end, from `/proc/<pid>/status` (Linux).

use serde::Serialize;

/// One process's resident memory (KiB) at the two instants, and its high-water mark.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct ProcessMemory {
    pub process: String,
    pub pid: u32,
    pub rss_start_kib: u64,
    pub rss_end_kib: u64,
    /// VmHWM: the largest resident set the process had, up to the end.
    pub rss_peak_kib: u64,
}

/// `VmRSS` and `VmHWM` of a process, KiB (None when it is gone or not Linux).
pub fn rss_kib(pid: u32) -> Option<(u64, u64)> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let field = |name: &str| {
        text.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
    };
    Some((field("VmRSS:")?, field("VmHWM:")?))
}

/// The first snapshot (taken once the set is warm), completed by the last.
#[derive(Debug, Default)]
pub struct MemoryWatch {
    start: Vec<(String, u32, u64)>,
}

impl MemoryWatch {
    /// True once the first snapshot is taken.
    pub fn started(&self) -> bool {
        !self.start.is_empty()
    }

    /// The first snapshot: `hand` and the `children` (name, PID).
    pub fn snapshot_start(&mut self, children: &[(String, u32)]) {
        let me = ("hand".to_string(), std::process::id());
        self.start = std::iter::once(me)
            .chain(children.iter().cloned())
            .filter_map(|(name, pid)| rss_kib(pid).map(|(rss, _)| (name, pid, rss)))
            .collect();
    }

    /// The last snapshot: every process of the first that is still there.
    pub fn finish(&self) -> Vec<ProcessMemory> {
        self.start
            .iter()
            .filter_map(|(name, pid, start)| {
                let (rss, peak) = rss_kib(*pid)?;
                Some(ProcessMemory {
                    process: name.clone(),
                    pid: *pid,
                    rss_start_kib: *start,
                    rss_end_kib: rss,
                    // The kernel's counters are per-CPU caches: the high-water mark can read a
                    // little below an RSS sampled earlier, which it cannot be.
                    rss_peak_kib: peak.max(rss).max(*start),
                })
            })
            .collect()
    }
}

/// The table printed with a run's report.
pub fn table(mem: &[ProcessMemory]) -> String {
    let mut s =
        "process          RSS warm [KiB]  RSS end [KiB]  growth [KiB]  peak [KiB]\n".to_string();
    for m in mem {
        s += &format!(
            "{:<16} {:>14} {:>14} {:>13} {:>11}\n",
            m.process,
            m.rss_start_kib,
            m.rss_end_kib,
            m.rss_end_kib as i64 - m.rss_start_kib as i64,
            m.rss_peak_kib
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_has_a_resident_set() {
        let (rss, peak) = rss_kib(std::process::id()).expect("Linux /proc");
        assert!(rss > 0 && peak >= rss);
        let mut w = MemoryWatch::default();
        w.snapshot_start(&[("gone".into(), u32::MAX)]);
        let m = w.finish();
        // The process that does not exist is left out.
        assert_eq!(m.len(), 1);
        assert_eq!(m[0].process, "hand");
    }
}
