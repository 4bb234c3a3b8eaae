//! Vertical rail irregularity r(x): a seeded random profile with the PSD of the paper's Eq. 46.
//!
//! # Model
//! S(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)) is read as a **one-sided** PSD in m²/(rad/m):
//! the profile's variance is ∫ S dΩ over Ω > 0 (restricted to the band below).
//!
//! # Method (spectral representation, Shinozuka)
//! r(x) = Σ_k A_k cos(Ω_k (x − x_start) + φ_k), with
//! * Ω_k = k ΔΩ, ΔΩ = 2π/P, on the bins k whose cell [(k−½)ΔΩ, (k+½)ΔΩ] meets the band;
//! * A_k = √(2 S_k ΔΩ) (the one-sided convention, so Σ A_k²/2 = ∫ S dΩ; the two-sided
//!   √(4 S ΔΩ) of some codes would double the variance), where S_k ΔΩ is evaluated as the exact
//!   integral of S over the bin's cell clipped to the band (closed form). To first order this is
//!   S(Ω_k) ΔΩ, but it makes Σ A_k²/2 equal the band variance to rounding, instead of being off
//!   by up to one edge bin (≈ 1.4 % at the 80 m edge, where S is largest);
//! * φ_k uniform in [0, 2π) from [`SplitMix64`] seeded with `seed`, one draw per band bin in
//!   increasing frequency.
//!
//! Because the amplitudes are deterministic, the variance over one full period P is exactly
//! Σ A_k²/2 for every seed (only the phases are random). Over the guideway, a window shorter than
//! P, the mean square fluctuates from seed to seed around that value, with a relative standard
//! deviation ≈ √(2π ∫S² dΩ / (L σ⁴)) (L the window length, σ² the band variance; the Gaussian
//! estimate), ≈ 14 % for the paper's spectrum over a 1720 m guideway (12.8 % measured over 32
//! seeds): the long wavelengths, which carry most of the
//! variance, fit only ~20 times into it. That is the sampling variability of a real rail, not an
//! error; studies that need ensemble statistics should run several seeds.
//!
//! # Band: wavelengths 0.5 m to 80 m (Ω = 0.0785 to 12.57 rad/m)
//! * 0.5 m is well below the magnet spacing (15 m car: 2.5–3 m with 6 magnets, ≈ 0.94 m with 16)
//!   and 4× shorter than the shortest bending wavelength represented by 20 modes of a 20 m span
//!   (2L/20 = 2 m). At the paper's 0.005 s step it is still resolved in time at 100 km/h
//!   (56 Hz < 100 Hz Nyquist; the time-step Nyquist wavelength there is 0.28 m).
//! * 80 m covers four 20 m spans, so span-to-span variation is present, while longer waves would
//!   be vertical alignment that the levitation control follows quasi-statically.
//! * The paper prints Ω_r = 2.06e-6 rad/m; the German high-speed spectrum it comes from has
//!   0.0206 rad/m (and Ω_c = 0.8246). [`IrregularityParams::paper`] keeps the printed value: with
//!   the band's lower limit at 2π/80 = 0.0785 rad/m the two give band variances 1.6415e-6 m² and
//!   1.6004e-6 m², i.e. Ω_r = 0.0206 lowers the variance by 2.5 % (the rms by 1.3 %; with
//!   Ω_c = 0.8246 as well, also 2.5 %). Between Ω_r and Ω_c, S ≈ A_v/Ω² with either Ω_r, so
//!   the variance ≈ A_v (1/Ω_min − 1/Ω_c): it is set by the 80 m cut-off (and grows about
//!   linearly with it), not by Ω_r.
//!
//! The paper's profile then has rms √1.6415e-6 = 1.281 mm (one seed over the 1720 m guideway:
//! 1.15–1.33 mm for seeds 0–4, by the fluctuation above).
//!
//! # Grid, FFT, interpolation
//! * The profile is synthesised at grid spacing dx = [`GRID_DX_M`] = 0.025 m (20 points per
//!   shortest wavelength) by one complex inverse FFT of N points: c_k = A_k e^{iφ_k} on the band
//!   bins, zero elsewhere; r_j = Re(Σ_k c_k e^{2πi kj/N}) (rustfft's unnormalised inverse), which
//!   is the sum above at x_j = x_start + j dx exactly, with no extra scale factor.
//! * N is the smallest power of two with N dx ≥ max(2 (x_end − x_start), 8 × 80 m, 6553.6 m): the
//!   floor makes every guideway up to 3.2 km share one profile per seed (the profile depends on N),
//!   so a 3-span check and the 80-span crossing run over the same rail; the period
//!   P = N dx is at least twice the guideway, so the profile does not repeat along it, and ΔΩ is
//!   at most 1/8 of the band's lowest frequency. For [−20 m, 1700 m]: N = 2¹⁸ = 262 144,
//!   P = 6553.6 m, ΔΩ = 9.59e-4 rad/m, 13 026 band bins; generation takes 10–25 ms on a shared
//!   2-core machine (a direct sum would need ~10⁹ cosines). Only the first ⌈L/dx⌉ + 1 samples are kept.
//! * Between grid points r is interpolated linearly (O(1), no allocation). For a harmonic of
//!   wavelength λ the worst (mid-cell) error is 1 − cos(π dx/λ) of its amplitude: 1.2 % at 0.5 m,
//!   0.05 % at 2.5 m. For the whole profile the rms error is dx²/√120 · rms(r'') ≈ 0.06 µm,
//!   5e-5 of the profile's rms, since the short waves carry little amplitude (S ∝ Ω⁻⁴ there).
//!   The interpolated slope r' is piecewise constant; differentiate with care.
//!
//! # Determinism
//! The FFT size depends only on the inputs, random draws happen in a fixed order, and the FFT is
//! planned with rustfft's *scalar* planner: the default planner picks AVX/SSE/NEON kernels at run
//! time, which would make the bits depend on the CPU the same binary runs on. The remaining
//! platform dependence is std's `sin`/`cos` (phases and rustfft's twiddles), which may differ in
//! the last ulp between C math libraries; on one target and libm the output is bit-identical.
//!
//! # Lead-in
//! [`Irregularity::at`] is 0 for x ≤ 0, so that the car starts on a smooth rail in equilibrium,
//! and fades the raw profile in with a raised cosine (1 − cos(π x/ℓ))/2 over [0, ℓ], ℓ =
//! `lead_in_m` (continuous with a continuous slope at both ends; ℓ = 0 gives a step at x = 0).

