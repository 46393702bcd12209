//! servo-bridge: drives real servos from the controller's commands through a digital twin. The
//! logic is `shared::procs::bridge`.

fn main() {
    std::process::exit(shared::procs::cli::main(
        "servo-bridge",
        shared::procs::bridge::run,
    ));
}
