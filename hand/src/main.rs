//! `hand`: the operator's command line. All logic lives in the library modules.

fn main() {
    std::process::exit(hand::cli::main());
}
