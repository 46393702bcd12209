//! `hand identify`: a finger's dynamics from a recorded run. The regressor of the base
//! parameters ([`regressor`]), their least-squares fit ([`fit`]) and the command ([`cmd`]).

pub mod cmd;
pub mod fit;
pub mod regressor;
