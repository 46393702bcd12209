//! `hand identify`: a finger's dynamics from a recorded run. The regressor of the base
//! parameters ([`regressor`]), their least-squares fit ([`fit`]) (the command is `cmd::identify`).

pub mod fit;
pub mod regressor;
