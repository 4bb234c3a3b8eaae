//! `maglev-plant studies`: the paper's numerical investigations (Sec. 7) in one command — the
//! Z-N tuning run, the time histories, the speed sweeps with and without seismic input, the
//! magnet-count sweep — with CSV files, SVG plots, `studies.json` and a verdict on each of the
//! paper's claims computed from the same runs.
//!
//! Runs are independent offline crossings, spread over the machine's cores by a small work
//! queue; a progress line shows how far it got.

mod claims;
mod zn;

use crate::plot::{Chart, Panel, Series};
use anyhow::{Context, Result};
use maglev_plant::car::{LATERAL, VERTICAL};
use maglev_plant::closed_loop::ClosedLoop;
use maglev_plant::model::Model;
use maglev_shared::report::Summary;
use maglev_shared::scenario::{Scenario, VehicleKind, WaveSpeed};
use serde::Serialize;
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The seismic input of a sweep point.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Excitation {
    /// No earthquake (rail irregularity only).
    None,
    /// All supports in phase.
    Uniform,
    /// Wave passage at 100 m/s.
    Wave100,
}

impl Excitation {
    pub const ALL: [Excitation; 3] = [Self::None, Self::Uniform, Self::Wave100];

    pub fn label(self) -> &'static str {
        match self {
            Self::None => "no seismic input",
            Self::Uniform => "uniform support motion",
            Self::Wave100 => "wave passage, 100 m/s",
        }
    }

    fn apply(self, s: &mut Scenario) {
        match self {
            Self::None => s.seismic = false,
            Self::Uniform => s.wave_speed = WaveSpeed::Uniform,
            Self::Wave100 => s.wave_speed = WaveSpeed::MetersPerSecond(100.0),
        }
    }
}

/// One crossing of a sweep and its headline results.
#[derive(Debug, Clone, Serialize)]
pub struct Point {
    pub vehicle: &'static str,
    pub magnets: usize,
    pub speed_kmh: f64,
    pub excitation: Excitation,
    pub seed: u64,
    pub dt_s: f64,
    pub modes: usize,
    pub a_v_max: f64,
    pub a_l_max: f64,
    pub gap_z_min: f64,
    pub contact: bool,
    pub uz1_mid_max: f64,
    pub uy1_mid_max: f64,
}

#[derive(Debug, Clone)]
struct Job {
    group: &'static str,
    scenario: Scenario,
    excitation: Excitation,
}

/// What the command was asked to do.
#[derive(Debug, Clone)]
pub struct StudyConfig {
    pub out: PathBuf,
    pub quick: bool,
    /// Worker threads (default: the machine's cores).
    pub jobs: usize,
    pub progress: bool,
}

fn base(vehicle: VehicleKind) -> Scenario {
    Scenario {
        vehicle,
        record_spans: vec![1],
        ..Scenario::default()
    }
}

fn vehicle_name(v: VehicleKind) -> &'static str {
    match v {
        VehicleKind::Mg1 => "MG-1",
        VehicleKind::Mg2 => "MG-2",
        VehicleKind::MovingForce => "moving force",
        VehicleKind::None => "none",
    }
}

/// The job list: speed sweep (Figs. 9–10), magnet sweep (Fig. 11), sensitivity.
fn jobs(quick: bool) -> Vec<Job> {
    let speeds: Vec<f64> = if quick {
        vec![40.0, 70.0, 100.0]
    } else {
        (4..=10).map(|s| s as f64 * 10.0).collect()
    };
    let mut out = Vec::new();
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        for &speed in &speeds {
            for e in Excitation::ALL {
                let mut s = Scenario {
                    speed_kmh: speed,
                    ..base(vehicle)
                };
                e.apply(&mut s);
                out.push(Job {
                    group: "speed",
                    scenario: s,
                    excitation: e,
                });
            }
        }
    }
    let magnets: &[usize] = if quick {
        &[4, 16, 32]
    } else {
        &[2, 4, 6, 8, 12, 16, 20, 24, 32]
    };
    for &k in magnets {
        for e in [Excitation::Uniform, Excitation::Wave100] {
            let mut s = Scenario {
                magnets: Some(k),
                ..base(VehicleKind::Mg2)
            };
            e.apply(&mut s);
            out.push(Job {
                group: "magnets",
                scenario: s,
                excitation: e,
            });
        }
    }
    // Sensitivity of the headline case (MG-2, 100 km/h, wave passage): seeds, dt, modes.
    let seeds: &[u64] = if quick { &[1, 2] } else { &[1, 2, 3, 4, 5] };
    for vehicle in [VehicleKind::Mg1, VehicleKind::Mg2] {
        for &seed in seeds {
            out.push(Job {
                group: "seeds",
                scenario: Scenario {
                    seed,
                    ..base(vehicle)
                },
                excitation: Excitation::Wave100,
            });
        }
    }
    let (dts, modes): (&[f64], &[usize]) = if quick {
        (&[0.0005], &[40])
    } else {
        (&[0.0005, 0.00025], &[10, 40])
    };
    for &dt in dts {
        out.push(Job {
            group: "dt",
            scenario: Scenario {
                dt_s: dt,
                ..base(VehicleKind::Mg2)
            },
            excitation: Excitation::Wave100,
        });
    }
    for &m in modes {
        out.push(Job {
            group: "modes",
            scenario: Scenario {
                modes: m,
                ..base(VehicleKind::Mg2)
            },
            excitation: Excitation::Wave100,
        });
    }
    out
}

