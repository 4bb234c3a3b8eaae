//! A general small-matrix solver for the continuous algebraic Riccati equation (CARE)
//!
//! ```text
//! A'P + PA − P B R⁻¹ B' P + Q = 0
//! ```
//!
//! **Method: the matrix sign function of the Hamiltonian** (Roberts 1971; Byers 1987), chosen over
//! Kleinman–Newton because it needs no stabilising initial gain (the lateral plant `M0·ü = g` is
//! a double integrator, not stable on its own) and it is a dozen dense inversions for the 2×2 to
//! 4×4 systems this crate meets.
//!
//! 1. `H = [[A, −B R⁻¹ B'], [−Q, −A']]`. Its eigenvalues come in pairs `±λ`; the CARE's
//!    stabilising solution spans its stable invariant subspace `[I; P]`.
//! 2. Newton iteration `Z ← ½ (Z/c + c Z⁻¹)` from `Z = H`, with determinant scaling
//!    `c = |det Z|^(1/2n)` (Byers) that makes the early steps contract fast; scaling is dropped
//!    once the iterate is close, so the last steps converge quadratically. `Z → W = sign(H)`.
//! 3. `(W + I)[I; P] = 0`, i.e. `[W12; W22 + I] P = −[W11 + I; W21]`, an overdetermined but
//!    consistent `2n × n` system, solved by least squares (thin QR), then symmetrised.
//! 4. The result is checked, not trusted: relative residual, and the closed loop
//!    `A − B R⁻¹ B' P` must be Hurwitz.
//!
//! A singular iterate means `H` has an eigenvalue on the imaginary axis (no stabilising solution:
//! `(A, B)` not stabilisable or `(A, Q)` with an unobservable mode on the axis).

use nalgebra::DMatrix;

/// Newton-sign iterations allowed; scaled iteration needs ~10 for any reasonable conditioning.
const MAX_ITERATIONS: usize = 100;
/// Relative change below which the determinant scaling is switched off.
const UNSCALE_BELOW: f64 = 1e-6;
/// Relative change at which the sign iteration has converged.
const CONVERGED_BELOW: f64 = 1e-13;
/// Largest accepted relative residual of the computed P.
const RESIDUAL_TOLERANCE: f64 = 1e-9;

/// Why [`solve_care`] gave no solution.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RiccatiError {
    #[error("matrix {name} is {rows}×{cols}, expected {expected_rows}×{expected_cols}")]
    Dimensions {
        name: &'static str,
        rows: usize,
        cols: usize,
        expected_rows: usize,
        expected_cols: usize,
    },
    #[error("matrix {name} is empty: the system needs at least one state and one input")]
    Empty { name: &'static str },
    #[error("matrix {name} has a non-finite entry {value} at ({row}, {col})")]
    NonFinite {
        name: &'static str,
        row: usize,
        col: usize,
        value: f64,
    },
    #[error("matrix {name} is not symmetric: entries ({row}, {col}) and ({col}, {row}) differ by {difference}")]
    NotSymmetric {
        name: &'static str,
        row: usize,
        col: usize,
        difference: f64,
    },
    #[error("input weight R is not positive definite (Cholesky factorisation failed)")]
    RNotPositiveDefinite,
    #[error("the Hamiltonian has an eigenvalue on (or numerically at) the imaginary axis (singular iterate at step {iteration}): no stabilising solution")]
    ImaginaryAxisEigenvalue { iteration: usize },
    #[error("sign iteration did not converge in {iterations} steps (last relative change {relative_change:e})")]
    NoConvergence {
        iterations: usize,
        relative_change: f64,
    },
    #[error("the stable subspace does not have the form [I; P] (least-squares system singular)")]
    NoGraphSubspace,
    #[error("computed P has relative residual {residual:e} > {RESIDUAL_TOLERANCE:e}")]
    Inaccurate { residual: f64 },
    #[error("computed P does not stabilise the closed loop: eigenvalue with real part {max_real_part:e}")]
    NotStabilizing { max_real_part: f64 },
    #[error("the discrete Riccati iteration did not converge in {iterations} steps (last relative change {relative_change:e}): (A, B) not stabilisable or (A, Q) with an undetectable mode on the unit circle")]
    NoDiscreteConvergence {
        iterations: usize,
        relative_change: f64,
    },
    #[error(
        "computed P does not stabilise the sampled closed loop: eigenvalue of modulus {max_abs}"
    )]
    NotStabilizingDiscrete { max_abs: f64 },
    #[error("the closed loop's eigenvalues")]
    Eigen(#[from] crate::eigen::EigenError),
}

