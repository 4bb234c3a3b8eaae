//! A planar Bernoulli–Euler finite-element beam with prescribed support
//! displacements, integrated in total coordinates.
//!
//! This is the independent check of the simulator's modal guideway model
//! (modal truncation, pseudo-static decomposition of support motion, Newmark
//! on modal coordinates): here nothing is decomposed. The transverse
//! displacement at both ends is *prescribed* as a function of time, the
//! rotations there are free (simply supported: zero end moment), and the
//! free degrees of freedom are solved for directly.
//!
//! # Discretisation
//!
//! `n_el` equal elements of length `h = L/n_el`, Hermite cubic shape
//! functions, DOFs `(w_i, θ_i = ∂w/∂x)` at every node `i = 0..n_el` (global
//! index `2i`, `2i + 1`). With `ξ = (x − x_e)/h ∈ [0, 1]`:
//!
//! ```text
//! N₁ = 1 − 3ξ² + 2ξ³,  N₂ = h(ξ − 2ξ² + ξ³),  N₃ = 3ξ² − 2ξ³,  N₄ = h(ξ³ − ξ²)
//! K_e = EI/h³ [ 12   6h   −12   6h
//!               6h   4h²  −6h   2h²
//!              −12  −6h    12  −6h
//!               6h   2h²  −6h   4h² ]
//! M_e = m h/420 [ 156   22h   54   −13h
//!                 22h   4h²   13h  −3h²
//!                 54    13h   156  −22h
//!                −13h  −3h²  −22h   4h² ]      (consistent mass)
//! C = (c/m) M                                  (mass-proportional damping)
//! ```
//!
//! Mass-proportional damping gives every mode `ζ_n = c/(2 m ω_n)`, the
//! simulator's modal damping, and acts on *absolute* velocity, like the
//! `c U̇_ps` term of the paper's Eq. 39. A point force `F` at `x` enters as
//! the consistent nodal load `F·(N₁, N₂, N₃, N₄)` of the element holding `x`
//! (forces outside `[0, L]` are off the beam and ignored).
//!
//! # Prescribed supports, total coordinates
//!
//! With free DOFs `f` (all rotations and the interior displacements) and
//! prescribed DOFs `p` (`w_0 = u_0(t)`, `w_n = u_L(t)`):
//!
//! ```text
//! M_ff ü_f + C_ff u̇_f + K_ff u_f = f_f(t) − M_fp ü_p − C_fp u̇_p − K_fp u_p
//! ```
//!
//! # Time integration
//!
//! Newmark average acceleration (`β = ¼`, `γ = ½`, unconditionally stable, no
//! numerical damping, period error `(ω Δt)²/12`) in acceleration form:
//!
//! ```text
//! ũ = u_n + Δt v_n + (½ − β) Δt² a_n,   ṽ = v_n + (1 − γ) Δt a_n,
//! (M_ff + γΔt C_ff + βΔt² K_ff) a_{n+1} = r_{n+1} − C_ff ṽ − K_ff ũ,
//! u_{n+1} = ũ + βΔt² a_{n+1},   v_{n+1} = ṽ + γΔt a_{n+1},
//! ```
//!
//! the effective matrix factorised (LU) once.
//!
//! **Initial state:** the pseudo-static state of the supports at `t = 0`,
//! `u_f = −K_ff⁻¹ K_fp u_p(0)`, `u̇_f = −K_ff⁻¹ K_fp u̇_p(0)` (for a simply
//! supported beam this is exactly the straight line between the supports):
//! the beam is at rest relative to its supports, i.e. the dynamic part of the
//! pseudo-static decomposition starts from zero, as the modal model's
//! `q(0) = q̇(0) = 0` does. When the supports start at rest this is rest. The
//! initial acceleration follows from the equation of motion.

use nalgebra::{DMatrix, DVector};

/// Prescribed motion of both supports at one instant:
/// `((u_0, u̇_0, ü_0), (u_L, u̇_L, ü_L))` (m, m/s, m/s²).
pub type SupportMotion = ((f64, f64, f64), (f64, f64, f64));

/// Recorded probe history of [`FeBeam::simulate`]: one entry per step,
/// including `t = 0`.
#[derive(Debug, Clone, Default)]
pub struct FeHistory {
    pub t_s: Vec<f64>,
    /// Total transverse displacement at the probe (m).
    pub disp_m: Vec<f64>,
    /// Total transverse acceleration at the probe (m/s²).
    pub acc_m_per_s2: Vec<f64>,
}