use std::f64::consts::{PI, TAU};
use std::fmt;

use rustfft::num_complex::Complex;
use rustfft::FftPlannerScalar;
use thiserror::Error;

use maglev_shared::rng::SplitMix64;

/// The seed of the alignment profile for a run's `seed`: its own stream, so that switching the
/// lateral irregularity on or off leaves the vertical profile as it was.
pub fn alignment_seed(seed: u64) -> u64 {
    SplitMix64::new(seed ^ u64::from_le_bytes(*b"lateral\0")).next_u64()
}

/// Spacing of the precomputed profile grid (m).
pub const GRID_DX_M: f64 = 0.025;
/// Shortest FFT period (m): 2¹⁸ grid points. See the module doc.
const MIN_PERIOD_M: f64 = 262_144.0 * GRID_DX_M;
/// Fewest grid points per shortest wavelength accepted by [`IrregularityParams::validate`].
const MIN_POINTS_PER_WAVELENGTH: f64 = 10.0;
/// The FFT period is at least this many times the profile length ...
const PERIOD_OVER_LENGTH: f64 = 2.0;
/// ... and at least this many longest wavelengths (so ΔΩ ≤ Ω_min / 8).
const PERIOD_OVER_LONGEST_WAVELENGTH: f64 = 8.0;
/// Largest FFT accepted (2²⁴ points: a profile of up to ~200 km, 256 MiB of work buffer).
pub const MAX_FFT_LEN: usize = 1 << 24;

/// Why parameters or a profile range were rejected.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IrregularityError {
    #[error("irregularity parameter {name} = {value} is invalid: {requirement}")]
    InvalidParameter {
        name: &'static str,
        value: f64,
        requirement: String,
    },
    #[error("irregularity corner frequencies are out of order: need omega_r = {omega_r} rad/m < omega_c = {omega_c} rad/m")]
    CornerOrder { omega_r: f64, omega_c: f64 },
    #[error(
        "irregularity band is empty: need wavelength_min_m = {min} m < wavelength_max_m = {max} m"
    )]
    BandOrder { min: f64, max: f64 },
    #[error("irregularity range x_start = {x_start} m, x_end = {x_end} m is invalid: need finite x_start < x_end")]
    InvalidRange { x_start: f64, x_end: f64 },
    #[error("irregularity range of {length_m} m needs an FFT of more than {max} points (at {GRID_DX_M} m spacing)")]
    TooLong { length_m: f64, max: usize },
}

/// Eq. 46: S(Ω) = A_v Ω_c² / ((Ω² + Ω_r²)(Ω² + Ω_c²)), a one-sided PSD in m²/(rad/m).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IrregularityParams {
    /// A_v (m²·rad/m = m·rad): S ≈ A_v/Ω² for Ω_r ≪ Ω ≪ Ω_c.
    pub a_v: f64,
    /// Low corner Ω_r (rad/m).
    pub omega_r: f64,
    /// High corner Ω_c (rad/m).
    pub omega_c: f64,
    /// Shortest wavelength synthesised (m).
    pub wavelength_min_m: f64,
    /// Longest wavelength synthesised (m).
    pub wavelength_max_m: f64,
    /// Length of the raised-cosine fade-in after x = 0 (m).
    pub lead_in_m: f64,
}

impl IrregularityParams {
    /// The paper's values (Ω_r as printed, see the module docs), band 0.5–80 m, 5 m lead-in.
    pub fn paper() -> Self {
        Self {
            a_v: 1.5e-7,
            omega_r: 2.06e-6,
            omega_c: 0.825,
            wavelength_min_m: 0.5,
            wavelength_max_m: 80.0,
            lead_in_m: 5.0,
        }
    }

    /// The lateral (alignment) profile: the same spectrum, band and lead-in, with A scaled by
    /// the ratio of the German high-speed spectra of low irregularity, A_a/A_v = 2.119e-7 /
    /// 4.032e-7 m·rad (the family Eq. 46 comes from): A_a = 7.883e-8 m·rad.
    pub fn alignment() -> Self {
        Self {
            a_v: Self::paper().a_v * (2.119e-7 / 4.032e-7),
            ..Self::paper()
        }
    }

