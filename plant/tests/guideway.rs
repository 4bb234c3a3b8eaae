//! The guideway model against independent solutions: Frýba's moving-force series and a
//! finite-element beam with prescribed support motion.

mod common;
mod reference;

use common::{rel, run_model, run_with};
use maglev_plant::excitation::ground_motion::GroundMotion;
use maglev_plant::excitation::record::embedded_chichi;
use maglev_plant::guideway::Direction;
use maglev_plant::model::Model;
use maglev_shared::docs::assert_measured;
use maglev_shared::params::GuidewayParams;
use maglev_shared::scenario::{Scenario, VehicleKind, WaveSpeed};
use reference::{fe_beam::FeBeam, fryba};

#[test]
fn one_moving_force_matches_frybas_series_at_four_speeds() {
    let g = GuidewayParams::paper();
    let force = 205_800.0;
    let (mut maxima, mut errors) = (Vec::new(), Vec::new());
    for alpha in [0.1, 0.25, 0.5, 1.0] {
        let speed = alpha * 2.0 * g.f_v1_hz() * g.span_length_m;
        // Loaded crossing plus one first-mode period of free vibration.
        let duration = g.span_length_m / speed + 0.2;
        let s = Scenario {
            vehicle: VehicleKind::MovingForce,
            magnets: Some(1),
            spans: 1,
            modes: 20,
            speed_kmh: speed * 3.6,
            dt_s: 1e-4,
            duration_s: Some(duration),
            seismic: false,
            irregularity: false,
            ..Scenario::default()
        };
        let summary = run_with(&s, |_| {});
        let ours = summary.spans["1"].uz_mid_max;
        let reference = fryba::max_midspan_deflection(&g, force, speed, 20, duration);
        let err = rel(ours, reference);
        assert!(err < 0.01, "α = {alpha}: {ours} vs {reference}");
        maxima.push(format!("{ours:.6e}"));
        errors.push(format!("{err:.1e}"));
    }
    assert_measured(
        "guideway",
        "one 205.8 kN force, 1 span, 20 modes, dt 1e-4: max midspan deflection vs Frýba's \
         series, α = 0.1 / 0.25 / 0.5 / 1.0",
        &format!("{} m; errors {}", maxima.join(" / "), errors.join(" / ")),
    );
}

/// Total lateral midspan displacement of span 1 of the modal model and of a 40-element beam
/// in total coordinates, both driven by the same support motions.
fn lateral_histories(wave: WaveSpeed, duration: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let g = GuidewayParams::paper();
    let dt = 1e-3;
    let s = Scenario {
        vehicle: VehicleKind::None,
        spans: 1,
        modes: 20,
        dt_s: dt,
        duration_s: Some(duration),
        wave_speed: wave,
        pga_gal: 100.0,
        irregularity: false,
        ..Scenario::default()
    };
    let mut modal_total = vec![0.0];
    let mut modal_rel = vec![0.0];
    run_with(&s, |sim| {
        let m = sim.guideway().midspan(0);
        modal_total.push(m.uy);
        modal_rel.push(m.uy_rel);
    });
    let ground = GroundMotion::new(&embedded_chichi(), 1.0).unwrap();
    let lag = wave.delay_s(g.span_length_m);
    let tri = |t: f64| {
        let a = ground.sample(t);
        (a.disp_m, a.vel_m_per_s, a.acc_m_per_s2)
    };
    let beam = FeBeam::new(
        g.span_length_m,
        g.ei_lateral_nm2,
        g.mass_per_m,
        g.damping_per_m,
        40,
    );
    let fe = beam.simulate(
        dt,
        duration,
        g.span_length_m / 2.0,
        &|t| (tri(t), tri(t - lag)),
        &|_| Vec::new(),
    );
    (modal_total, modal_rel, fe.disp_m)
}

#[test]
fn lateral_support_motion_matches_a_finite_element_beam() {
    for wave in [WaveSpeed::Uniform, WaveSpeed::MetersPerSecond(100.0)] {
        let (total, rel_part, fe) = lateral_histories(wave, 30.0);
        let n = total.len().min(fe.len());
        let max_abs = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        // Total motion: the peak and the whole history.
        let peak_err = rel(max_abs(&total[..n]), max_abs(&fe[..n]));
        let worst = (0..n).map(|i| (total[i] - fe[i]).abs()).fold(0.0, f64::max);
        // The dynamic part alone (total minus the chord), the stricter comparison: the FE
        // chord is the same support motion, so subtract it from the FE history.
        let g = GuidewayParams::paper();
        let ground = GroundMotion::new(&embedded_chichi(), 1.0).unwrap();
        let lag = wave.delay_s(g.span_length_m);
        let fe_rel: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 * 1e-3;
                fe[i] - 0.5 * (ground.sample(t).disp_m + ground.sample(t - lag).disp_m)
            })
            .collect();
        let rel_err = rel(max_abs(&rel_part[..n]), max_abs(&fe_rel));
        let check = match wave {
            WaveSpeed::Uniform => {
                "lateral support motion (Chi-Chi at 1 m/s², 30 s) vs 40-element FE beam in \
                 total coordinates, uniform"
            }
            _ => "same, v_s = 100 m/s",
        };
        assert_measured(
            "guideway",
            check,
            &format!(
                "total peak error {peak_err:.1e}, worst difference {worst:.1e} m of {:.3e} m; \
                 dynamic part {:.3e} vs {:.3e} m ({rel_err:.1e})",
                max_abs(&fe[..n]),
                max_abs(&rel_part[..n]),
                max_abs(&fe_rel)
            ),
        );
        assert!(peak_err < 0.02, "{wave}: total peak differs by {peak_err}");
        assert!(worst < 0.02 * max_abs(&fe[..n]));
        assert!(
            rel_err < 0.02,
            "{wave}: dynamic part peak differs by {rel_err}"
        );
    }
}