/// A simply supported Hermite-cubic beam with prescribed end displacements.
#[derive(Debug, Clone)]
pub struct FeBeam {
    length_m: f64,
    ei_nm2: f64,
    mass_per_m: f64,
    damping_per_m: f64,
    elements: usize,
    /// Global stiffness and consistent mass, `2(n_el + 1)` square.
    k: DMatrix<f64>,
    m: DMatrix<f64>,
    /// Global indices of the free DOFs, in order.
    free: Vec<usize>,
    /// Global indices of the prescribed DOFs: `w_0`, `w_{n_el}`.
    prescribed: [usize; 2],
}

/// Hermite cubic shape functions at `ξ` for element length `h`.
fn shape(xi: f64, h: f64) -> [f64; 4] {
    let (x2, x3) = (xi * xi, xi * xi * xi);
    [
        1.0 - 3.0 * x2 + 2.0 * x3,
        h * (xi - 2.0 * x2 + x3),
        3.0 * x2 - 2.0 * x3,
        h * (x3 - x2),
    ]
}

/// Extract the sub-matrix `a[rows, cols]`.
fn sub(a: &DMatrix<f64>, rows: &[usize], cols: &[usize]) -> DMatrix<f64> {
    DMatrix::from_fn(rows.len(), cols.len(), |i, j| a[(rows[i], cols[j])])
}

impl FeBeam {
    /// Assemble a beam of `elements` equal elements. `damping_per_m` is the
    /// viscous damping per unit length `c`, applied as `C = (c/m) M`.
    pub fn new(
        length_m: f64,
        ei_nm2: f64,
        mass_per_m: f64,
        damping_per_m: f64,
        elements: usize,
    ) -> Self {
        assert!(elements >= 1, "at least one element");
        assert!(length_m > 0.0 && ei_nm2 > 0.0 && mass_per_m > 0.0);
        assert!(damping_per_m >= 0.0);
        let n_dof = 2 * (elements + 1);
        let h = length_m / elements as f64;
        let kc = ei_nm2 / h.powi(3);
        let ke = [
            [12.0, 6.0 * h, -12.0, 6.0 * h],
            [6.0 * h, 4.0 * h * h, -6.0 * h, 2.0 * h * h],
            [-12.0, -6.0 * h, 12.0, -6.0 * h],
            [6.0 * h, 2.0 * h * h, -6.0 * h, 4.0 * h * h],
        ];
        let mc = mass_per_m * h / 420.0;
        let me = [
            [156.0, 22.0 * h, 54.0, -13.0 * h],
            [22.0 * h, 4.0 * h * h, 13.0 * h, -3.0 * h * h],
            [54.0, 13.0 * h, 156.0, -22.0 * h],
            [-13.0 * h, -3.0 * h * h, -22.0 * h, 4.0 * h * h],
        ];
        let mut k = DMatrix::zeros(n_dof, n_dof);
        let mut m = DMatrix::zeros(n_dof, n_dof);
        for e in 0..elements {
            let base = 2 * e;
            for i in 0..4 {
                for j in 0..4 {
                    k[(base + i, base + j)] += kc * ke[i][j];
                    m[(base + i, base + j)] += mc * me[i][j];
                }
            }
        }
        let prescribed = [0, 2 * elements];
        let free = (0..n_dof).filter(|d| !prescribed.contains(d)).collect();
        Self {
            length_m,
            ei_nm2,
            mass_per_m,
            damping_per_m,
            elements,
            k,
            m,
            free,
            prescribed,
        }
    }

    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Element index and local coordinate ξ of position `x` (clamped to the beam).
    fn locate(&self, x: f64) -> (usize, f64) {
        let h = self.length_m / self.elements as f64;
        let e = ((x / h).floor().max(0.0) as usize).min(self.elements - 1);
        let xi = ((x - e as f64 * h) / h).clamp(0.0, 1.0);
        (e, xi)
    }

    /// Hermite interpolation of a global DOF vector at `x`.
    fn interpolate(&self, u: &DVector<f64>, x: f64) -> f64 {
        let (e, xi) = self.locate(x);
        let n = shape(xi, self.length_m / self.elements as f64);
        (0..4).map(|i| n[i] * u[2 * e + i]).sum()
    }