    /// S(Ω) in m²/(rad/m).
    pub fn psd(&self, omega: f64) -> f64 {
        let w2 = omega * omega;
        let (r2, c2) = (self.omega_r * self.omega_r, self.omega_c * self.omega_c);
        self.a_v * c2 / ((w2 + r2) * (w2 + c2))
    }

    /// The band's angular frequencies (Ω_min, Ω_max) in rad/m.
    pub fn band(&self) -> (f64, f64) {
        (TAU / self.wavelength_max_m, TAU / self.wavelength_min_m)
    }

    /// ∫ S dΩ over the band (closed form) = the profile's variance (m²). Meaningful for
    /// parameters that pass [`validate`](Self::validate).
    pub fn band_variance(&self) -> f64 {
        let (lo, hi) = self.band();
        self.integral(lo, hi)
    }

    /// ∫_lo^hi S dΩ for 0 < lo ≤ hi, by partial fractions:
    /// 1/((Ω²+a²)(Ω²+c²)) = (1/(Ω²+a²) − 1/(Ω²+c²)) / (c² − a²).
    fn integral(&self, lo: f64, hi: f64) -> f64 {
        // ∫_lo^hi dΩ/(Ω²+w²) = (atan(hi/w) − atan(lo/w))/w, written as one atan to avoid the
        // cancellation of two values near π/2 when w ≪ lo (the printed Ω_r).
        let inv_sq = |w: f64| {
            if w == 0.0 {
                (hi - lo) / (lo * hi)
            } else {
                (w * (hi - lo) / (w * w + lo * hi)).atan() / w
            }
        };
        let (a, c) = (self.omega_r, self.omega_c);
        self.a_v * c * c / ((c - a) * (c + a)) * (inv_sq(a) - inv_sq(c))
    }

    /// Checks every field; the error names the offending value.
    pub fn validate(&self) -> Result<(), IrregularityError> {
        let check = |name, value: f64, ok: bool, requirement: &str| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(IrregularityError::InvalidParameter {
                    name,
                    value,
                    requirement: requirement.to_owned(),
                })
            }
        };
        check("a_v", self.a_v, self.a_v >= 0.0, "must be finite and >= 0")?;
        check(
            "omega_r",
            self.omega_r,
            self.omega_r >= 0.0,
            "must be finite and >= 0 rad/m",
        )?;
        check(
            "omega_c",
            self.omega_c,
            self.omega_c > 0.0,
            "must be finite and > 0 rad/m",
        )?;
        if self.omega_r >= self.omega_c {
            return Err(IrregularityError::CornerOrder {
                omega_r: self.omega_r,
                omega_c: self.omega_c,
            });
        }
        let min_wavelength = MIN_POINTS_PER_WAVELENGTH * GRID_DX_M;
        check(
            "wavelength_min_m",
            self.wavelength_min_m,
            self.wavelength_min_m >= min_wavelength,
            &format!(
                "must be finite and >= {min_wavelength} m ({MIN_POINTS_PER_WAVELENGTH} grid points of {GRID_DX_M} m)"
            ),
        )?;
        check(
            "wavelength_max_m",
            self.wavelength_max_m,
            self.wavelength_max_m > 0.0,
            "must be finite and > 0 m",
        )?;
        if self.wavelength_min_m >= self.wavelength_max_m {
            return Err(IrregularityError::BandOrder {
                min: self.wavelength_min_m,
                max: self.wavelength_max_m,
            });
        }
        check(
            "lead_in_m",
            self.lead_in_m,
            self.lead_in_m >= 0.0,
            "must be finite and >= 0 m",
        )
    }
}

/// FFT layout and deterministic amplitudes for one profile length.
struct SpectralPlan {
    n_fft: usize,
    /// Bin index of `amplitudes[0]`.
    k_first: usize,
    /// A_k = √(2 ∫_cell S dΩ) for k = k_first, k_first + 1, ...
    amplitudes: Vec<f64>,
}

impl SpectralPlan {
    fn new(params: &IrregularityParams, length_m: f64) -> Result<Self, IrregularityError> {
        let period_min = (PERIOD_OVER_LENGTH * length_m)
            .max(PERIOD_OVER_LONGEST_WAVELENGTH * params.wavelength_max_m)
            .max(MIN_PERIOD_M);
        let points_min = (period_min / GRID_DX_M).ceil();
        if points_min > MAX_FFT_LEN as f64 {
            return Err(IrregularityError::TooLong {
                length_m,
                max: MAX_FFT_LEN,
            });
        }
        let n_fft = (points_min as usize).next_power_of_two();
        let d_omega = TAU / (n_fft as f64 * GRID_DX_M);
        let (lo, hi) = params.band();
        // Bin k owns the cell [(k - 1/2) dΩ, (k + 1/2) dΩ); the band edges fall in these cells.
        // validate() keeps hi below the grid's Nyquist frequency π/dx, so k_last < n_fft/2.
        let k_first = (lo / d_omega + 0.5).floor() as usize;
        let k_last = (hi / d_omega + 0.5).floor() as usize;
        let amplitudes = (k_first..=k_last)
            .map(|k| {
                let cell_lo = ((k as f64 - 0.5) * d_omega).max(lo);
                let cell_hi = ((k as f64 + 0.5) * d_omega).min(hi);
                (2.0 * params.integral(cell_lo, cell_hi).max(0.0)).sqrt()
            })
            .collect();
        Ok(Self {
            n_fft,
            k_first,
            amplitudes,
        })
    }

