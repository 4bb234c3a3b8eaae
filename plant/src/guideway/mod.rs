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

mod modal;
mod stations;

pub use modal::Isa;
pub use stations::Stations;
use stations::LANES;

use crate::excitation::ground_motion::{GroundMotion, GroundSample};
use crate::newmark::Newmark;
use maglev_shared::params::GuidewayParams;
use maglev_shared::scenario::WaveSpeed;
use modal::ModalSet;
use std::f64::consts::PI;

/// Bending direction.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    Vertical,
    Lateral,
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

/// What is known of a span's vertical motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Vertical {
    /// No magnet has reached it: exactly at rest, not stepped.
    AtRest,
    /// Stepped every period.
    Moving,
    /// Behind the car and vibrating freely, with no midspan value it can still reach above the
    /// peaks it has shown: no longer stepped (see [`Guideway::retire_spent_spans`]).
    Retired,
}

/// What is known of a span's lateral motion. Spans the car is not on move only with the ground,
/// which is known in advance: that motion is computed off the real-time loop (before the run up
/// to the car's arrival, after it from when the car has left), since nothing in the loop reads it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Lateral {
    /// The car has not reached it: computed before the run up to the step before it arrives
    /// ([`Guideway::prepare`]), not stepped until then.
    Ahead,
    /// Stepped every period: under the car, or watched.
    Live,
    /// Behind the car from step `since` (its state is that step's); the rest is computed when
    /// the maxima are asked for ([`Guideway::deferred_peaks`]).
    Behind { since: u64 },
}

/// Peaks of |u_y|, |u_y,rel| and |ü_y| at midspan.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LateralPeaks {
    pub uy: f64,
    pub uy_rel: f64,
    pub ay: f64,
}

impl LateralPeaks {
    fn add(&mut self, (uy, uy_rel, ay): (f64, f64, f64)) {
        self.merge(&LateralPeaks { uy, uy_rel, ay });
    }

    fn merge(&mut self, other: &LateralPeaks) {
        self.uy = self.uy.max(other.uy.abs());
        self.uy_rel = self.uy_rel.max(other.uy_rel.abs());
        self.ay = self.ay.max(other.ay.abs());
    }
}

/// A span's motion before the car arrives, computed by [`Guideway::prepare`]: its state is that
/// of step `until`, and `peaks` its midspan peaks over steps 0..=until.
#[derive(Debug, Clone, Copy, Default)]
struct AheadRun {
    until: u64,
    peaks: LateralPeaks,
}

#[derive(Debug, Clone)]
pub struct Guideway {
    pub params: GuidewayParams,
    pub modes: usize,
    /// With a rigid guideway only the supports' motion remains.
    pub rigid: bool,
    nm: Newmark,
    isa: Isa,
    vert: ModalSet,
    lat: ModalSet,
    /// Ground motion at each of the N + 1 supports at the end of the step.
    support: Vec<GroundSample>,
    /// −2/(nπ) for the lateral pseudo-static forcing.
    neg_ps_factor: Vec<f64>,
    /// sin(nπ/2) for midspan values.
    mid_shape: Vec<f64>,
    /// Scratch: one span's modal forces; and no force at all (−0.0, what a zero support motion
    /// gives, so that the sums come out the same to the bit).
    force: Vec<f64>,
    silence: Vec<f64>,
    vertical: Vec<Vertical>,
    /// Peaks of |u_z| and |ü_z| at midspan of the moving spans so far.
    vertical_peak: Vec<(f64, f64)>,
    /// Spans whose midspan histories are read every step (never retired, always live).
    watched: Vec<bool>,
    retire: bool,
    defer: bool,
    lateral: Vec<Lateral>,
    ahead: Vec<AheadRun>,
    /// Spans with a value at midspan this step: lateral live or vertical moving, ascending.
    in_view: Vec<usize>,
    /// Scratch: the spans a step touches, those in view and those loaded, ascending.
    active: Vec<usize>,
    /// Steps committed.
    step: u64,
}

