//! Cost of one plant step (`Simulation::step`) as the model grows, and the loop rate it allows;
//! beside it the whole per-period work of the plant as the real-time loop does it: the step, the
//! observation and its time-history row copied into the spool (whose writer thread formats it,
//! into a sink here).
//!
//! Each case runs the real crossing (MG-2 by default, seismic input and irregularity on, control
//! law in the loop) and times every step with the monotonic clock; the law's own cost is timed
//! apart. Cases are interleaved round by round so that machine drift hits all alike.

use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::observe::Observer;
use maglev_plant_app::output::timeseries::CsvRows;
use maglev_plant_app::rig::spool::Spool;
use maglev_shared::params::{CarKind, ModelKind};
use maglev_shared::scenario::{Scenario, VehicleKind};
use serde::Serialize;
use std::time::Instant;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Case {
    pub model: ModelKind,
    /// The module car (`ems-modules/…`) or the rigid one (not written: earlier results' form).
    #[serde(skip_serializing_if = "is_rigid")]
    pub car: CarKind,
    pub magnets: usize,
    pub modes: usize,
    pub spans: usize,
}

fn is_rigid(c: &CarKind) -> bool {
    *c == CarKind::Rigid
}

impl Case {
    /// `K/modes/spans` for the paper's model (the keys of earlier results), `ems/K/modes/spans`
    /// for the EMS, `ems-modules/K/modes/spans` for the EMS on the module car.
    pub fn key(&self) -> String {
        let k = format!("{}/{}/{}", self.magnets, self.modes, self.spans);
        match self.model {
            ModelKind::Paper => k,
            ModelKind::Ems => format!("{}/{k}", self.name()),
        }
    }

    /// The model's name, `ems-modules` for the module car.
    pub fn name(&self) -> &'static str {
        match self.car {
            CarKind::Rigid => self.model.name(),
            CarKind::Modules => "ems-modules",
        }
    }
}

#[derive(Debug, Clone, Serialize)]
pub struct StepCost {
    pub case: Case,
    pub steps: usize,
    /// Where along the crossing the timed window started (fraction of the run).
    pub window_start: f64,
    pub mean_ns: f64,
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub max_ns: u64,
    /// Control law (all magnets) per period.
    pub law_mean_ns: f64,
    /// Highest loop rate at which the step alone takes at most half the period (Hz).
    pub rate_limit_hz: f64,
    /// The whole per-period work: step, observation, time-history row.
    pub period_work: Percentiles,
}

/// `plant_period_work_ns` of one case.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Percentiles {
    pub p50_ns: u64,
    pub p99_ns: u64,
    pub mean_ns: f64,
}

fn percentiles(v: &mut [u64]) -> Percentiles {
    let n = v.len();
    let mean_ns = v.iter().sum::<u64>() as f64 / n as f64;
    v.sort_unstable();
    Percentiles {
        p50_ns: v[(n - 1) / 2],
        p99_ns: v[((n - 1) as f64 * 0.99) as usize],
        mean_ns,
    }
}

struct Runner {
    case: Case,
    lp: ClosedLoop,
    observer: Observer,
    rows: Spool<CsvRows<std::io::Sink>>,
    step_ns: Vec<u64>,
    work_ns: Vec<u64>,
    law_ns: u64,
    window_start: f64,
}

impl Runner {
    fn new(case: Case) -> anyhow::Result<Self> {
        let scenario = Scenario {
            model: case.model,
            car: case.car,
            vehicle: VehicleKind::Mg2,
            magnets: Some(case.magnets),
            modes: case.modes,
            spans: case.spans,
            ..Scenario::default()
        };
        let lp = ClosedLoop::new(Model::build(&scenario)?)?;
        let observer = Observer::new(lp.sim(), Some(1));
        let layout = observer.layout();
        let csv = CsvRows::of(std::io::sink(), &layout)?;
        let rows = Spool::new(csv, layout.words(), "timeseries")?;
        Ok(Self {
            case,
            lp,
            observer,
            rows,
            step_ns: Vec::new(),
            work_ns: Vec::new(),
            law_ns: 0,
            window_start: 0.0,
        })
    }

    /// Runs `n` periods, restarting the crossing when it ends.
    fn run(&mut self, n: usize) -> anyhow::Result<()> {
        for _ in 0..n {
            if self.lp.finished() {
                *self = Runner {
                    step_ns: std::mem::take(&mut self.step_ns),
                    work_ns: std::mem::take(&mut self.work_ns),
                    law_ns: self.law_ns,
                    window_start: self.window_start,
                    ..Runner::new(self.case)?
                };
            }
            let t0 = Instant::now();
            self.lp.control();
            let t1 = Instant::now();
            self.lp.step();
            let t2 = Instant::now();
            if let Some(row) = self.observer.observe(self.lp.sim()) {
                self.rows.push(row)?;
            }
            let t3 = Instant::now();
            self.law_ns += (t1 - t0).as_nanos() as u64;
            self.step_ns.push((t2 - t1).as_nanos() as u64);
            self.work_ns.push((t3 - t1).as_nanos() as u64);
        }
        Ok(())
    }

    fn result(mut self) -> StepCost {
        let n = self.step_ns.len();
        let mean = self.step_ns.iter().sum::<u64>() as f64 / n as f64;
        self.step_ns.sort_unstable();
        let pct = |p: f64| self.step_ns[((n - 1) as f64 * p) as usize];
        StepCost {
            case: self.case,
            steps: n,
            window_start: self.window_start,
            mean_ns: mean,
            p50_ns: pct(0.5),
            p99_ns: pct(0.99),
            max_ns: self.step_ns[n - 1],
            law_mean_ns: self.law_ns as f64 / n as f64,
            rate_limit_hz: 0.5e9 / mean,
            period_work: percentiles(&mut self.work_ns),
        }
    }
}

/// Times `steps` steps of each case, in rounds of `round` steps, after a warm-up that brings the
/// car `late` of the way along the guideway (0: just onto span 2). Spans the car has not reached
/// are at rest vertically and cost nothing, so a late window is the honest worst case.
pub fn measure(
    cases: &[Case],
    steps: usize,
    round: usize,
    late: f64,
) -> anyhow::Result<Vec<StepCost>> {
    let mut runners = cases
        .iter()
        .map(|&c| Runner::new(c))
        .collect::<anyhow::Result<Vec<_>>>()?;
    for r in runners.iter_mut() {
        let total = r.lp.sim().model().steps as f64;
        let warm =
            ((late * total) as usize).clamp(2000, (total as usize).saturating_sub(steps).max(2000));
        r.run(warm)?;
        r.step_ns.clear();
        r.work_ns.clear();
        r.law_ns = 0;
        r.window_start = warm as f64 / total;
    }
    let mut done = 0;
    while done < steps {
        let n = round.min(steps - done);
        for r in runners.iter_mut() {
            r.run(n)?;
        }
        done += n;
    }
    Ok(runners.into_iter().map(Runner::result).collect())
}
