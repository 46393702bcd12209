//! servo-bridge: the hardware half. Integrates the finger model under each command (the digital
//! twin), publishes the twin's state (marked estimated) on the same state service plant-sim uses,
//! and writes the twin's angles to the servos at the servo frame rate, with the fail-safe
//! behaviour of DESIGN.md §7: a stale command holds the last safe pulses, a long silence parks or
//! releases, NaN never reaches the wire, a failing port is retried with backoff while the outputs
//! stay safe, and every way out (end, Ctrl-C, SIGTERM, errors) writes the safe state.

use std::sync::atomic::AtomicBool;

use crate::clock::monotonic_ns;
use crate::config::{Config, Silence};
use crate::ipc;
use crate::msg::{output, source, ServoSample, MAX_CHANNELS};
use crate::plant::Plant;
use crate::servo::board::Board;
use crate::servo::mapping::RateLimiter;

use super::plant_side::PlantSide;
use super::serial_line::{Frame, Line, SerialLine, Written};
use super::wake::Waker;
use super::{linger, setup, stopped, LoopGuard, ProcArgs, ProcError};

/// What the outputs are doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Output {
    Track,
    Hold,
    Silent,
}

/// The safe pulses of `out` (hold: the last safe ones; silent: parked or released), appended
/// to `pulses` (no allocation within its capacity).
fn safe_pulses(cfg: &Config, last: &[Option<f64>], out: Output, pulses: &mut Vec<(u8, f64)>) {
    pulses.extend(cfg.servo.channels.iter().zip(last).map(|(c, l)| {
        let p = match (out, cfg.servo.on_silence) {
            (Output::Silent, Silence::Release) => 0.0,
            (Output::Silent, Silence::Park) => c.neutral,
            _ => l.unwrap_or(c.neutral),
        };
        (c.channel, p)
    }));
}

/// Publish what became of a frame on the `servo` stream.
fn publish_frame(outlet: &mut ipc::Outlet<ServoSample>, w: &Written) -> Result<(), ipc::IpcError> {
    let f = &w.frame;
    let (started, done) = w.stamps.unwrap_or((0, 0));
    outlet.publish(|s| {
        s.frame = f.frame;
        s.k = f.k;
        s.channels = f.pulses().len() as u32;
        s.output = f.output;
        for (i, (ch, p)) in f.pulses().iter().enumerate() {
            s.channel[i] = *ch as u32;
            s.pulse_us[i] = *p;
        }
        s.write_started_ns = started;
        s.write_done_ns = done;
        s.serial_failures = w.failures;
    })?;
    Ok(())
}