fn summary_of(s: &Scenario) -> Result<Summary> {
    Ok(ClosedLoop::summary(Model::build(s)?)?)
}

fn point(job: &Job, sum: &Summary) -> Point {
    let s = &job.scenario;
    Point {
        vehicle: vehicle_name(s.vehicle),
        magnets: s.magnet_count(),
        speed_kmh: s.speed_kmh,
        excitation: job.excitation,
        seed: s.seed,
        dt_s: s.dt_s,
        modes: s.modes,
        a_v_max: sum.vehicle.a_v_max,
        a_l_max: sum.vehicle.a_l_max,
        gap_z_min: sum.vehicle.gap_z_min,
        contact: sum.vehicle.contact,
        uz1_mid_max: sum.spans["1"].uz_mid_max,
        uy1_mid_max: sum.spans["1"].uy_mid_max,
    }
}

/// Runs `work` over `items` on `threads` threads, reporting progress.
fn parallel<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    label: &str,
    progress: bool,
    work: impl Fn(&T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<R>>>> =
        Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = work(&items[i]);
                results.lock().expect("no panics")[i] = Some(r);
                let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                // On a terminal one line redrawn; in a log a line per tenth.
                let tty = std::io::stderr().is_terminal();
                if progress && !tty && (d * 10 / items.len() != (d - 1) * 10 / items.len()) {
                    eprintln!("studies: {label}: {d}/{}", items.len());
                }
                if progress && tty {
                    let width = 30;
                    let filled = width * d / items.len();
                    eprint!(
                        "\rstudies: {label:<22} [{}{}] {d}/{}",
                        "#".repeat(filled),
                        ".".repeat(width - filled),
                        items.len()
                    );
                }
            });
        }
    });
    if progress && std::io::stderr().is_terminal() {
        eprintln!();
    }
    results
        .into_inner()
        .expect("no panics")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect()
}

/// Histories of the car and the first girder (Figs. 6–7), every `every` steps.
#[derive(Debug, Clone, Default)]
struct History {
    t: Vec<f64>,
    car_av: Vec<f64>,
    car_al: Vec<f64>,
    girder_az: Vec<f64>,
    girder_ay: Vec<f64>,
}

fn history(vehicle: VehicleKind, duration_s: Option<f64>) -> Result<History> {
    let s = Scenario {
        duration_s,
        ..base(vehicle)
    };
    let mut h = History::default();
    ClosedLoop::new(Model::build(&s)?)?.run(|sim| {
        if sim.step_index().is_multiple_of(5) {
            let car = sim.car();
            let m = sim.guideway().midspan(0);
            h.t.push(sim.time_s());
            h.car_av.push(car.a[VERTICAL]);
            h.car_al.push(car.a[LATERAL]);
            h.girder_az.push(m.az);
            h.girder_ay.push(m.ay);
        }
    });
    Ok(h)
}

