//! A real scheduler, not only job specs: a one-node Slurm (munged, slurmctld, slurmd, Debian's
//! `slurm-wlm` and `munge`) that the test starts itself in a scratch directory, running the job
//! specs of docs/cluster/ as they are — the studies and the margins as job arrays, each followed
//! by its merge job — and the merged results compared byte for byte with one unsharded run on
//! this machine. Needs root and the two packages (`apt-get install slurm-wlm munge`, as `.ci/run`
//! does); about a minute, in the default run:
//!
//!     cargo test --release -p maglev-tests --test slurm -- --nocapture

use maglev_tests::*;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

const LIMIT: Duration = Duration::from_secs(900);

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The daemons of a one-node cluster, stopped (and reaped) when dropped.
struct Cluster {
    dir: PathBuf,
    daemons: Vec<std::process::Child>,
}

impl Drop for Cluster {
    fn drop(&mut self) {
        for d in &mut self.daemons {
            let _ = d.kill();
            let _ = d.wait();
        }
    }
}

fn hostname() -> String {
    let o = Command::new("hostname").arg("-s").output().unwrap();
    String::from_utf8_lossy(&o.stdout).trim().to_string()
}

impl Cluster {
    fn conf(&self) -> PathBuf {
        self.dir.join("slurm.conf")
    }

    /// A command of Slurm's (sbatch, squeue, sinfo) against this cluster, with this build's
    /// maglev-plant first on PATH.
    fn tool(&self, name: &str) -> Command {
        let bin = binaries().0.parent().unwrap().to_path_buf();
        let mut c = Command::new(name);
        c.env("SLURM_CONF", self.conf()).env(
            "PATH",
            format!(
                "{}:{}",
                bin.display(),
                std::env::var("PATH").unwrap_or_default()
            ),
        );
        c
    }