    /// c_k = A_k e^{iφ_k}, one phase draw per band bin in increasing frequency.
    fn coefficients(&self, seed: u64) -> Vec<Complex<f64>> {
        let mut rng = SplitMix64::new(seed);
        self.amplitudes
            .iter()
            .map(|&a| {
                let (s, c) = (TAU * rng.next_f64()).sin_cos();
                Complex::new(a * c, a * s)
            })
            .collect()
    }

    /// The first `keep` samples of one period at spacing dx / `refine`:
    /// r_j = Re Σ_k c_k e^{2πi kj/(refine N)}.
    fn synthesize(&self, coefficients: &[Complex<f64>], refine: usize, keep: usize) -> Vec<f64> {
        let n = self.n_fft * refine;
        let mut buffer = vec![Complex::new(0.0, 0.0); n];
        buffer[self.k_first..self.k_first + coefficients.len()].copy_from_slice(coefficients);
        FftPlannerScalar::new()
            .plan_fft_inverse(n)
            .process(&mut buffer);
        buffer.iter().take(keep).map(|z| z.re).collect()
    }
}

/// A sampled vertical rail profile r(x) (m), precomputed on a fine grid and linearly interpolated.
#[derive(Clone)]
pub struct Irregularity {
    x0: f64,
    inv_dx: f64,
    /// Raw profile at x0 + j dx; always at least two points.
    values: Vec<f64>,
    lead_in_m: f64,
}

impl fmt::Debug for Irregularity {
    // The grid has ~10⁵ points: summarise instead of printing them.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let (x_start, x_end) = self.x_range();
        f.debug_struct("Irregularity")
            .field("x_start", &x_start)
            .field("x_end", &x_end)
            .field("points", &self.values.len())
            .field("rms", &self.rms())
            .field("lead_in_m", &self.lead_in_m)
            .finish()
    }
}

impl Irregularity {
    /// Generates the profile over [x_start, x_end] (m) from `seed`. Deterministic: same inputs →
    /// same bits (see the module docs for the platform caveat).
    pub fn generate(
        params: &IrregularityParams,
        seed: u64,
        x_start: f64,
        x_end: f64,
    ) -> Result<Self, IrregularityError> {
        params.validate()?;
        // Also rejects NaN and infinities.
        if !(x_start.is_finite() && x_end.is_finite() && x_start < x_end) {
            return Err(IrregularityError::InvalidRange { x_start, x_end });
        }
        let length_m = x_end - x_start;
        let plan = SpectralPlan::new(params, length_m)?;
        // P >= 2 L, so one period covers [x_start, x_end] with room to spare.
        let points = (length_m / GRID_DX_M).ceil() as usize + 1;
        let values = plan.synthesize(&plan.coefficients(seed), 1, points);
        Ok(Self {
            x0: x_start,
            inv_dx: 1.0 / GRID_DX_M,
            values,
            lead_in_m: params.lead_in_m,
        })
    }

    /// A perfectly smooth rail.
    pub fn none() -> Self {
        Self {
            x0: 0.0,
            inv_dx: 1.0 / GRID_DX_M,
            values: vec![0.0; 2],
            lead_in_m: 0.0,
        }
    }

    /// Whether this is the smooth rail of [`Irregularity::none`] (everywhere 0).
    pub fn is_none(&self) -> bool {
        self.values.len() == 2 && self.values.iter().all(|&v| v == 0.0)
    }

    /// r(x): 0 for x <= 0 (the car starts on a smooth approach, in equilibrium), ramped in with a
    /// raised-cosine window over [0, lead_in_m], the raw profile beyond; clamps outside the grid.
    /// O(1), no allocation.
    pub fn at(&self, x: f64) -> f64 {
        if x <= 0.0 {
            return 0.0;
        }
        let raw = self.raw_at(x);
        if x >= self.lead_in_m {
            raw
        } else {
            0.5 * (1.0 - (PI * x / self.lead_in_m).cos()) * raw
        }
    }

    /// The raw (un-windowed) profile at x, linearly interpolated; clamped to the end values
    /// outside the grid.
    pub fn raw_at(&self, x: f64) -> f64 {
        let last = self.values.len() - 1;
        let s = ((x - self.x0) * self.inv_dx).clamp(0.0, last as f64);
        // `as` saturates (NaN → 0); the min keeps i + 1 in range at the right end.
        let i = (s as usize).min(last - 1);
        let frac = s - i as f64;
        let (a, b) = (self.values[i], self.values[i + 1]);
        a + frac * (b - a)
    }

    /// Root mean square of the raw grid values (m).
    pub fn rms(&self) -> f64 {
        let sum_sq: f64 = self.values.iter().map(|v| v * v).sum();
        (sum_sq / self.values.len() as f64).sqrt()
    }