    /// Natural frequencies (Hz), lowest first, of the simply supported beam
    /// (`w_0 = w_n = 0`) from `K_ff φ = ω² M_ff φ`, solved as the symmetric
    /// standard problem `L⁻¹ K_ff L⁻ᵀ` with the Cholesky factor `M_ff = L Lᵀ`.
    /// The closed form is `f_n = (nπ/L)² √(EI/m) / 2π`.
    pub fn natural_frequencies_hz(&self, count: usize) -> Vec<f64> {
        let kff = sub(&self.k, &self.free, &self.free);
        let mff = sub(&self.m, &self.free, &self.free);
        let l = mff
            .cholesky()
            .expect("consistent mass is positive definite")
            .unpack();
        let x = l
            .solve_lower_triangular(&kff)
            .expect("Cholesky factor is regular");
        let a = l
            .solve_lower_triangular(&x.transpose())
            .expect("Cholesky factor is regular");
        let a = (&a + a.transpose()) * 0.5;
        let mut lambda: Vec<f64> = a.symmetric_eigenvalues().iter().copied().collect();
        lambda.sort_by(f64::total_cmp);
        lambda
            .into_iter()
            .take(count)
            .map(|l| l.max(0.0).sqrt() / std::f64::consts::TAU)
            .collect()
    }

    /// Integrates from the initial state described in the module doc to
    /// `t_end_s` with the fixed step `dt_s` (`round(t_end/dt)` steps).
    ///
    /// `supports(t)` returns `((u_0, u̇_0, ü_0), (u_L, u̇_L, ü_L))`, the
    /// prescribed transverse displacement, velocity and acceleration of the
    /// ends `x = 0` and `x = L`. `loads(t)` returns point forces `(x, F)` in
    /// the positive displacement direction. Records, every step, the total
    /// displacement and acceleration at `x_probe_m` (Hermite-interpolated;
    /// midspan is a node when `n_el` is even).
    pub fn simulate(
        &self,
        dt_s: f64,
        t_end_s: f64,
        x_probe_m: f64,
        supports: &dyn Fn(f64) -> SupportMotion,
        loads: &dyn Fn(f64) -> Vec<(f64, f64)>,
    ) -> FeHistory {
        assert!(dt_s > 0.0 && t_end_s >= 0.0);
        assert!(
            (0.0..=self.length_m).contains(&x_probe_m),
            "probe off the beam"
        );
        const BETA: f64 = 0.25;
        const GAMMA: f64 = 0.5;
        let damp = self.damping_per_m / self.mass_per_m;
        let (f, p) = (&self.free, &self.prescribed[..]);
        let kff = sub(&self.k, f, f);
        let kfp = sub(&self.k, f, p);
        let mff = sub(&self.m, f, f);
        let mfp = sub(&self.m, f, p);
        let n_dof = self.k.nrows();
        let h_el = self.length_m / self.elements as f64;

        let prescribed = |t: f64| {
            let ((u0, v0, a0), (ul, vl, al)) = supports(t);
            (
                DVector::from_vec(vec![u0, ul]),
                DVector::from_vec(vec![v0, vl]),
                DVector::from_vec(vec![a0, al]),
            )
        };
        let external = |t: f64| {
            let mut g = DVector::zeros(n_dof);
            for (x, force) in loads(t) {
                if !(0.0..=self.length_m).contains(&x) {
                    continue;
                }
                let (e, xi) = self.locate(x);
                let n = shape(xi, h_el);
                for i in 0..4 {
                    g[2 * e + i] += force * n[i];
                }
            }
            DVector::from_iterator(f.len(), f.iter().map(|&d| g[d]))
        };
        // r = f_f − M_fp ü_p − C_fp u̇_p − K_fp u_p, with C = (c/m) M.
        let rhs = |t: f64, up: &DVector<f64>, vp: &DVector<f64>, ap: &DVector<f64>| {
            external(t) - &mfp * (ap + vp * damp) - &kfp * up
        };
        let total = |uf: &DVector<f64>, up: &DVector<f64>| {
            let mut g = DVector::zeros(n_dof);
            for (i, &d) in f.iter().enumerate() {
                g[d] = uf[i];
            }
            g[p[0]] = up[0];
            g[p[1]] = up[1];
            g
        };

        let k_lu = kff.clone().lu();
        let (up, vp, ap) = prescribed(0.0);
        let mut u = k_lu
            .solve(&(-(&kfp * &up)))
            .expect("K_ff is regular for a supported beam");
        let mut v = k_lu.solve(&(-(&kfp * &vp))).expect("K_ff is regular");
        let m_lu = mff.clone().lu();
        let r0 = rhs(0.0, &up, &vp, &ap) - &mff * (&v * damp) - &kff * &u;
        let mut a = m_lu.solve(&r0).expect("M_ff is regular");

        let steps = (t_end_s / dt_s).round() as usize;
        let mut hist = FeHistory {
            t_s: Vec::with_capacity(steps + 1),
            disp_m: Vec::with_capacity(steps + 1),
            acc_m_per_s2: Vec::with_capacity(steps + 1),
        };
        let mut record =
            |t: f64, u: &DVector<f64>, a: &DVector<f64>, up: &DVector<f64>, ap: &DVector<f64>| {
                hist.t_s.push(t);
                hist.disp_m.push(self.interpolate(&total(u, up), x_probe_m));
                hist.acc_m_per_s2
                    .push(self.interpolate(&total(a, ap), x_probe_m));
            };
        record(0.0, &u, &a, &up, &ap);

        let dt = dt_s;
        let eff = &mff * (1.0 + GAMMA * dt * damp) + &kff * (BETA * dt * dt);
        let eff_lu = eff.lu();
        for step in 1..=steps {
            let t = step as f64 * dt;
            let (up, vp, ap) = prescribed(t);
            let u_pred = &u + &v * dt + &a * ((0.5 - BETA) * dt * dt);
            let v_pred = &v + &a * ((1.0 - GAMMA) * dt);
            let r = rhs(t, &up, &vp, &ap) - &mff * (&v_pred * damp) - &kff * &u_pred;
            a = eff_lu.solve(&r).expect("effective matrix is regular");
            u = u_pred + &a * (BETA * dt * dt);
            v = v_pred + &a * (GAMMA * dt);
            record(t, &u, &a, &up, &ap);
        }
        hist
    }
}

