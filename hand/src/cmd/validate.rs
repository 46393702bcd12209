//! `hand validate FILE`: check a configuration (every problem of the file at once) and print
//! what it describes, with its warnings.

use std::path::Path;

use crate::base::failure::{usage, Failure};

pub fn validate(config: &Path) -> Result<(), Failure> {
    let hand = shared::config::load_hand(config).map_err(usage)?;
    println!("{}: valid", config.display());
    for w in &hand.warnings {
        eprintln!("hand: warning: {}: {w}", config.display());
    }
    for cfg in &hand.fingers {
        println!("{}", crate::report::describe_config(cfg));
    }
    Ok(())
}
