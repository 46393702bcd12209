//! The files of a run, written as the run goes: the recorder's writer thread takes every
//! sample from a bounded ring, appends it to its stream's CSV, joins the streams into
//! `trajectory.csv` period by period, summarises the rows as they are joined, and flushes every
//! second. Memory stays flat over a run of any length, and a killed `hand` leaves every sample
//! up to the last flush readable.

use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use ::csv::StringRecord;
use anyhow::{Context, Result};

use crate::inprocess::Row;
use crate::summary::SummaryAcc;
use record::csv;
use record::rows::{CmdRow, Record, RefRow, StateRow};
use shared::sdre::Diagnostics;

/// How often the files are flushed to the kernel.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// Periods a partial period waits for its other parts before it counts as missing.
const JOIN_WINDOW: u64 = 1024;

/// A CSV file written record by record (the `csv` crate, through its 64 KiB buffer).
pub struct Lines {
    path: PathBuf,
    w: ::csv::Writer<File>,
}

impl Lines {
    pub fn create(path: &Path, header: &StringRecord) -> Result<Self> {
        let file = File::create(path).with_context(|| format!("creating {}", path.display()))?;
        let mut l = Lines {
            path: path.to_path_buf(),
            w: ::csv::WriterBuilder::new()
                .buffer_capacity(1 << 16)
                .flexible(false)
                .from_writer(file),
        };
        l.line(header.clone())?;
        Ok(l)
    }

    /// Append one record (as many fields as the header: the writer refuses another count).
    pub fn line(&mut self, rec: StringRecord) -> Result<()> {
        self.w
            .write_record(&rec)
            .with_context(|| format!("writing {}", self.path.display()))
    }