fn write_csv(path: &Path, header: &str, rows: impl Iterator<Item = String>) -> Result<()> {
    let mut text = String::from(header);
    text.push('\n');
    for r in rows {
        text.push_str(&r);
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
}

/// Everything `studies.json` holds.
#[derive(Debug, Serialize)]
struct StudiesJson {
    quick: bool,
    zn: Vec<zn::ZnResult>,
    speed_sweep: Vec<Point>,
    magnet_sweep: Vec<Point>,
    sensitivity: Vec<Point>,
    claims: Vec<claims::Claim>,
    files: Vec<String>,
}

pub fn run(cfg: &StudyConfig) -> Result<()> {
    std::fs::create_dir_all(&cfg.out)
        .with_context(|| format!("cannot create {}", cfg.out.display()))?;
    let started = std::time::Instant::now();
    let threads = cfg.jobs.max(1);
    let mut files = Vec::new();

    // Z-N tuning (Sec. 7.1, Fig. 5, Table 3).
    let zn_jobs = zn::jobs(cfg.quick);
    let zn_runs = parallel(&zn_jobs, threads, "Z-N tuning", cfg.progress, zn::run_one)?;
    let zn_results = zn::analyse(&zn_jobs, &zn_runs);
    files.extend(zn::write(&cfg.out, &zn_jobs, &zn_runs, &zn_results)?);

    // Time histories at 100 km/h (Figs. 6–7).
    let hist_duration = if cfg.quick { Some(20.0) } else { None };
    let vehicles = [VehicleKind::Mg1, VehicleKind::Mg2];
    let hist = parallel(&vehicles, threads, "time histories", cfg.progress, |&v| {
        history(v, hist_duration)
    })?;
    files.extend(write_histories(&cfg.out, &hist)?);

    // Sweeps.
    let all = jobs(cfg.quick);
    let sums = parallel(&all, threads, "sweeps", cfg.progress, |j| {
        summary_of(&j.scenario)
    })?;
    let mut speed_sweep = Vec::new();
    let mut magnet_sweep = Vec::new();
    let mut sensitivity = Vec::new();
    for (j, s) in all.iter().zip(&sums) {
        let p = point(j, s);
        match j.group {
            "speed" => speed_sweep.push(p),
            "magnets" => magnet_sweep.push(p),
            _ => sensitivity.push(p),
        }
    }
    files.extend(write_sweeps(
        &cfg.out,
        &speed_sweep,
        &magnet_sweep,
        &sensitivity,
    )?);
    let claims = claims::evaluate(&speed_sweep, &magnet_sweep);
    let json = StudiesJson {
        quick: cfg.quick,
        zn: zn_results,
        speed_sweep,
        magnet_sweep,
        sensitivity,
        claims,
        files: files
            .iter()
            .map(|p| {
                p.file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default()
            })
            .collect(),
    };
    let path = cfg.out.join("studies.json");
    std::fs::write(&path, serde_json::to_string_pretty(&json)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    if cfg.progress || std::io::stderr().is_terminal() {
        eprintln!(
            "studies: {} crossings in {:.0} s; results in {}",
            all.len() + zn_jobs.len() + 2,
            started.elapsed().as_secs_f64(),
            cfg.out.display()
        );
        for c in &json.claims {
            eprintln!(
                "  claim {}: {} — {}",
                c.id,
                if c.holds { "holds" } else { "does not hold" },
                c.claim
            );
        }
    }
    Ok(())
}

fn write_histories(dir: &Path, hist: &[History]) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (h, name) in hist.iter().zip(["mg1", "mg2"]) {
        let p = dir.join(format!("histories_{name}.csv"));
        write_csv(
            &p,
            "t_s,car_a_v_m_s2,car_a_l_m_s2,girder1_az_mid_m_s2,girder1_ay_mid_m_s2",
            (0..h.t.len()).map(|i| {
                format!(
                    "{},{:e},{:e},{:e},{:e}",
                    h.t[i], h.car_av[i], h.car_al[i], h.girder_az[i], h.girder_ay[i]
                )
            }),
        )?;
        files.push(p);
    }
    let pts = |h: &History, v: &[f64]| -> Vec<(f64, f64)> {
        h.t.iter().copied().zip(v.iter().copied()).collect()
    };
    let fig6 = Chart::new(
        "Fig. 6 — midpoint acceleration of the car at 100 km/h",
        "time (s)",
    )
    .panel(
        Panel::new("vertical (m/s²)")
            .series(Series::line("MG-1", pts(&hist[0], &hist[0].car_av)))
            .series(Series::line("MG-2", pts(&hist[1], &hist[1].car_av))),
    )
    .panel(
        Panel::new("lateral (m/s²)")
            .series(Series::line("MG-1", pts(&hist[0], &hist[0].car_al)))
            .series(Series::line("MG-2", pts(&hist[1], &hist[1].car_al))),
    );
    let p = dir.join("fig6_car_acceleration.svg");
    fig6.write(&p)?;
    files.push(p);
    let end = |h: &History| h.t.iter().copied().take_while(|&t| t < 3.0).count();
    let first = |h: &History, v: &[f64]| -> Vec<(f64, f64)> {
        h.t.iter()
            .copied()
            .zip(v.iter().copied())
            .take(end(h))
            .collect()
    };
    let fig7 = Chart::new(
        "Fig. 7 — midspan acceleration of the first girder at 100 km/h",
        "time (s)",
    )
    .panel(
        Panel::new("vertical (m/s²)")
            .series(Series::line("MG-1", first(&hist[0], &hist[0].girder_az)))
            .series(Series::line("MG-2", first(&hist[1], &hist[1].girder_az))),
    )
    .panel(
        Panel::new("lateral, total (m/s²)")
            .series(Series::line("MG-1", first(&hist[0], &hist[0].girder_ay)))
            .series(Series::line("MG-2", first(&hist[1], &hist[1].girder_ay))),
    );
    let p = dir.join("fig7_girder_acceleration.svg");
    fig7.write(&p)?;
    files.push(p);
    Ok(files)
}

fn point_row(p: &Point) -> String {
    format!(
        "{},{},{},{:?},{},{},{},{:e},{:e},{:e},{},{:e},{:e}",
        p.vehicle,
        p.magnets,
        p.speed_kmh,
        p.excitation,
        p.seed,
        p.dt_s,
        p.modes,
        p.a_v_max,
        p.a_l_max,
        p.gap_z_min,
        p.contact,
        p.uz1_mid_max,
        p.uy1_mid_max
    )
}

const POINT_HEADER: &str = "vehicle,magnets,speed_kmh,excitation,seed,dt_s,modes,a_v_max_m_s2,a_l_max_m_s2,gap_z_min_m,contact,uz1_mid_max_m,uy1_mid_max_m";

fn write_sweeps(
    dir: &Path,
    speed: &[Point],
    magnets: &[Point],
    sensitivity: &[Point],
) -> Result<Vec<PathBuf>> {
    let mut files = Vec::new();
    for (name, pts) in [
        ("speed_sweep.csv", speed),
        ("magnet_sweep.csv", magnets),
        ("sensitivity.csv", sensitivity),
    ] {
        let p = dir.join(name);
        write_csv(&p, POINT_HEADER, pts.iter().map(point_row))?;
        files.push(p);
    }
    let curve = |vehicle: &str, e: Excitation, f: fn(&Point) -> f64| -> Series {
        Series::with_markers(
            format!("{vehicle}, {}", e.label()),
            speed
                .iter()
                .filter(|p| p.vehicle == vehicle && p.excitation == e)
                .map(|p| (p.speed_kmh, f(p))),
        )
    };
    for (file, title, ylabel, f) in [
        (
            "fig9_al_max_vs_speed.svg",
            "Fig. 9 — a_l,max of the car against speed",
            "a_l,max (m/s²)",
            (|p: &Point| p.a_l_max) as fn(&Point) -> f64,
        ),
        (
            "fig10_av_max_vs_speed.svg",
            "Fig. 10 — a_v,max of the car against speed",
            "a_v,max (m/s²)",
            |p: &Point| p.a_v_max,
        ),
    ] {
        let mut panel = Panel::new(ylabel);
        for v in ["MG-1", "MG-2"] {
            for e in Excitation::ALL {
                panel = panel.series(curve(v, e, f));
            }
        }
        let p = dir.join(file);
        Chart::new(title, "speed (km/h)").panel(panel).write(&p)?;
        files.push(p);
    }
    let mut panel = Panel::new("a_l,max (m/s²)");
    for e in [Excitation::Uniform, Excitation::Wave100] {
        panel = panel.series(Series::with_markers(
            e.label(),
            magnets
                .iter()
                .filter(|p| p.excitation == e)
                .map(|p| (p.magnets as f64, p.a_l_max)),
        ));
    }
    let p = dir.join("fig11_al_max_vs_magnets.svg");
    Chart::new(
        "Fig. 11 — a_l,max against the number of magnets (100 km/h, M0 fixed)",
        "number of magnets K",
    )
    .panel(panel)
    .write(&p)?;
    files.push(p);
    Ok(files)
}