    /// The grid's first and last abscissae (m); the last is at or just beyond the requested end.
    pub fn x_range(&self) -> (f64, f64) {
        let last = (self.values.len() - 1) as f64;
        (self.x0, self.x0 + last / self.inv_dx)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rustfft::FftPlanner;
    use std::time::Instant;

    /// Composite Simpson in t = ln Ω (the PSD spans decades), `n` even.
    fn quad_log(f: impl Fn(f64) -> f64, lo: f64, hi: f64, n: usize) -> f64 {
        let (t0, t1) = (lo.ln(), hi.ln());
        let h = (t1 - t0) / n as f64;
        let g = |i: usize| {
            let w = (t0 + i as f64 * h).exp();
            f(w) * w
        };
        let inner: f64 = (1..n)
            .map(|i| if i % 2 == 1 { 4.0 * g(i) } else { 2.0 * g(i) })
            .sum();
        (g(0) + inner + g(n)) * h / 3.0
    }

    fn german() -> IrregularityParams {
        IrregularityParams {
            omega_r: 0.0206,
            omega_c: 0.8246,
            ..IrregularityParams::paper()
        }
    }

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    fn mean_square(v: &[f64]) -> f64 {
        v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64
    }

    #[test]
    fn psd_matches_eq_46() {
        let p = IrregularityParams::paper();
        let w: f64 = 0.3;
        let expected =
            1.5e-7 * 0.825f64.powi(2) / ((w * w + 2.06e-6f64.powi(2)) * (w * w + 0.825f64.powi(2)));
        assert_eq!(p.psd(w), expected);
        assert!(p.validate().is_ok());
        let (lo, hi) = p.band();
        assert!(rel(lo, TAU / 80.0) < 1e-15 && rel(hi, 4.0 * PI) < 1e-15);
    }

    #[test]
    fn band_variance_matches_quadrature() {
        let zero_r = IrregularityParams {
            omega_r: 0.0,
            ..IrregularityParams::paper()
        };
        for p in [IrregularityParams::paper(), german(), zero_r] {
            let (lo, hi) = p.band();
            let numeric = quad_log(|w| p.psd(w), lo, hi, 20_000);
            let closed = p.band_variance();
            assert!(rel(closed, numeric) < 1e-6, "{p:?}: {closed} vs {numeric}");
        }
        // The sub-band integral used for the bins, too.
        let p = IrregularityParams::paper();
        let numeric = quad_log(|w| p.psd(w), 1.0, 1.001, 100);
        assert!(rel(p.integral(1.0, 1.001), numeric) < 1e-9);
    }

    #[test]
    fn printed_omega_r_changes_band_variance_by_2_5_percent() {
        let printed = IrregularityParams::paper().band_variance();
        let germ_r = IrregularityParams {
            omega_r: 0.0206,
            ..IrregularityParams::paper()
        }
        .band_variance();
        let germ = german().band_variance();
        println!(
            "band variance: printed {printed:.5e} m² (rms {:.4} mm), Ω_r = 0.0206: {germ_r:.5e} \
             ({:+.2} %), German Ω_r, Ω_c: {germ:.5e} ({:+.2} %)",
            printed.sqrt() * 1e3,
            100.0 * (germ_r / printed - 1.0),
            100.0 * (germ / printed - 1.0),
        );
        assert!(rel(printed, 1.6415e-6) < 1e-4);
        assert!(rel(germ_r, 1.6004e-6) < 1e-4);
        assert!((germ_r / printed - 1.0 + 0.0250).abs() < 5e-4);
        maglev_shared::docs::assert_measured(
            "excitation",
            "band variance, closed form vs quadrature",
            &format!("{printed:.4e} m² (rms {:.4} mm)", printed.sqrt() * 1e3),
        );
        maglev_shared::docs::assert_measured(
            "excitation",
            "Ω_r = 0.0206 instead of 2.06e-6",
            &format!(
                "{germ_r:.5e} m² ({:+.2} %)",
                100.0 * (germ_r / printed - 1.0)
            ),
        );
    }

    #[test]
    fn validate_rejects_bad_values_and_names_them() {
        let p = IrregularityParams::paper();
        let cases = [
            (IrregularityParams { a_v: -1.0, ..p }, "a_v = -1"),
            (
                IrregularityParams {
                    omega_c: f64::NAN,
                    ..p
                },
                "omega_c = NaN",
            ),
            (IrregularityParams { omega_r: 0.9, ..p }, "omega_r = 0.9"),
            (
                IrregularityParams {
                    wavelength_min_m: 0.1,
                    ..p
                },
                "wavelength_min_m = 0.1",
            ),
            (
                IrregularityParams {
                    wavelength_max_m: 0.4,
                    ..p
                },
                "wavelength_max_m = 0.4",
            ),
            (
                IrregularityParams {
                    lead_in_m: -2.0,
                    ..p
                },
                "lead_in_m = -2",
            ),
        ];
        for (bad, needle) in cases {
            let msg = bad.validate().unwrap_err().to_string();
            assert!(msg.contains(needle), "{msg:?} lacks {needle:?}");
            assert!(Irregularity::generate(&bad, 1, 0.0, 10.0).is_err());
        }
        let msg = Irregularity::generate(&p, 1, 5.0, 5.0)
            .unwrap_err()
            .to_string();
        assert!(
            msg.contains("x_start = 5") && msg.contains("x_end = 5"),
            "{msg}"
        );
        assert!(Irregularity::generate(&p, 1, 0.0, f64::INFINITY).is_err());
        let msg = Irregularity::generate(&p, 1, 0.0, 1e6)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("1000000 m"), "{msg}");
    }

