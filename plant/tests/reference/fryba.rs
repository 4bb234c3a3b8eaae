//! One constant force crossing a damped simply supported beam: the exact modal
//! series (Frýba, *Vibration of Solids and Structures under Moving Loads*,
//! ch. 1, the "moving force" problem), with every mode solved in closed form.
//!
//! # Problem
//!
//! A Bernoulli–Euler beam of span `L`, mass per unit length `m`, flexural
//! rigidity `EI` (the vertical `EI_y`, [`GuidewayParams::ei_vertical_nm2`]) and
//! viscous damping `c` per unit length (mass proportional), simply supported,
//! at rest at `t = 0`. A constant force `P` enters at `x = 0` at `t = 0`, moves
//! at constant speed `v` and leaves at `T = L/v`; the beam then vibrates freely.
//!
//! ```text
//! m ü + c u̇ + EI u'''' = P δ(x − v t) [0 ≤ t ≤ T]
//! ```
//!
//! **Sign convention:** `u` is the deflection in the direction of the force,
//! so a positive `P` gives a positive deflection (and a negative `P` a
//! negative one).
//!
//! # Modal equations
//!
//! With `u(x, t) = Σ_n q_n(t) sin(nπx/L)` and Galerkin projection onto
//! `sin(nπx/L)` (norm `L/2`):
//!
//! ```text
//! q̈_n + 2 ζ_n ω_n q̇_n + ω_n² q_n = F sin(Ω_n t)  for 0 ≤ t ≤ T,   0 after,
//! F = 2P/(mL),  Ω_n = nπv/L,  ω_n = (nπ/L)² √(EI/m),  2 ζ_n ω_n = c/m,
//! q_n(0) = q̇_n(0) = 0.
//! ```
//!
//! Write `a = ζ_n ω_n = c/(2m)` (the same for all modes) and
//! `ω_d² = ω_n² − a²` (signed: negative for an over-damped mode).
//!
//! **Free response** from `(q_0, q̇_0)`, valid for under-, critically and
//! over-damped modes alike (`C` and `S` below take the three forms):
//!
//! ```text
//! q(t) = q_0 C(t) + (q̇_0 + a q_0) S(t)
//! q̇(t) = q̇_0 C(t) − (ω² q_0 + a q̇_0) S(t)
//! q̈(t) = −2a q̇(t) − ω² q(t)
//! C = e^{−at} cos ω_d t,   S = e^{−at} sin(ω_d t)/ω_d      (ω_d² > 0)
//! C = e^{−at},             S = e^{−at} t                  (ω_d² = 0)
//! C = e^{−at} cosh ω_h t,  S = e^{−at} sinh(ω_h t)/ω_h    (ω_h² = −ω_d² > 0)
//! ```
//!
//! **Loaded phase, damped (`c > 0`):** steady state plus the free response
//! that cancels its initial values,
//!
//! ```text
//! q_p = A sin Ω t + B cos Ω t,
//! A = F (ω² − Ω²)/D,  B = −2aΩ F/D,  D = (ω² − Ω²)² + (2aΩ)²,
//! q(t) = q_p(t) + free(t; q_0 = −B, q̇_0 = −AΩ),   q̈_p = −Ω² q_p.
//! ```
//!
//! For light damping at resonance `|B| ≈ F/(2ζω²)` is much larger than `q`,
//! and the sum loses `log10(1/ζ)` digits; so for under-damped modes the same
//! solution is evaluated as Duhamel's integral in complex form (no
//! cancellation; see `loaded_convolution`):
//!
//! ```text
//! μ = −a + iω_d,   G(μ) = (e^{iΩt} − e^{μt})/(iΩ − μ) = t e^{μt} φ₁((iΩ − μ)t),
//! φ₁(z) = (e^z − 1)/z,
//! q = F Im[(G(μ) − G(μ̄))/(2iω_d)],   q̇ = F Im[(μG(μ) − μ̄G(μ̄))/(2iω_d)],
//! q̈ = F sin Ωt − 2a q̇ − ω² q.
//! ```
//!
//! The steady-state form is kept for near-critical and over-damped modes
//! (there `D ≥ (2aΩ)²` with `a ≳ ω`, well conditioned); the tests check the two
//! forms against each other where both are accurate.
//!
//! **Loaded phase, undamped (`c = 0`):** the classical
//! `q = F/(ω² − Ω²) (sin Ω t − (Ω/ω) sin ω t)`, rewritten with
//! `δ = ω − Ω`, `σ = ω + Ω`, `sinc x = sin x / x` so that it stays exact at
//! and near resonance `Ω = ω`:
//!
//! ```text
//! q  = (F/σ) [ sin(ωt)/ω − t cos(σt/2) sinc(δt/2) ]
//! q̇  = (FΩ/σ) t sin(σt/2) sinc(δt/2)
//! q̈  = (FΩ/σ) [ sin ωt + Ω t cos(σt/2) sinc(δt/2) ]
//! ```
//!
//! (at `δ = 0`: `q = F/(2ω²) (sin ωt − ωt cos ωt)`).
//!
//! **After the crossing** (`t > T`): `free(t − T; q(T), q̇(T))`. Because
//! `sin Ω_n T = sin nπ = 0`, the forcing vanishes continuously at `T`, so
//! `q`, `q̇` and `q̈` are all continuous there.
//!
//! # Classical undamped first-mode values (used by the tests)
//!
//! With the first-mode static value `q_st = F/ω_1² = 2PL³/(π⁴EI)` and
//! Frýba's speed parameter `α = Ω_1/ω_1 = v/(2 f_1 L)`:
//!
//! * during the crossing (`α ≤ 1`) the maxima are at `ω_1 t = 2πk/(1 + α)`,
//!   where `q/q_st = sin(2πkα/(1+α))/(1 − α)`; e.g. `α = 1/2 → √3`,
//!   `α = 1 → π/2` (reached as the force leaves);
//! * after the crossing the free amplitude is
//!   `q/q_st = 2α |cos(π/(2α))| / |1 − α²|` (`α = 1 → π/2`).
//!
//! The overall largest value, ≈ 1.77 q_st near `α ≈ 0.6`, is the classical
//! ≈ 1.74 times the true static deflection `PL³/(48EI)` (`q_st` is 1.5 %
//! below it).
//!
//! The deflection series converges like `n⁻⁴` (3 odd modes give the midspan
//! static value to 0.2 %); the acceleration series converges much more slowly
//! (each mode's free part after a crossing is `O(1/n)` in acceleration), so it
//! is only meaningful for a stated number of modes.

