//! The documents are checked against the tree and the code, so they cannot drift apart.

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("tests/ is in the workspace")
        .to_path_buf()
}

fn readme() -> String {
    std::fs::read_to_string(root().join("README.md")).expect("README.md")
}

/// The README's section under `## {heading}`, to the next `## ` heading.
fn readme_section(heading: &str) -> String {
    let text = readme();
    let mark = format!("## {heading}");
    let start = text
        .find(&mark)
        .unwrap_or_else(|| panic!("a {heading} section"))
        + mark.len();
    let rest = &text[start..];
    rest[..rest.find("\n## ").unwrap_or(rest.len())].to_string()
}

/// The README's layout block: its indented lines from `## Layout` to the next heading.
fn layout_block() -> Vec<String> {
    readme_section("Layout")
        .lines()
        .filter(|l| l.starts_with("    "))
        .map(str::to_string)
        .collect()
}

#[test]
fn every_folder_the_readme_layout_names_exists_and_every_crate_is_named() {
    let block = layout_block();
    let named: Vec<String> = block
        .iter()
        .filter_map(|l| l.split_whitespace().next())
        .filter(|w| w.ends_with('/'))
        .map(str::to_string)
        .collect();
    assert!(named.len() >= 6, "{named:?}");
    for d in &named {
        assert!(
            root().join(d).is_dir(),
            "README names {d}, which does not exist"
        );
    }
    // Every workspace member is in the layout.
    let manifest = std::fs::read_to_string(root().join("Cargo.toml")).unwrap();
    let members = manifest
        .split("members = [")
        .nth(1)
        .and_then(|m| m.split(']').next())
        .expect("workspace members");
    for m in members.split(',').map(|m| m.trim().trim_matches('"')) {
        assert!(
            named.iter().any(|d| d.trim_end_matches('/') == m),
            "workspace member {m} is not in the README's layout"
        );
    }
}

#[test]
fn every_rig_stage_the_readme_names_is_a_module_of_the_rig() {
    let block = layout_block().join(" ");
    let rig = block
        .split("the rig")
        .nth(1)
        .and_then(|r| r.split('(').nth(1))
        .and_then(|r| r.split(')').next())
        .expect("the rig's modules in parentheses");
    let dir = root().join("plant/app/src/rig");
    let mut named = Vec::new();
    for word in rig.split(',').map(|w| w.trim()) {
        let file = word.replace(' ', "_").replace("run_loop", "run");
        assert!(
            dir.join(format!("{file}.rs")).is_file(),
            "README names the rig module '{word}', which is not plant/app/src/rig/{file}.rs"
        );
        named.push(file);
    }
    for e in std::fs::read_dir(&dir).unwrap().flatten() {
        let name = e
            .file_name()
            .to_string_lossy()
            .trim_end_matches(".rs")
            .to_string();
        if name != "mod" {
            assert!(
                named.contains(&name),
                "rig module {name} is not in the README's layout"
            );
        }
    }
}

/// The text between `<!-- BEGIN name -->` and `<!-- END name -->` in `doc`.
fn embedded<'a>(doc: &'a str, name: &str) -> &'a str {
    maglev_shared::docs::block(doc, name).unwrap_or_else(|| panic!("no block {name}"))
}

#[test]
fn results_md_is_the_report_the_committed_studies_json_renders_to() {
    use maglev_plant_app::studies::report::render;
    let dir = root().join("docs/results");
    let text =
        std::fs::read_to_string(dir.join("studies.json")).expect("docs/results/studies.json");
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report == render(&json, "").unwrap(),
        "docs/results/report.md is not what docs/results/studies.json renders to: rerun the studies"
    );
    let results = std::fs::read_to_string(root().join("docs/RESULTS.md")).unwrap();
    assert!(
        embedded(&results, "report.md") == render(&json, "results/").unwrap(),
        "docs/RESULTS.md's generated section differs from docs/results/report.md: copy it in \
         (figure links prefixed with results/)"
    );
    // Both models, full (not --quick), and every file the run lists is committed.
    assert_eq!(json["models"], serde_json::json!(["paper", "ems"]));
    assert_eq!(json["quick"], false);
    for f in json["files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(
            dir.join(f).is_file(),
            "docs/results/{f} is listed but missing"
        );
    }
}