    #[test]
    fn fft_layout_for_the_paper_guideway() {
        let plan = SpectralPlan::new(&IrregularityParams::paper(), 1720.0).unwrap();
        assert_eq!(plan.n_fft, 1 << 18);
        assert_eq!(plan.k_first, 82);
        assert_eq!(plan.amplitudes.len(), 13_026);
        // Short profiles still get a period of at least 8 longest wavelengths.
        let short = SpectralPlan::new(&IrregularityParams::paper(), 1.0).unwrap();
        assert!(short.n_fft as f64 * GRID_DX_M >= 640.0 && short.k_first >= 8);
    }

    #[test]
    fn amplitudes_sum_to_band_variance() {
        let p = IrregularityParams::paper();
        let plan = SpectralPlan::new(&p, 1720.0).unwrap();
        let sum: f64 = plan.amplitudes.iter().map(|a| a * a / 2.0).sum();
        assert!(rel(sum, p.band_variance()) < 1e-12, "{sum}");
        // Interior bins are the textbook √(2 S(Ω_k) ΔΩ) to second order in ΔΩ.
        let d_omega = TAU / (plan.n_fft as f64 * GRID_DX_M);
        let k = 1000;
        let a = (2.0 * p.psd(k as f64 * d_omega) * d_omega).sqrt();
        assert!(rel(plan.amplitudes[k - plan.k_first], a) < 1e-5);
    }

    #[test]
    fn full_period_variance_is_exactly_the_band_variance() {
        // Deterministic amplitudes: over one period the mean square is Σ A²/2 for any seed.
        let p = IrregularityParams::paper();
        let plan = SpectralPlan::new(&p, 1720.0).unwrap();
        for seed in [0, 1, 99] {
            let full = plan.synthesize(&plan.coefficients(seed), 1, usize::MAX);
            let mean = full.iter().sum::<f64>() / full.len() as f64;
            assert!(mean.abs() < 1e-12, "mean {mean}");
            assert!(rel(mean_square(&full), p.band_variance()) < 1e-10);
        }
    }

    #[test]
    fn full_period_dft_recovers_the_coefficients() {
        // Checks the FFT sign and scale: forward DFT / N of r_j = Re Σ c_k e^{+...} is c_k / 2.
        let plan = SpectralPlan::new(&IrregularityParams::paper(), 100.0).unwrap();
        let coefficients = plan.coefficients(7);
        let full = plan.synthesize(&coefficients, 1, usize::MAX);
        let n = full.len();
        let mut spectrum: Vec<Complex<f64>> = full.iter().map(|&v| Complex::new(v, 0.0)).collect();
        FftPlanner::new().plan_fft_forward(n).process(&mut spectrum);
        let scale = 2.0 / n as f64;
        let a_max = plan.amplitudes.iter().cloned().fold(0.0, f64::max);
        for (k, &x) in spectrum.iter().enumerate().take(n / 2).skip(1) {
            let got = x * scale;
            let want = k
                .checked_sub(plan.k_first)
                .and_then(|i| coefficients.get(i))
                .copied()
                .unwrap_or_default();
            assert!(
                (got - want).norm() < 1e-10 * a_max,
                "bin {k}: {got} vs {want}"
            );
        }
    }

    /// Relative standard deviation of the mean square of a window of length `l` of a stationary
    /// Gaussian process with one-sided PSD `s` on [lo, hi]: √(2π ∫s² / (l (∫s)²)) (`c` corrects
    /// for a taper; 1 for none).
    fn window_rel_sigma(s: impl Fn(f64) -> f64, lo: f64, hi: f64, l: f64, c: f64) -> f64 {
        let power = quad_log(&s, lo, hi, 2000);
        let power_sq = quad_log(|w| s(w).powi(2), lo, hi, 2000);
        (2.0 * PI * power_sq * c / (l * power * power)).sqrt()
    }

    #[test]
    fn guideway_variance_matches_band_variance_over_seeds() {
        let p = IrregularityParams::paper();
        let target = p.band_variance();
        let (x_start, x_end) = (-20.0, 1700.0);
        let (lo, hi) = p.band();
        let sigma = window_rel_sigma(|w| p.psd(w), lo, hi, x_end - x_start, 1.0);
        let seeds = 32;
        let ratios: Vec<f64> = (0..seeds)
            .map(|seed| {
                let r = Irregularity::generate(&p, seed, x_start, x_end).unwrap();
                r.rms().powi(2) / target
            })
            .collect();
        let mean = ratios.iter().sum::<f64>() / seeds as f64;
        let spread =
            (ratios.iter().map(|q| (q - mean).powi(2)).sum::<f64>() / (seeds - 1) as f64).sqrt();
        // 4 standard errors of the mean; the spread itself within a factor 1.6 of theory.
        assert!((mean - 1.0).abs() < 4.0 * sigma / (seeds as f64).sqrt());
        assert!(spread > sigma / 1.6 && spread < sigma * 1.6);
        maglev_shared::docs::assert_measured(
            "excitation",
            "guideway-length mean square / band variance, 32 seeds",
            &format!("mean {mean:.4}, spread {spread:.3} (theory {sigma:.3})"),
        );
    }