/// Run the bridge on `port` (the configuration's `servo.port` when `None`).
pub fn run_on(args: &ProcArgs, port: Option<&str>, stop: &AtomicBool) -> Result<(), ProcError> {
    let (cfg, bus) = setup("servo-bridge", args)?;
    let path = port
        .map(str::to_string)
        .or_else(|| cfg.servo.port.clone())
        .ok_or_else(|| {
            ProcError::Config(crate::config::ConfigError::Invalid {
                path: args.config.clone(),
                key: "servo.port".into(),
                message: "no serial port: set servo.port or pass --port".into(),
            })
        })?;
    let mut board = Board::open(cfg.servo.board, &path, cfg.servo.baud).map_err(|e| {
        ProcError::Config(crate::config::ConfigError::Invalid {
            path: args.config.clone(),
            key: "servo.port".into(),
            message: format!(
                "cannot open serial port {path}: {e} (is the board connected? --port overrides)"
            ),
        })
    })?;
    let start_errors = match board.errors() {
        Ok(Some(errs)) => {
            if errs.is_empty() {
                eprintln!("servo-bridge: {path}: board reports no errors");
            } else {
                eprintln!("servo-bridge: {path}: board reports errors: {errs}");
            }
            errs
        }
        Ok(None) => Default::default(),
        Err(e) => {
            eprintln!("servo-bridge: {path}: Get Errors failed: {e}");
            Default::default()
        }
    };
    let (node, cleaned) = ipc::node("servo-bridge")?;
    let mut side = PlantSide::open(&node, &bus, &cfg, source::ESTIMATED, stop)?;
    let mut frames = ipc::Outlet::<ServoSample>::open(&node, &bus, ipc::Stream::Servo)?;
    eprintln!(
        "servo-bridge: {:?} board on {path}, {} channels at {} Hz, {} mode; reclaimed {cleaned} dead node(s)",
        cfg.servo.board,
        cfg.servo.channels.len(),
        cfg.servo.frame_rate,
        cfg.mode.name()
    );
    let inputs = cfg
        .servo
        .feedback
        .as_ref()
        .map_or(Vec::new(), |f| f.inputs.clone());
    let line = Line::new(&cfg.servo, &path, Some(board), start_errors, inputs);
    let mut serial = SerialLine::start(line).map_err(|e| {
        ProcError::Runtime(format!("servo-bridge: cannot start the serial thread: {e}"))
    })?;
    let n = cfg.joints();
    let last_k = cfg.steps() as u64;
    let mut twin = Plant::new(
        &cfg.finger,
        &cfg.initial_angles,
        &cfg.initial_rates,
        cfg.plant_substeps,
    );
    let frame_ns = (1e9 / cfg.servo.frame_rate) as u64;
    let frame_ms = (1e3 / cfg.servo.frame_rate).round() as u32;
    let hold_ns = (cfg.servo.timeout_periods as f64 * cfg.period * 1e9) as u64;
    let silence_ns = (cfg.servo.silence * 1e9) as u64;
    let mut limiters = vec![RateLimiter::default(); cfg.servo.channels.len()];
    let mut last_safe: Vec<Option<f64>> = vec![None; cfg.servo.channels.len()];
    let mut bad_values = 0u64;
    let mut measured = 0u64;
    let mut done = false;
    // Period of the twin's state.
    let mut twin_k = 0u64;
    let mut pulses: Vec<(u8, f64)> = Vec::with_capacity(cfg.servo.channels.len());
    let mut frame_index = 0u64;
    let mut frame = |k: u64, out: Output, pulses: &[(u8, f64)]| {
        let c = pulses.len().min(MAX_CHANNELS);
        let mut f = Frame {
            frame: frame_index,
            k,
            output: output_code(out),
            channels: c,
            pulses: [(0, 0.0); MAX_CHANNELS],
            frame_ms,
        };
        f.pulses[..c].copy_from_slice(&pulses[..c]);
        frame_index += 1;
        f
    };
    let period_ns = (cfg.period * 1e9).round() as u64;
    let mut waker = Waker::new(&cfg);
    let guard = LoopGuard::enter();
    // The loop; whatever way it ends, the safe state is written below.
    let result = (|| -> Result<(), ProcError> {
        side.publish(&twin, 0, None)?;
        let mut last_cmd_ns = monotonic_ns();
        let mut next_frame = monotonic_ns();
        let mut output = Output::Track;
        while !stopped(stop) && !done {
            waker.wait(&side.commands)?;
            if let Some(sample) = side.commands.newest()? {
                let received = monotonic_ns();
                let cmd = *sample.payload();
                let seq = sample.user_header().seq;
                drop(sample);
                last_cmd_ns = received;
                if cfg.mode == crate::config::Mode::Realtime {
                    waker.expect(cmd.origin_ns + period_ns);
                }
                if cmd.k >= last_k {
                    done = true;
                } else if cmd.tau[..n].iter().all(|t| t.is_finite()) {
                    if twin.step(&cmd.tau, cfg.period).is_err() {
                        bad_values += 1;
                    } else {
                        twin_k = cmd.k + 1;
                        side.publish(&twin, twin_k, Some((seq, &cmd, received)))?;
                        side.source = source::ESTIMATED;
                    }
                } else {
                    bad_values += 1;
                    if bad_values == 1 {
                        eprintln!("servo-bridge: a command with non-finite torques was ignored (outputs held)");
                    }
                }
            }
            while let Some(w) = serial.take() {
                publish_frame(&mut frames, &w)?;
                if let (Some(r), Some(fs)) = (&w.readings, &cfg.servo.feedback) {
                    if measure(&cfg.servo.channels, fs, r, &mut twin.q[..n]) {
                        // The next state carries the measured angles.
                        side.source = source::MEASURED;
                        measured += 1;
                    }
                }
            }
            let now = monotonic_ns();
            if now < next_frame {
                continue;
            }
            next_frame = next_frame.max(now.saturating_sub(frame_ns)) + frame_ns;
            let quiet = now.saturating_sub(last_cmd_ns);
            let wanted = if quiet > silence_ns {
                Output::Silent
            } else if quiet > hold_ns {
                Output::Hold
            } else {
                Output::Track
            };
            if wanted != output {
                eprintln!(
                    "servo-bridge: outputs {:?} → {:?} ({:.3} s without a command)",
                    output,
                    wanted,
                    quiet as f64 / 1e9
                );
                output = wanted;
            }
            pulses.clear();
            if output == Output::Track {
                for ((c, lim), safe) in cfg
                    .servo
                    .channels
                    .iter()
                    .zip(&mut limiters)
                    .zip(&mut last_safe)
                {
                    match c.pulse(&twin.q[..n]) {
                        Some(p) => {
                            let p = lim.step(p, frame_ns as f64 / 1e9, c.rate_limit);
                            *safe = Some(p);
                            pulses.push((c.channel, p));
                        }
                        None => pulses.push((c.channel, safe.unwrap_or(c.neutral))),
                    }
                }
            } else {
                safe_pulses(&cfg, &last_safe, output, &mut pulses);
            }
            serial.post(frame(twin_k, output, &pulses));
        }
        Ok(())
    })();
    drop(guard);
    // Every way out ends in the safe state on the wire: post it, let the serial thread write
    // everything posted, and record what it wrote.
    pulses.clear();
    safe_pulses(&cfg, &last_safe, Output::Silent, &mut pulses);
    serial.post(frame(twin_k, Output::Silent, &pulses));
    let line = serial.finish();
    while let Some(w) = serial.take() {
        let _ = publish_frame(&mut frames, &w);
    }
    eprintln!(
        "servo-bridge: stopped with outputs {}: {} states sent ({measured} measured), {} commands received, {} lost, {} bad commands, {} serial failures, {} frames dropped",
        match cfg.servo.on_silence {
            Silence::Release => "released",
            Silence::Park => "parked",
        },
        side.states.sent(),
        side.commands.received,
        side.commands.lost,
        bad_values,
        line.as_ref().map_or(0, |l| l.failures),
        serial.dropped
    );
    if line.is_none() {
        return Err(ProcError::Runtime(
            "servo-bridge: the serial thread panicked; the safe state may not have reached the board".into(),
        ));
    }
    result?;
    if done {
        linger(stop, args.linger);
    }
    Ok(())
}

