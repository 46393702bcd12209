//! plant-sim: not built yet (the process set comes with its own issue).

fn main() {
    eprintln!("plant-sim: not built yet; use `hand sim --in-process` for now");
    std::process::exit(2);
}
