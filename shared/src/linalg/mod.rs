//! The numerical core: LU, matrix exponential, Lyapunov and Riccati solvers on stack matrices.

pub mod balance;
pub mod care;
pub mod eig;
pub mod expm;
pub mod lu;
pub mod lyap;

pub use care::{care, care_newton, care_residual, care_sign, CareError, CareSolution};
pub use eig::Spectrum;
pub use expm::expm;
pub use lu::{inverse, solve, Singular};
pub use lyap::lyap;