#[cfg(test)]
mod tests {
    use super::super::fryba;
    use super::*;
    use maglev_shared::params::GuidewayParams;
    use std::f64::consts::PI;

    fn beam(g: &GuidewayParams, ei: f64, c: f64, n_el: usize) -> FeBeam {
        FeBeam::new(g.span_length_m, ei, g.mass_per_m, c, n_el)
    }

    fn fixed(_: f64) -> SupportMotion {
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    }

    fn no_loads(_: f64) -> Vec<(f64, f64)> {
        Vec::new()
    }

    #[test]
    fn natural_frequencies_match_the_closed_form() {
        let g = GuidewayParams::paper();
        let mut first = Vec::new();
        for (ei, f1) in [(g.ei_vertical_nm2, 5.0), (g.ei_lateral_nm2, 49.7)] {
            let fe = beam(&g, ei, g.damping_per_m, 40).natural_frequencies_hz(3);
            for (k, &f) in fe.iter().enumerate() {
                let n = k + 1;
                let exact = (n as f64 * PI / g.span_length_m).powi(2) * (ei / g.mass_per_m).sqrt()
                    / (2.0 * PI);
                let e = (f - exact) / exact;
                assert!(e.abs() < 1e-3, "EI {ei:.3e}, mode {n}: {f} vs {exact} Hz");
                if n == 1 {
                    first.push(format!("{e:.1e} ({f:.6} Hz)"));
                }
            }
            assert!((fe[0] - f1).abs() / f1 < 2e-3, "f_1 = {}", fe[0]);
        }
        maglev_shared::docs::assert_measured(
            "guideway",
            "FE beam itself: frequencies vs closed form",
            &format!("mode 1 rel {}", first.join(", ")),
        );
    }

    /// Sinusoidal support motion with its derivatives.
    fn sine(amp: f64, w: f64, t: f64) -> (f64, f64, f64) {
        (
            amp * (w * t).sin(),
            amp * w * (w * t).cos(),
            -amp * w * w * (w * t).sin(),
        )
    }

