//! servo-bridge: not built yet (see the open issue on servo boards).

fn main() {
    eprintln!("servo-bridge: not built yet; the servo bridge comes with its own issue");
    std::process::exit(2);
}
