//! Starting, watching and stopping the child processes of a run.

use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use anyhow::{anyhow, Context, Result};
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use shared::process::{ProcArgs, ProcessKind};

const TAIL_LINES: usize = 20;

/// A process of the set: its kind and, for a controller of a hand of several fingers, its
/// finger (shown as `controller[index]`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Member {
    pub kind: ProcessKind,
    pub finger: Option<String>,
}

impl Member {
    pub fn of(kind: ProcessKind) -> Self {
        Member { kind, finger: None }
    }
}

impl std::fmt::Display for Member {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match &self.finger {
            Some(finger) => write!(f, "{}[{finger}]", self.kind),
            None => write!(f, "{}", self.kind),
        }
    }
}

/// One supervised child.
pub struct Supervised {
    pub name: Member,
    args: ProcArgs,
    child: Child,
    tail: Arc<Mutex<VecDeque<String>>>,
    reader: Option<JoinHandle<()>>,
    status: Option<ExitStatus>,
}

/// The process set.
pub struct ProcessSet {
    children: Vec<Supervised>,
}

/// Where the sibling binaries live (next to `hand`).
pub fn binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the hand executable")?;
    let dir = exe
        .parent()
        .ok_or_else(|| anyhow!("the hand executable has no directory"))?;
    let path = dir.join(name);
    if path.exists() {
        Ok(path)
    } else {
        Err(anyhow!(
            "cannot find `{name}` next to {} (build the whole workspace: cargo build --release --workspace)",
            exe.display()
        ))
    }
}

/// "exited with status 1", "killed by signal 9 (SIGKILL)".
pub fn describe(status: &ExitStatus) -> String {
    if let Some(code) = status.code() {
        format!("exited with status {code}")
    } else if let Some(sig) = status.signal() {
        let name = Signal::try_from(sig).map_or(String::new(), |s| format!(" ({})", s.as_str()));
        format!("killed by signal {sig}{name}")
    } else {
        "ended".to_string()
    }
}

