//! `hand config schema` and `hand config show FILE`: the configuration's JSON Schema, and a
//! file as resolved, every default filled in.

use std::path::Path;

use crate::base::failure::{runtime, usage, Failure};

pub fn schema() -> Result<(), Failure> {
    let schema = shared::config::schema();
    println!(
        "{}",
        serde_json::to_string_pretty(&schema).map_err(runtime)?
    );
    Ok(())
}

pub fn show(config: &Path) -> Result<(), Failure> {
    let hand = shared::config::load_hand(config).map_err(usage)?;
    print!("{}", toml::to_string_pretty(&hand.source).map_err(runtime)?);
    Ok(())
}
