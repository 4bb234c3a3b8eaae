//! `maglev-scope`: a passive live viewer of a maglev-hil run (see the library's docs).

use anyhow::{bail, Context, Result};
use clap::Parser;
use maglev_scope::cli::Args;
use maglev_scope::envelope::{Meta, Phase};
use maglev_scope::hub::Hub;
use maglev_scope::live::{self, Outcome};
use maglev_scope::record::{self, About, Recorder};
use maglev_scope::{discover, http, priority, replay};
use maglev_shared::contract::RunId;
use maglev_shared::rt::stop_requested;
use std::io::{BufRead, IsTerminal, Write};
use std::process::ExitCode;
use std::time::{Duration, Instant};

fn main() -> ExitCode {
    maglev_shared::ipc::quiet_iceoryx2_log();
    let args = Args::parse();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("maglev-scope: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn say(args: &Args, text: &str) {
    if !args.quiet {
        eprintln!("maglev-scope: {text}");
    }
}

fn run(args: &Args) -> Result<()> {
    // Before any thread exists, so that every thread inherits them.
    if let Some(c) = &args.cores {
        let cores = priority::parse_cores(c).map_err(|e| anyhow::anyhow!("--cores: {e}"))?;
        priority::only_on(&cores).map_err(|e| anyhow::anyhow!("--cores: {e}"))?;
    }
    if !priority::lowest() {
        say(args, "SCHED_IDLE was refused: running at nice 19 instead");
    }
    maglev_shared::rt::install_stop_handler();
    if let Some(dir) = &args.replay {
        let env = replay::load(dir)?;
        let listener = http::bind(args.bind, args.port, args.allow_remote)?;
        let hub = Hub::with_envelope(env, false);
        announce(args, &listener, &format!("replay of {}", dir.display()))?;
        let h = hub.clone();
        std::thread::spawn(move || http::serve(listener, h));
        linger(args);
        return Ok(());
    }
    // Everything is checked before anything is touched.
    if let Some(path) = &args.record {
        record::check_target(path, args.overwrite)?;
    }
    let run = resolve(args)?;
    let plant = if args.wait {
        None
    } else {
        live::await_plant(&run, false)?
    };
    let listener = http::bind(args.bind, args.port, args.allow_remote)?;
    let hub = Hub::new(
        Meta {
            mode: "live".into(),
            run_id: run.to_string(),
            ..Meta::default()
        },
        true,
    );
    announce(args, &listener, &format!("run {run}"))?;
    let h = hub.clone();
    std::thread::Builder::new()
        .name("http".into())
        .spawn(move || http::serve(listener, h))
        .context("cannot start the server")?;
    let plant = match plant {
        Some(p) => p,
        None => {
            say(args, &format!("waiting for run {run} to start"));
            match live::await_plant(&run, true)? {
                Some(p) => p,
                None => return Ok(()),
            }
        }
    };
    let recorder = match &args.record {
        Some(path) => {
            let (r, outlet) = Recorder::start(
                path,
                args.overwrite,
                About {
                    run_id: run.to_string(),
                },
            )?;
            hub.set_recorder(Some(outlet));
            Some(r)
        }
        None => None,
    };
    say(args, &format!("watching run {run} (plant pid {})", plant.1));
    let outcome = live::watch(&run, plant.0, &hub);
    // The queues close: the recorder writes what it has and ends the file.
    hub.close_outlets();
    if let Some(r) = recorder {
        let done = r.finish()?;
        let what = format!(
            "recorded {} periods{} to {}{}{}",
            done.messages,
            match (done.first_seq, done.last_seq) {
                (Some(a), Some(b)) => format!(" ({a}–{b})"),
                _ => String::new(),
            },
            done.path.display(),
            if done.gaps + done.dropped > 0 {
                format!(
                    "; {} periods missing (the viewer fell behind the loop)",
                    done.gaps + done.dropped
                )
            } else {
                String::new()
            },
            done.cut_short
                .as_ref()
                .map_or(String::new(), |why| format!(
                    "; the recording stopped early: {why} (the file is a valid MCAP up to there; the run was not affected)"
                )),
        );
        if done.cut_short.is_some() {
            eprintln!("maglev-scope: {what}");
        } else {
            say(args, &what);
        }
        hub.with(|e| e.notes.push(what));
    }
    match outcome? {
        Outcome::Ended(v) => say(
            args,
            &format!(
                "run {run} ended: {} (exit {v})",
                maglev_scope::verdict::name(v)
            ),
        ),
        Outcome::Gone => say(
            args,
            &format!("run {run}: the plant went away without a verdict"),
        ),
        Outcome::Stopped => return Ok(()),
    }
    let lost = hub.with(|e| e.lost);
    if lost > 0 {
        say(
            args,
            &format!("{lost} periods never reached the viewer (it was starved of the CPU)"),
        );
    }
    debug_assert!(hub.with(|e| e.phase != Phase::Waiting));
    linger(args);
    Ok(())
}

/// Prints the URL (the first line on stdout, for scripts) and what is served.
fn announce(args: &Args, l: &std::net::TcpListener, what: &str) -> Result<()> {
    let addr = l.local_addr().context("the server's address")?;
    let mut out = std::io::stdout();
    writeln!(out, "http://{addr}/").and_then(|()| out.flush())?;
    say(
        args,
        &format!(
            "{what}: page http://{addr}/, Foxglove ws://{addr}/ (subprotocol foxglove.sdk.v1)"
        ),
    );
    Ok(())
}

/// Serves on after the run: for `--linger-s`, or until Ctrl-C.
fn linger(args: &Args) {
    let until = args
        .linger_s
        .map(|s| Instant::now() + Duration::from_secs_f64(s.max(0.0)));
    if until.is_none() {
        say(args, "serving the page until Ctrl-C");
    }
    while !stop_requested() && until.is_none_or(|u| Instant::now() < u) {
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// The run to watch: `--run-id`, or the one under way, or the user's choice among several.
fn resolve(args: &Args) -> Result<RunId> {
    if let Some(id) = &args.run_id {
        return Ok(RunId::new(id)?);
    }
    let runs = discover::runs_under_way();
    match runs.len() {
        0 => {
            bail!("no run under way (start one with maglev-plant run, or pass --run-id ID --wait)")
        }
        1 => Ok(runs[0].id.clone()),
        _ if std::io::stdin().is_terminal() => {
            eprintln!("maglev-scope: several runs under way:");
            for (i, r) in runs.iter().enumerate() {
                eprintln!("  {}: {} (plant pid {})", i + 1, r.id, r.plant_pid);
            }
            eprint!("watch which [1-{}]? ", runs.len());
            let mut line = String::new();
            std::io::stdin().lock().read_line(&mut line)?;
            let pick: usize = line.trim().parse().context("not a number")?;
            runs.get(pick.wrapping_sub(1))
                .map(|r| r.id.clone())
                .context("no such run")
        }
        _ => bail!(
            "several runs under way: {}; pick one with --run-id",
            discover::describe(&runs)
        ),
    }
}
