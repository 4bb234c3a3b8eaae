//! Command timing (docs/MODEL.md §8): a command that arrives within a step acts from its
//! instant. The one-step scheme (coils per segment, time-weighted forces) against a reference
//! that integrates the same loop on a grid ten times finer, the command switching at its
//! sub-step; and the identities: zero delay is the period-start timing, bit for bit.

mod common;

use common::rel;
use maglev_controller::ControlLaw;
use maglev_plant::car::VERTICAL;
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_plant::observe::Observer;
use maglev_plant::simulation::Simulation;
use maglev_shared::messages::{Command, StateSample};
use maglev_shared::params::ModelKind;
use maglev_shared::report::Summary;
use maglev_shared::scenario::{CommandTiming, Scenario};

const SUB: u64 = 10;

/// A transient the loop alone shapes: the car released 1 mm above its nominal gap on a rigid,
/// smooth guideway (no earthquake), so that neither scheme's mechanical step error hides what
/// the timing does.
fn scenario(model: ModelKind) -> Scenario {
    Scenario {
        model,
        rigid_guideway: true,
        irregularity: false,
        seismic: false,
        duration_s: Some(1.5),
        ..Scenario::default()
    }
}

const LIFT_M: f64 = 1e-3;

/// The loop at period T on a grid of T/10: the law samples every tenth sub-step and its command
/// takes over after `j` sub-steps (a delay of j·T/10), the previous one acting until then.
fn reference(s: &Scenario, j: u64) -> Summary {
    let coarse = Model::build(s).unwrap();
    let mut law = ControlLaw::new(&coarse.controller_setup().unwrap()).unwrap();
    let fine = Model::build(&Scenario {
        dt_s: s.dt_s / SUB as f64,
        design_period_s: Some(s.dt_s),
        ..s.clone()
    })
    .unwrap();
    let mut sim = Simulation::new(fine);
    sim.displace_car(VERTICAL, LIFT_M);
    let mut observer = Observer::new(&sim, None);
    observer.observe(&sim);
    let mut sample = StateSample::default();
    let (mut old, mut new) = (Command::default(), Command::default());
    sim.sample(&mut sample);
    law.clone().update(&sample, &mut old);
    let mut k = 0;
    while !sim.finished() {
        if k % SUB == 0 {
            sim.sample(&mut sample);
            law.update(&sample, &mut new);
        }
        sim.step(if k % SUB < j { &old } else { &new });
        k += 1;
        // Observed where the one-step scheme is: at the periods' ends.
        if k % SUB == 0 {
            observer.observe(&sim);
            old = new;
        }
    }
    observer.finish(&sim)
}

fn delayed(s: &Scenario, j: u64) -> Summary {
    let model = Model::build(&Scenario {
        command_delay_s: s.dt_s * j as f64 / SUB as f64,
        ..s.clone()
    })
    .unwrap();
    let mut lp = ClosedLoop::new(model).unwrap();
    lp.sim_mut().displace_car(VERTICAL, LIFT_M);
    lp.run_observed(|_| {})
}

/// The car's maxima a comparison looks at: a_v,max and the gap's excursions from nominal.
fn maxima(s: &Summary, gap0: f64) -> [(&'static str, f64); 3] {
    let v = &s.vehicle;
    [
        ("a_v_max", v.a_v_max),
        ("gap below nominal", gap0 - v.gap_z_min),
        ("gap above nominal", v.gap_z_max - gap0),
    ]
}

#[test]
fn a_command_arriving_within_the_step_matches_a_ten_times_finer_grid() {
    let mut table = String::from(
        "| model | delay | a_v,max | gap below nominal | gap above nominal |\n\
         | --- | --- | --- | --- | --- |\n",
    );
    for model in [ModelKind::Paper, ModelKind::Ems] {
        let s = scenario(model);
        let gap0 = Model::build(&s).unwrap().vehicle.gap_z0_m;
        for j in [0, 3, 7] {
            let a = maxima(&delayed(&s, j), gap0);
            let r = maxima(&reference(&s, j), gap0);
            let mut cells = vec![model.name().to_string(), format!("{j}/10 of T")];
            for ((name, x), (_, rx)) in a.into_iter().zip(r) {
                assert!(rx > 0.0, "{model:?}: the transient has no {name}");
                let err = rel(x, rx);
                // The paper's a_v,max is the spike of its near-instant coil (Γ0 = 8e-5 H·m) as
                // the first command acts: set by the integration step itself, at any delay and
                // at none, so not a measure of the timing.
                if model == ModelKind::Paper && name == "a_v_max" {
                    cells.push(format!("{err:.1e} (not compared)"));
                    continue;
                }
                assert!(err < 0.01, "{model:?}, delay {j}/10: {name} off by {err}");
                cells.push(format!("{err:.1e}"));
            }
            table += &format!("| {} |\n", cells.join(" | "));
        }
    }
    assert!(
        common::model_md_block("command timing") == table,
        "docs/MODEL.md §8.2's table should be:\n{table}"
    );
}

/// Every observed row of a run, as text: two runs are the same run if these are equal.
fn history(s: &Scenario) -> Vec<String> {
    let mut lp = ClosedLoop::new(Model::build(s).unwrap()).unwrap();
    let mut observer = Observer::new(lp.sim(), Some(1));
    let mut rows = Vec::new();
    lp.run(|sim| {
        if let Some(r) = observer.observe(sim) {
            rows.push(format!("{r:?}"));
        }
    });
    rows
}

#[test]
fn zero_delay_is_period_start_and_next_period_is_a_delay_of_one_period() {
    for model in [ModelKind::Paper, ModelKind::Ems] {
        let s = Scenario {
            model,
            spans: 3,
            ..Scenario::default()
        };
        let arrival = history(&s);
        assert!(arrival.len() > 1000, "{} rows", arrival.len());
        let period_start = history(&Scenario {
            command_timing: CommandTiming::PeriodStart,
            ..s.clone()
        });
        assert!(
            arrival == period_start,
            "{model:?}: arrival at zero delay differs from period-start"
        );
        let next = history(&Scenario {
            command_timing: CommandTiming::NextPeriod,
            ..s.clone()
        });
        let one_period = history(&Scenario {
            command_delay_s: s.dt_s,
            ..s.clone()
        });
        assert!(
            next == one_period,
            "{model:?}: next-period differs from a delay of one period"
        );
        assert!(
            next != arrival,
            "{model:?}: a period's delay changed nothing"
        );
    }
}