    /// Runs a support-motion case and returns the worst deviation of the
    /// midspan displacement from `expected(t) = (rigid, relative)` over
    /// `t ≥ t_from`, relative to the peak of the relative part.
    fn support_case(
        fe: &FeBeam,
        supports: &dyn Fn(f64) -> SupportMotion,
        expected: &dyn Fn(f64) -> (f64, f64),
        t_from: f64,
        t_end: f64,
        dt: f64,
    ) -> f64 {
        let h = fe.simulate(dt, t_end, 0.5 * fe.length_m(), supports, &no_loads);
        let mut peak: f64 = 0.0;
        let mut err: f64 = 0.0;
        for (i, &t) in h.t_s.iter().enumerate() {
            if t < t_from {
                continue;
            }
            let (rigid, rel) = expected(t);
            peak = peak.max(rel.abs());
            err = err.max((h.disp_m[i] - rigid - rel).abs());
        }
        err / peak
    }

    /// Exact steady state of the midspan deflection *relative to the chord*
    /// for harmonic supports `u_0 = A_0 sin ωt`, `u_L = A_L sin ωt`: the
    /// Galerkin projection of `−(m Ü_ps + c U̇_ps)` onto `sin(nπx/L)` gives
    /// `q̈_n + (c/m) q̇_n + ω_n² q_n = −(2/(nπ)) (Π̈_n + (c/m) Π̇_n)`,
    /// `Π_n = u_0 − u_L cos nπ` (the paper's Eqs. 39, 41), solved by its
    /// harmonic steady state; summed over `modes` modes.
    fn harmonic_relative_midspan(
        fe: &FeBeam,
        a0: f64,
        al: f64,
        w: f64,
        t: f64,
        modes: usize,
    ) -> f64 {
        let (l, m, ei, c) = (fe.length_m, fe.mass_per_m, fe.ei_nm2, fe.damping_per_m);
        let mut sum = 0.0;
        for n in 1..=modes {
            let nf = n as f64;
            let wn2 = (nf * PI / l).powi(4) * ei / m;
            let b = a0 - al * (nf * PI).cos();
            // Forcing Im[K e^{iωt}], K = −(2/(nπ)) b (−ω² + i (c/m) ω).
            let (kr, ki) = (
                2.0 / (nf * PI) * b * w * w,
                -2.0 / (nf * PI) * b * c / m * w,
            );
            // Divide by (ω_n² − ω² + i (c/m) ω).
            let (dr, di) = (wn2 - w * w, c / m * w);
            let d2 = dr * dr + di * di;
            let (qr, qi) = ((kr * dr + ki * di) / d2, (ki * dr - kr * di) / d2);
            // Im[(qr + i qi)(cos ωt + i sin ωt)].
            let q = qr * (w * t).sin() + qi * (w * t).cos();
            sum += q * (nf * PI / 2.0).sin();
        }
        sum
    }

    #[test]
    fn uniform_support_motion_is_rigid_translation_plus_quasi_static_inertia() {
        let g = GuidewayParams::paper();
        let (l, m, ei) = (g.span_length_m, g.mass_per_m, g.ei_vertical_nm2);
        let w1 = g.omega_vertical(1);
        // ζ_1 = 0.1 so that the start-up transient has died out after 3 s.
        let c = 0.2 * m * w1;
        let fe = beam(&g, ei, c, 40);
        let (amp, w) = (0.01, 0.05 * w1);
        let supports = |t: f64| (sine(amp, w, t), sine(amp, w, t));
        let (t_from, t_end) = (3.0, 3.0 + 2.0 * PI / w);
        // Quasi-static relative deflection under the load −m ü_g − c u̇_g.
        let quasi_static = |t: f64| {
            let (ug, vg, ag) = sine(amp, w, t);
            (ug, 5.0 * (-m * ag - c * vg) * l.powi(4) / (384.0 * ei))
        };
        let e_qs = support_case(&fe, &supports, &quasi_static, t_from, t_end, 1e-3);
        // The dynamic correction of the relative part, |1/(1 − r² + 2iζr) − 1|
        // with r = 0.05, ζ = 0.1, is 1.1 %: the quasi-static form is this good.
        let harmonic = |t: f64| {
            (
                sine(amp, w, t).0,
                harmonic_relative_midspan(&fe, amp, amp, w, t, 61),
            )
        };
        let e_h = support_case(&fe, &supports, &harmonic, t_from, t_end, 1e-3);
        eprintln!(
            "uniform support motion, relative part: vs quasi-static {e_qs:.3e}, \
             vs harmonic steady state {e_h:.3e} of its peak"
        );
        assert!(e_qs < 0.03);
        assert!(e_h < 1e-3);
    }