impl Guideway {
    pub fn new(params: GuidewayParams, modes: usize, nm: Newmark, rigid: bool) -> Self {
        let c = params.damping_per_m / params.mass_per_m;
        let omega =
            |w: fn(&GuidewayParams, usize) -> f64| (1..=modes).map(|n| w(&params, n)).collect();
        let spans = if rigid { 0 } else { params.spans };
        Self {
            params,
            modes,
            rigid,
            nm,
            isa: Isa::detect(),
            vert: ModalSet::new(&nm, spans, c, omega(GuidewayParams::omega_vertical)),
            lat: ModalSet::new(&nm, spans, c, omega(GuidewayParams::omega_lateral)),
            support: vec![GroundSample::default(); params.spans + 1],
            neg_ps_factor: (1..=modes).map(|n| -(2.0 / (n as f64 * PI))).collect(),
            mid_shape: (1..=modes)
                .map(|n| match n % 4 {
                    1 => 1.0,
                    3 => -1.0,
                    _ => 0.0,
                })
                .collect(),
            force: vec![0.0; modes],
            silence: vec![-0.0; modes],
            vertical: vec![Vertical::AtRest; params.spans],
            vertical_peak: vec![(0.0, 0.0); params.spans],
            watched: vec![false; params.spans],
            retire: true,
            defer: true,
            lateral: vec![Lateral::Live; params.spans],
            ahead: vec![AheadRun::default(); params.spans],
            in_view: (0..params.spans).collect(),
            active: Vec::with_capacity(params.spans),
            step: 0,
        }
    }

    /// Computes the spans' lateral motion ahead of the car before the run: span j's up to the
    /// step before `entry[j]`, the first step it carries a magnet (or to `steps`, the run's
    /// length, if none reaches it), so that the loop steps only the spans under the car and
    /// those watched. Call once, before the first step, with the excitation the steps will see.
    pub fn prepare(&mut self, ground: &GroundMotion, wave: WaveSpeed, entry: &[u64], steps: u64) {
        if self.rigid || self.step != 0 || !self.defer {
            return;
        }
        let spans = self.params.spans;
        for (j, &e) in entry.iter().enumerate().take(spans) {
            if self.watched[j] {
                continue;
            }
            let until = e.saturating_sub(1).min(steps);
            let mut run = AheadRun::default();
            let mut state = ModalSet::rest(self.modes);
            self.run_lateral(j, ground, wave, 0, until, &mut state, &mut run.peaks);
            run.until = until;
            self.lat.set_state(j, &state);
            self.ahead[j] = run;
            self.lateral[j] = Lateral::Ahead;
        }
        self.rebuild_view();
    }

    /// Steps span `j`'s lateral modes, from `state` at step `from`, to step `to` under the ground
    /// alone, adding each step's midspan values (and step `from`'s, if it is 0) to `peaks`.
    #[allow(clippy::too_many_arguments)]
    fn run_lateral(
        &self,
        j: usize,
        ground: &GroundMotion,
        wave: WaveSpeed,
        from: u64,
        to: u64,
        [q, v, a]: &mut [Vec<f64>; 3],
        peaks: &mut LateralPeaks,
    ) {
        let l = self.params.span_length_m;
        let (d0, d1) = (wave.delay_s(j as f64 * l), wave.delay_s((j + 1) as f64 * l));
        let supports = |k: u64| {
            let t = k as f64 * self.nm.dt;
            (ground.sample(t - d0), ground.sample(t - d1))
        };
        if from == 0 {
            let (g0, gl) = supports(0);
            peaks.add(self.lateral_midspan(g0, gl, q, a));
        }
        let mut f = vec![0.0; self.modes];
        for k in from + 1..=to {
            let (g0, gl) = supports(k);
            self.lateral_forcing(g0, gl, &mut f);
            let lat = &self.lat;
            modal::advance(self.isa, &self.nm, lat.c, &lat.inv_k_eff, &f, q, v, a);
            peaks.add(self.lateral_midspan(g0, gl, q, a));
        }
    }