use maglev_shared::params::GuidewayParams;
use nalgebra::Complex;
use std::f64::consts::PI;

/// State of one modal coordinate `q_n` (m, m/s, m/s²).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalState {
    pub q: f64,
    pub q_dot: f64,
    pub q_ddot: f64,
}

/// One mode of one crossing, with its state at the instant the force leaves.
#[derive(Debug, Clone, Copy)]
struct Mode {
    /// Mode number n (1-based).
    n: usize,
    /// ω_n (rad/s).
    omega: f64,
    /// a = ζ_n ω_n = c/(2m) (1/s).
    a: f64,
    /// Ω_n = nπv/L (rad/s).
    big_omega: f64,
    /// F = 2P/(mL) (m/s²).
    f: f64,
    /// State at T = L/v.
    at_exit: ModalState,
}

/// A crossing: every mode's closed form, prepared once.
#[derive(Debug, Clone)]
struct Crossing {
    length: f64,
    t_exit: f64,
    modes: Vec<Mode>,
}

/// `sin x / x`, exact at 0.
fn sinc(x: f64) -> f64 {
    if x.abs() < 1e-4 {
        1.0 - x * x / 6.0
    } else {
        x.sin() / x
    }
}

/// Free damped response from (q0, v0) after time `t` (see the module doc).
fn free_response(omega: f64, a: f64, q0: f64, v0: f64, t: f64) -> ModalState {
    let w2 = omega * omega;
    let wd2 = w2 - a * a;
    let (c, s) = if wd2 > 0.0 {
        let wd = wd2.sqrt();
        let e = (-a * t).exp();
        (e * (wd * t).cos(), e * (wd * t).sin() / wd)
    } else if wd2 < 0.0 {
        // e^{−at} cosh, e^{−at} sinh / ω_h written with decaying exponentials.
        let wh = (-wd2).sqrt();
        let e_slow = ((-a + wh) * t).exp();
        let e_fast = ((-a - wh) * t).exp();
        (
            0.5 * (e_slow + e_fast),
            0.5 * e_fast * (2.0 * wh * t).exp_m1() / wh,
        )
    } else {
        let e = (-a * t).exp();
        (e, e * t)
    };
    let q = q0 * c + (v0 + a * q0) * s;
    let q_dot = v0 * c - (w2 * q0 + a * v0) * s;
    ModalState {
        q,
        q_dot,
        q_ddot: -2.0 * a * q_dot - w2 * q,
    }
}

