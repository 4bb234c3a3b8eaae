//! One direction's modal coordinates of all spans, in structure-of-arrays form, and the kernels
//! that step them: the per-period cost of the guideway is these loops, so they are written for
//! the compiler to vectorise (contiguous slices, no branches, one constant damping) and compiled
//! twice, for the baseline and for AVX2, the better one chosen once at start-up. Both do the same
//! IEEE operations in the same order (Rust never fuses a multiply and an add), so the results are
//! the same to the bit whichever runs.

use crate::newmark::{Newmark, Oscillator};

/// The instruction set the kernels run with: only [`Isa::detect`] ever chooses more than the
/// baseline, so no safe code can run AVX2 on a CPU without it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa(Kind);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Baseline,
    #[cfg(target_arch = "x86_64")]
    Avx2,
}

impl Isa {
    /// The best this CPU has.
    pub fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            return Isa(Kind::Avx2);
        }
        Isa(Kind::Baseline)
    }

    /// The target's baseline (SSE2 on x86-64).
    pub fn baseline() -> Self {
        Isa(Kind::Baseline)
    }

    /// Runs `f` compiled for this instruction set (inlined into a function compiled with it).
    #[inline(always)]
    pub fn run<R>(self, f: impl FnOnce() -> R) -> R {
        match self.0 {
            // SAFETY: `Kind::Avx2` is only ever chosen by `Isa::detect`, on a CPU with AVX2.
            #[cfg(target_arch = "x86_64")]
            Kind::Avx2 => unsafe { with_avx2(f) },
            Kind::Baseline => f(),
        }
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn with_avx2<R>(f: impl FnOnce() -> R) -> R {
    f()
}

/// The modal coordinates of one direction, indexed `span * modes + (n − 1)`.
#[derive(Debug, Clone)]
pub struct ModalSet {
    pub modes: usize,
    /// Damping per unit mass c/m (1/s): mass-proportional, the same for every mode.
    pub c: f64,
    /// 1 / (ω_n² + a1·c + a0), per mode.
    pub inv_k_eff: Vec<f64>,
    /// ω_n (rad/s), per mode.
    pub omega: Vec<f64>,
    pub q: Vec<f64>,
    pub v: Vec<f64>,
    pub a: Vec<f64>,
    /// Displacement at the end of the step being computed.
    pub q_new: Vec<f64>,
    /// `q_new` of the loaded spans before magnet forces, one block of `modes` per loaded span.
    pub q_free: Vec<f64>,
}

impl ModalSet {
    pub fn new(nm: &Newmark, spans: usize, c: f64, omega: Vec<f64>) -> Self {
        let len = spans * omega.len();
        Self {
            modes: omega.len(),
            c,
            inv_k_eff: omega
                .iter()
                .map(|w| Oscillator::new(nm, c, w.powi(2)).inv_k_eff)
                .collect(),
            omega,
            q: vec![0.0; len],
            v: vec![0.0; len],
            a: vec![0.0; len],
            q_new: vec![0.0; len],
            // Every span could be loaded at once (a long car on short spans): never grown in the loop.
            q_free: Vec::with_capacity(len),
        }
    }

    /// One span's (q, q̇, q̈) at rest.
    pub fn rest(modes: usize) -> [Vec<f64>; 3] {
        std::array::from_fn(|_| vec![0.0; modes])
    }

    /// A copy of span `span`'s (q, q̇, q̈).
    pub fn state_of(&self, span: usize) -> [Vec<f64>; 3] {
        let b = self.block(span);
        [&self.q, &self.v, &self.a].map(|x| x[b.clone()].to_vec())
    }

    /// Sets span `span`'s (q, q̇, q̈).
    pub fn set_state(&mut self, span: usize, state: &[Vec<f64>; 3]) {
        let b = self.block(span);
        for (x, s) in [&mut self.q, &mut self.v, &mut self.a]
            .into_iter()
            .zip(state)
        {
            x[b.clone()].copy_from_slice(s);
        }
    }

    pub fn block(&self, span: usize) -> std::ops::Range<usize> {
        span * self.modes..(span + 1) * self.modes
    }

    /// Steps span `span` to the end of the step under modal forces `f` and commits it.
    pub fn advance(&mut self, isa: Isa, nm: &Newmark, span: usize, f: &[f64]) {
        let b = self.block(span);
        let (q, v, a) = (
            &mut self.q[b.clone()],
            &mut self.v[b.clone()],
            &mut self.a[b],
        );
        advance(isa, nm, self.c, &self.inv_k_eff, f, q, v, a);
    }

    /// Span `span`'s end-of-step displacement under modal forces `f`, into `q_new`, the state
    /// left as it is (the magnet forces are still to come).
    pub fn predict(&mut self, isa: Isa, nm: &Newmark, span: usize, f: &[f64]) {
        let b = self.block(span);
        let (q, v, a) = (&self.q[b.clone()], &self.v[b.clone()], &self.a[b.clone()]);
        let q_new = &mut self.q_new[b];
        isa.run(|| predict_body(nm, self.c, &self.inv_k_eff, f, q, v, a, q_new));
    }

    /// Commits span `span`'s `q_new`: rates and state at the end of the step.
    pub fn commit(&mut self, nm: &Newmark, span: usize) {
        for i in self.block(span) {
            let (v, a) = nm.rates(self.q[i], self.v[i], self.a[i], self.q_new[i]);
            self.q[i] = self.q_new[i];
            self.v[i] = v;
            self.a[i] = a;
        }
    }

    /// Bounds on what span `span`, vibrating freely from now on, can ever show at midspan: the
    /// displacement and the acceleration (sums over the odd modes, the only ones with a midspan
    /// value). Newmark's average acceleration is the trapezoidal rule, which for a damped
    /// oscillator never increases ω²q² + q̇² (its energy norm): so |q_n| ≤ √(q² + q̇²/ω²) and
    /// |q̈_n| = |c q̇ + ω² q| ≤ (c + ω)·√(ω²q² + q̇²) at every later step.
    pub fn free_bound(&self, span: usize) -> (f64, f64) {
        let base = span * self.modes;
        let (mut u, mut acc) = (0.0, 0.0);
        for n in (0..self.modes).step_by(2) {
            let (q, v, w) = (self.q[base + n], self.v[base + n], self.omega[n]);
            let energy = (w * q).powi(2) + v * v;
            u += (energy.sqrt()) / w;
            acc += (self.c + w) * energy.sqrt();
        }
        (u, acc)
    }
}

/// Steps one span's modes (`q`, `q̇`, `q̈`, any copy of them) under modal forces `f` and commits.
#[allow(clippy::too_many_arguments)]
pub fn advance(
    isa: Isa,
    nm: &Newmark,
    c: f64,
    inv_k: &[f64],
    f: &[f64],
    q: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
) {
    isa.run(|| advance_body(nm, c, inv_k, f, q, v, a))
}

#[inline(always)]
fn advance_body(
    nm: &Newmark,
    c: f64,
    inv_k: &[f64],
    f: &[f64],
    q: &mut [f64],
    v: &mut [f64],
    a: &mut [f64],
) {
    let n = q.len();
    let (inv_k, f, v, a) = (&inv_k[..n], &f[..n], &mut v[..n], &mut a[..n]);
    for i in 0..n {
        let q_new = (f[i] + nm.memory(c, q[i], v[i], a[i])) * inv_k[i];
        let (v_new, a_new) = nm.rates(q[i], v[i], a[i], q_new);
        q[i] = q_new;
        v[i] = v_new;
        a[i] = a_new;
    }
}

#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn predict_body(
    nm: &Newmark,
    c: f64,
    inv_k: &[f64],
    f: &[f64],
    q: &[f64],
    v: &[f64],
    a: &[f64],
    q_new: &mut [f64],
) {
    let n = q_new.len();
    let (inv_k, f, q, v, a) = (&inv_k[..n], &f[..n], &q[..n], &v[..n], &a[..n]);
    for i in 0..n {
        q_new[i] = (f[i] + nm.memory(c, q[i], v[i], a[i])) * inv_k[i];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX2 kernels and the baseline ones give the same bits.
    #[test]
    fn every_instruction_set_gives_the_same_bits() {
        let nm = Newmark::new(1e-3);
        let omega: Vec<f64> = (1..=20).map(|n| 31.4 * (n * n) as f64).collect();
        let mut sets = [Isa::baseline(), Isa::detect()].map(|isa| {
            let mut s = ModalSet::new(&nm, 3, 0.627, omega.clone());
            for (i, q) in s.q.iter_mut().enumerate() {
                *q = 1e-3 * ((i as f64) * 0.37).sin();
            }
            (isa, s)
        });
        for step in 0..200 {
            let f: Vec<f64> = (0..20).map(|n| ((step * 20 + n) as f64).cos()).collect();
            for (isa, s) in sets.iter_mut() {
                for span in 0..3 {
                    s.advance(*isa, &nm, span, &f);
                }
                s.predict(*isa, &nm, 1, &f);
            }
        }
        let [(_, a), (_, b)] = &sets;
        let bits = |s: &ModalSet| -> Vec<u64> {
            [&s.q, &s.v, &s.a, &s.q_new]
                .iter()
                .flat_map(|x| x.iter().map(|y| y.to_bits()))
                .collect()
        };
        assert_eq!(bits(a), bits(b));
    }

    /// The free-vibration bound holds at every later step and is reached at the start.
    #[test]
    fn free_vibration_never_exceeds_its_bound() {
        let nm = Newmark::new(1e-3);
        let omega: Vec<f64> = (1..=20).map(|n| 31.4 * (n * n) as f64).collect();
        let mut s = ModalSet::new(&nm, 1, 0.627, omega.clone());
        // A consistent state (q̈ = −c q̇ − ω² q) with every mode moving.
        for (n, w) in omega.iter().enumerate() {
            s.q[n] = 1e-3 / (n + 1) as f64;
            s.v[n] = 0.1 * ((n as f64) * 1.3).cos();
            s.a[n] = -s.c * s.v[n] - w * w * s.q[n];
        }
        let (bu, ba) = s.free_bound(0);
        let zero = vec![-0.0; 20];
        let (mut peak_u, mut peak_a) = (0.0f64, 0.0f64);
        for _ in 0..20_000 {
            s.advance(Isa::detect(), &nm, 0, &zero);
            let (mut u, mut a) = (0.0, 0.0);
            for n in (0..20).step_by(2) {
                let sign = if n % 4 == 0 { 1.0 } else { -1.0 };
                u += sign * s.q[n];
                a += sign * s.a[n];
            }
            peak_u = peak_u.max(u.abs());
            peak_a = peak_a.max(a.abs());
        }
        assert!(
            peak_u <= bu && peak_a <= ba,
            "{peak_u} ≤ {bu}, {peak_a} ≤ {ba}"
        );
        // Not a vacuous bound: the motion comes within a factor of a few of it.
        assert!(peak_u > 0.2 * bu, "{peak_u} vs {bu}");
    }
}
