//! The guideway: N simply supported Bernoulli–Euler spans, n modes each way (Eqs. 37–41).
//!
//! Vertical: u_z,j(x,t) = Σ q_z,jn(t) sin(nπx/L), positive up (the gap of Eq. 10 closes as the
//! rail rises). Lateral: u_y,j = U_ps,j + Σ q_y,jn sin(nπx/L), with the pseudo-static part
//! U_ps,j = u_j0 + (u_jL − u_j0)·x/L following the two supports (Eq. 37). The modal equations,
//! per unit mass, are q̈ + (c/m) q̇ + ω_n² q = (2/(mL)) Σ F_k sin(nπξ_k/L) − (2/(nπ))(Π̈ + (c/m)Π̇)
//! with Π = u_j0 − u_jL cos nπ (Eq. 39 divided by m; the lateral forcing term is re-derived by
//! Galerkin projection in docs/MODEL.md). Vertical spans have no support motion.
//!
//! A step runs in three stages so the solver can iterate on the magnet forces only:
//! [`Guideway::predict`] moves every span with everything but the magnet forces,
//! [`Guideway::apply_forces`] adds the (current guess of the) magnet forces to the loaded spans —
//! the new displacement is linear in them — and [`Guideway::commit`] updates rates and state.

use crate::excitation::ground_motion::{GroundMotion, GroundSample};
use crate::newmark::{Newmark, Oscillator};
use maglev_shared::params::GuidewayParams;
use maglev_shared::scenario::WaveSpeed;
use std::f64::consts::PI;

/// Bending direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Vertical,
    Lateral,
}

/// One direction's modal coordinates of all spans, indexed `span * modes + (n − 1)`.
#[derive(Debug, Clone)]
struct ModalSet {
    osc: Vec<Oscillator>,
    q: Vec<f64>,
    v: Vec<f64>,
    a: Vec<f64>,
    /// Displacement at the end of the step being computed.
    q_new: Vec<f64>,
    /// `q_new` of the loaded spans before magnet forces, one block of `modes` per loaded span.
    q_free: Vec<f64>,
}

impl ModalSet {
    fn new(spans: usize, modes: usize, osc: Vec<Oscillator>) -> Self {
        let len = spans * modes;
        Self {
            osc,
            q: vec![0.0; len],
            v: vec![0.0; len],
            a: vec![0.0; len],
            q_new: vec![0.0; len],
            q_free: Vec::with_capacity(modes * 4),
        }
    }
}

/// Where a set of moving points (the magnets) stand at the end of the step: which span, and the
/// mode shapes there. Built once per step; the same stations serve both directions.
#[derive(Debug, Clone)]
pub struct Stations {
    modes: usize,
    /// Span index of each point, or `None` off the guideway (approach or exit, rigid ground).
    pub span: Vec<Option<usize>>,
    /// Position along the guideway (m) and within its span (m).
    pub x: Vec<f64>,
    pub xi: Vec<f64>,
    /// sin(nπξ/L) and (nπ/L)·cos(nπξ/L), `point * modes + (n − 1)`.
    sin: Vec<f64>,
    dsin: Vec<f64>,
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
            dsin: vec![0.0; points * modes],
            loaded: Vec::with_capacity(points + 1),
        }
    }

    pub fn len(&self) -> usize {
        self.span.len()
    }

    pub fn is_empty(&self) -> bool {
        self.span.is_empty()
    }

    /// Places the points at `x` (m along the guideway). A point exactly on an interior support
    /// belongs to the span it is entering.
    pub fn place(&mut self, g: &GuidewayParams, x: impl Iterator<Item = f64>) {
        let l = g.span_length_m;
        let total = g.length_m();
        self.loaded.clear();
        for (p, xp) in x.enumerate() {
            self.x[p] = xp;
            let span = if (0.0..total).contains(&xp) {
                Some(((xp / l) as usize).min(g.spans - 1))
            } else {
                None
            };
            self.span[p] = span;
            let row = p * self.modes..(p + 1) * self.modes;
            match span {
                Some(j) => {
                    let xi = xp - j as f64 * l;
                    self.xi[p] = xi;
                    // sin(nθ), cos(nθ) by rotation: deterministic and cheaper than n calls.
                    let theta = PI * xi / l;
                    let (s1, c1) = theta.sin_cos();
                    let (mut s, mut c) = (s1, c1);
                    for (n, (sv, dv)) in self.sin[row.clone()]
                        .iter_mut()
                        .zip(&mut self.dsin[row])
                        .enumerate()
                    {
                        *sv = s;
                        *dv = (n + 1) as f64 * PI / l * c;
                        (s, c) = (s * c1 + c * s1, c * c1 - s * s1);
                    }
                    if !self.loaded.contains(&j) {
                        self.loaded.push(j);
                    }
                }
                None => {
                    self.xi[p] = 0.0;
                    self.sin[row.clone()].fill(0.0);
                    self.dsin[row].fill(0.0);
                }
            }
        }
        self.loaded.sort_unstable();
    }

    fn shape(&self, p: usize) -> &[f64] {
        &self.sin[p * self.modes..(p + 1) * self.modes]
    }

    fn slope(&self, p: usize) -> &[f64] {
        &self.dsin[p * self.modes..(p + 1) * self.modes]
    }
}

