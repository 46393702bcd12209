//! One file per subcommand, the top of `hand`'s layers: its arguments and how they compose the
//! layers below (no command imports another: `hand/tests/layers.rs`).

pub mod bench;
pub mod calibrate;
pub mod config;
pub mod emulate_board;
pub mod gateway;
pub mod identify;
pub mod install;
pub mod monitor;
pub mod plot;
pub mod record;
pub mod run;
pub mod servo;
pub mod sim;
pub mod soak;
pub mod validate;
