//! reference-gen: one process of the simulated set. The logic is `shared::procs::refgen`.

fn main() {
    std::process::exit(shared::procs::cli::main(
        "reference-gen",
        shared::procs::refgen::run,
    ));
}
