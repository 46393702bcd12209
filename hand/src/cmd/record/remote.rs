//! `hand record --zenoh ENDPOINT`: the recording of `hand record`, made on another machine from
//! what that box's `hand gateway` publishes. The run directory is the same (stream CSVs,
//! `trajectory.csv`, `summary.json`, figures) with the gateway's decimated samples, and
//! `summary.json` says where they came from and at what rate (`remote`). It stops when the
//! finger's processes (their liveliness tokens) or the gateway have been gone for a second, or
//! on Ctrl-C.

use std::time::{Duration, Instant};

use anyhow::anyhow;
use shared::ipc::Bus;

use crate::base::failure::{runtime, usage, Failure};
use crate::base::signal::interrupted;
use crate::cmd::record::RecordArgs;
use crate::recorder::Recorder;
use crate::remote::{RemoteSample, RemoteSet};
use crate::report::RemoteInfo;

/// The first samples of the finger until one tells its joints (waiting up to `wait`).
fn first(
    set: &mut RemoteSet,
    wait: f64,
    what: &str,
) -> Result<(usize, Vec<RemoteSample>), Failure> {
    let start = Instant::now();
    let mut pending = Vec::new();
    loop {
        if let Some(s) = set.next(Duration::from_millis(20)) {
            let stream = s.row.stream();
            let joints = (stream != shared::ipc::Stream::Servo).then_some(s.head.count);
            pending.push(s);
            if let Some(n) = joints {
                return Ok((n, pending));
            }
        }
        if interrupted() || start.elapsed().as_secs_f64() > wait {
            let mut why = set.first_error.clone().map_or(String::new(), |e| {
                format!(
                    " ({} messages did not decode; the first: {e})",
                    set.undecodable
                )
            });
            if let Some(r) = &set.first_rejection {
                why += &format!(
                    " ({} samples refused as untrusted; the first: {r})",
                    set.rejected
                );
            }
            return Err(runtime(anyhow!(
                "no sample of {what} came over Zenoh (waited {wait} s){why}: is `hand gateway --prefix` running on the set's box, with the set started?"
            )));
        }
    }
}

pub fn record(args: RecordArgs) -> Result<(), Failure> {
    let endpoint = args.zenoh.clone().unwrap_or_default();
    let config = crate::remote::client_config(&endpoint).map_err(usage)?;
    crate::base::signal::polled()?;
    let name = format!("record-{}", args.prefix);
    let out = crate::cmd::record::out_dir(&args, &name)?;
    let what = format!("hand/{}/{}", args.prefix, args.finger);
    let mut set =
        RemoteSet::open(config, &endpoint, &args.prefix, Some(&args.finger)).map_err(runtime)?;
    let (joints, pending) = first(&mut set, args.wait, &what)?;
    let rate = pending.first().map_or(0, |s| s.head.rate_hz);
    crate::base::run_dir::create(&out)?;
    let bus = Bus::passive(&args.prefix, &args.finger);
    let meta = crate::meta::Meta::recorded(&args.prefix, &args.finger);
    let started = Instant::now();
    let mut recorder = Recorder::remote(&bus, &out, joints).map_err(runtime)?;
    let mut next = [0u64; 4];
    for s in pending {
        recorder.take_remote(s.row, s.head.sent_before, &mut next);
    }
    println!(
        "recording {what}/… over Zenoh from {endpoint} ({}) into {} (Ctrl-C to stop)",
        match rate {
            0 => "every sample".to_string(),
            r => format!("decimated to {r} Hz"),
        },
        out.display()
    );
    let stopped = watch(&mut set, &mut recorder, &args.finger, &mut next)?;
    let mut report = super::report_of(meta, (&name, &args.finger), started, &mut recorder)?;
    report.remote = Some(RemoteInfo {
        zenoh: endpoint,
        decimation_hz: rate,
        undecodable: set.undecodable,
        rejected: set.rejected,
    });
    if let Some(why) = &set.first_rejection {
        eprintln!(
            "warning: {} samples were refused as untrusted and not recorded; the first: {why}",
            set.rejected
        );
    }
    crate::cmd::record::conclude(&out, &report, stopped)
}

/// Record until Ctrl-C (true), or until the finger's processes or the gateway have been gone
/// for a second (false).
fn watch(
    set: &mut RemoteSet,
    recorder: &mut Recorder,
    finger: &str,
    next: &mut [u64; 4],
) -> Result<bool, Failure> {
    let mut gone_since: Option<Instant> = None;
    loop {
        let mut budget = 1024;
        let mut wait = Duration::from_millis(10);
        while let Some(s) = set.next(wait) {
            recorder.take_remote(s.row, s.head.sent_before, next);
            wait = Duration::ZERO;
            budget -= 1;
            if budget == 0 {
                break;
            }
        }
        recorder.poll(Duration::ZERO).map_err(runtime)?;
        if interrupted() {
            return Ok(true);
        }
        let alive = set.gateway_alive() && !set.processes(finger).is_empty();
        if alive {
            gone_since = None;
        } else if gone_since.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1) {
            while let Some(s) = set.next(Duration::from_millis(50)) {
                recorder.take_remote(s.row, s.head.sent_before, next);
            }
            return Ok(false);
        }
    }
}