    /// The lateral modal forces of the supports' motion on a span (Eq. 39's last term).
    fn lateral_forcing(&self, g0: GroundSample, gl: GroundSample, f: &mut [f64]) {
        let c = self.lat.c;
        let odd = g0.acc_m_per_s2 + gl.acc_m_per_s2 + c * (g0.vel_m_per_s + gl.vel_m_per_s);
        let even = g0.acc_m_per_s2 - gl.acc_m_per_s2 + c * (g0.vel_m_per_s - gl.vel_m_per_s);
        // Π = u0 − uL cos nπ: u0 + uL for odd n (index even), u0 − uL for even n.
        for (n, (f, p)) in f.iter_mut().zip(&self.neg_ps_factor).enumerate() {
            *f = p * if n % 2 == 0 { odd } else { even };
        }
    }

    /// Lateral (u_y, u_y,rel, ü_y) at midspan of a span with supports `g0`, `gl` and modal
    /// displacements and accelerations `q`, `a`.
    fn lateral_midspan(
        &self,
        g0: GroundSample,
        gl: GroundSample,
        q: &[f64],
        a: &[f64],
    ) -> (f64, f64, f64) {
        let chord = 0.5 * (g0.disp_m + gl.disp_m);
        let mut ay = 0.5 * (g0.acc_m_per_s2 + gl.acc_m_per_s2);
        if self.rigid {
            return (chord, 0.0, ay);
        }
        let mut uy_rel = 0.0;
        // Even modes vanish at midspan: step over them.
        for n in (0..self.modes).step_by(2) {
            let s = self.mid_shape[n];
            uy_rel += s * q[n];
            ay += s * a[n];
        }
        (chord + uy_rel, uy_rel, ay)
    }

    /// The lateral midspan peaks of every span over the stretches the loop did not step (before
    /// the car came, after it left), up to the last committed step; zero for the others (their
    /// every step was in view). What [`crate::observe::Observer`] adds to what it saw.
    pub fn deferred_peaks(&self, ground: &GroundMotion, wave: WaveSpeed) -> Vec<LateralPeaks> {
        let end = self.step;
        if self.rigid {
            return vec![LateralPeaks::default(); self.params.spans];
        }
        (0..self.lateral.len())
            .map(|j| {
                let run = self.ahead[j];
                let mut peaks = LateralPeaks::default();
                let from = match self.lateral[j] {
                    Lateral::Live => None,
                    // Stopped before the car came: from rest again, to the run's end.
                    Lateral::Ahead if end < run.until => Some((0, ModalSet::rest(self.modes))),
                    // Not reached by the run's end, or left behind: on from the state kept.
                    Lateral::Ahead => Some((run.until, self.lat.state_of(j))),
                    Lateral::Behind { since } => Some((since, self.lat.state_of(j))),
                };
                if let Some((from, mut state)) = from {
                    self.run_lateral(j, ground, wave, from, end, &mut state, &mut peaks);
                }
                // The stretch before the car, when the run saw it whole.
                if self.lateral[j] != Lateral::Ahead || end >= run.until {
                    peaks.merge(&run.peaks);
                }
                peaks
            })
            .collect()
    }

    /// The spans with a value at midspan at the last committed step (lateral live or vertical
    /// moving); the others' midspan values are NaN (computed apart, or final).
    pub fn spans_in_view(&self) -> &[usize] {
        &self.in_view
    }

    fn shows(&self, j: usize) -> bool {
        self.lateral[j] == Lateral::Live || self.vertical[j] == Vertical::Moving
    }

    /// `in_view` from every span's state.
    fn rebuild_view(&mut self) {
        self.in_view = (0..self.lateral.len()).filter(|&j| self.shows(j)).collect();
    }

    /// `active`: the spans in view and those `stations` load. A span only comes into view by
    /// being loaded, so a step need look at no other.
    fn gather_active(&mut self, stations: &Stations) {
        self.active.clear();
        self.active.extend_from_slice(&self.in_view);
        for &j in &stations.loaded {
            if !self.in_view.contains(&j) {
                self.active.push(j);
            }
        }
        self.active.sort_unstable();
    }

    /// Span `j` (0-based) will be read every step (a recorded midspan): keep stepping it.
    pub fn watch(&mut self, j: usize) {
        if let Some(w) = self.watched.get_mut(j) {
            *w = true;
        }
    }

