//! Device interrupts served on the CPUs a set runs on at SCHED_FIFO (`/proc/interrupts`). An
//! interrupt preempts whatever runs on its CPU, a SCHED_FIFO loop included, for as long as its
//! handler runs; `hand` names them once when a set starts so that they can be steered to other
//! CPUs where the kernel allows it (docs/deployment.md, "Interrupts").

use shared::config::RealtimeToml;
use shared::process::ProcessKind;

/// The device interrupts named per CPU (the most served first).
const SHOWN_PER_CPU: usize = 3;

/// A numbered interrupt line and how many times each CPU has served it since boot.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Irq {
    pub number: u32,
    pub name: String,
    /// (CPU, count), in the order of the header's CPUs.
    pub served: Vec<(usize, u64)>,
}

/// The numbered lines of `/proc/interrupts` (the architecture's own lines, `NMI`, `LOC` and the
/// like, are left out: they are the CPUs' own, not a device's). The header names the CPUs
/// online (`CPU0 CPU1 …`, with gaps where one is offline).
pub fn parse(text: &str) -> Vec<Irq> {
    let mut lines = text.lines();
    let Some(header) = lines.next() else {
        return Vec::new();
    };
    let cpus: Vec<usize> = header
        .split_whitespace()
        .filter_map(|c| c.strip_prefix("CPU")?.parse().ok())
        .collect();
    lines
        .filter_map(|line| {
            let mut words = line.split_whitespace();
            let number = words.next()?.strip_suffix(':')?.parse().ok()?;
            let counts: Vec<u64> = words
                .by_ref()
                .take(cpus.len())
                .map(|w| w.parse().ok())
                .collect::<Option<_>>()
                .filter(|c: &Vec<u64>| c.len() == cpus.len())?;
            // The chip, the line's hardware number and trigger, then the devices on it.
            let rest: Vec<&str> = words.collect();
            let name = rest.get(2..).map(|d| d.join(" ")).unwrap_or_default();
            let name = if name.is_empty() {
                rest.join(" ")
            } else {
                name
            };
            Some(Irq {
                number,
                name,
                served: cpus.iter().copied().zip(counts).collect(),
            })
        })
        .collect()
}

/// The note for the CPUs of `processes` (each CPU with the processes on it): the device
/// interrupts each has served, the most served first; None when none has.
pub fn describe(irqs: &[Irq], processes: &[(usize, Vec<&str>)]) -> Option<String> {
    let parts: Vec<String> = processes
        .iter()
        .filter_map(|(cpu, names)| {
            let mut on: Vec<(&Irq, u64)> = irqs
                .iter()
                .filter_map(|i| {
                    let n = i.served.iter().find(|(c, _)| c == cpu)?.1;
                    (n > 0).then_some((i, n))
                })
                .collect();
            on.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.number.cmp(&b.0.number)));
            let more = on.len().saturating_sub(SHOWN_PER_CPU);
            let shown: Vec<String> = on
                .iter()
                .take(SHOWN_PER_CPU)
                .map(|(i, n)| format!("{} (IRQ {}, {n} so far)", i.name, i.number))
                .collect();
            let more = if more > 0 {
                format!(" and {more} more")
            } else {
                String::new()
            };
            (!shown.is_empty()).then(|| {
                format!(
                    "CPU {cpu} ({}): {}{more}",
                    names.join(", "),
                    shown.join(", ")
                )
            })
        })
        .collect();
    (!parts.is_empty()).then(|| {
        format!(
            "device interrupts are served on the set's real-time CPUs: {}; each preempts the loop on its CPU (steer them to other CPUs where the kernel allows: /proc/irq/N/smp_affinity_list, irqaffinity=; docs/deployment.md)",
            parts.join("; ")
        )
    })
}