/// Loaded-phase response (0 ≤ t ≤ T) from rest (see the module doc): the
/// undamped sinc form for `c = 0`, the convolution form for an
/// under-damped mode (`ω_d > 10⁻³ ω`), steady state plus free response
/// otherwise (near-critical and over-damped modes, where `D ≥ (2aΩ)²` keeps
/// it well conditioned).
fn loaded_response(omega: f64, a: f64, big_omega: f64, f: f64, t: f64) -> ModalState {
    if a == 0.0 {
        loaded_undamped(omega, big_omega, f, t)
    } else if omega * omega - a * a > 1e-6 * omega * omega {
        loaded_convolution(omega, a, big_omega, f, t)
    } else {
        loaded_steady_plus_free(omega, a, big_omega, f, t)
    }
}

/// Undamped loaded phase in the resonance-safe sinc form.
fn loaded_undamped(omega: f64, big_omega: f64, f: f64, t: f64) -> ModalState {
    let sigma = omega + big_omega;
    let sc = sinc(0.5 * (omega - big_omega) * t);
    let half_sigma_t = 0.5 * sigma * t;
    let q = f / sigma * ((omega * t).sin() / omega - t * half_sigma_t.cos() * sc);
    let q_dot = f * big_omega / sigma * t * half_sigma_t.sin() * sc;
    let q_ddot =
        f * big_omega / sigma * ((omega * t).sin() + big_omega * t * half_sigma_t.cos() * sc);
    ModalState { q, q_dot, q_ddot }
}

/// Damped loaded phase as steady state `A sin Ωt + B cos Ωt` plus the free
/// response cancelling its initial values. Loses about `log10(1/ζ)` digits
/// at resonance for light damping, hence not used for under-damped modes.
fn loaded_steady_plus_free(omega: f64, a: f64, big_omega: f64, f: f64, t: f64) -> ModalState {
    let w2 = omega * omega;
    let det = w2 - big_omega * big_omega;
    let d = det * det + (2.0 * a * big_omega).powi(2);
    let amp_sin = f * det / d;
    let amp_cos = -2.0 * a * big_omega * f / d;
    let (s, c) = (big_omega * t).sin_cos();
    let qp = amp_sin * s + amp_cos * c;
    let qp_dot = big_omega * (amp_sin * c - amp_cos * s);
    let h = free_response(omega, a, -amp_cos, -amp_sin * big_omega, t);
    ModalState {
        q: qp + h.q,
        q_dot: qp_dot + h.q_dot,
        q_ddot: -big_omega * big_omega * qp + h.q_ddot,
    }
}

/// Under-damped loaded phase by Duhamel's integral, exact and well
/// conditioned at resonance for any damping:
///
/// ```text
/// q(t) = F ∫₀ᵗ h(t−s) sin Ωs ds,
/// h(τ) = e^{−aτ} sin(ω_d τ)/ω_d = (e^{μτ} − e^{μ̄τ})/(2iω_d),  μ = −a + iω_d,
/// G(μ) = ∫₀ᵗ e^{μ(t−s)} e^{iΩs} ds = (e^{iΩt} − e^{μt})/(iΩ − μ)
///      = t e^{μt} φ₁((iΩ − μ)t),  φ₁(z) = (e^z − 1)/z,
/// q  = F Im[(G(μ) − G(μ̄))/(2iω_d)],
/// q̇  = F Im[(μG(μ) − μ̄G(μ̄))/(2iω_d)],
/// q̈  = F sin Ωt − 2a q̇ − ω² q.
/// ```
fn loaded_convolution(omega: f64, a: f64, big_omega: f64, f: f64, t: f64) -> ModalState {
    let wd = (omega * omega - a * a).sqrt();
    let mu = Complex::new(-a, wd);
    let mu_bar = mu.conj();
    let i_big = Complex::new(0.0, big_omega);
    let g = |m: Complex<f64>| -> Complex<f64> {
        let z = (i_big - m) * t;
        if z.norm() < 0.5 {
            (m * t).exp() * t * phi1(z)
        } else {
            ((i_big * t).exp() - (m * t).exp()) / (i_big - m)
        }
    };
    let (g1, g2) = (g(mu), g(mu_bar));
    let two_i_wd = Complex::new(0.0, 2.0 * wd);
    let q = f * ((g1 - g2) / two_i_wd).im;
    let q_dot = f * ((mu * g1 - mu_bar * g2) / two_i_wd).im;
    ModalState {
        q,
        q_dot,
        q_ddot: f * (big_omega * t).sin() - 2.0 * a * q_dot - omega * omega * q,
    }
}