    #[test]
    fn one_support_moving_gives_half_translation_plus_half_inertia() {
        let g = GuidewayParams::paper();
        let (l, m, ei) = (g.span_length_m, g.mass_per_m, g.ei_vertical_nm2);
        let w1 = g.omega_vertical(1);
        let c = 0.2 * m * w1;
        let fe = beam(&g, ei, c, 40);
        let (amp, w) = (0.01, 0.05 * w1);
        let supports = |t: f64| (sine(amp, w, t), (0.0, 0.0, 0.0));
        let (t_from, t_end) = (3.0, 3.0 + 2.0 * PI / w);
        // Linear load q₀(1 − x/L): its antisymmetric part leaves midspan alone,
        // so midspan deflection is that of the uniform q₀/2: 5 q₀ L⁴/(768 EI).
        let quasi_static = |t: f64| {
            let (ug, vg, ag) = sine(amp, w, t);
            (
                0.5 * ug,
                5.0 * (-m * ag - c * vg) * l.powi(4) / (768.0 * ei),
            )
        };
        let e_qs = support_case(&fe, &supports, &quasi_static, t_from, t_end, 1e-3);
        let harmonic = |t: f64| {
            (
                0.5 * sine(amp, w, t).0,
                harmonic_relative_midspan(&fe, amp, 0.0, w, t, 61),
            )
        };
        let e_h = support_case(&fe, &supports, &harmonic, t_from, t_end, 1e-3);
        eprintln!(
            "one support moving, relative part: vs quasi-static {e_qs:.3e}, \
             vs harmonic steady state {e_h:.3e} of its peak"
        );
        assert!(e_qs < 0.03);
        assert!(e_h < 1e-3);
    }

    #[test]
    fn smooth_support_motion_acceleration_is_ground_plus_quasi_static() {
        // u_g = A sin⁴ωt = A (3/8 − ½ cos 2ωt + ⅛ cos 4ωt) starts with zero
        // velocity, acceleration and jerk, so the start-up transient is of
        // order (ω/ω_1)² of the relative part only. The total midspan motion is
        // u_g plus the quasi-static relative part 5 (−m ü_g − c u̇_g) L⁴/(384 EI)
        // (≈ 1.3 (ω/ω_1)² ü_g/ω², with ω/ω_1 = 0.01 here), whose second
        // derivative 5 (−m d⁴u_g/dt⁴ − c d³u_g/dt³) L⁴/(384 EI) reaches ≈ 0.5 %
        // of A ω² because of the 4ω harmonic: checks the total acceleration.
        // The transient that remains (≈ 30 (ω/ω_1)² A ω² in mode 1) is removed
        // by damping: with C = (c/m) M every mode decays as e^{−ct/(2m)};
        // ζ_1 = 0.1 makes that e^{−31 t}, so compare from t = 0.5 s.
        let g = GuidewayParams::paper();
        let (l, m, ei) = (g.span_length_m, g.mass_per_m, g.ei_lateral_nm2);
        let c = 0.2 * m * g.omega_lateral(1);
        let fe = beam(&g, ei, c, 40);
        let (amp, w) = (0.01, 0.01 * g.omega_lateral(1));
        let derivs = |t: f64| {
            let (s2, c2) = (2.0 * w * t).sin_cos();
            let (s4, c4) = (4.0 * w * t).sin_cos();
            [
                amp * (0.375 - 0.5 * c2 + 0.125 * c4),
                amp * w * (s2 - 0.5 * s4),
                amp * w.powi(2) * (2.0 * c2 - 2.0 * c4),
                amp * w.powi(3) * (-4.0 * s2 + 8.0 * s4),
                amp * w.powi(4) * (-8.0 * c2 + 32.0 * c4),
            ]
        };
        let motion = |t: f64| {
            let d = derivs(t);
            (d[0], d[1], d[2])
        };
        let supports = |t: f64| (motion(t), motion(t));
        let h = fe.simulate(1e-3, 4.0 * PI / w, 0.5 * l, &supports, &no_loads);
        let flex = 5.0 * l.powi(4) / (384.0 * ei);
        let (mut e_u, mut e_a, mut e_a_rigid): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for (i, &t) in h.t_s.iter().enumerate() {
            if t < 0.5 {
                continue;
            }
            let d = derivs(t);
            let u_exp = d[0] + flex * (-m * d[2] - c * d[1]);
            let a_exp = d[2] + flex * (-m * d[4] - c * d[3]);
            e_u = e_u.max((h.disp_m[i] - u_exp).abs() / amp);
            e_a = e_a.max((h.acc_m_per_s2[i] - a_exp).abs() / (amp * w * w));
            e_a_rigid = e_a_rigid.max((h.acc_m_per_s2[i] - d[2]).abs() / (amp * w * w));
        }
        eprintln!(
            "smooth uniform support motion: |u − expected| {e_u:.2e} A, \
             |ü − expected| {e_a:.2e} Aω² (|ü − ü_g| {e_a_rigid:.2e} Aω²)"
        );
        // Residuals: the next-order dynamic correction 2ζ(4ω/ω_1) ≈ 0.8 % of the
        // relative part (≈ 3e-3 A here, mostly from the c u̇_g load).
        assert!(e_u < 1e-4 && e_a < 1e-3);
    }