/// Stabilising solution `P` (symmetric, `n × n`) of `A'P + PA − P B R⁻¹ B' P + Q = 0`,
/// for `A` `n × n`, `B` `n × m`, `Q` `n × n` symmetric, `R` `m × m` symmetric positive definite.
pub fn solve_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let (n, s) = checked_gain_weight(a, b, q, r)?;

    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&s));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    let w = matrix_sign(h, n)?;

    // (W + I) [I; P] = 0  ⇒  [W12; W22 + I] P = −[W11 + I; W21].
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(w.view((n, n), (n, n)) + DMatrix::<f64>::identity(n, n)));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(w.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n))));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-w.view((n, 0), (n, n))));
    let qr = lhs.qr();
    let qtb = qr.q().transpose() * rhs;
    let p = qr
        .r()
        .solve_upper_triangular(&qtb)
        .ok_or(RiccatiError::NoGraphSubspace)?;
    if p.iter().any(|x| !x.is_finite()) {
        return Err(RiccatiError::NoGraphSubspace);
    }
    let p = symmetrize(&p);

    let residual = relative_residual(a, &s, q, &p);
    if residual.is_nan() || residual > RESIDUAL_TOLERANCE {
        return Err(RiccatiError::Inaccurate { residual });
    }
    let closed = a - &s * &p;
    let max_real_part = crate::eigen::eigenvalues(&closed)?
        .iter()
        .map(|z| z.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if max_real_part.is_nan() || max_real_part >= 0.0 {
        return Err(RiccatiError::NotStabilizing { max_real_part });
    }
    Ok(p)
}

/// Relative residual `‖A'P + PA − PSP + Q‖₁ / (‖A'P‖₁ + ‖PA‖₁ + ‖PSP‖₁ + ‖Q‖₁)`, `S = B R⁻¹ B'`.
/// Public so tests and callers can judge a solution on the same scale.
pub fn relative_residual(
    a: &DMatrix<f64>,
    s: &DMatrix<f64>,
    q: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let atp = a.transpose() * p;
    let pa = p * a;
    let psp = p * s * p;
    let res = &atp + &pa - &psp + q;
    let scale = norm1(&atp) + norm1(&pa) + norm1(&psp) + norm1(q);
    if scale == 0.0 {
        0.0
    } else {
        norm1(&res) / scale
    }
}

/// Doubling steps allowed for the DARE; each squares the contraction, so ~60 cover any loop.
const MAX_DOUBLINGS: usize = 200;

/// Stabilising solution `P` of the discrete algebraic Riccati equation (DARE)
///
/// ```text
/// P = A'PA − A'PB (R + B'PB)⁻¹ B'PA + Q
/// ```
///
/// by the structure-preserving doubling algorithm (Chu, Fan and Lin 2004): from `A₀ = A`,
/// `G₀ = B R⁻¹ B'`, `H₀ = Q`, each step `W = I + G H`, `A ← A W⁻¹ A`, `G ← G + A W⁻¹ G A'`,
/// `H ← H + A' H W⁻¹ A`, and `H → P` quadratically. It needs no stabilising initial gain (the
/// magnet is open-loop unstable). As with [`solve_care`], the result is checked: relative
/// residual, and every eigenvalue of the closed loop `A − B K` inside the unit circle.
pub fn solve_dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<DMatrix<f64>, RiccatiError> {
    let (n, g0) = checked_gain_weight(a, b, q, r)?;
    let identity = DMatrix::<f64>::identity(n, n);
    let (mut ak, mut gk, mut hk) = (a.clone(), g0, q.clone());
    let mut change = f64::INFINITY;
    for _ in 0..MAX_DOUBLINGS {
        let w = (&identity + &gk * &hk).lu().try_inverse().ok_or(
            RiccatiError::NoDiscreteConvergence {
                iterations: 0,
                relative_change: change,
            },
        )?;
        let a_next = &ak * &w * &ak;
        let g_next = symmetrize(&(&gk + &ak * &w * &gk * ak.transpose()));
        let h_next = symmetrize(&(&hk + ak.transpose() * &hk * &w * &ak));
        if h_next.iter().any(|x| !x.is_finite()) {
            break;
        }
        change = norm1(&(&h_next - &hk)) / norm1(&h_next).max(f64::MIN_POSITIVE);
        (ak, gk, hk) = (a_next, g_next, h_next);
        if change < CONVERGED_BELOW {
            let p = hk;
            let residual = dare_residual(a, b, q, r, &p);
            if residual.is_nan() || residual > RESIDUAL_TOLERANCE {
                return Err(RiccatiError::Inaccurate { residual });
            }
            let k = dare_gain(a, b, r, &p).ok_or(RiccatiError::RNotPositiveDefinite)?;
            let max_abs = crate::eigen::eigenvalues(&(a - b * k))?
                .iter()
                .map(|z| z.norm())
                .fold(0.0, f64::max);
            if max_abs.is_nan() || max_abs >= 1.0 {
                return Err(RiccatiError::NotStabilizingDiscrete { max_abs });
            }
            return Ok(p);
        }
    }
    Err(RiccatiError::NoDiscreteConvergence {
        iterations: MAX_DOUBLINGS,
        relative_change: change,
    })
}