/// `φ₁(z) = (e^z − 1)/z` for `|z| < 0.5` by its Taylor series `Σ z^k/(k+1)!`.
fn phi1(z: Complex<f64>) -> Complex<f64> {
    let mut term = Complex::new(1.0, 0.0);
    let mut sum = term;
    for k in 1..24 {
        term = term * z / (k as f64 + 1.0);
        sum += term;
    }
    sum
}

impl Mode {
    fn state(&self, t: f64, t_exit: f64) -> ModalState {
        if t <= 0.0 {
            ModalState {
                q: 0.0,
                q_dot: 0.0,
                q_ddot: 0.0,
            }
        } else if t <= t_exit {
            loaded_response(self.omega, self.a, self.big_omega, self.f, t)
        } else {
            let s = self.at_exit;
            free_response(self.omega, self.a, s.q, s.q_dot, t - t_exit)
        }
    }
}

impl Crossing {
    fn new(g: &GuidewayParams, force_n: f64, speed_m_per_s: f64, modes: usize) -> Self {
        assert!(speed_m_per_s > 0.0, "the force must move (v > 0)");
        assert!(modes >= 1, "at least one mode");
        let length = g.span_length_m;
        let t_exit = length / speed_m_per_s;
        let a = g.damping_per_m / (2.0 * g.mass_per_m);
        let f = 2.0 * force_n / (g.mass_per_m * length);
        let modes = (1..=modes)
            .map(|n| {
                let omega = g.omega_vertical(n);
                let big_omega = n as f64 * PI * speed_m_per_s / length;
                Mode {
                    n,
                    omega,
                    a,
                    big_omega,
                    f,
                    at_exit: loaded_response(omega, a, big_omega, f, t_exit),
                }
            })
            .collect();
        Self {
            length,
            t_exit,
            modes,
        }
    }

    /// (deflection, acceleration) at x, t.
    fn response(&self, x: f64, t: f64) -> (f64, f64) {
        self.modes.iter().fold((0.0, 0.0), |(u, acc), m| {
            let s = m.state(t, self.t_exit);
            let phi = (m.n as f64 * PI * x / self.length).sin();
            (u + s.q * phi, acc + s.q_ddot * phi)
        })
    }

    /// Deflection only (the hot path of the maximum search).
    fn deflection(&self, x: f64, t: f64) -> f64 {
        self.response(x, t).0
    }
}

/// Closed-form state of modal coordinate `q_n` (`mode` = n, 1-based) for the
/// crossing described in the module doc.
pub fn modal_state(
    g: &GuidewayParams,
    force_n: f64,
    speed_m_per_s: f64,
    mode: usize,
    t_s: f64,
) -> ModalState {
    let c = Crossing::new(g, force_n, speed_m_per_s, mode);
    c.modes[mode - 1].state(t_s, c.t_exit)
}

/// Exact modal-series deflection `u(x, t) = Σ_{n ≤ modes} q_n(t) sin(nπx/L)`
/// (m, in the direction of the force) of the damped simply supported beam
/// (span length, `m`, `EI_y` and `c` from `g`) under a constant force
/// `force_n` entering at `x = 0` at `t = 0` with speed `speed_m_per_s`; the
/// force leaves at `t = L/v` and the beam then vibrates freely. Zero for
/// `t ≤ 0`. `x_m` in `[0, L]`.
pub fn moving_force_deflection(
    g: &GuidewayParams,
    force_n: f64,
    speed_m_per_s: f64,
    x_m: f64,
    t_s: f64,
    modes: usize,
) -> f64 {
    Crossing::new(g, force_n, speed_m_per_s, modes).deflection(x_m, t_s)
}

