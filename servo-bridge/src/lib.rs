//! servo-bridge: the hardware half of the set (docs/architecture.md §1, §6, §7). A hobby servo has no
//! feedback, so the bridge integrates the finger model under each command (the digital twin),
//! publishes the twin's state on the state service plant-sim uses, and writes the twin's angles
//! through the channel mapping to a Pololu Maestro or Lynxmotion SSC-32 at the servo frame rate,
//! with the fail-safe of docs/architecture.md §7.
//!
//! * [`bridge::Bridge`]: the logic without the transport (twin, fail-safe, mapping, feedback);
//! * [`failsafe`]: the Track/Hold/Silent state machine, a pure function of time;
//! * [`protocol`], [`board`]: the boards' bytes and the serial port;
//! * [`serial_line`]: the port on its own thread, so the loop never blocks on it;
//! * [`run`]: the loop; `emulator` (feature `emulator`): a board on a pseudo-terminal.

pub mod board;
pub mod bridge;
#[cfg(any(test, feature = "emulator"))]
pub mod emulator;
pub mod failsafe;
pub mod feedback;
pub mod hand_bridge;
pub mod mapping;
pub mod protocol;
pub mod run;
pub mod serial_line;
pub mod servo_model;

pub use run::run;