/// Motion of the rail at a station: displacement, its total time derivative along the moving
/// point (∂u/∂t + v ∂u/∂x) and acceleration (∂²u/∂t², for output).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct RailMotion {
    pub disp_m: f64,
    pub rate_m_per_s: f64,
}

/// Midspan response of one span.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Midspan {
    pub uz: f64,
    pub az: f64,
    /// Total lateral displacement and acceleration (pseudo-static + dynamic).
    pub uy: f64,
    pub ay: f64,
    /// Lateral displacement relative to the chord between the supports (the dynamic part).
    pub uy_rel: f64,
}

#[derive(Debug, Clone)]
pub struct Guideway {
    pub params: GuidewayParams,
    pub modes: usize,
    /// With a rigid guideway only the supports' motion remains.
    pub rigid: bool,
    nm: Newmark,
    vert: ModalSet,
    lat: ModalSet,
    /// Ground motion at each of the N + 1 supports at the end of the step.
    support: Vec<GroundSample>,
    /// 2/(nπ) for the lateral pseudo-static forcing.
    ps_factor: Vec<f64>,
    /// sin(nπ/2) for midspan values.
    mid_shape: Vec<f64>,
    /// Spans 0..this have carried a magnet; the rest are still exactly at rest vertically.
    vertical_reached: usize,
}

impl Guideway {
    pub fn new(params: GuidewayParams, modes: usize, nm: Newmark, rigid: bool) -> Self {
        let c = params.damping_per_m / params.mass_per_m;
        let osc = |omega: fn(&GuidewayParams, usize) -> f64| -> Vec<Oscillator> {
            (1..=modes)
                .map(|n| Oscillator::new(&nm, c, omega(&params, n).powi(2)))
                .collect()
        };
        let spans = if rigid { 0 } else { params.spans };
        Self {
            params,
            modes,
            rigid,
            nm,
            vert: ModalSet::new(spans, modes, osc(GuidewayParams::omega_vertical)),
            lat: ModalSet::new(spans, modes, osc(GuidewayParams::omega_lateral)),
            support: vec![GroundSample::default(); params.spans + 1],
            ps_factor: (1..=modes).map(|n| 2.0 / (n as f64 * PI)).collect(),
            mid_shape: (1..=modes)
                .map(|n| match n % 4 {
                    1 => 1.0,
                    3 => -1.0,
                    _ => 0.0,
                })
                .collect(),
            vertical_reached: 0,
        }
    }

    fn set(&self, dir: Direction) -> &ModalSet {
        match dir {
            Direction::Vertical => &self.vert,
            Direction::Lateral => &self.lat,
        }
    }

    /// Samples the ground at every support for time `t` (the end of the step), with support s
    /// lagging by s·L/v_s.
    pub fn set_support_motion(&mut self, ground: &GroundMotion, wave: WaveSpeed, t: f64) {
        let l = self.params.span_length_m;
        for (s, g) in self.support.iter_mut().enumerate() {
            *g = ground.sample(t - wave.delay_s(s as f64 * l));
        }
    }

