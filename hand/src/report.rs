//! The report of a run: what it printed and `summary.json` (with the servo outputs, memory,
//! restarts and where a remote recording came from), its label, and writing it.

use std::path::Path;

use serde::Serialize;
use shared::config::Config;

use crate::base::failure::Failure;
use crate::latency::StageSummary;
use crate::recorder::StreamStats;
use crate::summary::{RunLabel, Summary};

/// The summary of a run, as printed and as `summary.json`.
#[derive(Debug, Clone, Serialize)]
pub struct Report {
    #[serde(flatten)]
    pub meta: crate::meta::Meta,
    #[serde(flatten)]
    pub summary: Summary,
    /// `in-process`, `lockstep` or `realtime`.
    pub mode: String,
    pub wall_time_s: f64,
    /// Per stream (process runs only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub streams: Vec<StreamStats>,
    /// Periods missing a reference, state or command sample (process runs only).
    pub missing_periods: usize,
    /// Samples of periods already written or given up: repeated or out of order.
    pub late_samples: usize,
    /// Samples the recorder dropped because its writer fell behind (the disk stalled).
    pub recorder_dropped: u64,
    pub failed_steps: usize,
    /// Per-stage latency (process runs only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub latency: Vec<StageSummary>,
    /// What the servo outputs did (runs with the servo bridge).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub servo_outputs: Option<OutputTimes>,
    /// Resident memory of every process once the set was warm and at the end (process runs).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub memory: Vec<crate::memory::ProcessMemory>,
    /// Every restart of a failed process (`[supervise] restart = "on-failure"`).
    pub restarts: Vec<RestartRecord>,
    /// A recording over Zenoh (`hand record --zenoh`): where from and at what decimation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub remote: Option<RemoteInfo>,
}

/// Where a recording over Zenoh came from.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RemoteInfo {
    /// The `--zenoh` endpoint or configuration file.
    pub zenoh: String,
    /// The gateway's decimation rate (Hz per stream, in the set's time; 0 = every sample).
    pub decimation_hz: u32,
    /// Messages that were not samples of the gateway's binary layout.
    pub undecodable: u64,
    /// Samples refused as untrusted (no gateway alive, a value not finite, out of the
    /// gateway's sequence): never recorded.
    pub rejected: u64,
}

/// How long the servo outputs tracked, held and were safe, from the frames the bridge wrote
/// (each lasting one servo frame period), and the frames that never reached the board.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct OutputTimes {
    pub track_s: f64,
    pub hold_s: f64,
    pub safe_s: f64,
    pub frames: usize,
    /// Frames with no write stamps: the port was down, or a newer frame superseded them.
    pub frames_not_written: usize,
    /// Time between the first and the last frame in which the bridge wrote no frame at all
    /// (a hung or restarting bridge), s.
    pub silent_s: f64,
    /// From the first frame to the last, the time the board was not driven by tracking frames
    /// that were written: held, released or parked, not written, or silent (s).
    pub untracked_s: f64,
    /// `untracked_s` as a share of that span (0 to 1); above `servo.max_untracked` the run
    /// fails.
    pub untracked_share: f64,
    /// Every channel: the written frames whose pulse was clipped at its limits.
    pub channels: Vec<ChannelClipping>,
}

/// A channel's clipped frames in a run.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChannelClipping {
    pub channel: u32,
    pub finger: String,
    pub frames_at_min: u64,
    pub frames_at_max: u64,
    /// The largest excess of the pulse asked over the limit, µs and in the channel's angle.
    pub largest_excess_us: f64,
    pub largest_excess_rad: f64,
}

impl OutputTimes {
    pub fn of(c: &crate::recorder::OutputCounts, cfg: &shared::config::Config) -> Self {
        let period = 1.0 / cfg.servo.frame_rate;
        let channels = cfg
            .servo
            .channels
            .iter()
            .zip(&c.clip)
            .map(|(m, k)| ChannelClipping {
                channel: m.channel as u32,
                finger: cfg.finger_name.clone(),
                frames_at_min: k.at_min,
                frames_at_max: k.at_max,
                largest_excess_us: k.largest_us,
                largest_excess_rad: k.largest_us / m.gain,
            })
            .collect();
        let span = match c.frames {
            0 => 0.0,
            _ => c.last_ns.saturating_sub(c.first_ns) as f64 * 1e-9 + period,
        };
        let covered = c.frames as f64 * period;
        let tracked = c.track.saturating_sub(c.track_not_written) as f64 * period;
        let untracked = (span - tracked).max(0.0);
        OutputTimes {
            track_s: c.track as f64 * period,
            hold_s: c.hold as f64 * period,
            safe_s: c.safe as f64 * period,
            frames: c.frames as usize,
            frames_not_written: c.not_written as usize,
            silent_s: (span - covered).max(0.0),
            untracked_s: untracked,
            untracked_share: if span > 0.0 { untracked / span } else { 0.0 },
            channels,
        }
    }
}

impl Report {
    /// The report of what `recorder` saw and wrote (`recorded`), labelled; the servo outputs,
    /// memory and restarts are the caller's to add.
    pub fn recorded(
        meta: crate::meta::Meta,
        label: &RunLabel,
        mode: &str,
        wall_time_s: f64,
        recorder: &crate::recorder::Recorder,
        recorded: &crate::recorder::Recorded,
    ) -> Self {
        Report {
            meta,
            summary: recorded.written.summary.finish(label),
            mode: mode.to_string(),
            wall_time_s,
            streams: recorder.stats(),
            missing_periods: recorded.written.missing_periods,
            late_samples: recorded.written.late_samples,
            recorder_dropped: recorded.dropped,
            failed_steps: recorder.failed_steps,
            latency: recorder
                .stages
                .iter()
                .map(|s| s.summary())
                .filter(|s| s.count > 0)
                .collect(),
            servo_outputs: None,
            memory: Vec::new(),
            restarts: Vec::new(),
            remote: None,
        }
    }