/// Start one child: its standard error echoed with a `[name]` prefix and its last lines kept;
/// SIGTERM when `hand` dies (PR_SET_PDEATHSIG), and an immediate exit when its parent is
/// already gone by the time it starts.
fn start(name: Member, args: &ProcArgs, path: &std::path::Path) -> Result<Supervised> {
    let parent = nix::unistd::getpid();
    let mut cmd = Command::new(path);
    // SAFETY: the closure runs in the child between fork and exec and only makes
    // async-signal-safe calls (sched_setscheduler, sched_setaffinity, prctl, getppid, _exit),
    // allocating nothing.
    unsafe {
        cmd.pre_exec(move || {
            // What hand was started with, not its own [realtime.hand]: the child asks its own.
            crate::base::own_realtime::restore_started();
            let _ = nix::sys::prctl::set_pdeathsig(Signal::SIGTERM);
            if nix::unistd::getppid() != parent {
                // SAFETY: _exit is async-signal-safe and never returns.
                libc::_exit(1);
            }
            Ok(())
        });
    }
    let mut child = cmd
        .args(args.to_args())
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {}", path.display()))?;
    let tail = Arc::new(Mutex::new(VecDeque::with_capacity(TAIL_LINES)));
    let label = name.to_string();
    let reader = child.stderr.take().map(|err| {
        let tail = tail.clone();
        std::thread::spawn(move || {
            crate::base::own_realtime::restore_started();
            for line in BufReader::new(err).lines().map_while(|l| l.ok()) {
                eprintln!("  [{label}] {line}");
                if let Ok(mut t) = tail.lock() {
                    if t.len() == TAIL_LINES {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
            }
        })
    });
    Ok(Supervised {
        name,
        args: args.clone(),
        child,
        tail,
        reader,
        status: None,
    })
}

impl ProcessSet {
    /// Start each `(process, args)`; their standard error is echoed with a `[name]` prefix and
    /// its last lines kept. Every child gets SIGTERM when `hand` dies (PR_SET_PDEATHSIG), and one
    /// whose parent is already gone by the time it starts exits at once.
    pub fn spawn(specs: &[(Member, ProcArgs)]) -> Result<Self> {
        let mut set = ProcessSet {
            children: Vec::new(),
        };
        let paths: Vec<PathBuf> = specs
            .iter()
            .map(|(k, _)| binary(k.kind.name()))
            .collect::<Result<_>>()?;
        for ((name, args), path) in specs.iter().zip(paths) {
            set.children.push(start(name.clone(), args, &path)?);
        }
        Ok(set)
    }

    /// Start an ended child again with its arguments changed by `adjust` (kept for the next
    /// restart); its PID.
    pub fn restart(&mut self, name: &Member, adjust: impl FnOnce(&mut ProcArgs)) -> Result<u32> {
        let path = binary(name.kind.name())?;
        let c = self
            .children
            .iter_mut()
            .find(|c| c.name == *name && c.status.is_some())
            .ok_or_else(|| anyhow!("{name} has not ended; nothing to restart"))?;
        if let Some(r) = c.reader.take() {
            let _ = r.join();
        }
        adjust(&mut c.args);
        let fresh = start(name.clone(), &c.args, &path)?;
        *c = fresh;
        Ok(c.child.id())
    }

    /// The children with their PIDs.
    pub fn pids(&self) -> Vec<(Member, u32)> {
        self.children
            .iter()
            .map(|c| (c.name.clone(), c.child.id()))
            .collect()
    }

    /// The first child found to have ended since the last call, with its status.
    pub fn ended(&mut self) -> Option<(Member, ExitStatus)> {
        for c in &mut self.children {
            if c.status.is_none() {
                if let Ok(Some(st)) = c.child.try_wait() {
                    c.status = Some(st);
                    return Some((c.name.clone(), st));
                }
            }
        }
        None
    }

    /// SIGKILL a running child (one that hangs, or is stopped) and reap it; its status.
    pub fn kill(&mut self, name: &Member) -> Option<ExitStatus> {
        let c = self
            .children
            .iter_mut()
            .find(|c| c.name == *name && c.status.is_none())?;
        let _ = c.child.kill();
        c.status = c.child.wait().ok();
        c.status
    }

    /// The last lines a child wrote to its standard error (waits briefly for its reader).
    pub fn last_words(&mut self, name: &Member) -> Vec<String> {
        for c in &mut self.children {
            if c.name == *name {
                if c.status.is_some() {
                    if let Some(r) = c.reader.take() {
                        let _ = r.join();
                    }
                }
                return c
                    .tail
                    .lock()
                    .map(|t| t.iter().cloned().collect())
                    .unwrap_or_default();
            }
        }
        Vec::new()
    }

    /// Ask every running child to stop (SIGTERM), wait up to `grace`, then SIGKILL what is left;
    /// reap everyone. Returns each child's status.
    pub fn stop(&mut self, grace: Duration) -> Vec<(Member, ExitStatus)> {
        for c in &mut self.children {
            if c.status.is_none() {
                if let Ok(Some(st)) = c.child.try_wait() {
                    c.status = Some(st);
                } else {
                    // The pid of a child we have not reaped yet: it cannot have been reused.
                    let _ = kill(Pid::from_raw(c.child.id() as i32), Signal::SIGTERM);
                }
            }
        }
        let start = Instant::now();
        while self.children.iter().any(|c| c.status.is_none()) && start.elapsed() < grace {
            for c in &mut self.children {
                if c.status.is_none() {
                    if let Ok(Some(st)) = c.child.try_wait() {
                        c.status = Some(st);
                    }
                }
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        for c in &mut self.children {
            if c.status.is_none() {
                let _ = c.child.kill();
                c.status = c.child.wait().ok();
            }
            if let Some(r) = c.reader.take() {
                let _ = r.join();
            }
        }
        self.children
            .iter()
            .filter_map(|c| c.status.map(|s| (c.name.clone(), s)))
            .collect()
    }
}

impl Drop for ProcessSet {
    fn drop(&mut self) {
        if self.children.iter().any(|c| c.status.is_none()) {
            self.stop(Duration::from_millis(500));
        }
    }
}
