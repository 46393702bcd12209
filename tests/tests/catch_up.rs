//! A consumer in the chain that fell behind catches up without losing a sample, through the
//! real binaries: the plant steps every command it missed and the controller reads every state
//! of the burst that follows.

use std::time::Duration;

use hand_tests::set::{signal, sim, wait_for_rows};
use hand_tests::{scratch, summary, wait_for_process};

/// A realtime run at 50 Hz whose plant is stopped for 70 ms (three or four commands published
/// meanwhile): once it runs again it steps every one in order, the controller reads every
/// state of the burst, and the run has every period with nothing lost.
#[test]
fn a_stalled_plant_steps_every_command_it_missed() {
    let dir = scratch("catch-up");
    let text = std::fs::read_to_string(hand_tests::root().join("configs/thumb-sine-preview.toml"))
        .unwrap()
        .replace("duration = 10.0", "duration = 3.0")
        .replace("period = 0.001", "period = 0.02");
    let cfg = dir.join("slow.toml");
    std::fs::write(&cfg, text).unwrap();
    let prefix = format!("catch-up-{}", std::process::id());
    let out = dir.join("run");
    let run = sim(&cfg.display().to_string(), &prefix, &out);
    let plant = wait_for_process("plant-sim", &prefix);
    wait_for_rows(&out, 20);
    signal(plant, libc::SIGSTOP);
    std::thread::sleep(Duration::from_millis(70));
    signal(plant, libc::SIGCONT);
    let o = run.wait_with_output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let s = summary(&out);
    for st in s["streams"].as_array().unwrap() {
        assert_eq!(st["sent"], 151, "{st}");
        assert_eq!(
            (&st["lost"], &st["lost_by_consumer"]),
            (&0.into(), &0.into()),
            "{st}"
        );
    }
    assert_eq!(s["missing_periods"], 0);
}
