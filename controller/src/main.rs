//! controller: one process of the simulated set. The logic is `shared::procs::controller`.

fn main() {
    std::process::exit(shared::procs::cli::main(
        "controller",
        shared::procs::controller::run,
    ));
}
