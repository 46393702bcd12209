//! plant-sim: one process of the simulated set. The logic is `shared::procs::plant`.

fn main() {
    std::process::exit(shared::procs::cli::main(
        "plant-sim",
        shared::procs::plant::run,
    ));
}
