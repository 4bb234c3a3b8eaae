//! Newmark's average-acceleration rule (γ = ½, β = ¼): unconditionally stable, no numerical
//! damping, second-order accurate. It is the paper's integrator, used for the guideway's modal
//! oscillators and the car's rigid-body DOFs alike.

/// Step constants for a fixed step `dt`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Newmark {
    pub dt: f64,
    /// 4/dt².
    pub a0: f64,
    /// 2/dt.
    pub a1: f64,
    /// 4/dt.
    pub a2: f64,
}

impl Newmark {
    pub fn new(dt: f64) -> Self {
        Self {
            dt,
            a0: 4.0 / (dt * dt),
            a1: 2.0 / dt,
            a2: 4.0 / dt,
        }
    }

    /// Displacement at the end of the step of a DOF with no stiffness of its own (the car),
    /// given the new acceleration: u + dt·u̇ + dt²/4·(ü + ü_new).
    #[inline]
    pub fn displacement(&self, u: f64, v: f64, a: f64, a_new: f64) -> f64 {
        u + self.dt * v + 0.25 * self.dt * self.dt * (a + a_new)
    }

    /// Velocity at the end of the step: u̇ + dt/2·(ü + ü_new).
    #[inline]
    pub fn velocity(&self, v: f64, a: f64, a_new: f64) -> f64 {
        v + 0.5 * self.dt * (a + a_new)
    }

    /// The part of a unit-mass oscillator's effective load (damping `c` per unit mass) that
    /// comes from the state at the start of the step.
    #[inline(always)]
    pub fn memory(&self, c: f64, q: f64, v: f64, a: f64) -> f64 {
        self.a0 * q + self.a2 * v + a + c * (self.a1 * q + v)
    }

    /// Velocity at the end of a step from the new displacement (the first of [`Newmark::rates`]).
    #[inline(always)]
    pub fn velocity_from(&self, u: f64, v: f64, u_new: f64) -> f64 {
        self.a1 * (u_new - u) - v
    }

    /// Velocity and acceleration at the end of a step from the new displacement.
    #[inline(always)]
    pub fn rates(&self, u: f64, v: f64, a: f64, u_new: f64) -> (f64, f64) {
        let du = u_new - u;
        (self.a1 * du - v, self.a0 * du - self.a2 * v - a)
    }
}

/// A unit-mass linear oscillator q̈ + c q̇ + k q = f, stepped by [`Newmark`]: the new displacement
/// is `(f_new + memory(q, q̇, q̈)) / k_eff`, linear in the new force, which is what lets the solver
/// iterate on the magnet forces alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Oscillator {
    /// Damping per unit mass c/m (1/s).
    pub c: f64,
    /// 1 / (k + a1·c + a0).
    pub inv_k_eff: f64,
}

impl Oscillator {
    pub fn new(nm: &Newmark, c: f64, k: f64) -> Self {
        Self {
            c,
            inv_k_eff: 1.0 / (k + nm.a1 * c + nm.a0),
        }
    }

    /// The part of the effective load that comes from the state at the start of the step.
    #[inline]
    pub fn memory(&self, nm: &Newmark, q: f64, v: f64, a: f64) -> f64 {
        nm.memory(self.c, q, v, a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn free_oscillator_keeps_its_amplitude_and_nearly_its_period() {
        // Average acceleration conserves energy of an undamped oscillator exactly and
        // elongates the period by about (ω dt)²/12.
        let omega = std::f64::consts::TAU;
        let dt = 0.01;
        let nm = Newmark::new(dt);
        let osc = Oscillator::new(&nm, 0.0, omega * omega);
        let (mut q, mut v, mut a) = (1.0, 0.0, -omega * omega);
        let mut max_late = 0.0f64;
        let mut crossings = Vec::new();
        for i in 0..1000 {
            let q_new = osc.memory(&nm, q, v, a) * osc.inv_k_eff;
            let (v_new, a_new) = nm.rates(q, v, a, q_new);
            if q > 0.0 && q_new <= 0.0 {
                crossings.push(i as f64 * dt + dt * q / (q - q_new));
            }
            (q, v, a) = (q_new, v_new, a_new);
            let energy = 0.5 * v * v + 0.5 * omega * omega * q * q;
            max_late = max_late.max((energy - 0.5 * omega * omega).abs());
        }
        assert!(max_late < 1e-9, "energy drift {max_late}");
        let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
        let expected = 1.0 + (omega * dt).powi(2) / 12.0;
        assert!(
            (period - expected).abs() < 1e-4,
            "period {period} vs {expected}"
        );
    }

    #[test]
    fn damped_oscillator_reaches_static_deflection() {
        let nm = Newmark::new(0.001);
        let osc = Oscillator::new(&nm, 20.0, 400.0);
        let (mut q, mut v, mut a) = (0.0, 0.0, 0.0);
        for _ in 0..5000 {
            let q_new = (100.0 + osc.memory(&nm, q, v, a)) * osc.inv_k_eff;
            let (v_new, a_new) = nm.rates(q, v, a, q_new);
            (q, v, a) = (q_new, v_new, a_new);
        }
        assert!((q - 0.25).abs() < 1e-9, "q = {q}");
    }
}
