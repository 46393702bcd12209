//! Eigenvalue facts the controller needs: the spectral abscissa (largest real part), from
//! nalgebra's real Schur form on the concrete matrix sizes a finger can have.

use nalgebra::SMatrix;

/// Spectral abscissa of a square stack matrix.
pub trait Spectrum {
    /// Largest real part of the eigenvalues; `None` when the matrix is not finite.
    fn spectral_abscissa(&self) -> Option<f64>;
}

macro_rules! impl_spectrum {
    ($($n:literal),*) => {$(
        impl Spectrum for SMatrix<f64, $n, $n> {
            fn spectral_abscissa(&self) -> Option<f64> {
                // nalgebra's Schur iterates without bound on non-finite input.
                if !self.iter().all(|v| v.is_finite()) {
                    return None;
                }
                let ev = self.complex_eigenvalues();
                Some(ev.iter().map(|c| c.re).fold(f64::NEG_INFINITY, f64::max))
            }
        }
    )*};
}

impl_spectrum!(1, 2, 3, 4, 5, 6, 7, 8);

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    #[test]
    fn abscissa_of_known_spectra() {
        // Eigenvalues -1 ± 2i.
        let a = Matrix2::new(-1.0, 2.0, -2.0, -1.0);
        assert!((a.spectral_abscissa().unwrap() + 1.0).abs() < 1e-12);
        let b = Matrix2::new(3.0, 0.0, 1.0, -7.0);
        assert!((b.spectral_abscissa().unwrap() - 3.0).abs() < 1e-12);
        assert_eq!(
            Matrix2::new(f64::NAN, 0.0, 0.0, 1.0).spectral_abscissa(),
            None
        );
    }
}