#[test]
fn uniform_support_motion_is_rigid_translation_plus_the_inertial_part() {
    // With all supports in phase the chord is the ground itself, and the dynamic part is the
    // response to the inertial load −(m ü_g + c u̇_g): for a smooth 2 Hz motion, far below the
    // 49.7 Hz first lateral mode, it is quasi-static, 5(−m ü_g − c u̇_g)L⁴/(384 EI) at midspan.
    let g = GuidewayParams::paper();
    let mut text = String::from("time_s,accel_m_per_s2\n");
    let (f, t_rec) = (2.0, 10.0);
    for i in 0..=(t_rec / 0.005) as usize {
        let t = i as f64 * 0.005;
        let envelope = (std::f64::consts::PI * t / t_rec).sin().powi(4);
        text += &format!("{t},{}\n", envelope * (std::f64::consts::TAU * f * t).sin());
    }
    let s = Scenario {
        vehicle: VehicleKind::None,
        spans: 2,
        modes: 20,
        duration_s: Some(t_rec),
        wave_speed: WaveSpeed::Uniform,
        ground_motion: "smooth.csv".into(),
        pga_gal: 100.0,
        irregularity: false,
        ..Scenario::default()
    };
    let record = maglev_plant::excitation::record::parse(&text, "smooth.csv").unwrap();
    let ground = GroundMotion::new(&record, 1.0).unwrap();
    let (mut worst_chord, mut worst_inertial, mut peak_quasi) = (0.0f64, 0.0f64, 0.0f64);
    run_model(Model::with_record(&s, &record).unwrap(), |sim| {
        let gs = ground.sample(sim.time_s());
        let quasi = -5.0
            * (g.mass_per_m * gs.acc_m_per_s2 + g.damping_per_m * gs.vel_m_per_s)
            * g.span_length_m.powi(4)
            / (384.0 * g.ei_lateral_nm2);
        for j in 0..2 {
            let m = sim.guideway().midspan(j);
            worst_chord = worst_chord.max((m.uy - m.uy_rel - gs.disp_m).abs());
            worst_inertial = worst_inertial.max((m.uy_rel - quasi).abs());
        }
        peak_quasi = peak_quasi.max(quasi.abs());
        // Both spans move identically.
        let (a, b) = (sim.guideway().midspan(0), sim.guideway().midspan(1));
        assert_eq!(a.uy, b.uy);
        assert_eq!(
            sim.guideway().modal_displacement(Direction::Lateral, 0, 2),
            0.0,
            "an antisymmetric mode was excited"
        );
    });
    assert!(
        worst_chord < 1e-15,
        "chord differs from the ground by {worst_chord}"
    );
    assert!(
        worst_inertial < 0.02 * peak_quasi,
        "inertial part departs from quasi-static by {worst_inertial} of {peak_quasi}"
    );
    assert_measured(
        "guideway",
        "uniform smooth 2 Hz motion: chord = ground; dynamic part = quasi-static \
         5(−mü_g − cu̇_g)L⁴/(384EI_z); no antisymmetric mode",
        &format!(
            "within {worst_inertial:.2e} m of a {peak_quasi:.3e} m peak ({:.2} %); chord within \
             {worst_chord:.1e} m",
            100.0 * worst_inertial / peak_quasi
        ),
    );
}

/// The guideway's shortcuts — spans behind the car retired vertically once their free vibration
/// can no longer reach their peaks, the lateral motion of spans the car is not on computed apart
/// from the loop, the AVX2 kernels — give the summary and every recorded value of the plain
/// computation to the bit, for both models; and they did act (the check is not vacuous).
#[test]
fn shortcuts_change_nothing_to_the_bit() {
    use maglev_plant::closed_loop::ClosedLoop;
    use maglev_plant::observe::Observer;
    use maglev_shared::params::ModelKind;
    for model in [ModelKind::Paper, ModelKind::Ems] {
        let s = Scenario {
            model,
            vehicle: VehicleKind::Mg2,
            spans: 12,
            record_spans: vec![1, 7],
            ..Scenario::default()
        };
        let run = |plain: bool| {
            let mut lp = ClosedLoop::new(Model::build(&s).unwrap()).unwrap();
            if plain {
                let g = lp.sim_mut().guideway_mut();
                g.keep_every_span();
                g.use_baseline_isa();
            }
            let mut obs = Observer::new(lp.sim(), Some(1));
            let (mut rows, mut apart, mut retired) = (Vec::new(), 0, 0);
            obs.observe(lp.sim());
            while !lp.finished() {
                lp.period();
                if let Some(r) = obs.observe(lp.sim()) {
                    rows.push(format!("{r:?}"));
                }
                let g = lp.sim().guideway();
                apart = apart.max(g.spans_apart());
                retired = retired.max(g.retired_spans());
            }
            let summary = serde_json::to_string(&obs.finish(lp.sim())).unwrap();
            (summary, rows, apart, retired)
        };
        let (fast, plain) = (run(false), run(true));
        assert_eq!(fast.0, plain.0, "{model:?}: summaries differ");
        assert!(fast.1 == plain.1, "{model:?}: time-history rows differ");
        assert_eq!((plain.2, plain.3), (0, 0));
        // Spans 1 and 7 are watched: the 10 others computed apart at some point, most retired.
        assert_eq!(fast.2, 10, "{model:?}: spans computed apart");
        assert!(fast.3 >= 8, "{model:?}: {} spans retired", fast.3);
    }
}