    pub fn print(&self) {
        print!("{}", self.summary.table());
        if !self.streams.is_empty() {
            println!("stream                          sent  received  lost  lost by consumer  rejected by consumer  deadline misses");
            for s in &self.streams {
                println!(
                    "{:<28} {:>7} {:>9} {:>5} {:>17} {:>21} {:>16}",
                    s.stream,
                    s.sent,
                    s.received,
                    s.lost,
                    s.lost_by_consumer,
                    s.rejected_by_consumer,
                    s.deadline_misses
                );
            }
        }
        if !self.latency.is_empty() {
            print!("{}", crate::latency::table(&self.latency));
        }
        if self.missing_periods > 0 {
            println!(
                "{} periods lack a sample and are not in trajectory.csv",
                self.missing_periods
            );
        }
        if self.late_samples > 0 {
            println!(
                "{} samples came after their period was written (repeated or out of order)",
                self.late_samples
            );
        }
        if self.recorder_dropped > 0 {
            println!(
                "the recorder dropped {} samples: its writer fell behind (a stalled disk)",
                self.recorder_dropped
            );
        }
        if let Some(o) = &self.servo_outputs {
            println!(
                "servo outputs: track {:.2} s, hold {:.2} s, safe {:.2} s over {} frames; {} frames not written (port down or superseded), {:.2} s with no frame; not tracking {:.2} s ({:.1} %)",
                o.track_s, o.hold_s, o.safe_s, o.frames, o.frames_not_written, o.silent_s,
                o.untracked_s, 100.0 * o.untracked_share
            );
            for c in o
                .channels
                .iter()
                .filter(|c| c.frames_at_min + c.frames_at_max > 0)
            {
                println!(
                    "servo channel {} ({}): clipped in {} frames at its min and {} at its max, by up to {:.0} µs ({:.1}°)",
                    c.channel, c.finger, c.frames_at_min, c.frames_at_max,
                    c.largest_excess_us, c.largest_excess_rad.to_degrees()
                );
            }
        }
        for r in &self.restarts {
            println!(
                "restart: {} {} at {:.3} s; restarted as PID {}, {}",
                r.process,
                r.ended,
                r.at_s,
                r.pid,
                r.down_s
                    .map_or("never back".to_string(), |d| format!("back after {d:.3} s"))
            );
        }
        if !self.memory.is_empty() {
            print!("{}", crate::memory::table(&self.memory));
        }
        println!("wall time {:.3} s ({})", self.wall_time_s, self.mode);
    }
}

pub fn label(cfg: &Config) -> RunLabel<'_> {
    RunLabel {
        name: &cfg.name,
        finger: &cfg.finger_name,
        reference: &cfg.reference_name,
        variant: cfg.variant.name(),
    }
}

/// Write `summary.json`: the whole report; and `units.json`, the unit of every column of
/// every CSV beside it.
pub fn write_summary(out: &Path, report: &Report) -> Result<(), Failure> {
    crate::base::run_dir::write_json(&out.join("summary.json"), report)?;
    crate::base::run_dir::write_json(&out.join("units.json"), &csv_units(out))
}

/// `{ "<file>.csv": { "<column>": "<unit>", … }, … }` from each CSV's header line (a file
/// that cannot be read is left out: the run's own error says why).
pub fn csv_units(
    dir: &Path,
) -> std::collections::BTreeMap<String, serde_json::Map<String, serde_json::Value>> {
    let mut all = std::collections::BTreeMap::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return all;
    };
    for e in entries.flatten() {
        let path = e.path();
        if path.extension().is_none_or(|x| x != "csv") {
            continue;
        }
        let Ok(f) = std::fs::File::open(&path) else {
            continue;
        };
        let mut header = String::new();
        if std::io::BufRead::read_line(&mut std::io::BufReader::new(f), &mut header).is_err() {
            continue;
        }
        let columns = header
            .trim_end()
            .split(',')
            .filter(|c| !c.is_empty())
            .map(|c| (c.to_string(), record::columns::unit(c).into()))
            .collect();
        all.insert(e.file_name().to_string_lossy().into_owned(), columns);
    }
    all
}

/// One restart, as the report lists it.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RestartRecord {
    pub process: String,
    /// Seconds into the run when it was found ended.
    pub at_s: f64,
    /// How it ended.
    pub ended: String,
    /// The new PID.
    pub pid: u32,
    /// Seconds from its end until its stream carried a sample of the new process (to within
    /// the recorder's 10 ms poll); none if it never did.
    pub down_s: Option<f64>,
}

/// One paragraph describing a configuration.
pub fn describe_config(cfg: &Config) -> String {
    format!(
        "{}: {} finger ({} joints), {} reference, variant {} ({} schedule), period {} s, duration {} s ({} periods), preview {} points × {} s, {} mode",
        cfg.name,
        cfg.finger_name,
        cfg.joints(),
        cfg.reference_name,
        cfg.variant.name(),
        cfg.prediction.schedule.name(),
        cfg.period,
        cfg.duration,
        cfg.steps(),
        cfg.preview_points,
        cfg.preview_spacing,
        cfg.mode.name()
    )
}