    /// Steps every span in the loop, all the run (for the check that the shortcuts change
    /// nothing): none retired, none computed apart. Before the first step only.
    pub fn keep_every_span(&mut self) {
        assert_eq!(self.step, 0, "keep_every_span after the run started");
        self.retire = false;
        self.defer = false;
        for j in 0..self.lateral.len() {
            if self.lateral[j] == Lateral::Ahead {
                self.lat.set_state(j, &ModalSet::rest(self.modes));
                self.lateral[j] = Lateral::Live;
                self.ahead[j] = AheadRun::default();
            }
        }
        self.rebuild_view();
    }

    /// Spans whose lateral motion is computed apart from the loop at this step (ahead of the car
    /// or behind it).
    pub fn spans_apart(&self) -> usize {
        self.lateral.iter().filter(|&&l| l != Lateral::Live).count()
    }

    /// Runs the kernels with the baseline instruction set (for the check that every one agrees).
    pub fn use_baseline_isa(&mut self) {
        self.isa = Isa::baseline();
    }

    /// Spans no longer stepped vertically (their maxima are final).
    pub fn retired_spans(&self) -> usize {
        self.vertical
            .iter()
            .filter(|&&p| p == Vertical::Retired)
            .count()
    }

    fn set(&self, dir: Direction) -> &ModalSet {
        match dir {
            Direction::Vertical => &self.vert,
            Direction::Lateral => &self.lat,
        }
    }

    /// Samples the ground for time `t` (the end of the step), with support s lagging by s·L/v_s,
    /// at the supports the step reads: those of the spans stepped (live, or loaded at
    /// `stations`) and the two abutments.
    pub fn set_support_motion(
        &mut self,
        ground: &GroundMotion,
        wave: WaveSpeed,
        t: f64,
        stations: &Stations,
    ) {
        let l = self.params.span_length_m;
        let spans = self.params.spans;
        self.gather_active(stations);
        let mut next = 0;
        let mut sample = |support: &mut [GroundSample], s: usize| {
            if s >= next {
                support[s] = ground.sample(t - wave.delay_s(s as f64 * l));
                next = s + 1;
            }
        };
        sample(&mut self.support, 0);
        for &j in &self.active {
            sample(&mut self.support, j);
            sample(&mut self.support, j + 1);
        }
        sample(&mut self.support, spans);
    }

    /// Ground motion at support `s` at the last step, if the step read it (see
    /// [`Guideway::set_support_motion`]; always for the abutments and a watched span's).
    pub fn support_motion(&self, s: usize) -> GroundSample {
        self.support[s]
    }

    /// Stage 1: every span's end-of-step displacement under all loads but the magnets'. Spans
    /// that carry no magnet are final after this and are committed at once (one pass over the
    /// memory instead of two); spans at rest or retired vertically are not stepped.
    pub fn predict(&mut self, stations: &Stations) {
        if self.rigid {
            return;
        }
        let (nm, isa) = (self.nm, self.isa);
        for &j in &stations.loaded {
            self.vertical[j] = Vertical::Moving;
        }
        self.gather_active(stations);
        let active = std::mem::take(&mut self.active);
        let mut loaded = stations.loaded.iter().peekable();
        self.lat.q_free.clear();
        let mut force = std::mem::take(&mut self.force);
        for &j in &active {
            let is_loaded = loaded.next_if_eq(&&j).is_some();
            if !is_loaded && self.lateral[j] != Lateral::Live {
                continue;
            }
            self.lateral_forcing(self.support[j], self.support[j + 1], &mut force);
            if is_loaded {
                self.lateral[j] = Lateral::Live;
                self.lat.predict(isa, &nm, j, &force);
                let b = self.lat.block(j);
                self.lat.q_free.extend_from_slice(&self.lat.q_new[b]);
            } else {
                self.lat.advance(isa, &nm, j, &force);
            }
        }
        self.force = force;
        let mut loaded = stations.loaded.iter().peekable();
        self.vert.q_free.clear();
        for &j in &active {
            if loaded.next_if_eq(&&j).is_some() {
                self.vert.predict(isa, &nm, j, &self.silence);
                let b = self.vert.block(j);
                self.vert.q_free.extend_from_slice(&self.vert.q_new[b]);
            } else if self.vertical[j] == Vertical::Moving {
                self.vert.advance(isa, &nm, j, &self.silence);
            }
        }
        self.active = active;
    }

