//! The periodic loops of reference-gen, controller and plant-sim (or the servo bridge on an
//! emulated board): the processes' logic runs here on threads over real iceoryx2 services, under a counting allocator that
//! counts what a thread allocates while inside its periodic loop, apart for what iceoryx2
//! allocates inside its own calls.
//!
//! The project's code in the loops allocates nothing (asserted). iceoryx2 0.10 itself does:
//! `Publisher::loan_uninit` boxes one `Rc` per sample (upstream issue eclipse-iceoryx/iceoryx2#101,
//! "Introduce `Rc` with custom allocator"), and its receive/wait path allocates now and then;
//! those counts are printed and bounded below, so a change in them is seen.

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use servo_bridge::emulator::{BoardKind, EmulatedBoard};
use shared::process::ProcArgs;

struct Counting;
static IN_LOOPS: AtomicUsize = AtomicUsize::new(0);
static IN_ICEORYX2: AtomicUsize = AtomicUsize::new(0);

/// Where the project's first allocation in a loop happened (for the failure message).
static FIRST: std::sync::Mutex<Option<String>> = std::sync::Mutex::new(None);

thread_local! {
    /// Set while this thread records a backtrace (which allocates itself).
    static TRACING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn note() {
    if shared::process::in_periodic_loop() {
        if shared::ipc::in_transport() {
            IN_ICEORYX2.fetch_add(1, Ordering::SeqCst);
        } else if !TRACING.with(|t| t.get()) {
            IN_LOOPS.fetch_add(1, Ordering::SeqCst);
            TRACING.with(|t| t.set(true));
            if let Ok(mut first) = FIRST.try_lock() {
                if first.is_none() {
                    *first = Some(std::backtrace::Backtrace::force_capture().to_string());
                }
            }
            TRACING.with(|t| t.set(false));
        }
    }
}

// SAFETY: every call is forwarded to the system allocator unchanged; counting has no effect on
// the memory handed out.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: the caller upholds GlobalAlloc\'s contract, which System needs as well.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller upholds GlobalAlloc\'s contract, which System needs as well.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: the caller upholds GlobalAlloc\'s contract, which System needs as well.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The counters are global: one set at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// The index on plant-sim or the bridge (with `board`) in `mode`, one second.
fn run_set(mode: &str, board: Option<BoardKind>) {
    let tag = board.map_or("plant".to_string(), |b| format!("{b:?}"));
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../configs/index-sine-preview.toml"
    ))
    .unwrap()
    .replace("duration = 10.0", "duration = 1.0")
    // Gains computed ahead: the loop's most code (prediction, window, solve, law).
    .replace(
        "variant = \"preview\"",
        "variant = \"preview\"\nschedule = \"predicted\"",
    ) + &board.map_or(String::new(), |b| {
        format!(
            "\n[servo]\nboard = \"{}\"\n",
            if b == BoardKind::Maestro {
                "maestro"
            } else {
                "ssc32"
            }
        )
    });
    run_with(mode, &tag, &text, board, 1);
}

/// The five-finger grasp with one controller process for the hand and plant-sim in one loop
/// (each one loop stepping every finger), one second.
fn run_hand(mode: &str) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../configs");
    let text = std::fs::read_to_string(format!("{root}/hand-grasp.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 1.0")
        .replace(
            "variant = \"preview\"",
            "variant = \"preview\"\nschedule = \"predicted\"",
        )
        .replace(
            "file = \"hand-grasp.csv\"",
            &format!("file = \"{root}/hand-grasp.csv\""),
        )
        + "\n[supervise]\ncontrollers = \"one\"\nplant_threads = \"one\"\n";
    run_with(mode, "hand", &text, None, 5);
}

