//! servo-bridge's loop: the [`Bridge`] coupled to the transport. Commands in, the twin's state
//! out on the state service plant-sim uses (marked estimated or measured), frames to the serial
//! thread at the servo frame rate and every written frame on the `servo` stream. Every way out
//! (end, Ctrl-C, SIGTERM, errors) writes the safe state.

use shared::notice::{self, Arg, Notice};
use std::sync::atomic::AtomicBool;

use shared::clock::monotonic_ns;
use shared::config::{Config, ConfigError, Mode, Silence};
use shared::ipc::{self, Outlet, Stream};
use shared::msg::{ServoSample, Source};
use shared::process::plant_side::PlantSide;
use shared::process::wake::Waker;
use shared::process::{linger, setup_hand, stopped, LoopGuard, ProcArgs, ProcError, ProcessKind};

use crate::board::Board;
use crate::bridge::{Bridge, Commanded};
use crate::hand_bridge::HandBridge;
use crate::protocol::MaestroErrors;
use crate::serial_line::{Line, SerialLine, Written};

/// Publish what became of a frame on the `servo` stream.
fn publish_frame(outlet: &mut Outlet<ServoSample>, w: &Written) -> Result<(), ipc::IpcError> {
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
            s.excess_us[i] = f.excess_us[i];
        }
        s.write_started_ns = started;
        s.write_done_ns = done;
        s.serial_failures = w.failures;
    })?;
    Ok(())
}

fn port_error(args: &ProcArgs, message: String) -> ProcError {
    ProcError::Config(ConfigError::Invalid {
        path: args.config.clone(),
        key: "servo.port".into(),
        message,
    })
}

/// Open the board on the port (`--port` or `servo.port`) and ask its error bits once.
fn open_board(args: &ProcArgs, cfg: &Config) -> Result<(String, Board, MaestroErrors), ProcError> {
    let path = args
        .port
        .clone()
        .or_else(|| cfg.servo.port.clone())
        .ok_or_else(|| port_error(args, "no serial port: set servo.port or pass --port".into()))?;
    let board = Board::open(cfg.servo.board, &path, cfg.servo.baud)
        .map(|b| b.with_multiple_targets(cfg.servo.multiple_targets));
    let mut board = board.map_err(|e| {
        port_error(
            args,
            format!(
                "cannot open serial port {path}: {e} (is the board connected? --port overrides)"
            ),
        )
    })?;
    let errors = match board.errors() {
        Ok(Some(errs)) => {
            if errs.is_empty() {
                tracing::info!("{path}: board reports no errors");
            } else {
                tracing::warn!("{path}: board reports errors: {errs}");
            }
            errs
        }
        Ok(None) => Default::default(),
        Err(e) => {
            tracing::warn!("{path}: Get Errors failed: {e}");
            Default::default()
        }
    };
    Ok((path, board, errors))
}

/// One finger's services.
struct FingerSide {
    side: PlantSide,
    frames: Outlet<ServoSample>,
    done: bool,
    /// The newest period whose command the finger's twin stepped.
    last_k: Option<u64>,
}

/// The period the hand's fingers are answering: the newest one any finger's command was for,
/// and when that first command came (CLOCK_MONOTONIC ns).
#[derive(Debug, Clone, Copy, Default)]
struct Round {
    k: Option<u64>,
    since_ns: u64,
}

impl Round {
    fn stepped(&mut self, k: u64, now_ns: u64) {
        if self.k.is_none_or(|r| k > r) {
            *self = Round {
                k: Some(k),
                since_ns: now_ns,
            };
        }
    }
}

/// Every finger's services, in finger order.
fn open_sides(
    node: &ipc::SvcNode,
    fingers: &[(Config, ipc::Bus)],
    stop: &AtomicBool,
) -> Result<Vec<FingerSide>, ProcError> {
    let mut sides = Vec::with_capacity(fingers.len());
    for (cfg, bus) in fingers {
        sides.push(FingerSide {
            side: PlantSide::open(node, bus, cfg, Source::ESTIMATED, stop)?,
            frames: Outlet::<ServoSample>::open(node, bus, Stream::Servo)?,
            done: false,
            last_k: None,
        });
    }
    Ok(sides)
}