/// The note for a set about to start with `rt` and `plant` (plant-sim or the servo bridge):
/// only for the processes it pins at SCHED_FIFO, where `/proc/interrupts` can be read, and
/// once per `hand` (a benchmark starts a set per setting and round).
pub fn report(rt: &RealtimeToml, plant: ProcessKind) -> Option<String> {
    static SAID: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if SAID.load(std::sync::atomic::Ordering::Relaxed) {
        return None;
    }
    let mut processes: Vec<(usize, Vec<&str>)> = Vec::new();
    for kind in [ProcessKind::ReferenceGen, ProcessKind::Controller, plant] {
        let req = rt.request(kind);
        if req.priority.is_none_or(|p| p == 0) {
            continue;
        }
        for cpu in req.cpus.unwrap_or_default() {
            match processes.iter_mut().find(|(c, _)| *c == cpu) {
                Some((_, names)) => names.push(kind.name()),
                None => processes.push((cpu, vec![kind.name()])),
            }
        }
    }
    processes.sort_by_key(|(c, _)| *c);
    let text = std::fs::read_to_string("/proc/interrupts").ok()?;
    let note = describe(&parse(&text), &processes)?;
    SAID.store(true, std::sync::atomic::Ordering::Relaxed);
    Some(note)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "           CPU0       CPU1       \n\
\x20 0:         44          0   IO-APIC   2-edge      timer\n\
\x20 8:          0          3   IO-APIC   8-edge      rtc0\n\
\x2031:          0       1109  PCI-MSIX-0000:00:01.0    3-edge      virtio0-stats\n\
\x2036:          0     274452  PCI-MSIX-0000:00:02.0    1-edge      virtio1-req.0\n\
\x2040:         12          7  PCI-MSI   524288-edge      ahci[0000:00:1f.2], ehci_hcd:usb1\n\
\x2041:          0          0  PCI-MSI   524289-edge      nvme0q0\n\
NMI:          0          0   Non-maskable interrupts\n\
LOC:    1234567    7654321   Local timer interrupts\n\
ERR:          0\n";

    #[test]
    fn the_numbered_lines_are_parsed_with_their_devices() {
        let irqs = parse(TEXT);
        let numbers: Vec<u32> = irqs.iter().map(|i| i.number).collect();
        assert_eq!(numbers, [0, 8, 31, 36, 40, 41]);
        let disk = &irqs[3];
        assert_eq!(disk.name, "virtio1-req.0");
        assert_eq!(disk.served, [(0, 0), (1, 274452)]);
        assert_eq!(irqs[4].name, "ahci[0000:00:1f.2], ehci_hcd:usb1");
        assert_eq!(irqs[0].name, "timer");
    }

    #[test]
    fn an_offline_cpu_leaves_a_gap_in_the_header() {
        let text = "   CPU0   CPU2\n 5:   1   9   IO-APIC 5-edge  eth0\n";
        assert_eq!(parse(text)[0].served, [(0, 1), (2, 9)]);
        assert!(parse("").is_empty());
        // A line cut short is left out, not misread.
        assert!(parse("   CPU0   CPU1\n 5:   1\n").is_empty());
    }

    #[test]
    fn the_note_names_what_each_cpu_serves_most() {
        let irqs = parse(TEXT);
        let note = describe(&irqs, &[(1, vec!["reference-gen", "controller"])]).unwrap();
        assert!(
            note.contains("CPU 1 (reference-gen, controller): virtio1-req.0 (IRQ 36, 274452 so far), virtio0-stats (IRQ 31, 1109 so far), ahci[0000:00:1f.2], ehci_hcd:usb1 (IRQ 40, 7 so far) and 1 more"),
            "{note}"
        );
        let note = describe(&irqs, &[(0, vec!["plant-sim"])]).unwrap();
        assert!(
            note.contains("CPU 0 (plant-sim): timer (IRQ 0, 44 so far), ahci"),
            "{note}"
        );
        assert!(!note.contains("more"), "{note}");
        // A CPU that served none, or one not in the file, says nothing.
        assert_eq!(describe(&irqs, &[(3, vec!["controller"])]), None);
        assert_eq!(describe(&parse("   CPU0\n"), &[(0, vec!["x"])]), None);
    }
}
