//! What the test modules share: running the `rollcli` binary, reading its tables, the
//! small study most CLI tests use, and running studies and samples in-process.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use rollcore::{
    CellResult, Isa, Kernel, SampleMetrics, SampleParams, SimSettings, Study, Trajectory, run_cells,
};

/// The test binary's allocator: the system's, counting the bytes each thread asks for, so
/// that a test can show that some work was never done without reading a clock.
struct CountingAlloc;

thread_local! {
    static ALLOCATED: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

fn count(bytes: usize) {
    // try_with: no count while a thread is torn down.
    let _ = ALLOCATED.try_with(|c| c.set(c.get() + bytes as u64));
}

// SAFETY: every call is forwarded unchanged to the system allocator; counting touches
// only a thread-local Cell that needs no allocation.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: the caller's contract for `alloc` is passed on unchanged.
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: std::alloc::Layout) -> *mut u8 {
        count(layout.size());
        // SAFETY: as above.
        unsafe { std::alloc::System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        count(new_size.saturating_sub(layout.size()));
        // SAFETY: as above.
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        // SAFETY: as above.
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAlloc = CountingAlloc;

/// Bytes allocated so far by the calling thread (growth of reallocations included).
pub fn allocated_by_this_thread() -> u64 {
    ALLOCATED.with(|c| c.get())
}

/// Prints a line that every run shows: written to the process's stderr directly, past the
/// test harness's capture (which holds only `print!` and `eprint!` output).
pub fn notice(msg: &str) {
    let _ = writeln!(std::io::stderr(), "note: {msg}");
}

/// Whether the tests run under CI (the environment variable `CI` is set and not empty).
pub fn under_ci() -> bool {
    std::env::var_os("CI").is_some_and(|v| !v.is_empty())
}

/// A check of `test` that cannot run here, for the reason `why`: printed as skipped, and
/// under CI a failure, because there every test must run.
pub fn skip(test: &str, why: &str) {
    assert!(
        !under_ci(),
        "{test} cannot run here ({why}), but under CI every test must run"
    );
    notice(&format!("SKIPPED {test}: {why}"));
}

/// A tmpfs mounted at `dir` with the mount options `opts` (the full-disk and read-only
/// checks), unmounted on drop. Only root can mount: elsewhere `None`, printed as a skip of
/// `test`, and under CI a failure ([`skip`]).
pub struct Tmpfs(PathBuf);

impl Tmpfs {
    pub fn mount(dir: &Path, opts: &str, test: &str) -> Option<Self> {
        let uid = Command::new("id").arg("-u").output().ok()?;
        if String::from_utf8_lossy(&uid.stdout).trim() != "0" {
            skip(test, "not root: it mounts a tmpfs");
            return None;
        }
        std::fs::create_dir_all(dir).expect("mount point");
        let st = Command::new("mount")
            .args(["-t", "tmpfs", "-o", opts, "tmpfs"])
            .arg(dir)
            .status()
            .expect("mount runs");
        assert!(
            st.success(),
            "root could not mount a tmpfs at {}",
            dir.display()
        );
        Some(Self(dir.to_path_buf()))
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(&self.0).status();
    }
}

/// The instruction sets this CPU runs. The others are printed as skipped by `test`: no
/// machine has every one, so this is no failure under CI.
pub fn available_isas(test: &str) -> Vec<Isa> {
    let (have, lacking): (Vec<Isa>, Vec<Isa>) =
        Isa::ALL.into_iter().partition(|i| i.is_available());
    if !lacking.is_empty() {
        notice(&format!(
            "{test}: skipped the instruction sets {lacking:?}, which this CPU lacks"
        ));
    }
    have
}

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

/// The Melnikov integrals along a homoclinic or heteroclinic orbit with rate p0(t):
/// (∫ p0² dt, ∫ p0(t) w(t) dt) for the forcing's shape w, by the midpoint rule on
/// [−60, 60] at 240 000 points. For rates that decay like e^{−|t|} or faster the tails
/// (e^{−60}) and the O(h²) error lie far below 1e-9.
pub fn melnikov_integrals(p0: impl Fn(f64) -> f64, w: impl Fn(f64) -> f64) -> (f64, f64) {
    let (n, a, b) = (240_000, -60.0, 60.0);
    let h = (b - a) / n as f64;
    let (mut damp, mut force) = (0.0, 0.0);
    for k in 0..n {
        let t = a + (k as f64 + 0.5) * h;
        damp += p0(t) * p0(t) * h;
        force += p0(t) * w(t) * h;
    }
    (damp, force)
}
