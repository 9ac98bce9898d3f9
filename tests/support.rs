//! What the test modules share: running the `rollcli` binary, reading its tables, the
//! small study most CLI tests use, and running studies and samples in-process.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rollcore::{
    CellResult, Isa, Kernel, SampleMetrics, SampleParams, SimSettings, Study, Trajectory, run_cells,
};

/// Runs `rollcli` with `args` in `dir`.
pub fn rollcli(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rollcli"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("rollcli runs")
}

/// A CSV file as (header, rows of fields).
pub fn read_csv(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut r = csv::Reader::from_path(path).expect("csv opens");
    let header = r
        .headers()
        .expect("header")
        .iter()
        .map(String::from)
        .collect();
    let rows = r
        .records()
        .map(|x| x.expect("row").iter().map(String::from).collect())
        .collect();
    (header, rows)
}

/// A small study: 2 gain sets × 2 wave amplitudes, 12 samples with drawn phase and α0.
pub const SMALL: &str = r#"
seed = 11
samples = 12
design = "latin"
[sim]
dt = 0.002
duration = 6.0
settling_band = 0.02
[plant]
beta = { dist = "uniform", low = 0.2, high = 0.6 }
[wave]
amplitude = [0.0, 0.3]
omega = 2.0
phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }
[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 0.08
[initial]
alpha = { dist = "uniform", low = -0.5, high = 0.5 }
[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
[[gains]]
name = "weak"
k1 = 0.1
k2 = 0.0
[output]
samples = true
trajectories = true
record_every = 5
"#;

/// Writes `text` as `dir/study.toml` and returns its path.
pub fn write_config(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("study.toml");
    std::fs::write(&p, text).expect("config written");
    p
}

/// The study of the report tests (`tests/data/report_study.toml`, shared with the Python
/// report and plot tests): 2 gain sets × F (2) × Ω (3) × ω_max (2) = 24 cells of 8
/// samples, with samples.csv and trajectories.mcap; F = 0.2
/// near resonance capsizes the ship when the motor is small.
pub const REPORT_STUDY: &str = include_str!("data/report_study.toml");

/// A study from TOML text (panics with the error: the texts here are valid).
pub fn study(text: &str) -> Study {
    let spec = toml::from_str(text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    Study::new(spec).unwrap_or_else(|e| panic!("{e}\n{text}"))
}

/// Every cell of a study, in order.
pub fn run_study(s: &Study) -> Vec<CellResult> {
    let mut cells = Vec::new();
    run_cells(
        s,
        0..s.n_cells(),
        Default::default(),
        |r| -> Result<(), ()> {
            cells.push(r);
            Ok(())
        },
    )
    .unwrap_or_else(|_| panic!("sweep failed"));
    cells
}

/// `params` on lanes of type `L`, on the fastest kernel that computes them.
pub fn simulate<L: rollcore::Lane>(
    sim: &SimSettings,
    params: &[SampleParams],
) -> Vec<SampleMetrics> {
    Kernel::for_samples(sim, params).run::<L>(sim, params)
}

/// `params` with instruction set `isa`, on the fastest kernel that computes them.
pub fn simulate_on(isa: Isa, sim: &SimSettings, params: &[SampleParams]) -> Vec<SampleMetrics> {
    Kernel::for_samples(sim, params).run_on(isa, sim, params)
}

/// One sample recorded every `every` points, on the fastest kernel that computes it.
pub fn record(sim: &SimSettings, p: &SampleParams, every: u64) -> (SampleMetrics, Trajectory) {
    rollcore::record(
        Kernel::for_samples(sim, std::slice::from_ref(p)),
        sim,
        p,
        every,
    )
}

/// Every entry below `dir` except rollcli's own `.rollcli/`, as relative path → SHA-256
/// of its content ("dir" for a directory): equal before and after a command when it
/// changed no file in `dir`.
pub fn tree(dir: &Path) -> std::collections::BTreeMap<String, String> {
    use sha2::{Digest, Sha256};
    fn walk(root: &Path, at: &Path, out: &mut std::collections::BTreeMap<String, String>) {
        let Ok(entries) = std::fs::read_dir(at) else {
            return;
        };
        for e in entries.filter_map(|e| e.ok()) {
            let p = e.path();
            let rel = p
                .strip_prefix(root)
                .expect("below root")
                .to_string_lossy()
                .into_owned();
            if rel == ".rollcli" {
                continue;
            }
            if p.is_dir() {
                out.insert(rel, "dir".into());
                walk(root, &p, out);
            } else {
                let bytes = std::fs::read(&p).expect("readable");
                let h: String = Sha256::digest(&bytes)
                    .iter()
                    .map(|b| format!("{b:02x}"))
                    .collect();
                out.insert(rel, h);
            }
        }
    }
    let mut out = std::collections::BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// Starts `rollcli args` in `dir` with `env`, stderr piped.
pub fn spawn(dir: &Path, args: &[&str], env: &[(&str, &str)]) -> std::process::Child {
    let mut c = Command::new(env!("CARGO_BIN_EXE_rollcli"));
    c.current_dir(dir)
        .args(args)
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped());
    for (k, v) in env {
        c.env(k, v);
    }
    c.spawn().expect("rollcli starts")
}

/// Waits (at most two minutes: a wide margin for a loaded machine) until `ready` holds.
pub fn wait_until(what: &str, mut ready: impl FnMut() -> bool) {
    let until = std::time::Instant::now() + std::time::Duration::from_secs(120);
    while !ready() {
        assert!(
            std::time::Instant::now() < until,
            "waited two minutes for {what}"
        );
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// Sends signal `sig` to `child`.
#[cfg(unix)]
pub fn signal(child: &std::process::Child, sig: i32) {
    // SAFETY: kill(2) on the pid of a child this test started and has not reaped.
    let r = unsafe { libc::kill(child.id() as libc::pid_t, sig) };
    assert_eq!(r, 0, "kill({}, {sig})", child.id());
}