/// Run the bridge for every finger of the hand until each has had its last period's command
/// (then linger) or `stop` is set: one board, one frame for every finger's channels.
pub fn run(args: &ProcArgs, stop: &AtomicBool) -> Result<(), ProcError> {
    let fingers = setup_hand(ProcessKind::ServoBridge, args)?;
    let (cfg, bus) = &fingers[0];
    let configs = crate::hand_bridge::check_resume(&fingers, &args.resume)?;
    let (path, board, errors) = open_board(args, cfg)?;
    let (node, cleaned) = ipc::node(bus, ProcessKind::ServoBridge)?;
    let mut sides = open_sides(&node, &fingers, stop)?;
    let mut all = cfg.servo.clone();
    all.channels = configs
        .iter()
        .flat_map(|c| c.servo.channels.clone())
        .collect();
    tracing::info!(
        "{:?} board on {path}, {} channels of {} finger(s) at {} Hz, {} mode; reclaimed {cleaned} dead node(s)",
        cfg.servo.board,
        all.channels.len(),
        configs.len(),
        cfg.servo.frame_rate,
        cfg.mode.name()
    );
    let line = Line::new(
        &all,
        &path,
        Some(board),
        errors,
        HandBridge::inputs(&configs),
    );
    let mut serial = SerialLine::start(line)
        .map_err(|e| ProcError::Runtime(format!("cannot start the serial thread: {e}")))?;
    let mut hand = HandBridge::new(&configs, monotonic_ns());
    hand.resume(&args.resume);
    // Declared after the services: normal priority again before they are torn down.
    let _rt = shared::rt::LeaveOnDrop;
    shared::process::sd::ready("servo-bridge");
    let guard = LoopGuard::enter();
    // The loop; whatever way it ends, the safe state is written below.
    let result = run_loop(cfg, &mut hand, &mut sides, &mut serial, stop);
    drop(guard);
    // Every way out ends in the safe state on the wire: post it, let the serial thread write
    // everything posted, and record what it wrote.
    serial.post(hand.safe_frame());
    let line = serial.finish();
    while let Some(w) = serial.take() {
        for (i, f) in sides.iter_mut().enumerate() {
            let _ = publish_frame(&mut f.frames, &hand.part(&w, i));
        }
    }
    for (b, f) in hand.fingers.iter().zip(&sides) {
        report(
            cfg,
            b,
            &f.side,
            &serial,
            line.as_ref().map_or(0, |l| l.failures),
        );
    }
    if line.is_none() {
        return Err(ProcError::Runtime(
            "the serial thread panicked; the safe state may not have reached the board".into(),
        ));
    }
    if result? {
        linger(stop, args.linger);
    }
    Ok(())
}

/// What a finger's bridge did, in the log.
fn report(cfg: &Config, bridge: &Bridge, side: &PlantSide, serial: &SerialLine, failures: u64) {
    tracing::info!(
        "stopped with outputs {}: {} states sent ({} measured), {} commands received, {} lost, {}, {} refused by the twin, {} serial failures, {} frames dropped, {} not written (port down or superseded)",
        match cfg.servo.on_silence {
            Silence::Release => "released",
            Silence::Park => "parked",
        },
        side.states.sent(),
        bridge.measured,
        side.commands.received,
        side.commands.lost,
        side.rejected.describe(side.commands.out_of_order),
        bridge.bad_commands,
        failures,
        serial.dropped,
        serial.not_written
    );
    for why in crate::feedback::Rejected::ALL {
        let count = bridge.rejected[why.index()];
        if count > 0 {
            tracing::warn!("{count} feedback measurements rejected: {}", why.describe());
        }
    }
}

/// Wait for the next command. While the round's period is not answered by every finger whose
/// controller is there, the wait is on the first finger still behind, for at most half a
/// period after the round's first command (event: on its stream; spin and hybrid: one poll,
/// never a sleep), so every finger's command is taken as soon as it comes and none is
/// overwritten by its next one, while a silent finger holds the others up for no more than
/// that. Once every finger answered, the wait is the loop's own, on the first finger still
/// running (a hand of one waits as plant-sim does).
fn wait(
    waker: &mut Waker,
    sides: &[FingerSide],
    round: Round,
    period_ns: u64,
) -> Result<(), ProcError> {
    let live = |f: &&FingerSide| !f.done && f.side.commands.publishers() > 0;
    let grace_end = round.since_ns + period_ns / 2;
    let now = monotonic_ns();
    let behind = round
        .k
        .filter(|_| sides.len() > 1 && now < grace_end)
        .and_then(|k| {
            sides
                .iter()
                .filter(live)
                .find(|f| f.last_k.is_none_or(|l| l < k))
        });
    if let Some(f) = behind {
        shared::process::sd::beat();
        return match waker.mode() {
            shared::config::Wake::Event => Ok(f
                .side
                .commands
                .wait(std::time::Duration::from_nanos(grace_end - now))?),
            _ => {
                std::hint::spin_loop();
                Ok(())
            }
        };
    }
    let Some(f) = sides.iter().find(live).or(sides.first()) else {
        return Ok(());
    };
    if sides.len() > 1 && waker.mode() == shared::config::Wake::Event {
        return Ok(f
            .side
            .commands
            .wait(std::time::Duration::from_nanos(period_ns))?);
    }
    Ok(waker.wait(&f.side.commands)?)
}

