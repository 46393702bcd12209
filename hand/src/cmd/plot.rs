//! `hand plot DIR`: the figures of a run directory.

use crate::base::failure::{runtime, usage, Failure};

/// `hand plot DIR`: the figures of a finger's run, or of every finger of a hand's run (with
/// the fingertip paths).
pub fn plot(run_dir: &std::path::Path) -> Result<(), Failure> {
    if run_dir.join("trajectory.csv").exists() {
        for p in crate::plot::plot_run(run_dir).map_err(runtime)? {
            println!("wrote {}", p.display());
        }
        return Ok(());
    }
    let cfg = run_dir.join("config.toml");
    let hand = cfg
        .exists()
        .then(|| shared::config::load_hand(&cfg))
        .and_then(Result::ok)
        .filter(|h| h.fingers.len() > 1)
        .ok_or_else(|| {
            usage(anyhow::anyhow!(
                "{} is not a run directory (no trajectory.csv, nor a hand's config.toml)",
                run_dir.display()
            ))
        })?;
    let mut dirs = Vec::new();
    for f in &hand.fingers {
        let dir = crate::set_run::finger_dir(&hand, f, run_dir);
        for p in crate::plot::plot_run(&dir).map_err(runtime)? {
            println!("wrote {}", p.display());
        }
        dirs.push(dir);
    }
    let p = crate::plot::fingertips(run_dir, &hand.name, &hand.fingers, &dirs).map_err(runtime)?;
    println!("wrote {}", p.display());
    Ok(())
}