    pub fn flush(&mut self) -> Result<()> {
        self.w
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The trajectory header: `k,t,q1..qn,qd1..qdn,z1..zn,zd1..zdn,tau1..taun`.
pub fn trajectory_header(n: usize) -> StringRecord {
    let mut cols = StringRecord::from(vec!["k", "t"]);
    for prefix in ["q", "qd", "z", "zd", "tau"] {
        for j in 1..=n {
            cols.push_field(&format!("{prefix}{j}"));
        }
    }
    cols
}

/// `trajectory.csv` (`k,t,q1..qn,qd1..qdn,z1..zn,zd1..zdn,tau1..taun`, SI units) and the
/// summary of its rows.
pub struct Trajectory {
    file: Lines,
    n: usize,
    pub summary: SummaryAcc,
    pub failed_steps: usize,
}

impl Trajectory {
    pub fn create(path: &Path, n: usize) -> Result<Self> {
        Ok(Trajectory {
            file: Lines::create(path, &trajectory_header(n))?,
            n,
            summary: SummaryAcc::new(n),
            failed_steps: 0,
        })
    }

    pub fn push(&mut self, r: &Row) -> Result<()> {
        let mut line = csv::join(&[&r.k, &r.t]);
        for arr in [&r.q, &r.qd, &r.z, &r.zd, &r.tau] {
            csv::floats(&mut line, &arr[..self.n]);
        }
        self.summary.push(r);
        if r.flags.contains(shared::msg::CommandFlags::STEP_FAILED) {
            self.failed_steps += 1;
        }
        self.file.line(line)
    }

    pub fn flush(&mut self) -> Result<()> {
        self.file.flush()
    }
}

/// The parts of one period seen so far.
#[derive(Default)]
struct Partial {
    r: Option<RefRow>,
    s: Option<StateRow>,
    c: Option<CmdRow>,
}

impl Partial {
    fn row(&self) -> Option<Row> {
        let (r, s, c) = (self.r?, self.s?.s, self.c?.c);
        Some(Row {
            k: r.k,
            t: r.t,
            q: s.q,
            qd: s.qd,
            z: r.z,
            zd: r.zd,
            tau: c.tau,
            diagnostics: Diagnostics {
                abscissa: c.abscissa,
                residual: c.residual,
                solve_ns: c.solve_ns,
                newton_iterations: c.newton_iterations,
                cold_start: c.cold_start != 0,
            },
            flags: c.flags,
        })
    }
}

/// Joins reference k, state k and command k into the row of period k, in order of k. A period
/// whose parts do not all arrive within [`JOIN_WINDOW`] periods of the newest is missing.
#[derive(Default)]
pub struct Joiner {
    pending: BTreeMap<u64, Partial>,
    next: u64,
    newest: u64,
    pub missing: usize,
    /// Parts of periods already written or given up (out of order or repeated).
    pub late: usize,
    /// The samples are a decimated selection (a recording over Zenoh): periods with no part
    /// at all were never meant to come and are not missing.
    pub sparse: bool,
}

impl Joiner {
    fn slot(&mut self, k: u64) -> Option<&mut Partial> {
        if k < self.next {
            self.late += 1;
            return None;
        }
        self.newest = self.newest.max(k);
        Some(self.pending.entry(k).or_default())
    }

    /// Take one sample (servo frames are not part of the trajectory).
    pub fn add(&mut self, rec: &Record) {
        match rec {
            Record::Ref(r) => self.slot(r.k).map(|p| p.r = Some(*r)),
            Record::State(s) => self.slot(s.s.k).map(|p| p.s = Some(*s)),
            Record::Cmd(c) => self.slot(c.c.k).map(|p| p.c = Some(*c)),
            Record::Servo(_) => None,
        };
    }

    /// The rows that are ready, in order; with `all`, everything (the run is over).
    pub fn ready(&mut self, all: bool, mut out: impl FnMut(&Row) -> Result<()>) -> Result<()> {
        while let Some(entry) = self.pending.first_entry() {
            let k = *entry.key();
            let row = entry.get().row();
            let give_up = all || self.newest >= k + JOIN_WINDOW;
            if row.is_none() && !give_up {
                break;
            }
            entry.remove();
            // Periods between with no part at all are missing too (unless decimated).
            if !self.sparse {
                self.missing += (k - self.next) as usize;
            }
            self.next = k + 1;
            match row {
                Some(row) => out(&row)?,
                None => self.missing += 1,
            }
        }
        Ok(())
    }
}

/// The per-stream files and the trajectory of a process run.
pub struct StreamFiles {
    n: usize,
    refs: Lines,
    states: Lines,
    cmds: Lines,
    servo: Option<Lines>,
    servo_path: Option<PathBuf>,
    pub trajectory: Trajectory,
    pub joiner: Joiner,
}

impl StreamFiles {
    /// Create the files in `dir` (`servo.csv` with the first servo frame, when `servo`).
    pub fn create(dir: &Path, n: usize, servo: bool) -> Result<Self> {
        Ok(StreamFiles {
            n,
            refs: Lines::create(&dir.join("reference.csv"), &csv::reference_header(n))?,
            states: Lines::create(&dir.join("state.csv"), &csv::state_header(n))?,
            cmds: Lines::create(&dir.join("command.csv"), &csv::command_header(n))?,
            servo: None,
            servo_path: servo.then(|| dir.join("servo.csv")),
            trajectory: Trajectory::create(&dir.join("trajectory.csv"), n)?,
            joiner: Joiner::default(),
        })
    }

    pub fn add(&mut self, rec: &Record) -> Result<()> {
        match rec {
            Record::Ref(r) => self.refs.line(csv::reference_line(r, self.n))?,
            Record::State(s) => self.states.line(csv::state_line(s, self.n))?,
            Record::Cmd(c) => self.cmds.line(csv::command_line(c, self.n))?,
            Record::Servo(s) => {
                if self.servo.is_none() {
                    if let Some(p) = &self.servo_path {
                        let head = csv::servo_header(s.s.used_channels());
                        self.servo = Some(Lines::create(p, &head)?);
                    }
                }
                if let Some(f) = self.servo.as_mut() {
                    f.line(csv::servo_line(s))?;
                }
            }
        }
        self.joiner.add(rec);
        let traj = &mut self.trajectory;
        self.joiner.ready(false, |row| traj.push(row))
    }

    pub fn flush(&mut self) -> Result<()> {
        for f in [&mut self.refs, &mut self.states, &mut self.cmds] {
            f.flush()?;
        }
        if let Some(f) = self.servo.as_mut() {
            f.flush()?;
        }
        self.trajectory.flush()
    }

    /// The run is over: join what remains and flush everything.
    pub fn finish(mut self) -> Result<Written> {
        let traj = &mut self.trajectory;
        self.joiner.ready(true, |row| traj.push(row))?;
        self.flush()?;
        Ok(Written {
            summary: self.trajectory.summary,
            missing_periods: self.joiner.missing,
            late_samples: self.joiner.late,
        })
    }
}

/// What the writer thread leaves when the run is over.
pub struct Written {
    pub summary: SummaryAcc,
    pub missing_periods: usize,
    pub late_samples: usize,
}

/// The writer thread: drain the ring into the files until the recorder drops its end.
pub fn spawn_writer(
    mut files: StreamFiles,
    mut ring: rtrb::Consumer<Record>,
) -> Result<std::thread::JoinHandle<Result<Written>>> {
    std::thread::Builder::new()
        .name("hand-writer".into())
        .spawn(move || {
            let mut flushed = Instant::now();
            loop {
                let mut got = false;
                while let Ok(rec) = ring.pop() {
                    files.add(&rec)?;
                    got = true;
                }
                if flushed.elapsed() >= FLUSH_EVERY {
                    files.flush()?;
                    flushed = Instant::now();
                }
                if ring.is_abandoned() && ring.is_empty() {
                    return files.finish();
                }
                if !got {
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
        })
        .context("starting the recorder's writer thread")
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::model::MAX_JOINTS;
    use shared::msg::blank;

    fn parts(k: u64) -> [Record; 3] {
        let mut s: shared::msg::StateSample = blank();
        s.k = k;
        let mut c: shared::msg::CommandSample = blank();
        c.k = k;
        [
            Record::Ref(RefRow {
                stamp: Default::default(),
                received_ns: 0,
                k,
                t: k as f64,
                scheduled_ns: 0,
                deadline_misses: 0,
                z: [0.0; MAX_JOINTS],
                zd: [0.0; MAX_JOINTS],
                zdd: [0.0; MAX_JOINTS],
            }),
            Record::State(StateRow {
                stamp: Default::default(),
                received_ns: 0,
                s,
            }),
            Record::Cmd(CmdRow {
                stamp: Default::default(),
                received_ns: 0,
                c,
            }),
        ]
    }

    fn times(j: &mut Joiner, all: bool) -> Vec<f64> {
        let mut v = Vec::new();
        j.ready(all, |r| {
            v.push(r.t);
            Ok(())
        })
        .unwrap();
        v
    }

    #[test]
    fn periods_come_out_in_order_whatever_order_their_parts_arrive_in() {
        let mut j = Joiner::default();
        let [r0, s0, c0] = parts(0);
        let [r1, s1, c1] = parts(1);
        for rec in [r1, r0, s1, c1, s0] {
            j.add(&rec);
        }
        // Period 1 is complete but waits for period 0.
        assert!(times(&mut j, false).is_empty());
        j.add(&c0);
        assert_eq!(times(&mut j, false), vec![0.0, 1.0]);
        // A repeated part of a written period is late, not a second row.
        j.add(&c0);
        assert_eq!(j.late, 1);
        assert!(times(&mut j, true).is_empty());
        assert_eq!(j.missing, 0);
    }

    #[test]
    fn a_period_missing_a_part_is_given_up_after_the_window_and_at_the_end() {
        let mut j = Joiner::default();
        let [r0, s0, _] = parts(0);
        j.add(&r0);
        j.add(&s0);
        for rec in parts(2) {
            j.add(&rec);
        }
        assert!(times(&mut j, false).is_empty());
        // Far enough ahead, period 0 (no command), 1 and 3 … JOIN_WINDOW − 1 (nothing) are
        // missing.
        for rec in parts(JOIN_WINDOW) {
            j.add(&rec);
        }
        assert_eq!(times(&mut j, false), vec![2.0, JOIN_WINDOW as f64]);
        let gap = (JOIN_WINDOW - 3) as usize;
        assert_eq!(j.missing, 2 + gap);
        let [r, _, _] = parts(JOIN_WINDOW + 1);
        j.add(&r);
        assert!(times(&mut j, true).is_empty());
        assert_eq!(j.missing, 3 + gap);
    }
}