    #[test]
    fn moving_force_matches_fryba() {
        let (mut worst_peak, mut worst_history) = (0.0f64, 0.0f64);
        for (c_scale, alpha) in [(1.0, 0.3), (1.0, 1.0), (10.0, 0.3)] {
            let paper = GuidewayParams::paper();
            let g = GuidewayParams {
                damping_per_m: c_scale * paper.damping_per_m,
                ..paper
            };
            let p = 100_000.0;
            let v = alpha * 2.0 * g.f_v1_hz() * g.span_length_m;
            let t_exit = g.span_length_m / v;
            let t_end = t_exit + 0.4;
            let fe = beam(&g, g.ei_vertical_nm2, g.damping_per_m, 40);
            let dt = 1e-4;
            let loads = |t: f64| vec![(v * t, p)];
            let h = fe.simulate(dt, t_end, 0.5 * g.span_length_m, &fixed, &loads);
            let fe_max = h.disp_m.iter().map(|u| u.abs()).fold(0.0, f64::max);
            let exact_max = fryba::max_midspan_deflection(&g, p, v, 25, t_end);
            let e_max = (fe_max - exact_max).abs() / exact_max;
            worst_peak = worst_peak.max(e_max);
            // Whole midspan history, every 10th step.
            let mut e_hist: f64 = 0.0;
            for i in (0..h.t_s.len()).step_by(10) {
                let u =
                    fryba::moving_force_deflection(&g, p, v, 0.5 * g.span_length_m, h.t_s[i], 25);
                e_hist = e_hist.max((h.disp_m[i] - u).abs() / exact_max);
            }
            worst_history = worst_history.max(e_hist);
            assert!(e_max < 1e-2 && e_hist < 1e-2, "c ×{c_scale}, α = {alpha}");
        }
        maglev_shared::docs::assert_measured(
            "guideway",
            "FE beam itself: a force crossing vs Frýba's series (3 cases)",
            &format!("peak {worst_peak:.1e}, whole history {worst_history:.1e} of the peak"),
        );
    }

    #[test]
    fn slowly_applied_midspan_force_gives_the_static_deflection() {
        let g = GuidewayParams::paper();
        let p = 100_000.0;
        let l = g.span_length_m;
        // Ramp over many periods, with heavy damping to reach the static state.
        let fe_damped = beam(
            &g,
            g.ei_vertical_nm2,
            4.0 * g.mass_per_m * g.omega_vertical(1),
            40,
        );
        let ramp = |t: f64| vec![(0.5 * l, p * (t / 2.0).min(1.0))];
        let h = fe_damped.simulate(2e-3, 4.0, 0.5 * l, &fixed, &ramp);
        let st = fryba::static_midspan_deflection(&g, p);
        let e = (h.disp_m.last().unwrap() - st).abs() / st;
        assert!(e < 1e-4, "{e}");
        maglev_shared::docs::assert_measured(
            "guideway",
            "FE beam itself: static deflection under a slowly applied midspan force",
            &format!("rel {e:.1e}"),
        );
    }
}