/// The periodic loop; true when every finger ran to its last period.
fn run_loop(
    cfg: &Config,
    hand: &mut HandBridge,
    sides: &mut [FingerSide],
    serial: &mut SerialLine,
    stop: &AtomicBool,
) -> Result<bool, ProcError> {
    let period_ns = (cfg.period * 1e9).round() as u64;
    let mut waker = Waker::new(cfg);
    for (b, f) in hand.fingers.iter().zip(sides.iter_mut()) {
        f.side.publish(b.twin(), 0, None)?;
    }
    let mut changes = [None; shared::config::MAX_FINGERS];
    let mut round = Round::default();
    while !stopped(stop) {
        wait(&mut waker, sides, round, period_ns)?;
        for (b, f) in hand.fingers.iter_mut().zip(sides.iter_mut()) {
            if !f.done {
                f.done = take_command(cfg, b, f, &mut waker, period_ns)?;
                if let Some(k) = f.last_k {
                    round.stepped(k, monotonic_ns());
                }
            }
        }
        if sides.iter().all(|f| f.done) {
            return Ok(true);
        }
        while let Some(w) = serial.take() {
            for (i, f) in sides.iter_mut().enumerate() {
                let part = hand.part(&w, i);
                publish_frame(&mut f.frames, &part)?;
                let b = &mut hand.fingers[i];
                if let Err(why) = b.written(&part) {
                    if b.rejected[why.index()] == 1 {
                        notice::post(Notice::warn(
                            "feedback rejected: {} (first of its kind; the state stays estimated)",
                            &[Arg::Str(why.describe())],
                        ));
                    }
                }
            }
        }
        if let Some(frame) = hand.frame(monotonic_ns(), &mut changes) {
            for (i, c) in changes.iter_mut().enumerate() {
                if let Some((from, to, quiet)) = c.take() {
                    notice::post(Notice::warn(
                        "finger {}: outputs {} → {} ({} s without a command)",
                        &[
                            Arg::name(sides[i].side.states.name()),
                            Arg::Str(from.name()),
                            Arg::Str(to.name()),
                            Arg::Num((quiet / 1_000_000) as f64 / 1e3),
                        ],
                    ));
                }
            }
            serial.post(frame);
        }
    }
    Ok(false)
}

/// Take a finger's pending commands, oldest first, into its bridge (each steps its twin and
/// publishes the state that answers it); true once the last period's came.
fn take_command(
    cfg: &Config,
    bridge: &mut Bridge,
    finger: &mut FingerSide,
    waker: &mut Waker,
    period_ns: u64,
) -> Result<bool, ProcError> {
    let side = &mut finger.side;
    let mut took = false;
    loop {
        let Some(c) = side.next_command()? else {
            if side.pending() {
                continue; // one was rejected; more may wait
            }
            break;
        };
        took = true;
        let (cmd, seq, received) = (c.sample, c.seq, c.received_ns);
        if cfg.mode == Mode::Realtime {
            waker.expect(cmd.origin_ns + period_ns);
        }
        match bridge.command(&cmd, received) {
            Commanded::Done => return Ok(true),
            Commanded::Stepped(k) => {
                finger.last_k = Some(k);
                side.source = bridge.take_source();
                side.publish(bridge.twin(), k, Some((seq, &cmd, received)))?;
            }
            Commanded::Ignored => {
                if bridge.bad_commands == 1 {
                    notice::post(Notice::warn(
                        "a command with non-finite torques was ignored (outputs held)",
                        &[],
                    ));
                }
            }
        }
    }
    if !took {
        side.rejoin()?;
    }
    Ok(false)
}