/// Second time derivative of [`moving_force_deflection`], the same truncated
/// series `Σ q̈_n(t) sin(nπx/L)` (m/s²). Converges slowly in `modes`.
pub fn moving_force_acceleration(
    g: &GuidewayParams,
    force_n: f64,
    speed_m_per_s: f64,
    x_m: f64,
    t_s: f64,
    modes: usize,
) -> f64 {
    Crossing::new(g, force_n, speed_m_per_s, modes)
        .response(x_m, t_s)
        .1
}

/// Largest `|u(L/2, t)|` over `t ∈ [0, t_end]` (m).
///
/// Sampling: a uniform grid with at least 2000 points per crossing time
/// `L/v` and at least 32 points per period of the highest mode used (and the
/// instant `L/v` itself), then every sampled local maximum within half of the
/// largest is refined by golden-section search on its two neighbouring
/// intervals to a relative time tolerance of 1e-13. Cost grows as
/// `t_end · f_modes`: keep `t_end · f_max` below ~1e7.
pub fn max_midspan_deflection(
    g: &GuidewayParams,
    force_n: f64,
    speed_m_per_s: f64,
    modes: usize,
    t_end_s: f64,
) -> f64 {
    assert!(t_end_s > 0.0, "t_end must be positive");
    let c = Crossing::new(g, force_n, speed_m_per_s, modes);
    let x = 0.5 * c.length;
    let shortest_period = 2.0 * PI / c.modes.last().map_or(1.0, |m| m.omega);
    let h_max = (c.t_exit / 2000.0).min(shortest_period / 32.0);
    let steps = (t_end_s / h_max).ceil() as usize;
    assert!(steps < 200_000_000, "t_end too long for the sampling");
    let mut ts: Vec<f64> = (0..=steps)
        .map(|i| t_end_s * i as f64 / steps as f64)
        .collect();
    if c.t_exit < t_end_s {
        ts.push(c.t_exit);
        ts.sort_by(f64::total_cmp);
    }
    let us: Vec<f64> = ts.iter().map(|&t| c.deflection(x, t).abs()).collect();
    let coarse = us.iter().copied().fold(0.0, f64::max);
    let mut best = coarse;
    let abs_u = |t: f64| c.deflection(x, t).abs();
    for i in 1..ts.len().saturating_sub(1) {
        if us[i] >= us[i - 1] && us[i] >= us[i + 1] && us[i] >= 0.5 * coarse {
            best = best.max(golden_max(&abs_u, ts[i - 1], ts[i + 1]));
        }
    }
    best
}

/// Golden-section maximisation of a unimodal function on [lo, hi].
fn golden_max(f: &dyn Fn(f64) -> f64, mut lo: f64, mut hi: f64) -> f64 {
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let tol = 1e-13 * hi.abs().max(1e-3);
    let mut x1 = hi - r * (hi - lo);
    let mut x2 = lo + r * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    while hi - lo > tol {
        if f1 < f2 {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        } else {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        }
    }
    f1.max(f2).max(f(0.5 * (lo + hi)))
}

/// Frýba's speed parameter `α = v/(2 f_1 L) = Ω_1/ω_1` (first vertical mode):
/// the ratio of the forcing frequency `πv/L` of the first mode to `ω_1`.
/// `α = 1` is the first-mode "resonance" speed `v = 2 f_1 L`.
pub fn speed_parameter(g: &GuidewayParams, speed_m_per_s: f64) -> f64 {
    speed_m_per_s / (2.0 * g.f_v1_hz() * g.span_length_m)
}