/// Replace the twin's joint angles `q` by those the feedback readings say (least squares over
/// the feedback channels, DESIGN.md §1); false, and `q` untouched, if any value is not finite.
fn measure(
    channels: &[crate::servo::mapping::ChannelMap],
    fs: &crate::config::FeedbackSolve,
    readings: &[u16; MAX_CHANNELS],
    q: &mut [f64],
) -> bool {
    let mut theta = [0.0; MAX_CHANNELS];
    for (slot, (&i, r)) in theta.iter_mut().zip(fs.channels.iter().zip(readings)) {
        let c = &channels[i];
        match c.angle_of_reading(*r as f64) {
            Some(a) => *slot = a - c.offset,
            None => return false,
        }
    }
    let mut out = [0.0; crate::model::MAX_JOINTS];
    for (j, row) in fs.pinv.iter().enumerate().take(q.len()) {
        out[j] = row.iter().zip(&theta).map(|(p, t)| p * t).sum();
    }
    if !out[..q.len()].iter().all(|v| v.is_finite()) {
        return false;
    }
    q.copy_from_slice(&out[..q.len()]);
    true
}

fn output_code(out: Output) -> u32 {
    match out {
        Output::Track => output::TRACK,
        Output::Hold => output::HOLD,
        Output::Silent => output::SAFE,
    }
}

/// Entry point with the port from the configuration (`--port` is handled by the binary).
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    run_on(args, args.port.as_deref(), stop)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg(on_silence: &str) -> Config {
        let text = format!(
            "[finger]\npreset = \"thumb\"\n[reference]\nkind = \"sine\"\n[servo]\non_silence = \"{on_silence}\"\n"
        );
        crate::config::parse(&text, std::path::Path::new("t.toml"), "t").unwrap()
    }

    fn safe(cfg: &Config, last: &[Option<f64>], out: Output) -> Vec<(u8, f64)> {
        let mut v = Vec::new();
        safe_pulses(cfg, last, out, &mut v);
        v
    }

    #[test]
    fn safe_outputs_hold_park_and_release() {
        let last = [Some(1700.0), None];
        let release = cfg("release");
        assert_eq!(
            safe(&release, &last, Output::Hold),
            vec![(0, 1700.0), (1, 1520.0)],
            "hold the last safe pulse, neutral if none"
        );
        assert_eq!(
            safe(&release, &last, Output::Silent),
            vec![(0, 0.0), (1, 0.0)],
            "release: pulse 0"
        );
        let park = cfg("park");
        assert_eq!(
            safe(&park, &last, Output::Silent),
            vec![(0, 1520.0), (1, 1520.0)],
            "park: neutral"
        );
    }
}