    pub fn support_motion(&self, s: usize) -> GroundSample {
        self.support[s]
    }

    /// Stage 1: every span's end-of-step displacement under all loads but the magnets'. Spans
    /// that carry no magnet are final after this and are committed at once (one pass over the
    /// memory instead of two); spans never yet loaded vertically are exactly at rest and skipped.
    pub fn predict(&mut self, stations: &Stations) {
        if self.rigid {
            return;
        }
        let nm = self.nm;
        let modes = self.modes;
        let c = self.params.damping_per_m / self.params.mass_per_m;
        for &j in &stations.loaded {
            self.vertical_reached = self.vertical_reached.max(j + 1);
        }
        for (set, seismic) in [(&mut self.vert, false), (&mut self.lat, true)] {
            let spans = if seismic {
                self.params.spans
            } else {
                self.vertical_reached
            };
            let mut loaded = stations.loaded.iter().peekable();
            set.q_free.clear();
            for j in 0..spans {
                let (odd, even) = if seismic {
                    let (g0, gl) = (self.support[j], self.support[j + 1]);
                    (
                        g0.acc_m_per_s2 + gl.acc_m_per_s2 + c * (g0.vel_m_per_s + gl.vel_m_per_s),
                        g0.acc_m_per_s2 - gl.acc_m_per_s2 + c * (g0.vel_m_per_s - gl.vel_m_per_s),
                    )
                } else {
                    (0.0, 0.0)
                };
                let is_loaded = loaded.next_if_eq(&&j).is_some();
                let block = j * modes..(j + 1) * modes;
                // Π = u0 − uL cos nπ: u0 + uL for odd n (index even), u0 − uL for even n.
                let forcing = self
                    .ps_factor
                    .iter()
                    .enumerate()
                    .map(|(n, p)| -p * if n % 2 == 0 { odd } else { even });
                let state = set.osc.iter().zip(forcing).zip(
                    set.q[block.clone()]
                        .iter_mut()
                        .zip(&mut set.v[block.clone()])
                        .zip(&mut set.a[block.clone()]),
                );
                if is_loaded {
                    for (((osc, f), ((q, v), a)), q_new) in state.zip(&mut set.q_new[block.clone()])
                    {
                        *q_new = (f + osc.memory(&nm, *q, *v, *a)) * osc.inv_k_eff;
                    }
                } else {
                    for ((osc, f), ((q, v), a)) in state {
                        let q_new = (f + osc.memory(&nm, *q, *v, *a)) * osc.inv_k_eff;
                        let (v_new, a_new) = nm.rates(*q, *v, *a, q_new);
                        *q = q_new;
                        *v = v_new;
                        *a = a_new;
                    }
                }
                if is_loaded {
                    set.q_free.extend_from_slice(&set.q_new[block]);
                }
            }
        }
    }

    /// Stage 2: sets the loaded spans' end-of-step displacement for point forces `force_n` (N,
    /// positive in the direction's positive sense) at the stations.
    pub fn apply_forces(&mut self, dir: Direction, stations: &Stations, force_n: &[f64]) {
        if self.rigid {
            return;
        }
        let modes = self.modes;
        let scale = 2.0 / (self.params.mass_per_m * self.params.span_length_m);
        let set = match dir {
            Direction::Vertical => &mut self.vert,
            Direction::Lateral => &mut self.lat,
        };
        for (slot, &j) in stations.loaded.iter().enumerate() {
            let base = j * modes;
            set.q_new[base..base + modes]
                .copy_from_slice(&set.q_free[slot * modes..(slot + 1) * modes]);
            for (p, &f) in force_n.iter().enumerate() {
                if stations.span[p] != Some(j) {
                    continue;
                }
                let fs = f * scale;
                for (n, s) in stations.shape(p).iter().enumerate() {
                    set.q_new[base + n] += fs * s * set.osc[n].inv_k_eff;
                }
            }
        }
    }

