//! The rigid car: 4 DOFs (Eqs. 11–12) — lateral u_lc, yaw θ_z, vertical u_vc (up), pitch θ_y
//! (nose up). One sign convention everywhere: magnet k at offset d_k (forward positive) moves
//! by u_lc + d_k θ_z laterally and u_vc + d_k θ_y vertically (Eq. 9 and Eq. 47; Eq. 10's
//! −d_k θ_y is the same physics with θ_y of the opposite sense), so a force F_k on it gives the
//! moment d_k F_k (the virtual work of that kinematics).

use crate::newmark::Newmark;

pub const LATERAL: usize = 0;
pub const YAW: usize = 1;
pub const VERTICAL: usize = 2;
pub const PITCH: usize = 3;

/// Generalised forces on the car's DOFs, in the order above (N, N·m).
pub type CarLoads = [f64; 4];

#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CarState {
    pub u: [f64; 4],
    pub v: [f64; 4],
    pub a: [f64; 4],
}

impl CarState {
    /// Motion of a point at offset `d` along the car: (lateral, vertical) displacement.
    pub fn point_disp(&self, d: f64) -> (f64, f64) {
        (
            self.u[LATERAL] + d * self.u[YAW],
            self.u[VERTICAL] + d * self.u[PITCH],
        )
    }

    pub fn point_vel(&self, d: f64) -> (f64, f64) {
        (
            self.v[LATERAL] + d * self.v[YAW],
            self.v[VERTICAL] + d * self.v[PITCH],
        )
    }

    /// Accelerations of Eq. 47 at offset d: (lateral, vertical).
    pub fn point_acc(&self, d: f64) -> (f64, f64) {
        (
            self.a[LATERAL] + d * self.a[YAW],
            self.a[VERTICAL] + d * self.a[PITCH],
        )
    }

    /// The state at the end of a step under `loads`, held constant over it in Newmark's sense
    /// (the car has no stiffness of its own: every force comes from the magnets and the LQR).
    pub fn advanced(&self, nm: &Newmark, mass: &[f64; 4], loads: &CarLoads) -> CarState {
        let mut next = CarState::default();
        for i in 0..4 {
            let a_new = loads[i] / mass[i];
            next.a[i] = a_new;
            next.u[i] = nm.displacement(self.u[i], self.v[i], self.a[i], a_new);
            next.v[i] = nm.velocity(self.v[i], self.a[i], a_new);
        }
        next
    }
}