/// The set of the configuration `text` (of `fingers` fingers) in `mode`, its loops counted.
fn run_with(mode: &str, tag: &str, text: &str, board: Option<BoardKind>, fingers: usize) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = std::env::temp_dir().join(format!("hand-loops-{mode}-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cfg = dir.join("c.toml");
    std::fs::write(&cfg, text).unwrap();
    let emulated = board.map(|b| EmulatedBoard::start(b, &dir.join("board.tty")).unwrap());
    let mut args = ProcArgs::new(cfg);
    args.prefix = Some(format!("loops-{mode}-{tag}-{}", std::process::id()));
    args.mode = Some(mode.parse().unwrap());
    args.linger = 1.0;
    args.port = emulated.as_ref().map(|b| b.link.display().to_string());
    static STOP: AtomicBool = AtomicBool::new(false);
    let before = IN_LOOPS.load(Ordering::SeqCst);
    let iox_before = IN_ICEORYX2.load(Ordering::SeqCst);
    std::thread::scope(|s| {
        let a = s.spawn(|| {
            if board.is_some() {
                servo_bridge::run(&args, &STOP)
            } else {
                plant_sim::run(&args, &STOP)
            }
        });
        let b = s.spawn(|| controller::run(&args, &STOP));
        let c = s.spawn(|| reference_gen::run(&args, &STOP));
        for (name, h) in [("plant side", a), ("controller", b), ("reference-gen", c)] {
            h.join().unwrap().unwrap_or_else(|e| panic!("{name}: {e}"));
        }
    });
    let after = IN_LOOPS.load(Ordering::SeqCst);
    let iox = IN_ICEORYX2.load(Ordering::SeqCst) - iox_before;
    // 1001 periods: 1000 states, 1001 commands and 1001 references per finger published in
    // the loops, and with the bridge about 50 frames a second of wall time.
    let frames = emulated.map_or(0, |b| b.snapshot().commands.len());
    let published = 3002 * fingers + frames;
    println!(
        "{mode}: iceoryx2 allocated {iox} times inside the loops for {published} published samples"
    );
    assert_eq!(
        after - before,
        0,
        "{mode}: the project's code allocated {} times inside the periodic loops; the first at:\n{}",
        after - before,
        FIRST.lock().map(|f| f.clone().unwrap_or_default()).unwrap_or_default()
    );
    // Reference-gen publishes every period in both modes.
    assert!(
        iox >= 1001,
        "iceoryx2's per-loan allocation is gone: tighten this test"
    );
    assert!(
        iox <= 2 * published,
        "iceoryx2 allocates more than before: {iox}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_project_code_in_the_process_loops_does_not_allocate() {
    run_set("lockstep", None);
    run_set("realtime", None);
}

#[test]
fn the_hand_in_one_controller_loop_and_one_plant_loop_does_not_allocate() {
    run_hand("lockstep");
    run_hand("realtime");
}

#[test]
fn the_bridge_loop_does_not_allocate_with_either_board() {
    run_set("realtime", Some(BoardKind::Maestro));
    run_set("lockstep", Some(BoardKind::Ssc32));
}

/// What a loop logs (a rejected sample, a failed step, a fail-safe change) is posted without
/// allocating: the notice thread formats it outside the loop.
#[test]
fn a_notice_posted_from_a_loop_does_not_allocate() {
    use shared::notice::{post, Arg, Notice};
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    shared::notice::start();
    let before = IN_LOOPS.load(Ordering::SeqCst);
    {
        let _g = shared::process::LoopGuard::enter();
        for k in 0..100 {
            post(Notice::warn(
                "finger {}: outputs {} → {} ({} s without a command)",
                &[
                    Arg::name("test/thumb/state"),
                    Arg::Str("Track"),
                    Arg::Str("Hold"),
                    Arg::Num(k as f64),
                ],
            ));
            post(Notice::warn(
                "step failed at t = {} s: {}",
                &[Arg::Num(0.5), Arg::Sdre(shared::sdre::SdreError::Horizon)],
            ));
        }
    }
    assert_eq!(IN_LOOPS.load(Ordering::SeqCst) - before, 0);
    shared::notice::flush();
}