    /// Stage 2: sets the loaded spans' end-of-step displacement for point forces `force_n` (N,
    /// positive in the direction's positive sense) at the stations.
    pub fn apply_forces(&mut self, dir: Direction, stations: &Stations, force_n: &[f64]) {
        if self.rigid {
            return;
        }
        let scale = 2.0 / (self.params.mass_per_m * self.params.span_length_m);
        let set = match dir {
            Direction::Vertical => &mut self.vert,
            Direction::Lateral => &mut self.lat,
        };
        self.isa.run(|| add_forces(set, stations, force_n, scale));
    }

    /// Rail displacement and its rate along the points moving at `speed`, at the end of the
    /// step being computed (from the current `q_new`), at every station, into `out`. Lateral
    /// includes the supports' motion; off the guideway the rail follows the nearest abutment.
    pub fn rails(&self, dir: Direction, stations: &Stations, speed: f64, out: &mut [RailMotion]) {
        let l = self.params.span_length_m;
        for (p, m) in out.iter_mut().enumerate().take(stations.len()) {
            *m = RailMotion::default();
            if dir == Direction::Lateral {
                let (s0, s1, frac) = match stations.span[p] {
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
        }
        if self.rigid {
            return;
        }
        let set = self.set(dir);
        let nm = self.nm;
        self.isa
            .run(|| add_modal_rails(set, &nm, stations, speed, out));
    }

    /// Stage 3: rates and state at the end of the step of the loaded spans (the others were
    /// committed by [`Guideway::predict`]); then the spent spans are retired.
    pub fn commit(&mut self, stations: &Stations) {
        self.step += 1;
        if self.rigid {
            return;
        }
        let nm = self.nm;
        for set in [&mut self.vert, &mut self.lat] {
            for &j in &stations.loaded {
                set.commit(&nm, j);
            }
        }
        self.retire_spent_spans(stations);
    }

    /// Follows the vertical midspan peaks of the moving spans and stops stepping those behind
    /// the car that can never again exceed them: vibrating freely (no magnet will come back —
    /// the car only goes forward — and nothing else loads a span vertically), a span's modal
    /// energy only decays (`ModalSet::free_bound`), so once the bound on its midspan
    /// displacement and acceleration is below the peaks it has shown, its maxima are final and
    /// nothing else reads it (watched spans, the recorded ones, are never retired). The
    /// summary comes out the same to the bit (`plant/tests/guideway.rs`); only the free decay
    /// of spans nobody looks at is not computed.
    fn retire_spent_spans(&mut self, stations: &Stations) {
        let rear = stations.x.iter().copied().fold(f64::INFINITY, f64::min);
        let behind = if rear.is_finite() && rear >= 0.0 {
            ((rear / self.params.span_length_m) as usize).min(self.params.spans)
        } else {
            0
        };
        // The spans of this step (set by `predict`): only they can have changed.
        let active = std::mem::take(&mut self.active);
        for &j in active.iter().take_while(|&&j| j < behind) {
            if self.defer && !self.watched[j] && self.lateral[j] == Lateral::Live {
                self.lateral[j] = Lateral::Behind { since: self.step };
            }
        }
        for &j in &active {
            if self.vertical[j] != Vertical::Moving {
                continue;
            }
            let m = self.vertical_midspan(j);
            let peak = &mut self.vertical_peak[j];
            *peak = (peak.0.max(m.0.abs()), peak.1.max(m.1.abs()));
            if !self.retire || j >= behind || self.watched[j] {
                continue;
            }
            // A margin far above rounding's drift over any run.
            let (u, a) = self.vert.free_bound(j);
            let margin = 1.0 + 1e-6;
            if u * margin < peak.0 && a * margin < peak.1 {
                self.vertical[j] = Vertical::Retired;
            }
        }
        let mut view = std::mem::take(&mut self.in_view);
        view.clear();
        view.extend(active.iter().copied().filter(|&j| self.shows(j)));
        (self.in_view, self.active) = (view, active);
    }

    /// Vertical displacement and acceleration at midspan of span `j`, from its state.
    fn vertical_midspan(&self, j: usize) -> (f64, f64) {
        let base = j * self.modes;
        let (mut uz, mut az) = (0.0, 0.0);
        // Even modes vanish at midspan: step over them.
        for n in (0..self.modes).step_by(2) {
            let s = self.mid_shape[n];
            uz += s * self.vert.q[base + n];
            az += s * self.vert.a[base + n];
        }
        (uz, az)
    }

    /// Midspan response of span `j` (0-based) at the last committed step. Values not computed
    /// in the loop are NaN: u_z and ü_z of a span retired vertically (its maxima are final), the
    /// lateral ones of a span the car is not on (see [`Guideway::deferred_peaks`]); a watched
    /// span has them all.
    pub fn midspan(&self, j: usize) -> Midspan {
        let (g0, gl) = (self.support[j], self.support[j + 1]);
        let mut m = Midspan::default();
        (m.uy, m.uy_rel, m.ay) = match self.lateral.get(j) {
            Some(Lateral::Ahead | Lateral::Behind { .. }) => (f64::NAN, f64::NAN, f64::NAN),
            _ if self.rigid => self.lateral_midspan(g0, gl, &[], &[]),
            _ => {
                let b = self.lat.block(j);
                self.lateral_midspan(g0, gl, &self.lat.q[b.clone()], &self.lat.a[b])
            }
        };
        (m.uz, m.az) = match self.vertical.get(j) {
            Some(Vertical::Retired) => (f64::NAN, f64::NAN),
            Some(Vertical::Moving) => self.vertical_midspan(j),
            // At rest (or rigid): exactly zero, what the sums over zeros give.
            _ => (0.0, 0.0),
        };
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

/// Adds point forces `force_n` (N, times `scale` to modal force per unit mass) at the stations to
/// the loaded spans' free end-of-step displacement (Newmark's: linear in the forces).
#[inline(always)]
fn add_forces(set: &mut ModalSet, stations: &Stations, force_n: &[f64], scale: f64) {
    let modes = set.modes;
    for (slot, &j) in stations.loaded.iter().enumerate() {
        let block = set.block(j);
        let q_new = &mut set.q_new[block];
        q_new.copy_from_slice(&set.q_free[slot * modes..(slot + 1) * modes]);
        for p in stations.on_span(j) {
            let fs = force_n[p] * scale;
            for ((q, s), ik) in q_new.iter_mut().zip(stations.shape(p)).zip(&set.inv_k_eff) {
                *q += fs * s * ik;
            }
        }
    }
}

/// Adds the modes' part of the rail's displacement and rate at every station on the guideway to
/// `out`: Σ_n over the modes for the points of a span, LANES points at once — each point's sums
/// in the order of the modes, the points side by side in registers.
#[inline(always)]
fn add_modal_rails(
    set: &ModalSet,
    nm: &Newmark,
    stations: &Stations,
    speed: f64,
    out: &mut [RailMotion],
) {
    for &j in &stations.loaded {
        let points = stations.on_span(j);
        let b = set.block(j);
        let (q_new, q, v) = (&set.q_new[b.clone()], &set.q[b.clone()], &set.v[b]);
        for start in points.clone().step_by(LANES) {
            let (mut u, mut ut, mut ux) = ([0.0; LANES], [0.0; LANES], [0.0; LANES]);
            for n in 0..set.modes {
                let (sin, dsin) = stations.shapes_of_mode(n);
                let (sin, dsin) = (&sin[start..start + LANES], &dsin[start..start + LANES]);
                // Modal velocity at the end of the step from the Newmark rule.
                let (qn, vn) = (q_new[n], nm.velocity_from(q[n], v[n], q_new[n]));
                for i in 0..LANES {
                    u[i] += qn * sin[i];
                    ux[i] += qn * dsin[i];
                    ut[i] += vn * sin[i];
                }
            }
            for i in 0..LANES.min(points.end - start) {
                let m = &mut out[start + i];
                m.disp_m += u[i];
                m.rate_m_per_s += ut[i] + speed * ux[i];
            }
        }
    }
}