    #[test]
    fn periodogram_follows_the_psd_in_sub_bands() {
        let p = IrregularityParams::paper();
        let length = 8000.0;
        let seeds = 16;
        let sub_bands = [(0.1, 0.3), (0.3, 1.0), (1.0, 3.0), (3.0, 10.0)];
        let mut power = [0.0; 4];
        let m = (length / GRID_DX_M).ceil() as usize + 1;
        let fft_len = m.next_power_of_two();
        // Hann taper against leakage from the steep low-frequency part.
        let w: Vec<f64> = (0..m)
            .map(|j| 0.5 - 0.5 * (TAU * j as f64 / (m - 1) as f64).cos())
            .collect();
        let sum_w2 = w.iter().map(|x| x * x).sum::<f64>();
        let sum_w4 = w.iter().map(|x| x.powi(4)).sum::<f64>();
        // Effective-length correction of the taper (35/18 for Hann).
        let taper = m as f64 * sum_w4 / (sum_w2 * sum_w2);
        for seed in 0..seeds {
            let r = Irregularity::generate(&p, seed, 0.0, length).unwrap();
            assert_eq!(r.values.len(), m);
            let mut buf = vec![Complex::new(0.0, 0.0); fft_len];
            for (b, (v, wj)) in buf.iter_mut().zip(r.values.iter().zip(&w)) {
                b.re = v * wj;
            }
            FftPlanner::new()
                .plan_fft_forward(fft_len)
                .process(&mut buf);
            // One-sided estimate Ŝ_k = 2 dx |X_k|² / (2π Σw²), on bins of width 2π/(M dx).
            let d_omega = TAU / (fft_len as f64 * GRID_DX_M);
            for (k, x) in buf.iter().enumerate().take(fft_len / 2).skip(1) {
                let omega = k as f64 * d_omega;
                let s_hat = 2.0 * GRID_DX_M * x.norm_sqr() / (TAU * sum_w2);
                for (band, acc) in sub_bands.iter().zip(power.iter_mut()) {
                    if omega >= band.0 && omega < band.1 {
                        *acc += s_hat * d_omega / seeds as f64;
                    }
                }
            }
        }
        let (mut ratios, mut tolerances) = (Vec::new(), Vec::new());
        for ((lo, hi), got) in sub_bands.into_iter().zip(power) {
            let want = p.integral(lo, hi);
            let sigma = window_rel_sigma(|w| p.psd(w), lo, hi, length, taper);
            // 4 standard errors, plus 1 % for taper bias and leakage.
            let tol = 4.0 * sigma / (seeds as f64).sqrt() + 0.01;
            assert!(rel(got, want) < tol, "{lo}-{hi} rad/m: {got} vs {want}");
            ratios.push(format!("{:.4}", got / want));
            tolerances.push(format!("±{tol:.3}"));
        }
        maglev_shared::docs::assert_measured(
            "excitation",
            "periodogram / ∫S in sub-bands 0.1–0.3, 0.3–1, 1–3, 3–10 rad/m",
            &format!(
                "{} (tolerances {})",
                ratios.join(", "),
                tolerances.join(", ")
            ),
        );
    }

    #[test]
    fn same_seed_same_bits_different_seed_different_profile() {
        let p = IrregularityParams::paper();
        let a = Irregularity::generate(&p, 42, -20.0, 500.0).unwrap();
        let b = Irregularity::generate(&p, 42, -20.0, 500.0).unwrap();
        let c = Irregularity::generate(&p, 43, -20.0, 500.0).unwrap();
        assert!(a
            .values
            .iter()
            .zip(&b.values)
            .all(|(x, y)| x.to_bits() == y.to_bits()));
        let dot: f64 = a.values.iter().zip(&c.values).map(|(x, y)| x * y).sum();
        let corr = dot / (a.values.len() as f64 * a.rms() * c.rms());
        assert!(corr.abs() < 0.5, "correlation {corr}");
        assert!(a
            .values
            .iter()
            .zip(&c.values)
            .all(|(x, y)| x != y || *x == 0.0));
    }

    #[test]
    fn golden_values_pin_the_algorithm() {
        // Regression guard for the draw order, layout and scale. Relative 1e-9 rather than bits,
        // so an ulp-level libm difference on another platform does not trip it.
        let r = Irregularity::generate(&IrregularityParams::paper(), 2024, -20.0, 1700.0).unwrap();
        let golden = [(0.0, GOLDEN[0]), (123.4, GOLDEN[1]), (1650.0, GOLDEN[2])];
        for (x, want) in golden {
            let got = r.raw_at(x);
            println!("raw_at({x}) = {got:e}");
            assert!(
                rel(got, want) < 1e-9,
                "raw_at({x}) = {got:e}, golden {want:e}"
            );
        }
    }
    const GOLDEN: [f64; 3] = [
        -7.608_550_073_640_182e-5,
        1.044_974_393_915_197_7e-3,
        -1.598_564_647_418_863_5e-4,
    ];

    #[test]
    fn lead_in_window() {
        let p = IrregularityParams::paper();
        let r = Irregularity::generate(&p, 5, -20.0, 200.0).unwrap();
        for x in [-20.0, -1.0, -1e-9, 0.0] {
            assert_eq!(r.at(x), 0.0);
        }
        assert!(r.raw_at(0.0) != 0.0);
        // Continuous at both ends of the ramp (a step in x of 1e-9 m moves r by ~ slope × 1e-9).
        let eps = 1e-9;
        assert!(r.at(eps).abs() < 1e-12);
        let l = p.lead_in_m;
        assert!((r.at(l - eps) - r.at(l + eps)).abs() < 1e-12);
        assert_eq!(r.at(l), r.raw_at(l));
        // Half-way the raised cosine is 1/2.
        assert!(rel(r.at(l / 2.0), 0.5 * r.raw_at(l / 2.0)) < 1e-12);
        for i in 0..1000 {
            let x = l + i as f64 * 0.173;
            assert_eq!(r.at(x), r.raw_at(x));
        }
    }

