//! A configuration as a command takes it: a file or the built-in default, with the command
//! line's overrides applied.

use std::path::Path;

use shared::config::{self, Hand, Overrides};

use super::failure::{usage, Failure};

/// The hand of the file at `path` (or the built-in thumb) with `overrides` applied, recorded
/// as used; any problem is bad usage (exit 2).
pub fn hand_of(path: Option<&Path>, overrides: &Overrides) -> Result<Hand, Failure> {
    let mut hand = match path {
        Some(p) => config::load_hand(p).map_err(usage)?,
        None => Hand::from(config::builtin_default()),
    };
    hand.apply(overrides, Path::new("the command line"))
        .map_err(usage)?;
    Ok(hand)
}