    fn start(dir: &Path) -> Self {
        let host = hostname();
        let key = dir.join("munge.key");
        let socket = dir.join("munge.socket");
        let o = Command::new("mungekey")
            .args(["--create", "--force", "--keyfile"])
            .arg(&key)
            .output()
            .expect("mungekey (apt-get install munge)");
        assert!(
            o.status.success(),
            "mungekey: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let log = |name: &str| std::fs::File::create(dir.join(name)).unwrap();
        let munged = Command::new("munged")
            .arg("--foreground")
            .arg("--force")
            .arg(format!("--key-file={}", key.display()))
            .arg(format!("--socket={}", socket.display()))
            .arg(format!("--pid-file={}", dir.join("munged.pid").display()))
            .arg(format!("--log-file={}", dir.join("munged.log").display()))
            .arg(format!("--seed-file={}", dir.join("munged.seed").display()))
            .stderr(log("munged.stderr"))
            .spawn()
            .expect("munged");
        let mut c = Cluster {
            dir: dir.to_path_buf(),
            daemons: vec![munged],
        };
        let until = Instant::now() + Duration::from_secs(10);
        while !socket.exists() {
            assert!(
                Instant::now() < until,
                "munged did not start: see {}",
                dir.display()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
        let (ctld_port, d_port) = (scope::free_port(), scope::free_port());
        let state = dir.join("state");
        let spool = dir.join("spool");
        std::fs::create_dir_all(&state).unwrap();
        std::fs::create_dir_all(&spool).unwrap();
        let conf = format!(
            "ClusterName=maglev-test\nSlurmctldHost={host}(127.0.0.1)\nSlurmUser=root\nSlurmdUser=root\n\
             SlurmctldPort={ctld_port}\nSlurmdPort={d_port}\nAuthType=auth/munge\nCredType=cred/munge\n\
             AuthInfo=socket={sock}\nStateSaveLocation={state}\nSlurmdSpoolDir={spool}\n\
             SlurmctldPidFile={dir}/slurmctld.pid\nSlurmdPidFile={dir}/slurmd.pid\n\
             SlurmctldLogFile={dir}/slurmctld.log\nSlurmdLogFile={dir}/slurmd.log\n\
             ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\nMpiDefault=none\n\
             SwitchType=switch/none\nJobAcctGatherType=jobacct_gather/none\n\
             AccountingStorageType=accounting_storage/none\nSelectType=select/cons_tres\n\
             SelectTypeParameters=CR_CPU\nReturnToService=2\nSlurmdTimeout=30\nInactiveLimit=0\n\
             NodeName={host} NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN\n\
             PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP\n",
            sock = socket.display(),
            state = state.display(),
            spool = spool.display(),
            dir = dir.display(),
        );
        std::fs::write(c.conf(), conf).unwrap();
        for daemon in ["slurmctld", "slurmd"] {
            let mut cmd = Command::new(daemon);
            cmd.args(["-D", "-f"]).arg(c.conf());
            if daemon == "slurmctld" {
                // A fresh state: no jobs or nodes of an earlier cluster.
                cmd.arg("-c");
            }
            cmd.stdout(log(&format!("{daemon}.stdout")))
                .stderr(log(&format!("{daemon}.stderr")));
            c.daemons.push(cmd.spawn().expect(daemon));
            std::thread::sleep(Duration::from_millis(500));
        }
        // Until the node is idle and takes jobs.
        let until = Instant::now() + Duration::from_secs(60);
        loop {
            let o = c.tool("sinfo").args(["-h", "-o", "%T"]).output().unwrap();
            let state = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if state == "idle" {
                break;
            }
            assert!(
                Instant::now() < until,
                "the node is `{state}`, not idle: see {}",
                dir.display()
            );
            std::thread::sleep(Duration::from_millis(250));
        }
        c
    }

    /// `sbatch --parsable` of a job spec in `work`, with `args` before it, `script_args` after
    /// it and `env` in the job's environment (`--export` splits its list at commas, so
    /// values go through sbatch's own environment): the job id.
    fn submit(
        &self,
        work: &Path,
        args: &[&str],
        env: &[(&str, &str)],
        script: &str,
        script_args: &[&str],
    ) -> String {
        let o = self
            .tool("sbatch")
            .envs(env.iter().copied())
            .arg("--parsable")
            .arg("--export=ALL")
            .arg(format!("--chdir={}", work.display()))
            .args(args)
            .arg(root().join(script))
            .args(script_args)
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "sbatch {script}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        String::from_utf8_lossy(&o.stdout).trim().to_string()
    }

    /// Waits until none of `jobs` is queued or running.
    fn wait(&self, jobs: &[&str]) {
        let until = Instant::now() + LIMIT;
        loop {
            let o = self
                .tool("squeue")
                .args(["-h", "-o", "%i %T", "-j", &jobs.join(",")])
                .output()
                .unwrap();
            let left = String::from_utf8_lossy(&o.stdout).trim().to_string();
            if left.is_empty() {
                return;
            }
            assert!(Instant::now() < until, "jobs still queued: {left}");
            std::thread::sleep(Duration::from_millis(500));
        }
    }
}

/// Every file under `dir` but the run markers (they name the command that wrote them: the
/// merge, or the unsharded run), by relative path.
fn files(dir: &Path) -> Vec<(String, Vec<u8>)> {
    fn walk(dir: &Path, at: &str, out: &mut Vec<(String, Vec<u8>)>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let name = format!("{at}{}", e.file_name().to_string_lossy());
            if e.path().is_dir() {
                walk(&e.path(), &format!("{name}/"), out);
            } else if !name.ends_with(".maglev-run") {
                out.push((name, std::fs::read(e.path()).unwrap()));
            }
        }
    }
    let mut out = Vec::new();
    walk(dir, "", &mut out);
    out.sort();
    out
}

#[test]
fn the_studies_and_the_margins_as_slurm_job_arrays_merge_to_what_one_machine_writes() {
    let _serial = serial();
    let dir = scratch("slurm");
    let cluster = Cluster::start(&dir);
    let work = dir.join("work");
    std::fs::create_dir_all(work.join("shards")).unwrap();
    // The docs' job specs, smaller: two slices each, the quick studies, two margins.
    let margins = "--model ems --vehicle mg2 --quick --no-realtime --dimensions delay_s,drop_rate";
    let studies_job = cluster.submit(
        &work,
        &["--array=0-1"],
        &[("MAGLEV_STUDIES", "--quick")],
        "docs/cluster/slurm-studies.sh",
        &[],
    );
    let studies_merge = cluster.submit(
        &work,
        &[&format!("--dependency=afterok:{studies_job}")],
        &[],
        "docs/cluster/slurm-merge.sh",
        &["studies"],
    );
    let margins_job = cluster.submit(
        &work,
        &["--array=0-1"],
        &[("MAGLEV_MARGINS", margins)],
        "docs/cluster/slurm-margins.sh",
        &[],
    );
    let margins_merge = cluster.submit(
        &work,
        &[&format!("--dependency=afterok:{margins_job}")],
        &[],
        "docs/cluster/slurm-merge.sh",
        &["margins"],
    );
    cluster.wait(&[&studies_job, &studies_merge, &margins_job, &margins_merge]);
    // The same on one machine, unsharded.
    let mut cmd = plant();
    cmd.args(["studies", "--quick", "--quiet", "--out"])
        .arg(dir.join("one/studies"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    let mut cmd = plant();
    cmd.arg("margins")
        .args(margins.split(' '))
        .args(["--quiet", "--out"])
        .arg(dir.join("one/margins"));
    let o = run_with_watchdog(cmd, LIMIT);
    assert!(o.status.success(), "{}", stderr(&o));
    for what in ["studies", "margins"] {
        for i in 0..2 {
            let f = work.join(format!("shards/{what}-{i}/shard-{i}-of-2.json"));
            let shard: serde_json::Value = read_json(&f);
            assert!(
                !shard["results"].as_array().unwrap().is_empty(),
                "{what} {i}: empty slice"
            );
        }
        let merged = work.join("results").join(what);
        assert!(
            merged.join(".maglev-run").is_file(),
            "no merged {what}: the jobs' logs are in {}",
            work.join("shards").display()
        );
        let (a, b) = (files(&merged), files(&dir.join("one").join(what)));
        assert_eq!(
            a.iter().map(|f| &f.0).collect::<Vec<_>>(),
            b.iter().map(|f| &f.0).collect::<Vec<_>>(),
            "{what}: the merge wrote other files"
        );
        for ((name, x), (_, y)) in a.iter().zip(&b) {
            assert!(
                x == y,
                "{what}/{name} of the Slurm merge differs from one machine's"
            );
        }
    }
    drop(cluster);
}
