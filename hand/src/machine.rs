//! A description of the machine a benchmark ran on.

use serde::Serialize;

#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    pub cpu: String,
    pub cores: usize,
    pub kernel: String,
    pub memory_gib: f64,
}

fn first_line_with(path: &str, key: &str) -> Option<String> {
    let text = std::fs::read_to_string(path).ok()?;
    text.lines()
        .find(|l| l.starts_with(key))
        .and_then(|l| l.split(':').nth(1))
        .map(|v| v.trim().to_string())
}

pub fn describe() -> Machine {
    let kernel = std::fs::read_to_string("/proc/sys/kernel/osrelease")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unknown".into());
    let memory_kib: f64 = first_line_with("/proc/meminfo", "MemTotal")
        .and_then(|v| v.split_whitespace().next().and_then(|n| n.parse().ok()))
        .unwrap_or(0.0);
    Machine {
        cpu: first_line_with("/proc/cpuinfo", "model name").unwrap_or_else(|| "unknown".into()),
        cores: std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1),
        kernel,
        memory_gib: memory_kib / (1024.0 * 1024.0),
    }
}

impl Machine {
    pub fn line(&self) -> String {
        format!(
            "machine: {}, {} cores, {:.0} GiB, Linux {}",
            self.cpu, self.cores, self.memory_gib, self.kernel
        )
    }
}

/// The CPU time the hypervisor gave to others while this machine's CPUs wanted it ("steal",
/// every CPU summed), as /proc/stat counts it: in clock ticks (`sysconf(_SC_CLK_TCK)`, 10 ms
/// on Linux). On a virtual machine this is the host's share of a deadline miss that no setting
/// in the guest can prevent; on bare metal it stays 0.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Steal {
    ticks: u64,
}

impl Steal {
    /// The counter now, or None where the kernel does not count steal (no /proc/stat, or a
    /// line without the field: kernels before 2.6.11).
    pub fn now() -> Option<Steal> {
        let text = std::fs::read_to_string("/proc/stat").ok()?;
        steal_ticks(&text).map(|ticks| Steal { ticks })
    }

    /// Milliseconds stolen since `earlier` (a multiple of the tick).
    pub fn ms_since(&self, earlier: Steal) -> f64 {
        // SAFETY: sysconf reads a constant of the system; no memory is passed.
        let hz = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
        let hz = if hz > 0 { hz as f64 } else { 100.0 };
        self.ticks.saturating_sub(earlier.ticks) as f64 * 1e3 / hz
    }
}

/// The steal field (the eighth number) of /proc/stat's first line, `cpu  user nice system idle
/// iowait irq softirq steal …`.
fn steal_ticks(stat: &str) -> Option<u64> {
    let line = stat.lines().find(|l| l.starts_with("cpu "))?;
    line.split_whitespace().nth(8)?.parse().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steal_is_the_eighth_number_of_the_cpu_line() {
        let stat = "cpu  4735292 25856 555812 2878240 15599 0 3914 1541 0 0\n\
                    cpu0 2336485 12991 271789 1478319 4581 0 693 754 0 0\n";
        assert_eq!(steal_ticks(stat), Some(1541));
        // The per-CPU lines are not the sum.
        assert_eq!(steal_ticks("cpu0 1 2 3 4 5 6 7 8 0 0\n"), None);
        // A kernel that does not count it.
        assert_eq!(steal_ticks("cpu  1 2 3 4 5 6 7\n"), None);
        let (a, b) = (Steal { ticks: 1541 }, Steal { ticks: 1544 });
        let ms = b.ms_since(a);
        assert!(ms > 0.0 && ms <= 3.0 * 1e3, "{ms}");
        assert_eq!(a.ms_since(b), 0.0);
    }

    #[test]
    fn this_machine_counts_steal() {
        // Linux since 2.6.11 has the field; the counter never runs backwards.
        let a = Steal::now().expect("/proc/stat has a steal field");
        let b = Steal::now().expect("/proc/stat has a steal field");
        assert!(b.ms_since(a) >= 0.0 && b.ticks >= a.ticks);
    }
}