/// Static midspan deflection under `P` at midspan, `P L³/(48 EI_y)` (m).
pub fn static_midspan_deflection(g: &GuidewayParams, force_n: f64) -> f64 {
    force_n * g.span_length_m.powi(3) / (48.0 * g.ei_vertical_nm2)
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: f64 = 100_000.0;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    fn speed_for(g: &GuidewayParams, alpha: f64) -> f64 {
        alpha * 2.0 * g.f_v1_hz() * g.span_length_m
    }

    fn undamped() -> GuidewayParams {
        GuidewayParams {
            damping_per_m: 0.0,
            ..GuidewayParams::paper()
        }
    }

    /// Classical undamped first-mode amplification max|q_1|/q_st over the
    /// crossing and the free vibration after it (derived in the module doc).
    fn classical_first_mode(alpha: f64) -> f64 {
        let crossing = if alpha < 1.0 {
            let kmax = ((1.0 + alpha) / (2.0 * alpha)).floor() as usize;
            (1..=kmax)
                .map(|k| (2.0 * PI * k as f64 * alpha / (1.0 + alpha)).sin() / (1.0 - alpha))
                .fold(0.0, f64::max)
        } else if alpha == 1.0 {
            PI / 2.0
        } else {
            // Monotone during the crossing: the value as the force leaves.
            alpha * (PI / alpha).sin() / (alpha * alpha - 1.0)
        };
        let free = if alpha == 1.0 {
            PI / 2.0
        } else {
            2.0 * alpha * (PI / (2.0 * alpha)).cos().abs() / (1.0 - alpha * alpha).abs()
        };
        crossing.max(free)
    }

    /// Fixed-step RK4 on the modal ODEs; the step divides T exactly. Returns
    /// (t, q_n for every mode) at every step.
    fn rk4_modes(
        g: &GuidewayParams,
        force: f64,
        speed: f64,
        modes: usize,
        t_end: f64,
        steps_per_exit: usize,
    ) -> Vec<(f64, Vec<f64>)> {
        let l = g.span_length_m;
        let t_exit = l / speed;
        let h = t_exit / steps_per_exit as f64;
        let steps = (t_end / h).round() as usize;
        let two_a = g.damping_per_m / g.mass_per_m;
        let f = 2.0 * force / (g.mass_per_m * l);
        let mut out = Vec::with_capacity(steps + 1);
        let mut state: Vec<(f64, f64)> = vec![(0.0, 0.0); modes];
        out.push((0.0, vec![0.0; modes]));
        for i in 0..steps {
            let t = i as f64 * h;
            // The load is switched on for whole steps only: steps i < steps_per_exit.
            let loaded = i < steps_per_exit;
            for (k, s) in state.iter_mut().enumerate() {
                let n = k + 1;
                let w2 = g.omega_vertical(n).powi(2);
                let big = n as f64 * PI * speed / l;
                let rhs = |tt: f64, q: f64, v: f64| {
                    let p = if loaded { f * (big * tt).sin() } else { 0.0 };
                    (v, p - two_a * v - w2 * q)
                };
                let (q, v) = *s;
                let k1 = rhs(t, q, v);
                let k2 = rhs(t + 0.5 * h, q + 0.5 * h * k1.0, v + 0.5 * h * k1.1);
                let k3 = rhs(t + 0.5 * h, q + 0.5 * h * k2.0, v + 0.5 * h * k2.1);
                let k4 = rhs(t + h, q + h * k3.0, v + h * k3.1);
                *s = (
                    q + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
                    v + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
                );
            }
            out.push(((i + 1) as f64 * h, state.iter().map(|s| s.0).collect()));
        }
        out
    }

    #[test]
    fn speed_parameter_and_static_value() {
        let g = GuidewayParams::paper();
        assert!(rel(speed_parameter(&g, 200.0), 1.0) < 2e-3);
        let st = static_midspan_deflection(&g, P);
        assert!(rel(st, P * 8000.0 / (48.0 * 2.43e9)) < 1e-12);
    }

    #[test]
    fn crawling_force_gives_the_static_deflection() {
        for g in [GuidewayParams::paper(), undamped()] {
            let v = speed_for(&g, 1e-3);
            let t_exit = g.span_length_m / v;
            let got = max_midspan_deflection(&g, P, v, 9, t_exit);
            let st = static_midspan_deflection(&g, P);
            let e = rel(got, st);
            eprintln!("crawl c = {}: max/static − 1 = {e:.2e}", g.damping_per_m);
            assert!(e < 5e-3, "max {got} vs static {st}");
        }
    }

    #[test]
    fn negative_force_mirrors() {
        let g = GuidewayParams::paper();
        let v = speed_for(&g, 0.4);
        for t in [0.05, 0.13, 0.3, 0.7] {
            let a = moving_force_deflection(&g, P, v, 7.0, t, 6);
            let b = moving_force_deflection(&g, -P, v, 7.0, t, 6);
            assert!((a + b).abs() <= 1e-15 * a.abs());
        }
    }

    #[test]
    fn undamped_first_mode_matches_classical_values_and_rk4() {
        let g = undamped();
        let q_st = 2.0 * P * g.span_length_m.powi(3) / (PI.powi(4) * g.ei_vertical_nm2);
        // Exact special values first.
        assert!((classical_first_mode(0.5) - 3f64.sqrt()).abs() < 1e-14);
        assert!((classical_first_mode(0.999_999) - PI / 2.0).abs() < 1e-5);
        let period = 1.0 / g.f_v1_hz();
        let (mut at_half, mut worst_rk) = (0.0, 0.0f64);
        for alpha in [0.1, 0.25, 0.5, 0.6, 0.75, 1.0, 1.5, 2.0] {
            let v = speed_for(&g, alpha);
            let t_exit = g.span_length_m / v;
            let t_end = t_exit + 1.5 * period;
            let series = max_midspan_deflection(&g, P, v, 1, t_end) / q_st;
            let rk = rk4_modes(&g, P, v, 1, t_end, 20_000)
                .iter()
                .map(|(_, q)| q[0].abs())
                .fold(0.0, f64::max)
                / q_st;
            let classical = classical_first_mode(alpha);
            assert!(rel(series, classical) < 1e-9, "series {series}");
            // The RK4 sample maximum sits within (ω h)²/2 of the true one.
            assert!(rel(rk, classical) < 1e-6, "rk4 {rk}");
            worst_rk = worst_rk.max(rel(rk, classical));
            if alpha == 0.5 {
                at_half = series;
            }
        }
        maglev_shared::docs::assert_measured(
            "guideway",
            "Frýba series itself: undamped DAF vs classical values (α = 0.1 … 2)",
            &format!(
                "α = 0.5: {at_half:.9} (√3 = {:.9}); RK4 within {worst_rk:.1e} of the \
                 classical values",
                3f64.sqrt()
            ),
        );
        // Frýba's overall peak: ≈ 1.74 × PL³/(48EI) near α ≈ 0.6.
        let peak = (50..70)
            .map(|i| classical_first_mode(i as f64 / 100.0))
            .fold(0.0, f64::max)
            * q_st
            / static_midspan_deflection(&g, P);
        assert!((peak - 1.74).abs() < 0.01, "peak {peak}");
    }

    #[test]
    fn series_matches_rk4_of_the_modal_odes() {
        let paper = GuidewayParams::paper();
        let omega1 = paper.omega_vertical(1);
        let cases = [
            paper,
            undamped(),
            // ζ_1 = 0.2; ζ_1 = 1 (critical); ζ_1 = 1.5 (over-damped, ζ_2 = 0.375).
            GuidewayParams {
                damping_per_m: 0.4 * paper.mass_per_m * omega1,
                ..paper
            },
            GuidewayParams {
                damping_per_m: 2.0 * paper.mass_per_m * omega1,
                ..paper
            },
            GuidewayParams {
                damping_per_m: 3.0 * paper.mass_per_m * omega1,
                ..paper
            },
        ];
        let modes = 5;
        let mut worst: f64 = 0.0;
        for g in &cases {
            for alpha in [0.1, 0.5, 1.0] {
                let v = speed_for(g, alpha);
                let t_exit = g.span_length_m / v;
                let t_end = 2.0 * t_exit + 0.3;
                // ω_5 h ≈ 0.008 for α = 1.
                let spe = (200_000.0 * t_exit).ceil() as usize;
                let rk = rk4_modes(g, P, v, modes, t_end, spe);
                let c = Crossing::new(g, P, v, modes);
                let mut scale = vec![0.0f64; modes];
                let mut err = vec![0.0f64; modes];
                for (t, q) in rk.iter().step_by(97) {
                    for k in 0..modes {
                        let exact = c.modes[k].state(*t, c.t_exit).q;
                        scale[k] = scale[k].max(exact.abs());
                        err[k] = err[k].max((exact - q[k]).abs());
                    }
                }
                for k in 0..modes {
                    let e = err[k] / scale[k];
                    worst = worst.max(e);
                    assert!(
                        e < 1e-6,
                        "c = {}, α = {alpha}, mode {}: rel err {e:.2e}",
                        g.damping_per_m,
                        k + 1
                    );
                }
            }
        }
        eprintln!("series vs RK4, worst modal relative error {worst:.2e}");
    }

    #[test]
    fn undamped_branch_is_the_zero_damping_limit() {
        // Near and at resonance (α = 1), the stable undamped form vs the damped form.
        let g0 = undamped();
        let g1 = GuidewayParams {
            damping_per_m: 1e-6,
            ..g0
        };
        for alpha in [0.3, 0.999_999_9, 1.0, 1.7] {
            let v = speed_for(&g0, alpha);
            let t_exit = g0.span_length_m / v;
            for frac in [0.1, 0.5, 0.93, 1.0, 1.6] {
                let t = frac * t_exit;
                for n in 1..=3 {
                    let a = modal_state(&g0, P, v, n, t);
                    let b = modal_state(&g1, P, v, n, t);
                    let w = g0.omega_vertical(n);
                    // Envelope of q_n: static value F/ω² growing at most like ωt.
                    let f = 2.0 * P / (g0.mass_per_m * g0.span_length_m);
                    let s = f / (w * w) * (1.0 + w * t);
                    assert!((a.q - b.q).abs() < 1e-6 * s, "α {alpha} n {n}: {a:?} {b:?}");
                    assert!(
                        (a.q_dot - b.q_dot).abs() < 1e-6 * s * w,
                        "α {alpha} n {n} t {t}: {a:?} {b:?}"
                    );
                    assert!((a.q_ddot - b.q_ddot).abs() < 1e-6 * s * w * w);
                }
            }
        }
    }

    #[test]
    fn convolution_and_steady_state_forms_agree() {
        let g = GuidewayParams::paper();
        let f = 2.0 * P / (g.mass_per_m * g.span_length_m);
        let mut worst: f64 = 0.0;
        for zeta in [0.01, 0.2, 0.9, 0.999] {
            for n in 1..=4 {
                let w = g.omega_vertical(n);
                let a = zeta * w;
                for ratio in [0.05, 0.5, 0.97, 1.0, 1.03, 3.0] {
                    let big = ratio * w;
                    for wt in [0.01, 0.3, 2.0, 7.5, 31.0] {
                        let t = wt / w;
                        let c = loaded_convolution(w, a, big, f, t);
                        let s = loaded_steady_plus_free(w, a, big, f, t);
                        let scale = f / (w * w) * (1.0 + wt);
                        let e = ((c.q - s.q).abs() / scale)
                            .max((c.q_dot - s.q_dot).abs() / (scale * w))
                            .max((c.q_ddot - s.q_ddot).abs() / (scale * w * w));
                        worst = worst.max(e);
                        assert!(
                            e < 1e-11,
                            "ζ {zeta}, n {n}, Ω/ω {ratio}, ωt {wt}: {c:?} {s:?}"
                        );
                    }
                }
            }
        }
        eprintln!("convolution vs steady-state + free: worst {worst:.2e}");
    }

    #[test]
    fn state_is_continuous_when_the_force_leaves() {
        let g = GuidewayParams::paper();
        let v = speed_for(&g, 0.7);
        let t_exit = g.span_length_m / v;
        for n in 1..=4 {
            let a = modal_state(&g, P, v, n, t_exit);
            let b = modal_state(&g, P, v, n, t_exit * (1.0 + 1e-12));
            let s = a.q.abs() + a.q_dot.abs() / g.omega_vertical(n);
            assert!((a.q - b.q).abs() < 1e-9 * s);
            assert!((a.q_ddot - b.q_ddot).abs() < 1e-6 * s * g.omega_vertical(n).powi(2));
        }
    }

    #[test]
    fn acceleration_is_the_second_derivative_of_deflection() {
        let g = GuidewayParams::paper();
        let mut worst: f64 = 0.0;
        for alpha in [0.2, 1.0] {
            let v = speed_for(&g, alpha);
            let t_exit = g.span_length_m / v;
            let h = 1e-6;
            let modes = 5;
            for x in [5.0, 10.0] {
                let scale = (0..400)
                    .map(|i| {
                        moving_force_acceleration(&g, P, v, x, i as f64 * 2.0 * t_exit / 400.0, 5)
                            .abs()
                    })
                    .fold(0.0, f64::max);
                for frac in [0.11, 0.37, 0.5, 0.82, 1.3, 1.9] {
                    let t = frac * t_exit;
                    let u = |tt: f64| moving_force_deflection(&g, P, v, x, tt, modes);
                    let fd = (u(t + h) - 2.0 * u(t) + u(t - h)) / (h * h);
                    let acc = moving_force_acceleration(&g, P, v, x, t, modes);
                    let e = (fd - acc).abs() / scale;
                    worst = worst.max(e);
                    assert!(e < 1e-4, "α {alpha}, x {x}, t {t}: fd {fd} vs {acc}");
                }
            }
        }
        eprintln!("acceleration vs central difference: worst {worst:.2e} of max |ü|");
    }
}
