//! Eigenvalues with a bound on the work: nalgebra's `complex_eigenvalues` iterates its QR
//! sweeps until they converge, which for a matrix of absurd scale (a coil constant of 1e30
//! H·m, a non-finite entry) is never — 100 % CPU for good. Every eigenvalue this crate and the
//! plant's analyses compute goes through [`eigenvalues`], which refuses a non-finite matrix and
//! gives up after [`MAX_SWEEPS_PER_ROW`] sweeps a row with an error that says so.

use nalgebra::{Complex, DMatrix, Schur};

/// QR sweeps allowed per row of the matrix (LAPACK allows 30; a loop's matrix converges in a
/// handful).
pub const MAX_SWEEPS_PER_ROW: usize = 100;

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EigenError {
    #[error("the {dim}×{dim} matrix has a non-finite entry: its eigenvalues are undefined")]
    NonFinite { dim: usize },
    #[error("the eigenvalue iteration on the {dim}×{dim} matrix did not converge within {sweeps} QR sweeps (its entries span {span:.0e}: far outside any physical loop)")]
    Unconverged {
        dim: usize,
        sweeps: usize,
        span: f64,
    },
}

/// The eigenvalues of a square matrix, within [`MAX_SWEEPS_PER_ROW`] sweeps a row.
pub fn eigenvalues(m: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, EigenError> {
    let dim = m.nrows();
    if m.iter().any(|x| !x.is_finite()) {
        return Err(EigenError::NonFinite { dim });
    }
    let sweeps = MAX_SWEEPS_PER_ROW * dim.max(1);
    match Schur::try_new(m.clone(), f64::EPSILON, sweeps) {
        Some(s) => Ok(s.complex_eigenvalues().iter().copied().collect()),
        None => {
            let (lo, hi) = m
                .iter()
                .map(|x| x.abs())
                .filter(|&x| x > 0.0)
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), x| {
                    (lo.min(x), hi.max(x))
                });
            Err(EigenError::Unconverged {
                dim,
                sweeps,
                span: if lo.is_finite() { hi / lo } else { 1.0 },
            })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plain_matrix_has_its_eigenvalues_and_a_hostile_one_an_error_not_a_hang() {
        let m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, 0.0]);
        let z = eigenvalues(&m).unwrap();
        assert!(z
            .iter()
            .all(|z| z.re.abs() < 1e-12 && (z.im.abs() - 2.0).abs() < 1e-12));
        let mut bad = DMatrix::<f64>::identity(3, 3);
        bad[(1, 2)] = f64::NAN;
        assert_eq!(eigenvalues(&bad), Err(EigenError::NonFinite { dim: 3 }));
        // The paper's loop with Γ0 = 1e30 H·m: nalgebra's own routine never returns on it.
        let g0 = 1e30;
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                1.0,
                1e-3,
                1e-5,
                0.0,
                0.0,
                1.0,
                0.0196,
                0.0,
                -0.1 / g0,
                0.0,
                1.0 - 0.002 / g0,
                -1.0,
                0.0,
                0.0,
                -1e-3,
                1.0,
            ],
        );
        let started = std::time::Instant::now();
        let _ = eigenvalues(&a);
        assert!(started.elapsed() < std::time::Duration::from_secs(5));
    }
}