/// The state-feedback gain `K = (R + B'PB)⁻¹ B'PA` of a DARE solution (`u = −K x`).
pub fn dare_gain(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> Option<DMatrix<f64>> {
    let btp = b.transpose() * p;
    (r + &btp * b).cholesky().map(|c| c.solve(&(btp * a)))
}

/// Relative residual of a DARE solution, on the scale of its terms.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    p: &DMatrix<f64>,
) -> f64 {
    let Some(k) = dare_gain(a, b, r, p) else {
        return f64::NAN;
    };
    let apa = a.transpose() * p * a;
    let coupling = a.transpose() * p * b * &k;
    let res = &apa - &coupling + q - p;
    let scale = norm1(&apa) + norm1(&coupling) + norm1(q) + norm1(p);
    if scale == 0.0 {
        0.0
    } else {
        norm1(&res) / scale
    }
}

/// sign(H) by the scaled Newton iteration; `n` is half the dimension.
fn matrix_sign(mut z: DMatrix<f64>, n: usize) -> Result<DMatrix<f64>, RiccatiError> {
    let dim = 2 * n;
    let mut scaled = true;
    let mut last_change = f64::INFINITY;
    for iteration in 0..MAX_ITERATIONS {
        let lu = z.clone().lu();
        // log|det| from the LU diagonal: no overflow for large or badly scaled H.
        let u = lu.u();
        let mut log_det = 0.0;
        for i in 0..dim {
            let d = u[(i, i)].abs();
            if !(d > 0.0 && d.is_finite()) {
                return Err(RiccatiError::ImaginaryAxisEigenvalue { iteration });
            }
            log_det += d.ln();
        }
        let inv = lu
            .try_inverse()
            .ok_or(RiccatiError::ImaginaryAxisEigenvalue { iteration })?;
        let c = if scaled {
            (log_det / dim as f64).exp()
        } else {
            1.0
        };
        let next = (&z / c + inv * c) * 0.5;
        if next.iter().any(|x| !x.is_finite()) {
            return Err(RiccatiError::ImaginaryAxisEigenvalue { iteration });
        }
        let change = norm1(&(&next - &z)) / norm1(&next);
        z = next;
        if change < CONVERGED_BELOW || (!scaled && change >= last_change && change < 1e-10) {
            // Converged, or stalled at the rounding floor.
            return Ok(z);
        }
        if change < UNSCALE_BELOW {
            scaled = false;
        }
        last_change = change;
    }
    Err(RiccatiError::NoConvergence {
        iterations: MAX_ITERATIONS,
        relative_change: last_change,
    })
}

fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|x| x.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Both equations' checks of their inputs (shapes, non-empty, finite, Q and R symmetric, R > 0)
/// and the weight they share: `n` and `S = B R⁻¹ B'` (through R's Cholesky factor, which is what
/// proves R positive definite), symmetrised.
fn checked_gain_weight(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
) -> Result<(usize, DMatrix<f64>), RiccatiError> {
    let n = a.nrows();
    let m = b.ncols();
    check_shape("A", a, n, n)?;
    check_shape("B", b, n, m)?;
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    if n == 0 {
        return Err(RiccatiError::Empty { name: "A" });
    }
    if m == 0 {
        return Err(RiccatiError::Empty { name: "B" });
    }
    for (name, mat) in [("A", a), ("B", b), ("Q", q), ("R", r)] {
        check_finite(name, mat)?;
    }
    check_symmetric("Q", q)?;
    check_symmetric("R", r)?;
    let r_chol = r
        .clone()
        .cholesky()
        .ok_or(RiccatiError::RNotPositiveDefinite)?;
    Ok((n, symmetrize(&(b * r_chol.solve(&b.transpose())))))
}

fn symmetrize(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

fn check_shape(
    name: &'static str,
    m: &DMatrix<f64>,
    rows: usize,
    cols: usize,
) -> Result<(), RiccatiError> {
    if m.nrows() != rows || m.ncols() != cols {
        return Err(RiccatiError::Dimensions {
            name,
            rows: m.nrows(),
            cols: m.ncols(),
            expected_rows: rows,
            expected_cols: cols,
        });
    }
    Ok(())
}

fn check_finite(name: &'static str, m: &DMatrix<f64>) -> Result<(), RiccatiError> {
    for col in 0..m.ncols() {
        for row in 0..m.nrows() {
            let value = m[(row, col)];
            if !value.is_finite() {
                return Err(RiccatiError::NonFinite {
                    name,
                    row,
                    col,
                    value,
                });
            }
        }
    }
    Ok(())
}

fn check_symmetric(name: &'static str, m: &DMatrix<f64>) -> Result<(), RiccatiError> {
    let scale = m.iter().fold(0.0f64, |s, x| s.max(x.abs()));
    for row in 0..m.nrows() {
        for col in row + 1..m.ncols() {
            let difference = (m[(row, col)] - m[(col, row)]).abs();
            if difference > 1e-12 * scale {
                return Err(RiccatiError::NotSymmetric {
                    name,
                    row,
                    col,
                    difference,
                });
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn care_residual(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        r: &DMatrix<f64>,
        p: &DMatrix<f64>,
    ) -> f64 {
        let s = b * r.clone().try_inverse().unwrap() * b.transpose();
        relative_residual(a, &s, q, p)
    }

    #[test]
    fn double_integrator_textbook_solution() {
        // ẍ = u, Q = I, R = 1: P = [[√3, 1], [1, √3]].
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        let p = solve_care(&a, &b, &q, &r).unwrap();
        let s3 = 3f64.sqrt();
        let expected = DMatrix::from_row_slice(2, 2, &[s3, 1.0, 1.0, s3]);
        assert!((&p - &expected).amax() < 1e-13, "P = {p}");
    }

    #[test]
    fn scalar_care_closed_form() {
        // 2ap − p²b²/r + q = 0 ⇒ p = r(a + √(a² + b²q/r))/b², also for an unstable a.
        for (a, b, q, r) in [
            (1.0, 1.0, 1.0, 1.0),
            (-3.0, 2.0, 0.5, 4.0),
            (5.0, 0.1, 10.0, 0.01),
        ] {
            let p = solve_care(
                &DMatrix::from_element(1, 1, a),
                &DMatrix::from_element(1, 1, b),
                &DMatrix::from_element(1, 1, q),
                &DMatrix::from_element(1, 1, r),
            )
            .unwrap()[(0, 0)];
            let exact = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
            assert!(((p - exact) / exact).abs() < 1e-12, "{p} vs {exact}");
        }
    }

    #[test]
    fn four_state_two_input_system() {
        // Two masses coupled by a spring, one of them also tied to ground by a negative
        // (destabilising) spring, inputs on both: open-loop unstable, 4 states, 2 inputs.
        let a = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, //
                3.0, -0.1, -2.0, 0.0, //
                0.0, 0.0, 0.0, 1.0, //
                1.0, 0.0, -1.0, -0.2,
            ],
        );
        let b = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.3, 2.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![10.0, 1.0, 0.0, 0.5]));
        let r = DMatrix::from_row_slice(2, 2, &[1.0, 0.2, 0.2, 0.5]);
        assert!(a.complex_eigenvalues().iter().any(|z| z.re > 0.0));
        let p = solve_care(&a, &b, &q, &r).unwrap();
        let res = care_residual(&a, &b, &q, &r, &p);
        assert!(res < 1e-13, "relative residual {res:e}");
        assert!((&p - p.transpose()).amax() == 0.0);
        assert!(
            p.clone().cholesky().is_some(),
            "P must be positive definite"
        );
        let k = r.clone().try_inverse().unwrap() * b.transpose() * &p;
        let poles = (&a - &b * k).complex_eigenvalues();
        assert!(poles.iter().all(|z| z.re < 0.0), "closed loop {poles}");
    }

    #[test]
    fn three_state_system_residual_and_stability() {
        let a = DMatrix::from_row_slice(3, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, -2.0, 0.5]);
        let b = DMatrix::from_row_slice(3, 1, &[0.0, 0.0, 1.0]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.0, 0.0]));
        let r = DMatrix::from_element(1, 1, 0.1);
        let p = solve_care(&a, &b, &q, &r).unwrap();
        assert!(care_residual(&a, &b, &q, &r, &p) < 1e-13);
        let k = &b.transpose() * &p * 10.0;
        assert!((&a - &b * k)
            .complex_eigenvalues()
            .iter()
            .all(|z| z.re < 0.0));
    }

    #[test]
    fn unstabilisable_system_is_rejected() {
        // An unstable mode the input cannot reach: no stabilising solution.
        let a = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, -1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(solve_care(&a, &b, &q, &r).is_err());
    }

    #[test]
    fn bad_inputs_are_named() {
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::identity(2, 2);
        let r = DMatrix::from_element(1, 1, -1.0);
        assert_eq!(
            solve_care(&a, &b, &q, &r),
            Err(RiccatiError::RNotPositiveDefinite)
        );
        let q_bad = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 0.0, 1.0]);
        let e = solve_care(&a, &b, &q_bad, &DMatrix::from_element(1, 1, 1.0)).unwrap_err();
        assert!(e.to_string().contains("Q"), "{e}");
        let mut a_nan = a.clone();
        a_nan[(1, 0)] = f64::NAN;
        let e = solve_care(&a_nan, &b, &q, &DMatrix::from_element(1, 1, 1.0)).unwrap_err();
        assert!(e.to_string().contains("(1, 0)"), "{e}");
        let e = solve_care(&a, &q, &q, &DMatrix::from_element(1, 1, 1.0)).unwrap_err();
        assert!(e.to_string().contains("R is 1×1, expected 2×2"), "{e}");
    }

    #[test]
    fn dare_scalar_closed_form_and_an_unstable_sampled_plant() {
        // Scalar: p = a²p − a²p²b²/(r + b²p) + q has a closed-form positive root.
        let (a, b, q, r) = (1.2f64, 0.5f64, 2.0f64, 3.0f64);
        let p = solve_dare(
            &DMatrix::from_element(1, 1, a),
            &DMatrix::from_element(1, 1, b),
            &DMatrix::from_element(1, 1, q),
            &DMatrix::from_element(1, 1, r),
        )
        .unwrap()[(0, 0)];
        // b²p² + (r − a² r − q b²) p − q r = 0.
        let (qa, qb, qc) = (b * b, r - a * a * r - q * b * b, -q * r);
        let exact = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
        assert!((p - exact).abs() < 1e-12 * exact, "{p} vs {exact}");
        // A sampled unstable oscillator with two states and one input, fast sampling (poles
        // near 1): stabilised, residual at rounding level.
        let dt = 1e-3;
        let a = DMatrix::from_row_slice(2, 2, &[1.0, dt, 30.0 * dt, 1.0]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, dt]);
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.01]));
        let r = DMatrix::from_element(1, 1, 1e-4);
        let p = solve_dare(&a, &b, &q, &r).unwrap();
        assert!(dare_residual(&a, &b, &q, &r, &p) < 1e-12);
        let k = dare_gain(&a, &b, &r, &p).unwrap();
        let max_abs = (&a - &b * &k)
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(max_abs < 1.0);
    }

    #[test]
    fn dare_refuses_an_unstabilisable_plant() {
        let a = DMatrix::from_row_slice(2, 2, &[1.1, 0.0, 0.0, 0.5]);
        let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
        let q = DMatrix::<f64>::identity(2, 2);
        let r = DMatrix::from_element(1, 1, 1.0);
        assert!(solve_dare(&a, &b, &q, &r).is_err());
    }
}