    /// Rail displacement and its rate along a point moving at `speed`, at the end of the step
    /// being computed (from the current `q_new`), for station `p`. Lateral includes the supports'
    /// motion; off the guideway the rail follows the nearest abutment.
    pub fn rail_at(&self, dir: Direction, stations: &Stations, p: usize, speed: f64) -> RailMotion {
        let l = self.params.span_length_m;
        let mut m = RailMotion::default();
        let span = stations.span[p];
        if dir == Direction::Lateral {
            let (s0, s1, frac) = match span {
                Some(j) => (j, j + 1, stations.xi[p] / l),
                None if stations.x[p] < 0.0 => (0, 0, 0.0),
                None => (self.params.spans, self.params.spans, 0.0),
            };
            let (g0, g1) = (self.support[s0], self.support[s1]);
            m.disp_m = g0.disp_m + (g1.disp_m - g0.disp_m) * frac;
            m.rate_m_per_s = g0.vel_m_per_s
                + (g1.vel_m_per_s - g0.vel_m_per_s) * frac
                + speed * (g1.disp_m - g0.disp_m) / l;
        }
        if let (Some(j), false) = (span, self.rigid) {
            let set = self.set(dir);
            let base = j * self.modes;
            let (mut u, mut ut, mut ux) = (0.0, 0.0, 0.0);
            let block = base..base + self.modes;
            let state = set.q_new[block.clone()]
                .iter()
                .zip(&set.q[block.clone()])
                .zip(&set.v[block.clone()])
                .zip(&set.a[block]);
            for ((((&q_new, &q), &v), &a), (&s, &ds)) in
                state.zip(stations.shape(p).iter().zip(stations.slope(p)))
            {
                u += q_new * s;
                ux += q_new * ds;
                // Modal velocity at the end of the step from the Newmark rule.
                ut += self.nm.rates(q, v, a, q_new).0 * s;
            }
            m.disp_m += u;
            m.rate_m_per_s += ut + speed * ux;
        }
        m
    }

    /// Stage 3: rates and state at the end of the step of the loaded spans (the others were
    /// committed by [`Guideway::predict`]).
    pub fn commit(&mut self, stations: &Stations) {
        if self.rigid {
            return;
        }
        let nm = self.nm;
        for set in [&mut self.vert, &mut self.lat] {
            for &j in &stations.loaded {
                for i in j * self.modes..(j + 1) * self.modes {
                    let (v, a) = nm.rates(set.q[i], set.v[i], set.a[i], set.q_new[i]);
                    set.q[i] = set.q_new[i];
                    set.v[i] = v;
                    set.a[i] = a;
                }
            }
        }
    }

    /// Midspan response of span `j` (0-based) at the last committed step.
    pub fn midspan(&self, j: usize) -> Midspan {
        let (g0, gl) = (self.support[j], self.support[j + 1]);
        let mut m = Midspan {
            uy: 0.5 * (g0.disp_m + gl.disp_m),
            ay: 0.5 * (g0.acc_m_per_s2 + gl.acc_m_per_s2),
            ..Midspan::default()
        };
        if self.rigid {
            return m;
        }
        let base = j * self.modes;
        // Even modes vanish at midspan: step over them.
        for n in (0..self.modes).step_by(2) {
            let s = self.mid_shape[n];
            m.uz += s * self.vert.q[base + n];
            m.az += s * self.vert.a[base + n];
            m.uy_rel += s * self.lat.q[base + n];
            m.ay += s * self.lat.a[base + n];
        }
        m.uy += m.uy_rel;
        m
    }

    /// Modal displacement q_jn (n 1-based) of the last committed step, for checks.
    pub fn modal_displacement(&self, dir: Direction, span: usize, mode: usize) -> f64 {
        self.set(dir).q[span * self.modes + mode - 1]
    }

    /// Displacement of span `j` at `xi` (m from its left support), total for lateral, for checks.
    pub fn displacement_at(&self, dir: Direction, j: usize, xi: f64) -> f64 {
        let l = self.params.span_length_m;
        let mut u = match dir {
            Direction::Vertical => 0.0,
            Direction::Lateral => {
                let (g0, gl) = (self.support[j], self.support[j + 1]);
                g0.disp_m + (gl.disp_m - g0.disp_m) * xi / l
            }
        };
        if !self.rigid {
            let set = self.set(dir);
            for n in 0..self.modes {
                u += set.q[j * self.modes + n] * ((n + 1) as f64 * PI * xi / l).sin();
            }
        }
        u
    }
}
