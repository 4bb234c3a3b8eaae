//! Where the moving points (the magnets) stand at the end of a step, and the mode shapes there.

use super::modal::Isa;
use maglev_shared::params::GuidewayParams;
use std::f64::consts::PI;

/// Points computed side by side (an AVX2 register of f64).
pub(super) const LANES: usize = 4;

/// Where a set of moving points (the magnets) stand at the end of the step: which span, and the
/// mode shapes there. Built once per step; the same stations serve both directions.
#[derive(Debug, Clone)]
pub struct Stations {
    pub(super) modes: usize,
    /// Span index of each point, or `None` off the guideway (approach or exit, rigid ground).
    pub span: Vec<Option<usize>>,
    /// Position along the guideway (m) and within its span (m).
    pub x: Vec<f64>,
    pub xi: Vec<f64>,
    /// sin(nπξ/L), `point * modes + (n − 1)`; and it and (nπ/L)·cos(nπξ/L) mode-major,
    /// `(n − 1) * points + point`.
    sin: Vec<f64>,
    sin_t: Vec<f64>,
    dsin_t: Vec<f64>,
    /// Per point (sin θ, cos θ), θ = πξ/L, and the rotation's current (sin nθ, cos nθ).
    turn: Vec<(f64, f64)>,
    now: Vec<(f64, f64)>,
    isa: Isa,
    /// The distinct loaded spans, ascending.
    pub loaded: Vec<usize>,
}

impl Stations {
    pub fn new(points: usize, modes: usize) -> Self {
        Self {
            modes,
            span: vec![None; points],
            x: vec![0.0; points],
            xi: vec![0.0; points],
            sin: vec![0.0; points * modes],
            sin_t: vec![0.0; (points + LANES) * modes],
            dsin_t: vec![0.0; (points + LANES) * modes],
            isa: Isa::detect(),
            turn: vec![(0.0, 0.0); points],
            now: vec![(0.0, 0.0); points],
            loaded: Vec::with_capacity(points + 1),
        }
    }

    /// The span a point at `x` (m along the guideway) stands on, if any.
    pub fn span_of(g: &GuidewayParams, x: f64) -> Option<usize> {
        (0.0..g.length_m())
            .contains(&x)
            .then(|| ((x / g.span_length_m) as usize).min(g.spans - 1))
    }

    pub fn len(&self) -> usize {
        self.span.len()
    }

    pub fn is_empty(&self) -> bool {
        self.span.is_empty()
    }

    /// Places the points at `x` (m along the guideway), front first. A point exactly on an
    /// interior support belongs to the span it is entering.
    pub fn place(&mut self, g: &GuidewayParams, x: impl Iterator<Item = f64>) {
        let l = g.span_length_m;
        self.loaded.clear();
        for (p, xp) in x.enumerate() {
            self.x[p] = xp;
            let span = Self::span_of(g, xp);
            self.span[p] = span;
            (self.xi[p], self.turn[p]) = match span {
                Some(j) => {
                    if !self.loaded.contains(&j) {
                        self.loaded.push(j);
                    }
                    let xi = xp - j as f64 * l;
                    (xi, (PI * xi / l).sin_cos())
                }
                // Off the guideway every shape is zero (the rotation of zero stays zero).
                None => (0.0, (0.0, 0.0)),
            };
        }
        // Front first: the points on a span are consecutive ([`Stations::on_span`]).
        let mut last = usize::MAX;
        for &j in self.span.iter().flatten() {
            assert!(j <= last, "points must come front first");
            last = j;
        }
        self.loaded.sort_unstable();
        // sin(nθ), cos(nθ) by rotation: deterministic and cheaper than n calls; every point's
        // recurrence side by side, so that they run in parallel.
        let k = self.len();
        let stride = self.stride();
        let modes = self.modes;
        let (sin, sin_t, dsin_t) = (&mut self.sin, &mut self.sin_t, &mut self.dsin_t);
        let (now, turn) = (&mut self.now[..k], &self.turn[..k]);
        let shapes = Shapes {
            modes,
            stride,
            span_length_m: l,
        };
        self.isa
            .run(|| shapes.rotate(now, turn, sin, sin_t, dsin_t));
    }

    /// Row length of the mode-major shapes: the points and room to read a full lane group from
    /// any of them.
    fn stride(&self) -> usize {
        self.len() + LANES
    }

    /// The points standing on span `j`: consecutive, as the points are ordered along the car.
    pub(super) fn on_span(&self, j: usize) -> std::ops::Range<usize> {
        let first = self.span.iter().position(|&s| s == Some(j)).unwrap_or(0);
        let count = self.span[first..]
            .iter()
            .take_while(|&&s| s == Some(j))
            .count();
        first..first + count
    }

    /// sin(nπξ/L) and (nπ/L)·cos(nπξ/L) of mode n (0-based) at every point, and [`LANES`]
    /// values of padding after the last.
    pub(super) fn shapes_of_mode(&self, n: usize) -> (&[f64], &[f64]) {
        let stride = self.stride();
        (
            &self.sin_t[n * stride..(n + 1) * stride],
            &self.dsin_t[n * stride..(n + 1) * stride],
        )
    }

    pub(super) fn shape(&self, p: usize) -> &[f64] {
        &self.sin[p * self.modes..(p + 1) * self.modes]
    }
}

/// The mode shapes' layout, for [`Shapes::rotate`].
struct Shapes {
    modes: usize,
    stride: usize,
    span_length_m: f64,
}

impl Shapes {
    /// From each point's (sin θ, cos θ) in `turn`: sin nθ into `sin` (point-major) and `sin_t`,
    /// (nπ/L) cos nθ into `dsin_t` (mode-major), by rotation.
    #[inline(always)]
    fn rotate(
        &self,
        now: &mut [(f64, f64)],
        turn: &[(f64, f64)],
        sin: &mut [f64],
        sin_t: &mut [f64],
        dsin_t: &mut [f64],
    ) {
        let (k, modes, stride) = (turn.len(), self.modes, self.stride);
        now.copy_from_slice(turn);
        for n in 0..modes {
            let scale = (n + 1) as f64 * PI / self.span_length_m;
            let (st, dt) = (
                &mut sin_t[n * stride..][..k],
                &mut dsin_t[n * stride..][..k],
            );
            for p in 0..k {
                let ((s, c), (s1, c1)) = (now[p], turn[p]);
                st[p] = s;
                dt[p] = scale * c;
                now[p] = (s * c1 + c * s1, c * c1 - s * s1);
            }
        }
        for p in 0..k {
            for n in 0..modes {
                sin[p * modes + n] = sin_t[n * stride + p];
            }
        }
    }
}