/// The module car's studies (`studies --model ems --car modules`), committed in
/// docs/results/modules: its report is what its studies.json renders to, full, every file there.
#[test]
fn the_module_cars_studies_report_is_what_its_studies_json_renders_to() {
    use maglev_plant_app::studies::report::render;
    let dir = root().join("docs/results/modules");
    let text = std::fs::read_to_string(dir.join("studies.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let report = std::fs::read_to_string(dir.join("report.md")).unwrap();
    assert!(
        report == render(&json, "").unwrap(),
        "docs/results/modules/report.md is not what its studies.json renders to"
    );
    assert_eq!(json["models"], serde_json::json!(["ems-modules"]));
    assert_eq!(json["quick"], false);
    for f in json["files"].as_array().unwrap() {
        let f = f.as_str().unwrap();
        assert!(dir.join(f).is_file(), "docs/results/modules/{f} is missing");
    }
}

/// Every `maglev-plant` command in the job specs of docs/cluster, with the schedulers' variables
/// given sample values, parses with this build's flags.
#[test]
fn the_cluster_job_specs_use_flags_that_exist() {
    use clap::Parser;
    let dir = root().join("docs/cluster");
    let mut checked = 0;
    for entry in std::fs::read_dir(&dir).unwrap().flatten() {
        let text = std::fs::read_to_string(entry.path()).unwrap();
        for line in text.lines() {
            let line = line.trim().trim_start_matches("- ");
            if line.starts_with('#') || !line.starts_with("maglev-plant ") {
                continue;
            }
            let words: Vec<String> = line
                .replace('"', "")
                .replace("${SLURM_CPUS_PER_TASK:-2}", "2")
                .replace("${MAGLEV_STUDIES:---model both}", "--model both")
                .replace(
                    "${MAGLEV_MARGINS:---model ems --vehicle mg2}",
                    "--model ems --vehicle mg2",
                )
                .split_whitespace()
                .map(|w| {
                    w.replace("$JOB_COMPLETION_INDEX", "0")
                        .replace("$I", "0")
                        .replace("$N", "8")
                        .replace("$WHAT", "studies")
                })
                .collect();
            if let Err(e) = maglev_plant_app::cli::Cli::try_parse_from(&words) {
                panic!("{}: `{line}` does not parse: {e}", entry.path().display());
            }
            checked += 1;
        }
    }
    assert!(checked >= 5, "only {checked} commands found");
}

/// The committed margins runs, in the order the docs show them.
const MARGINS: [(&str, &str); 6] = [
    ("paper MG-1", "paper-mg1"),
    ("paper MG-2", "paper-mg2"),
    ("EMS MG-1", "ems-mg1"),
    ("EMS MG-2", "ems-mg2"),
    ("EMS modules MG-1", "ems-modules-mg1"),
    ("EMS modules MG-2", "ems-modules-mg2"),
];

#[test]
fn the_margins_tables_are_the_committed_margins_json_rendered() {
    use maglev_plant_app::margins::outputs::{from_json, side_by_side, table};
    let dir = root().join("docs/results/margins");
    let jsons: Vec<serde_json::Value> = MARGINS
        .iter()
        .map(|(_, d)| {
            let text = std::fs::read_to_string(dir.join(d).join("margins.json")).unwrap();
            serde_json::from_str(&text).unwrap()
        })
        .collect();
    let results = std::fs::read_to_string(root().join("docs/RESULTS.md")).unwrap();
    for ((_, d), json) in MARGINS.iter().zip(&jsons) {
        let t = table(&from_json(json).unwrap());
        let md = std::fs::read_to_string(dir.join(d).join("margins.md")).unwrap();
        assert!(
            md == t,
            "docs/results/margins/{d}/margins.md is not its margins.json's table"
        );
        let name = format!("margins/{d}/margins.md");
        assert!(
            embedded(&results, &name) == t,
            "docs/RESULTS.md's {name} block should be:\n{t}"
        );
        // The paper's margins are against ±15 mm, the EMS's against the default ±10 mm.
        assert_eq!(json["quick"], false, "{d}");
    }
    let labelled: Vec<(&str, &serde_json::Value)> =
        MARGINS.iter().map(|(l, _)| *l).zip(&jsons).collect();
    let side = side_by_side(&labelled).unwrap();
    for doc in ["README.md", "docs/RESULTS.md"] {
        let text = std::fs::read_to_string(root().join(doc)).unwrap();
        assert!(
            embedded(&text, "margins side by side") == side,
            "{doc}'s side-by-side margins should be:\n{side}"
        );
    }
}

#[test]
fn the_readme_exit_status_table_is_the_codes_the_plant_exits_with() {
    use maglev_plant_app::ending::{Ending, ERROR, USAGE};
    let mut t = String::from("| status | meaning |\n| -----: | ------- |\n");
    for e in Ending::ALL {
        t += &format!("| {} | {} |\n", e.code(), e.meaning());
    }
    t += &format!("| {ERROR} | an error: bad input, a failed start (the message says which) |\n");
    t += &format!("| {USAGE} | a command line that cannot be parsed |\n");
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        embedded(&readme, "exit status") == t,
        "README.md's exit status table should be:\n{t}"
    );
}

#[test]
fn protocol_md_states_the_contract_the_code_has() {
    use maglev_plant_app::commands::contract::markdown;
    use maglev_shared::contract::{RunId, PROTOCOL_VERSION};
    use maglev_shared::layout::contract;
    use maglev_shared::layout::LAYOUT_HASH;
    let doc = std::fs::read_to_string(root().join("docs/PROTOCOL.md")).unwrap();
    let expected = markdown(&contract(&RunId::new("RUN-ID").unwrap()));
    assert!(
        embedded(&doc, "contract") == expected,
        "docs/PROTOCOL.md's contract block should be (maglev-plant contract):\n{expected}"
    );
    assert!(doc.contains(&format!("protocol version {PROTOCOL_VERSION}")));
    // One hash, in backticks, and it is the code's.
    let hashes: Vec<&str> = doc
        .split('`')
        .skip(1)
        .step_by(2)
        .filter(|t| t.len() == 16 && t.chars().all(|c| c.is_ascii_hexdigit()))
        .collect();
    assert_eq!(
        hashes,
        vec![format!("{LAYOUT_HASH:016x}")],
        "the hashes PROTOCOL.md states"
    );
}

/// Every key of report.json's `loop` and of the car's summary is named in OUTPUTS.md (a new key
/// undocumented fails here).
#[test]
fn outputs_md_names_every_report_key() {
    use maglev_shared::report::{LoopReport, ProcessReport, VehicleSummary};
    let doc = std::fs::read_to_string(root().join("docs/OUTPUTS.md")).unwrap();
    let keys =
        |v: serde_json::Value| -> Vec<String> { v.as_object().unwrap().keys().cloned().collect() };
    for k in keys(serde_json::to_value(LoopReport::default()).unwrap()) {
        assert!(
            doc.contains(&format!("`{k}`")),
            "OUTPUTS.md: loop key `{k}` undocumented"
        );
    }
    for k in keys(serde_json::to_value(VehicleSummary::default()).unwrap()) {
        assert!(
            doc.contains(&format!("`vehicle.{k}`")),
            "OUTPUTS.md: `vehicle.{k}` undocumented"
        );
    }
    for k in keys(serde_json::to_value(ProcessReport::default()).unwrap()) {
        assert!(
            doc.contains(&format!("`{k}`")),
            "OUTPUTS.md: processes key `{k}` undocumented"
        );
    }
}

/// PROTOCOL.md's hash recipe, followed word for word on `maglev-plant contract --json`, gives
/// the hash the code computes: a client in another language can check its own layouts so.
#[test]
fn protocol_md_hash_recipe_gives_the_layout_hash() {
    use maglev_shared::contract::RunId;
    use maglev_shared::layout::LAYOUT_HASH;
    let doc = std::fs::read_to_string(root().join("docs/PROTOCOL.md")).unwrap();
    for stated in [
        "64-bit FNV-1a (offset basis `0xcbf29ce484222325`, prime `0x100000001b3`",
        "each fed as its 8 little-endian bytes",
        "its size, its alignment and the byte offset of each of its fields",
    ] {
        assert!(doc.contains(stated), "PROTOCOL.md no longer says: {stated}");
    }
    let c = serde_json::to_value(maglev_shared::layout::contract(
        &RunId::new("RUN-ID").unwrap(),
    ))
    .unwrap();
    let num = |v: &serde_json::Value| v.as_u64().expect("a number");
    let mut words = vec![num(&c["protocol_version"]), num(&c["max_magnets"])];
    let layouts = c["layouts"].as_array().unwrap();
    assert_eq!(layouts[0]["name"], "Hello", "Hello first");
    for l in layouts {
        words.extend([num(&l["size"]), num(&l["align"])]);
        words.extend(
            l["fields"]
                .as_array()
                .unwrap()
                .iter()
                .map(|f| num(&f["offset"])),
        );
    }
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in words.iter().flat_map(|w| w.to_le_bytes()) {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    assert_eq!(h, LAYOUT_HASH);
    assert_eq!(c["layout_hash"], format!("{LAYOUT_HASH:016x}"));
}

/// Three significant figures, in ms.
fn ms3(s: f64) -> String {
    let ms = s * 1e3;
    if ms >= 10.0 {
        format!("{ms:.1} ms")
    } else {
        format!("{ms:.2} ms")
    }
}

/// Poles as MODEL.md writes them: reals and conjugate pairs, with a true minus sign.
fn poles(list: &serde_json::Value) -> String {
    let p: Vec<(f64, f64)> = list
        .as_array()
        .unwrap()
        .iter()
        .map(|z| (z[0].as_f64().unwrap(), z[1].as_f64().unwrap()))
        .collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < p.len() {
        let (re, im) = p[i];
        if im.abs() > 1e-9 && i + 1 < p.len() && (p[i + 1].1 + im).abs() < 1e-9 {
            out.push(format!("{re:.2} ± {:.2}i", im.abs()));
            i += 2;
        } else {
            out.push(format!("{re:.2}"));
            i += 1;
        }
    }
    out.join("; ").replace('-', "−")
}

#[test]
fn model_md_ems_poles_are_what_params_prints() {
    let mut cells: Vec<Vec<String>> = vec![Vec::new(); 4];
    for vehicle in ["mg1", "mg2"] {
        let o = maglev_tests::plant()
            .args(["params", "--model", "ems", "--vehicle", vehicle, "--json"])
            .output()
            .unwrap();
        assert!(o.status.success());
        let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let loops = &p["levitation_poles"];
        let binding = |k: &str| {
            let (h, q) = (
                loops["heave"][k].as_f64().unwrap(),
                loops["pitch"][k].as_f64().unwrap(),
            );
            if h <= q {
                "heave"
            } else {
                "pitch"
            }
        };
        for mode in ["heave", "pitch"] {
            let l = &loops[mode];
            let bold = |s: String| {
                if binding("delay_margin_s") == mode {
                    format!("**{s}**")
                } else {
                    s
                }
            };
            cells[0].push(poles(&l["sampled_s"]));
            cells[1].push(bold(ms3(l["delay_margin_s"].as_f64().unwrap())));
            cells[2].push(format!(
                "{:.1}° ({:.0} rad/s)",
                l["phase_margin_deg"].as_f64().unwrap(),
                l["crossover_rad_per_s"].as_f64().unwrap()
            ));
            cells[3].push(ms3(l["max_stable_period_s"].as_f64().unwrap()));
        }
    }
    let mut t = String::from(
        "| | MG-1 heave | MG-1 pitch | MG-2 heave | MG-2 pitch |\n| --- | --- | --- | --- | --- |\n",
    );
    for (name, row) in [
        "sampled poles s (1/s)",
        "delay margin",
        "phase margin (at)",
        "longest stable period, gains fixed",
    ]
    .iter()
    .zip(&cells)
    {
        t += &format!("| {name} | {} |\n", row.join(" | "));
    }
    let doc = std::fs::read_to_string(root().join("docs/MODEL.md")).unwrap();
    assert!(
        embedded(&doc, "ems poles") == t,
        "docs/MODEL.md §7.4's table should be (from params --model ems --json):\n{t}"
    );
}

/// The README's "Numbers" are those of the committed bench run: every table row and every
/// machine line of the section is a line of bench-results/latest.md, and every figure the prose
/// around them quotes (in bold) is in it too.
#[test]
fn readme_numbers_are_the_committed_bench_run() {
    let section = readme_section("Numbers");
    let bench = std::fs::read_to_string(root().join("bench-results/latest.md"))
        .expect("bench-results/latest.md");
    let lines: std::collections::HashSet<&str> = bench.lines().map(str::trim_end).collect();
    let mut checked = 0;
    for line in section.lines().map(str::trim_end) {
        if line.starts_with("| ") || line.contains(" vCPUs, kernel ") {
            assert!(
                lines.contains(line),
                "README.md's line is not in bench-results/latest.md:\n{line}"
            );
            checked += 1;
        }
    }
    assert!(checked > 20, "only {checked} lines checked");
    for bold in section.split("**").skip(1).step_by(2) {
        for figure in bold.split(|c: char| !(c.is_ascii_digit() || c == '.')) {
            if figure.chars().any(|c| c.is_ascii_digit()) {
                assert!(
                    bench.contains(figure),
                    "README.md quotes {figure} (in **{bold}**), which bench-results/latest.md does not hold"
                );
            }
        }
    }
}

/// The figures MODEL.md §6 and the README quote from §7.5's runs are those runs' figures: MG-2's
/// gap above h_z0 and its pitch delay margin with the weights used (the bold row of the block
/// `ems weights`, rendered by plant/tests/ems.rs), the same run as the crossings row's highest
/// MG-2 gap and §7.4's delay margin.
#[test]
fn the_mg2_gap_and_delay_margin_quoted_elsewhere_are_those_of_the_ems_runs() {
    let doc = std::fs::read_to_string(root().join("docs/MODEL.md")).unwrap();
    let used = embedded(&doc, "ems weights")
        .lines()
        .find(|l| l.contains("(used)"))
        .expect("the row of the weights used");
    let cells: Vec<&str> = used
        .split('|')
        .map(|c| c.trim().trim_matches('*'))
        .collect();
    let gap = cells[2].strip_prefix('+').expect("a gap above h_z0");
    let margin = cells[3];
    let gap_mm: f64 = gap.strip_suffix(" mm").unwrap().parse().unwrap();
    let margin_ms: f64 = margin.strip_suffix(" ms").unwrap().parse().unwrap();
    let h_z0_mm = 1e3
        * maglev_shared::params::VehicleParams::preset(maglev_shared::params::VehiclePreset::Mg2)
            .gap_z0_m;
    let highest = format!("–{:.1} mm MG-2 (highest at 100 km/h)", h_z0_mm + gap_mm);
    assert!(
        embedded(&doc, "ems checks").contains(&highest),
        "the crossings row should end its MG-2 gap with {highest}"
    );
    assert!(
        embedded(&doc, "ems poles").contains(&format!("**{margin}**")),
        "§7.4's MG-2 pitch delay margin should be {margin}"
    );
    let flat = |text: &str| text.split_whitespace().collect::<Vec<_>>().join(" ");
    for (file, text, sentence) in [
        (
            "docs/MODEL.md",
            flat(&doc),
            format!("its MG-2 gap reaches {gap} above h_z0 at 100 km/h"),
        ),
        (
            "README.md",
            flat(&readme()),
            format!("MG-2's gaps reach {gap} from nominal"),
        ),
        (
            "README.md",
            flat(&readme()),
            format!("a delay margin of {margin_ms:.1} ms at 1 kHz"),
        ),
    ] {
        assert!(
            text.contains(&sentence),
            "{file} should say \"{sentence}\" (MODEL.md §7.5's figures)"
        );
    }
}

/// OUTPUTS.md's misses.csv header and cause table are the code's (`MissLog::HEADER`,
/// `MissCause::ALL` with their names and meanings).
#[test]
fn outputs_md_states_the_misses_csv_the_code_writes() {
    use maglev_plant_app::rig::misses::MissLog;
    use maglev_shared::telemetry::MissCause;
    let doc = std::fs::read_to_string(root().join("docs/OUTPUTS.md")).unwrap();
    assert_eq!(
        embedded(&doc, "misses.csv header").trim(),
        MissLog::<Vec<u8>>::HEADER,
        "docs/OUTPUTS.md's misses.csv header"
    );
    let mut table = String::from("| cause | meaning |\n| --- | --- |\n");
    for c in MissCause::ALL {
        table += &format!("| `{}` | {} |\n", c.name(), c.meaning());
    }
    assert_eq!(
        embedded(&doc, "miss causes").trim(),
        table.trim(),
        "docs/OUTPUTS.md's cause table"
    );
    for key in [
        "misses_by_cause",
        "unknown_stamps",
        "telemetry_published",
        "telemetry_publish_ns",
        "telemetry_failed",
    ] {
        assert!(
            doc.contains(&format!("`{key}`")),
            "OUTPUTS.md names loop.{key}"
        );
    }
}

/// docs/LATENCY.md's evidence: each committed run's `report.json` rendered as the doc shows it.
#[test]
fn latency_md_tables_are_the_committed_runs_reports() {
    let dir = root().join("docs/results/latency");
    let report = |d: &str| -> serde_json::Value {
        let text = std::fs::read_to_string(dir.join(d).join("report.json"))
            .unwrap_or_else(|e| panic!("docs/results/latency/{d}/report.json: {e}"));
        serde_json::from_str(&text).unwrap()
    };
    let us = |v: &serde_json::Value| v.as_f64().unwrap() / 1e3;
    let causes = |l: &serde_json::Value| -> String {
        let by = l["misses_by_cause"].as_object().unwrap();
        let sum: u64 = by.values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(
            sum,
            l["deadline_misses"].as_u64().unwrap(),
            "every miss attributed"
        );
        let named: Vec<String> = by
            .iter()
            .filter(|(_, v)| v.as_u64() != Some(0))
            .map(|(k, v)| format!("{k} {v}"))
            .collect();
        if named.is_empty() {
            "–".into()
        } else {
            named.join(", ")
        }
    };
    let mut throttling = String::from(
        "| run | controller waiting | cycles | deadline misses | by cause | round trip p50 / p99 µs |\n| --- | --- | --: | --: | --- | --: |\n",
    );
    for (d, waiting) in [
        ("paced-10khz", "paced, SCHED_FIFO"),
        ("paced-50us-10khz", "paced 50 µs early, by hand, SCHED_FIFO"),
        ("paced-90us-10khz", "paced 90 µs early, by hand, SCHED_FIFO"),
        ("spin-10khz", "spin, SCHED_OTHER"),
    ] {
        let l = &report(d)["loop"];
        let (cycles, misses) = (
            l["cycles"].as_u64().unwrap(),
            l["deadline_misses"].as_u64().unwrap(),
        );
        throttling += &format!(
            "| `{d}` | {waiting} | {cycles} | {misses} ({:.3} %) | {} | {:.1} / {:.1} |\n",
            100.0 * misses as f64 / cycles as f64,
            causes(l),
            us(&l["round_trip_ns"]["p50"]),
            us(&l["round_trip_ns"]["p99"]),
        );
    }
    let l = &report("default-1khz")["loop"];
    let t = &l["loop_thread"];
    let one_khz = format!(
        "| run | plant step p50 / p99 / max µs | steps over 200 µs | loop thread: preempted / slept / minor faults / CPU s | deadline misses by cause |\n| --- | --: | --: | --: | --- |\n| `default-1khz` | {:.1} / {:.1} / {:.1} | {} | {} / {} / {} / {:.2} | {} |\n",
        us(&l["plant_step_ns"]["p50"]),
        us(&l["plant_step_ns"]["p99"]),
        us(&l["plant_step_ns"]["max"]),
        l["plant_steps_over_200us"],
        t["involuntary_switches"],
        t["voluntary_switches"],
        t["minor_faults"],
        t["cpu_ns"].as_f64().unwrap() / 1e9,
        causes(l),
    );
    let doc = std::fs::read_to_string(root().join("docs/LATENCY.md")).unwrap();
    for (name, table) in [
        ("latency throttling", throttling),
        ("latency 1 kHz", one_khz),
    ] {
        assert!(
            embedded(&doc, name) == table,
            "docs/LATENCY.md's block {name} should be:\n{table}"
        );
    }
}

/// docs/VIEWER.md's names and figures are the viewer's: its subprotocols, topic, schema and
/// encoding, the recording's chunk size, and the crates it adds to what the plant builds.
#[test]
fn viewer_md_states_the_viewers_constants() {
    use maglev_scope::{cdr, foxglove, record};
    let doc = std::fs::read_to_string(root().join("docs/VIEWER.md")).unwrap();
    let subprotocols = foxglove::SUBPROTOCOLS
        .iter()
        .map(|p| format!("`{p}`"))
        .collect::<Vec<_>>()
        .join(", ");
    let topic = format!(
        "`{}`, encoding `cdr`, schema `{}` (`ros2msg`)",
        cdr::TOPIC,
        cdr::SCHEMA_NAME
    );
    for (name, want) in [
        ("viewer subprotocols", subprotocols),
        ("viewer topic", topic),
        ("viewer chunk", format!("{} bytes", record::CHUNK_BYTES)),
    ] {
        assert_eq!(embedded(&doc, name).trim(), want, "VIEWER.md block {name}");
    }
    // The crates the viewer adds: its normal dependency tree less the plant application's.
    let tree = |package: &str| -> std::collections::BTreeSet<String> {
        let o = std::process::Command::new(env!("CARGO"))
            .args([
                "tree",
                "--offline",
                "-e",
                "normal",
                "--prefix",
                "none",
                "-p",
                package,
            ])
            .current_dir(root())
            .output()
            .expect("cargo tree runs");
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| l.split_whitespace().next())
            .filter(|n| !n.starts_with("maglev"))
            .map(str::to_string)
            .collect()
    };
    let added = tree("maglev-scope")
        .difference(&tree("maglev-plant-app"))
        .count();
    assert_eq!(
        embedded(&doc, "viewer crates").trim(),
        added.to_string(),
        "VIEWER.md's count of the crates the viewer adds"
    );
    // The README's screenshot is there.
    assert!(readme().contains("(docs/img/scope-page.png)"));
    let png = std::fs::read(root().join("docs/img/scope-page.png")).unwrap();
    assert_eq!(
        &png[..8],
        b"\x89PNG\r\n\x1a\n",
        "docs/img/scope-page.png is a PNG"
    );
}

#[test]
fn campaigns_md_example_is_a_campaign_and_its_tables_name_every_key() {
    use maglev_plant_app::campaign::spec;
    let doc = std::fs::read_to_string(root().join("docs/CAMPAIGNS.md")).unwrap();
    let block = doc
        .split("```toml\n")
        .nth(1)
        .and_then(|b| b.split("```").next())
        .expect("a toml example");
    let table: toml::Table = block.parse().expect("the example is TOML");
    let c = spec::parse(&table, &root().join("docs"), "CAMPAIGNS.md")
        .unwrap_or_else(|e| panic!("the example is refused: {e:#}"));
    assert_eq!(c.cases.len(), 2);
    for key in spec::EXPECT_KEYS {
        assert!(
            doc.contains(&format!("| `{key}")) || doc.contains(&format!(", `{key} = X`")),
            "CAMPAIGNS.md does not explain expect.{key}"
        );
    }
    assert!(doc.contains("`margin_<dimension>_min = X`"));
    for key in spec::TOP_KEYS.iter().chain(&spec::CASE_KEYS) {
        assert!(
            doc.contains(&format!("`{key}`")),
            "CAMPAIGNS.md does not name the key {key}"
        );
    }
}

#[test]
fn model_md_worst_case_jitter_table_is_what_params_prints() {
    let us = |s: f64| format!("{:.1} µs", s * 1e6);
    let mut t = String::from(
        "| model | car | constant-delay margin | worst-case jitter margin | worst loop | worst pattern |\n| --- | --- | ---: | ---: | --- | --- |\n",
    );
    for (model, vehicle, car) in [
        ("paper", "mg1", "rigid"),
        ("paper", "mg2", "rigid"),
        ("ems", "mg1", "rigid"),
        ("ems", "mg2", "rigid"),
        ("ems", "mg1", "modules"),
        ("ems", "mg2", "modules"),
    ] {
        let o = maglev_tests::plant()
            .args([
                "params",
                "--model",
                model,
                "--vehicle",
                vehicle,
                "--car",
                car,
                "--json",
            ])
            .output()
            .unwrap();
        assert!(o.status.success());
        let p: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let worst = p["jitter_worst_margin_s"].as_f64().unwrap();
        let (name, l) = p["levitation_poles"]
            .as_object()
            .unwrap()
            .iter()
            .find(|(_, l)| l["jitter_worst_margin_s"].as_f64() == Some(worst))
            .unwrap();
        t += &format!(
            "| {model} {} | {car} | {} | {} | {name} | {} |\n",
            vehicle.to_uppercase().replace("MG", "MG-"),
            us(p["delay_margin_s"].as_f64().unwrap()),
            us(worst),
            l["jitter_worst_pattern"].as_str().unwrap()
        );
    }
    let doc = std::fs::read_to_string(root().join("docs/MODEL.md")).unwrap();
    assert!(
        embedded(&doc, "worst jitter") == t,
        "MODEL.md's worst-case jitter table should be:\n{t}"
    );
}

/// docs/PROTOCOL.md's "What it costs" over UDP is the committed bench run's
/// (bench-results/udp-latency.json): every round trip and both ratios.
#[test]
fn protocol_md_udp_costs_are_the_committed_bench_run() {
    let doc = std::fs::read_to_string(root().join("docs/PROTOCOL.md")).unwrap();
    let at = doc
        .find("- **What it costs.**")
        .expect("the UDP costs paragraph");
    let para: String = doc[at..].split("\n- **").next().unwrap().replace('\n', " ");
    let j: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(root().join("bench-results/udp-latency.json")).unwrap(),
    )
    .unwrap();
    let rt = &j["round_trip"];
    let us = |v: &serde_json::Value| format!("{:.1}", v.as_f64().unwrap() / 1e3);
    for k in ["loop_udp", "udp_busy", "iox_busy", "uds_busy"] {
        let pair = format!("{} / {}", us(&rt[k]["p50_ns"]), us(&rt[k]["p99_ns"]));
        assert!(para.contains(&pair), "{k}: {pair} not in: {para}");
    }
    for k in ["loop_udp_vs_raw_udp_p50", "loop_udp_vs_raw_udp_p99"] {
        let x = format!("{:.2}×", j["ratios"][k].as_f64().unwrap());
        assert!(para.contains(&x), "{k}: {x} not in: {para}");
    }
}