    #[test]
    fn raw_at_interpolates_and_clamps() {
        let r = Irregularity::generate(&IrregularityParams::paper(), 3, -20.0, 100.0).unwrap();
        let (x0, x1) = r.x_range();
        assert_eq!(x0, -20.0);
        assert!((100.0..100.0 + GRID_DX_M + 1e-9).contains(&x1));
        let j = 1234;
        let xj = x0 + j as f64 * GRID_DX_M;
        assert!((r.raw_at(xj) - r.values[j]).abs() < 1e-15);
        let mid = 0.5 * (r.values[j] + r.values[j + 1]);
        assert!((r.raw_at(xj + 0.5 * GRID_DX_M) - mid).abs() < 1e-15);
        assert_eq!(r.raw_at(-1e3), r.values[0]);
        assert_eq!(r.raw_at(1e9), *r.values.last().unwrap());
        assert!(r.raw_at(f64::NAN).is_nan());
    }

    #[test]
    fn interpolation_error_matches_estimate() {
        // Sample the same spectrum at dx/2: odd samples are exact cell midpoints.
        let p = IrregularityParams::paper();
        let plan = SpectralPlan::new(&p, 500.0).unwrap();
        let fine = plan.synthesize(&plan.coefficients(11), 2, usize::MAX);
        let err_sq: f64 = fine
            .chunks_exact(2)
            .zip(fine.iter().step_by(2).skip(1))
            .map(|(pair, next)| (0.5 * (pair[0] + next) - pair[1]).powi(2))
            .sum::<f64>()
            / (fine.len() / 2 - 1) as f64;
        // Mid-cell error ≈ dx²/8 · r''; rms(r'')² = ∫ Ω⁴ S dΩ.
        let (lo, hi) = p.band();
        let curv = quad_log(|w| w.powi(4) * p.psd(w), lo, hi, 2000).sqrt();
        let mid_estimate = GRID_DX_M.powi(2) / 8.0 * curv;
        let rms_everywhere = GRID_DX_M.powi(2) / 120f64.sqrt() * curv;
        assert!(rel(err_sq.sqrt(), mid_estimate) < 0.1);
        maglev_shared::docs::assert_measured(
            "excitation",
            "interpolation error",
            &format!(
                "mid-cell rms {:.2e} m (estimate {mid_estimate:.2e} m); so over all x ≈ \
                 {rms_everywhere:.1e} m, {:.1e} of the profile rms",
                err_sq.sqrt(),
                rms_everywhere / p.band_variance().sqrt()
            ),
        );
    }

    #[test]
    fn smooth_rail_is_zero() {
        let r = Irregularity::none();
        for x in [-5.0, 0.0, 3.0, 1e4] {
            assert_eq!(r.at(x), 0.0);
            assert_eq!(r.raw_at(x), 0.0);
        }
        assert_eq!(r.rms(), 0.0);
        let zero = IrregularityParams {
            a_v: 0.0,
            ..IrregularityParams::paper()
        };
        assert_eq!(
            Irregularity::generate(&zero, 1, 0.0, 50.0).unwrap().rms(),
            0.0
        );
    }

    #[test]
    fn paper_guideway_rms_and_generation_time() {
        let p = IrregularityParams::paper();
        let start = Instant::now();
        let r = Irregularity::generate(&p, 1, -20.0, 1700.0).unwrap();
        let elapsed = start.elapsed();
        println!(
            "generate [-20, 1700] m: {:.2} ms, {} points, rms {:.4} mm (band rms {:.4} mm); {r:?}",
            elapsed.as_secs_f64() * 1e3,
            r.values.len(),
            r.rms() * 1e3,
            p.band_variance().sqrt() * 1e3
        );
        assert_eq!(r.values.len(), 68_801);
        assert!(r.rms() > 0.5e-3 && r.rms() < 2.5e-3);
        maglev_shared::docs::assert_measured(
            "excitation",
            "profile over [−20, 1700] m, seed 1",
            &format!(
                "rms {:.4} mm (the generation time it prints is not checked)",
                r.rms() * 1e3
            ),
        );
    }

    #[test]
    fn the_alignment_profile_is_the_vertical_spectrum_scaled_and_its_own_stream() {
        let (v, a) = (IrregularityParams::paper(), IrregularityParams::alignment());
        let ratio = a.band_variance() / v.band_variance();
        assert!((ratio - 2.119 / 4.032).abs() < 1e-12, "{ratio}");
        assert_ne!(alignment_seed(1), 1);
        let r = Irregularity::generate(&v, 1, 0.0, 200.0).unwrap();
        let l = Irregularity::generate(&a, alignment_seed(1), 0.0, 200.0).unwrap();
        // Different phases: the two profiles are not the same shape scaled.
        let corr: f64 = (0..2000)
            .map(|i| r.raw_at(i as f64 * 0.1) * l.raw_at(i as f64 * 0.1))
            .sum::<f64>()
            / (2000.0 * r.rms() * l.rms());
        assert!(corr.abs() < 0.5, "correlation {corr}");
    }
}
