//! One file per subcommand, holding only its argument handling (the top of `hand`'s layers).

pub mod gateway;
