//! The README's promises about flags and outputs that the other modules leave alone, each held to its word,
//! and its numbers about the examples' results, recomputed from the examples themselves: each claim is
//! rebuilt from the output and must appear in the README word for word, so that neither can drift.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::process::{Command, Output, Stdio};

use rollcore::columns::{self as table, Value};

use crate::support::{self, REPORT_STUDY, SMALL, read_csv, rollcli, write_config};

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "rollcli failed: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).expect("json file")).expect("json")
}

/// Every file of a directory, by name.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| {
            (
                e.file_name().to_string_lossy().into_owned(),
                std::fs::read(e.path()).expect("file"),
            )
        })
        .collect()
}

// ----------------------------------------------------------------------------------------
// "A progress bar with ETA and sample-steps/s goes to stderr when it is a terminal. It is
// hidden with --quiet or when stderr is redirected."
// ----------------------------------------------------------------------------------------

/// Runs `rollcli args` in `dir` with stderr on a new pseudo-terminal (80 × 24) and stdout
/// on a pipe; returns the exit status and everything written to the terminal.
#[cfg(unix)]
fn run_on_a_terminal(dir: &Path, args: &[&str]) -> (std::process::ExitStatus, String) {
    use std::io::Read;
    use std::os::fd::{FromRawFd, OwnedFd};

    let (mut master, mut slave) = (0, 0);
    let size = libc::winsize {
        ws_row: 24,
        ws_col: 80,
        ws_xpixel: 0,
        ws_ypixel: 0,
    };
    // SAFETY: openpty writes two descriptors into the two ints; name and termios may be
    // null, the window size is a valid struct for the call's duration.
    let rc = unsafe {
        libc::openpty(
            &mut master,
            &mut slave,
            std::ptr::null_mut(),
            std::ptr::null(),
            &size,
        )
    };
    assert_eq!(rc, 0, "openpty: {}", std::io::Error::last_os_error());
    // SAFETY: both descriptors were just opened and are owned by nothing else.
    let (master, slave) = unsafe { (OwnedFd::from_raw_fd(master), OwnedFd::from_raw_fd(slave)) };
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_rollcli"));
    cmd.current_dir(dir)
        .args(args)
        .env("TERM", "xterm")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::from(slave));
    let mut child = cmd.spawn().expect("rollcli starts");
    // The child holds the terminal's other end; ours closes with the command.
    drop(cmd);
    let mut reader = std::fs::File::from(master);
    let mut out = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        match reader.read(&mut buf) {
            Ok(0) => break,
            Ok(n) => out.extend_from_slice(&buf[..n]),
            // Linux reports EIO once the last holder of the terminal's other end exits.
            Err(e) if e.raw_os_error() == Some(libc::EIO) => break,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => panic!("reading the terminal: {e}"),
        }
    }
    let status = child.wait().expect("rollcli ends");
    (status, String::from_utf8_lossy(&out).into_owned())
}

#[cfg(unix)]
#[test]
fn the_progress_bar_shows_on_a_terminal_and_hides_when_redirected_or_quiet() {
    let dir = tempfile::tempdir().expect("tmp");
    // About 10^8 sample-steps (a second or so): the bar draws at its first update and then
    // at 4 Hz, so a run of any length shows it at least once.
    write_config(
        dir.path(),
        &SMALL
            .replace("samples = 12", "samples = 2000")
            .replace("trajectories = true", "trajectories = false"),
    );
    let (status, screen) = run_on_a_terminal(dir.path(), &["sweep", "study.toml", "-o", "tty"]);
    assert!(status.success(), "{status}: {screen}");
    for part in ["ETA", "sample-steps/s", "%"] {
        assert!(
            screen.contains(part),
            "no `{part}` in the terminal's output: {screen:?}"
        );
    }
    // --quiet on the same terminal: no bar.
    let (status, quiet) = run_on_a_terminal(
        dir.path(),
        &["sweep", "study.toml", "-o", "quiet", "--quiet"],
    );
    assert!(status.success(), "{status}: {quiet}");
    assert!(
        !quiet.contains("sample-steps/s") && !quiet.contains("ETA"),
        "--quiet drew a bar: {quiet:?}"
    );
    // Redirected to a pipe: no bar, no control characters.
    let o = rollcli(dir.path(), &["sweep", "study.toml", "-o", "piped"]);
    ok(&o);
    let err = stderr(&o);
    assert!(
        !err.contains("ETA") && !err.contains('\r') && !err.contains('\u{1b}'),
        "a bar on a redirected stderr: {err:?}"
    );
    // The bar changes nothing else.
    assert_eq!(
        files(&dir.path().join("tty"))["summary.csv"],
        files(&dir.path().join("piped"))["summary.csv"]
    );
}

// ----------------------------------------------------------------------------------------
// "--isa: force one instruction set"; every one gives bit-identical results.
// ----------------------------------------------------------------------------------------

#[test]
fn every_instruction_set_writes_the_same_files_and_says_which_ran() {
    let dir = tempfile::tempdir().expect("tmp");
    write_config(dir.path(), SMALL);
    let d = dir.path();
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "default"],
    ));
    let reference = files(&d.join("default"));
    let have = support::available_isas("readme: --isa");
    for isa in rollcore::Isa::ALL {
        let out = format!("isa-{}", isa.name());
        let o = rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "-o",
                &out,
                "--isa",
                isa.name(),
            ],
        );
        if !have.contains(&isa) {
            // Refused before any work, naming the instruction set.
            assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
            assert!(
                stderr(&o).contains(&format!("this CPU cannot run {}", isa.name())),
                "{}",
                stderr(&o)
            );
            assert!(!d.join(&out).exists());
            continue;
        }
        ok(&o);
        let got = files(&d.join(&out));
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            reference.keys().collect::<Vec<_>>()
        );
        for (name, bytes) in &got {
            if name == "run.json" {
                continue;
            }
            assert!(
                *bytes == reference[name],
                "{name} differs with --isa {}",
                isa.name()
            );
        }
        let run = json(&d.join(&out).join("run.json"));
        assert_eq!(run["isa"], isa.name(), "run.json names the instruction set");
        assert_eq!(
            run["config_hash"],
            json(&d.join("default/run.json"))["config_hash"]
        );
    }
    let o = rollcli(d, &["sweep", "study.toml", "-o", "bad", "--isa", "sse9"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("expected one of scalar, baseline, avx2, avx512, not `sse9`"),
        "{}",
        stderr(&o)
    );
}

// ----------------------------------------------------------------------------------------
// "--trajectories (same as output.trajectories = true)", and "--samples".
// ----------------------------------------------------------------------------------------

#[test]
fn the_samples_and_trajectories_flags_add_their_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(
        d,
        &SMALL
            .replace("samples = true", "samples = false")
            .replace("trajectories = true", "trajectories = false"),
    );
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "bare"],
    ));
    let bare = files(&d.join("bare"));
    assert_eq!(
        bare.keys().collect::<Vec<_>>(),
        ["columns.json", "run.json", "summary.csv", "summary.parquet"],
        "nothing asked for, only the summary (CSV, Parquet, dictionary) written"
    );
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "-o",
            "flags",
            "--trajectories",
            "--samples",
        ],
    ));
    let flags = files(&d.join("flags"));
    assert_eq!(
        flags.keys().collect::<Vec<_>>(),
        [
            "columns.json",
            "run.json",
            "samples.csv",
            "samples.parquet",
            "summary.csv",
            "summary.parquet",
            "trajectories.mcap"
        ]
    );
    assert!(flags["trajectories.mcap"].starts_with(b"\x89MCAP0\r\n"));
    assert_eq!(flags["summary.csv"], bare["summary.csv"]);
    // The flags give the files the study's own keys give.
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "keys"],
    ));
    let keys = files(&d.join("keys"));
    for f in [
        "samples.csv",
        "samples.parquet",
        "trajectories.mcap",
        "summary.csv",
        "summary.parquet",
        "columns.json",
    ] {
        assert!(keys[f] == flags[f], "{f}: the flag and the key differ");
    }
}

// ----------------------------------------------------------------------------------------
// "simulate replays one sample exactly. Its metrics, printed as JSON, equal that sample's
// row in samples.csv" — every field of the row.
// ----------------------------------------------------------------------------------------

/// A field of samples.csv as JSON: empty → null, true/false → bool, else a number (or text).
fn csv_value(s: &str) -> serde_json::Value {
    match s {
        "" => serde_json::Value::Null,
        "true" => true.into(),
        "false" => false.into(),
        _ => s
            .parse::<f64>()
            .map_or_else(|_| s.into(), serde_json::Value::from),
    }
}

/// JSON numbers compared as f64 (an integer column reads back as a float here).
fn same(a: &serde_json::Value, b: &serde_json::Value) -> bool {
    match (a.as_f64(), b.as_f64()) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

#[test]
fn simulate_prints_every_field_of_its_samples_csv_row() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // The report study: drawn phases and α0, capsizes near resonance, settled runs.
    write_config(d, REPORT_STUDY);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
    ));
    let (header, rows) = read_csv(&d.join("out/samples.csv"));
    // Its gain sets, by name.
    let gains: BTreeMap<&str, (f64, f64)> = [("paper", (2.0, 3.0)), ("stiff", (4.0, 8.0))].into();
    // A capsized sample, a settled one, and the others of two cells: every kind of value.
    let capsized = header
        .iter()
        .position(|h| h == "capsized")
        .expect("capsized");
    let settled = header.iter().position(|h| h == "settled").expect("settled");
    assert!(rows.iter().any(|r| r[capsized] == "true"));
    assert!(rows.iter().any(|r| r[settled] == "true"));
    let mut picked: Vec<&Vec<String>> =
        rows.iter().filter(|r| r[0] == "1" || r[0] == "3").collect();
    picked.extend(rows.iter().find(|r| r[capsized] == "true"));
    picked.extend(rows.iter().find(|r| r[settled] == "true"));
    for row in picked {
        let (cell, sample) = (&row[0], &row[1]);
        let o = rollcli(
            d,
            &["simulate", "study.toml", "--cell", cell, "--sample", sample],
        );
        ok(&o);
        let report: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json on stdout");
        for (name, field) in header.iter().zip(row) {
            let want = csv_value(field);
            let what = format!("cell {cell} sample {sample}: {name}");
            let got = match name.as_str() {
                "cell" | "sample" => report[name.as_str()].clone(),
                "gains" => {
                    let (k1, k2) = gains[field.as_str()];
                    let g = &report["params"]["gains"];
                    assert_eq!(
                        (g["k1"].as_f64(), g["k2"].as_f64()),
                        (Some(k1), Some(k2)),
                        "{what}"
                    );
                    continue;
                }
                _ if report["metrics"].get(name.as_str()).is_some() => {
                    report["metrics"][name.as_str()].clone()
                }
                _ => {
                    // A drawn or grid value: section.key of the sample's parameters.
                    let (section, key) = name
                        .split_once('.')
                        .unwrap_or_else(|| panic!("{what}: not in simulate's output"));
                    report["params"][section]
                        .get(key)
                        .unwrap_or_else(|| panic!("{what}: not in simulate's output {report}"))
                        .clone()
                }
            };
            assert!(
                same(&got, &want),
                "{what}: simulate {got}, samples.csv {want}"
            );
        }
    }
}

// ----------------------------------------------------------------------------------------
// "Memory is bounded by the cells in flight (65 536 samples by default), not by the
// study. rollcli validate prints the figure."
// ----------------------------------------------------------------------------------------

/// Set in the child process that measures one rollcli run (this test binary, filtered to
/// the memory test): the run's directory and arguments, separated by newlines.
const MEASURE: &str = "ROLLSTAB_README_MEASURE_PEAK";

/// `rollcli args` in `dir` and its peak resident memory in bytes.
///
/// A child's peak (ru_maxrss) starts from the resident size of the process it was forked
/// from: forked from this test process (hundreds of MB while other tests run), it would
/// say nothing of rollcli. So a fresh copy of this test binary, small, runs rollcli and
/// reports the peak from wait4.
#[cfg(target_os = "linux")]
fn peak_memory(dir: &Path, args: &[&str]) -> f64 {
    let name = format!(
        "{}::the_memory_validate_prints_is_about_what_a_sweep_takes_whatever_the_cells",
        module_path!().split_once("::").map_or("", |(_, rest)| rest)
    );
    let mut job = vec![dir.to_str().expect("utf-8 path")];
    job.extend_from_slice(args);
    let out = Command::new(std::env::current_exe().expect("test binary"))
        .args(["--exact", &name, "--nocapture", "--test-threads=1"])
        .env(MEASURE, job.join("\n"))
        .output()
        .expect("child");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "the measuring child failed: {text}{}",
        stderr(&out)
    );
    // The harness prints the test's name on the same line, before the measurement.
    text.split("peak_rss_bytes=")
        .nth(1)
        .and_then(|rest| rest.split_whitespace().next())
        .unwrap_or_else(|| panic!("no measurement: {text}"))
        .parse()
        .expect("bytes")
}

/// In the measuring child: runs the job of [`MEASURE`] and prints its peak.
#[cfg(target_os = "linux")]
fn measure(job: &str) {
    let mut parts = job.split('\n');
    let dir = parts.next().expect("dir");
    let child = Command::new(env!("CARGO_BIN_EXE_rollcli"))
        .current_dir(dir)
        .args(parts)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("rollcli starts");
    let pid = child.id() as libc::pid_t;
    let mut status = 0;
    // SAFETY: a zeroed rusage is a valid value for wait4 to overwrite.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: pid is our child, not yet waited for; status and usage are valid pointers.
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    assert!(
        libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "rollcli failed"
    );
    // The child is reaped; dropping `child` does not wait again.
    drop(child);
    println!("peak_rss_bytes={}", usage.ru_maxrss as f64 * 1024.0);
}

/// The memory figure `rollcli validate` prints, in bytes, and its samples in flight.
fn validate_memory(dir: &Path) -> (f64, u64) {
    let o = rollcli(dir, &["validate", "study.toml"]);
    ok(&o);
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let line = out
        .lines()
        .find(|l| l.starts_with("memory needed:"))
        .unwrap_or_else(|| panic!("no memory line: {out}"));
    // "memory needed:      about 12.3 MiB (65536 samples in flight)"
    let words: Vec<&str> = line.split_whitespace().collect();
    let mib: f64 = words[3].parse().expect("MiB");
    assert_eq!(words[4], "MiB");
    let in_flight: u64 = words[5].trim_start_matches('(').parse().expect("samples");
    (mib * 1024.0 * 1024.0, in_flight)
}

#[cfg(target_os = "linux")]
#[test]
fn the_memory_validate_prints_is_about_what_a_sweep_takes_whatever_the_cells() {
    if let Ok(job) = std::env::var(MEASURE) {
        measure(&job);
        return;
    }
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // 65 536 samples per cell of 10 steps: the samples in flight dominate the memory.
    let study = |cells: &str| {
        SMALL
            .replace("samples = 12", "samples = 65536")
            .replace("duration = 6.0", "duration = 0.02")
            .replace("amplitude = [0.0, 0.3]", cells)
            .replace("samples = true", "samples = false")
            .replace("trajectories = true", "trajectories = false")
    };
    let sweep = |out: &str, threads: &str| {
        peak_memory(
            d,
            &[
                "sweep",
                "study.toml",
                "-o",
                out,
                "--quiet",
                "--threads",
                threads,
            ],
        )
    };
    // The baseline: the same binary on a study with one sample in flight.
    write_config(
        d,
        &study("amplitude = 0.0").replace("samples = 65536", "samples = 1"),
    );
    let (tiny, _) = validate_memory(d);
    let base = sweep("base", "2");
    write_config(d, &study("amplitude = [0.0, 0.3]"));
    let (figure, in_flight) = validate_memory(d);
    assert_eq!(
        in_flight, 131072,
        "two cells in flight: one computed while the previous is written"
    );
    let few = [sweep("a1", "1"), sweep("a2", "2")];
    // Ten times the cells: the same figure, and the same memory.
    write_config(
        d,
        &study("amplitude = { from = 0.0, to = 0.3, steps = 20 }"),
    );
    let (large, _) = validate_memory(d);
    assert_eq!(
        large, figure,
        "the figure does not depend on the number of cells"
    );
    let many = [sweep("b1", "1"), sweep("b2", "2")];
    let mib = |b: f64| b / 1048576.0;
    eprintln!(
        "validate: {:.1} MiB; growth over the {:.1} MiB baseline: {:.1} / {:.1} MiB (4 cells, 1 / 2 threads), \
         {:.1} / {:.1} MiB (40 cells)",
        mib(figure),
        mib(base),
        mib(few[0] - base),
        mib(few[1] - base),
        mib(many[0] - base),
        mib(many[1] - base)
    );
    // "about": what the figure counts (the samples in flight) comes on top of what any run
    // needs (the binary, the threads' stacks, the study); that growth over the one-sample
    // baseline is the figure within a factor of two, either way, for 1 or 2 threads.
    let need = figure - tiny;
    for peak in few.iter().chain(&many) {
        let grown = peak - base;
        assert!(
            (0.5 * need..=2.0 * need).contains(&grown),
            "the sweep took {:.1} MiB over its baseline, validate said about {:.1} MiB",
            mib(grown),
            mib(need)
        );
    }
    // Bounded by the cells in flight, not by the study: memory that grew with the cells
    // would take 36 more cells' samples, 18 times the figure (which counts two cells), for
    // ten times the cells. The allocator reuses the freed chunks of cells only
    // approximately, more so with two pieces in flight across the threads' arenas
    // (measured: up to four fifths of the figure more, flat from 40 to 200 cells), so the
    // figure itself is the bound, still 18 times below what growth with the cells gives.
    for (a, b) in few.iter().zip(&many) {
        assert!(
            b - a <= need,
            "{:.1} MiB more for ten times the cells",
            mib(b - a)
        );
    }
}

// ----------------------------------------------------------------------------------------
// Reports: "--png DIR2 writes the same figures as PNG files …; alone, it writes only the
// PNGs", "--worst N (default 4) worst runs of trajectories.mcap, capsized first", and
// "The figures render the same on any machine: a DejaVu Sans font is built in."
// ----------------------------------------------------------------------------------------

/// The report study swept into `dir/s`.
fn report_sweep(dir: &Path) {
    std::fs::write(dir.join("study.toml"), REPORT_STUDY).expect("study written");
    ok(&rollcli(
        dir,
        &["sweep", "study.toml", "-o", "s", "--quiet"],
    ));
}

#[test]
fn png_alone_writes_only_the_pngs() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    report_sweep(d);
    let before = files(&d.join("s"));
    let o = rollcli(d, &["report", "s", "--png", "figs", "--quiet"]);
    ok(&o);
    assert_eq!(
        files(&d.join("s")),
        before,
        "no report.html, nothing else changed"
    );
    let pngs = files(&d.join("figs"));
    assert_eq!(
        pngs.keys().collect::<Vec<_>>(),
        [
            "capsize-probability-map.png",
            "saturation.png",
            "settling-distribution.png",
            "settling-time-p90-map.png",
            "worst-samples.png"
        ]
    );
    assert!(pngs.values().all(|b| b.starts_with(b"\x89PNG\r\n\x1a\n")));
    // With -o too, the page and the same PNGs.
    let o = rollcli(
        d,
        &[
            "report",
            "s",
            "--png",
            "figs2",
            "-o",
            "page.html",
            "--quiet",
        ],
    );
    ok(&o);
    assert!(d.join("page.html").is_file());
    assert_eq!(files(&d.join("figs2")), pngs);
}

/// Runs `report s --png DIR` with `env` replacing the whole environment.
fn pngs_with_env(d: &Path, out: &str, env: &[(&str, &str)]) -> BTreeMap<String, Vec<u8>> {
    let o = Command::new(env!("CARGO_BIN_EXE_rollcli"))
        .current_dir(d)
        .args(["report", "s", "--png", out, "--quiet"])
        .env_clear()
        .envs(env.iter().copied())
        .output()
        .expect("rollcli runs");
    ok(&o);
    files(&d.join(out))
}

#[test]
fn figures_are_the_same_whatever_the_fonts_locale_and_home_of_the_machine() {
    // A renderer that used the system's fonts would change with them: here one run sees
    // no environment at all, one a fontconfig pointing nowhere, one another locale, time
    // zone and home. The PNGs (text included) must be the same bytes.
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    report_sweep(d);
    let empty = tempfile::tempdir().expect("empty home");
    let home = empty.path().to_str().expect("utf-8");
    let bare = pngs_with_env(d, "bare", &[]);
    for (out, env) in [
        (
            "nofonts",
            vec![
                ("FONTCONFIG_FILE", "/nonexistent/fonts.conf"),
                ("FONTCONFIG_PATH", "/nonexistent"),
                ("XDG_DATA_HOME", home),
                ("HOME", home),
            ],
        ),
        (
            "elsewhere",
            vec![
                ("LANG", "de_DE.UTF-8"),
                ("LC_ALL", "de_DE.UTF-8"),
                ("TZ", "Pacific/Kiritimati"),
                ("HOME", home),
            ],
        ),
    ] {
        let got = pngs_with_env(d, out, &env);
        assert_eq!(got.len(), 5);
        for (name, bytes) in &got {
            assert!(*bytes == bare[name], "{name} differs under {env:?}");
        }
    }
}

#[test]
fn worst_n_draws_the_n_worst_recorded_samples_capsized_first() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    report_sweep(d);
    // The ranking, from the tables alone: each cell's recorded sample is its worst_sample
    // (summary.csv); cells rank capsized first, then by the earliest capsize, then by the
    // largest peak |α|, then by index.
    let (sh, summary) = read_csv(&d.join("s/summary.csv"));
    let (h, samples) = read_csv(&d.join("s/samples.csv"));
    let col = |hh: &[String], n: &str| hh.iter().position(|x| x == n).expect("column");
    let mut ranked: Vec<(bool, f64, f64, u64, u64)> = summary
        .iter()
        .map(|r| {
            let cell: u64 = r[0].parse().expect("cell");
            let worst: u64 = r[col(&sh, "worst_sample")].parse().expect("worst_sample");
            let row = samples
                .iter()
                .find(|s| s[0] == r[0] && s[1] == worst.to_string())
                .expect("the worst sample's row");
            let capsized = row[col(&h, "capsized")] == "true";
            let tc: f64 = row[col(&h, "capsize_time")]
                .parse()
                .unwrap_or(f64::INFINITY);
            let peak: f64 = row[col(&h, "peak_abs_alpha")].parse().expect("peak");
            (!capsized, tc, -peak, cell, worst)
        })
        .collect();
    ranked.sort_by(|a, b| {
        a.0.cmp(&b.0)
            .then(a.1.total_cmp(&b.1))
            .then(a.2.total_cmp(&b.2))
            .then(a.3.cmp(&b.3))
    });
    assert!(
        !ranked[0].0 && ranked.last().expect("cells").0,
        "the study mixes capsizes and not"
    );
    for n in [1usize, 3, 6] {
        let o = rollcli(
            d,
            &[
                "report",
                "s",
                "-o",
                "w.html",
                "--worst",
                &n.to_string(),
                "--quiet",
            ],
        );
        ok(&o);
        let page = std::fs::read_to_string(d.join("w.html")).expect("page");
        assert!(
            page.contains(&format!("The {n} worst recorded samples")),
            "--worst {n}: title"
        );
        // Each drawn run is named "cell C, …: sample S"; the page names exactly the first n.
        let named: Vec<(u64, u64)> = ranked
            .iter()
            .filter(|r| {
                let prefix = format!("cell {}, gains ", r.3);
                page.match_indices(&prefix).any(|(i, _)| {
                    page[i..]
                        .split_once(": sample ")
                        .is_some_and(|(_, rest)| rest.starts_with(&format!("{} ", r.4)))
                })
            })
            .map(|r| (r.3, r.4))
            .collect();
        let want: Vec<(u64, u64)> = ranked.iter().take(n).map(|r| (r.3, r.4)).collect();
        assert_eq!(named, want, "--worst {n}");
    }
}

/// One example's summary, row by row: column → value.
struct Summary {
    rows: Vec<HashMap<String, Value>>,
}

impl Summary {
    /// Runs `examples/{name}.toml` in full and keeps its summary table.
    fn of(name: &str) -> Self {
        let path = format!("{}/../../examples/{name}.toml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).expect("the example");
        let study = support::study(&text);
        let names: Vec<String> = table::summary_columns(&study)
            .into_iter()
            .map(|c| c.name)
            .collect();
        let rows = support::run_study(&study)
            .iter()
            .map(|r| {
                names
                    .iter()
                    .cloned()
                    .zip(table::summary_row(&study, r))
                    .collect()
            })
            .collect();
        Summary { rows }
    }

    /// The rows whose columns equal `at` (numbers exactly, gain sets by name).
    fn select(&self, at: &[(&str, Value)]) -> Vec<&HashMap<String, Value>> {
        self.rows
            .iter()
            .filter(|r| at.iter().all(|(k, v)| r.get(*k) == Some(v)))
            .collect()
    }

    /// Column `col` of the rows at `at`, as numbers.
    fn values(&self, at: &[(&str, Value)], col: &str) -> Vec<f64> {
        let v: Vec<f64> = self
            .select(at)
            .iter()
            .map(|r| match &r[col] {
                Value::Float(x) => *x,
                Value::Int(i) => *i as f64,
                other => panic!("{col} = {other:?} is not a number"),
            })
            .collect();
        assert!(!v.is_empty(), "no rows at {at:?}");
        v
    }
}

fn f(x: f64) -> Value {
    Value::Float(x)
}

fn g(name: &str) -> Value {
    Value::Text(name.to_owned())
}

/// A fraction as a percentage with `decimals` decimals.
fn pct(p: f64, decimals: usize) -> String {
    format!("{:.*} %", decimals, 100.0 * p)
}

/// The range of fractions `ps` as "a–b %" (or "a %" when both round alike).
fn pct_range(ps: &[f64]) -> String {
    let lo = ps.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = ps.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let (a, b) = (format!("{:.0}", 100.0 * lo), format!("{:.0}", 100.0 * hi));
    if a == b {
        format!("{a} %")
    } else {
        format!("{a}–{b} %")
    }
}

fn readme() -> String {
    // The README wraps lines: compare with every run of white space as one space.
    let text = std::fs::read_to_string(format!("{}/../../README.md", env!("CARGO_MANIFEST_DIR")))
        .expect("README.md");
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Asserts that the README states `claim`.
fn states(readme: &str, claim: &str) {
    assert!(
        readme.contains(claim),
        "the README does not say (the output does): {claim}"
    );
}

#[test]
fn the_resonance_paragraph_is_the_examples_output() {
    let s = Summary::of("resonance");
    let r = readme();
    let p = "capsize_probability";
    let n = s.values(&[], "n");
    assert!(n.iter().all(|&k| k == 1000.0));
    states(
        &r,
        "It has 252 cells (3 gain sets × 7 wave frequencies × 4 wave heights × 3 motor top speeds), 1000 Latin-hypercube samples each",
    );
    assert_eq!(s.rows.len(), 252);

    let at = |w: f64, m: f64| {
        vec![
            ("wave.amplitude", f(0.2)),
            ("wave.omega", f(w)),
            ("actuator.omega_max", f(m)),
        ]
    };
    // 20 rad/s, F = 0.2.
    for w in [0.8, 0.9] {
        assert!(
            s.values(&at(w, 20.0), p).iter().all(|&x| x == 1.0),
            "Ω = {w}"
        );
    }
    let at_1 = s.values(&at(1.0, 20.0), p);
    let mut sat = Vec::new();
    for w in [0.8, 0.9, 1.0] {
        sat.extend(s.values(&at(w, 20.0), "saturated_fraction_mean"));
    }
    states(
        &r,
        &format!(
            "the 20 rad/s motor loses the ship at F = 0.2: every gain set capsizes in all 1000 samples at Ω = 0.8 and 0.9, and in {} at Ω = 1.0, with the actuator saturated {} of the time.",
            pct_range(&at_1),
            pct_range(&sat)
        ),
    );
    // 31.4 rad/s.
    let at_09 = s.values(&at(0.9, 31.4), p);
    let mut at_10 = at(1.0, 31.4);
    at_10.push(("gains", g("gentle")));
    let gentle = s.values(&at_10, p)[0];
    at_10.pop();
    at_10.push(("gains", g("stiff")));
    let stiff = s.values(&at_10, p)[0];
    at_10.pop();
    let all_10 = s.values(&at_10, p);
    assert!(
        all_10.iter().all(|&x| x >= gentle && x <= stiff),
        "gentle least, stiff most"
    );
    states(
        &r,
        &format!(
            "The 31.4 rad/s motor capsizes it at Ω = 0.9 in {} of samples, and at Ω = 1.0 in {} (gentle gains) to {} (stiff).",
            pct_range(&at_09),
            pct(gentle, 1),
            pct(stiff, 0)
        ),
    );
    // 50 rad/s: none; below F = 0.2 only Ω = 0.9 at 20 rad/s.
    assert!(
        s.values(&[("actuator.omega_max", f(50.0))], p)
            .iter()
            .all(|&x| x == 0.0)
    );
    states(&r, "At 50 rad/s no sample capsizes.");
    let mut small = Vec::new();
    for row in &s.rows {
        let (Value::Float(fa), Value::Float(pr)) = (&row["wave.amplitude"], &row[p]) else {
            panic!("numbers");
        };
        if *fa < 0.2 && *pr > 0.0 {
            assert_eq!(row["wave.omega"], f(0.9));
            assert_eq!(row["actuator.omega_max"], f(20.0));
            assert_eq!(row["wave.amplitude"], f(0.1));
            small.push(*pr);
        }
    }
    states(
        &r,
        &format!(
            "Below F = 0.2 only Ω = 0.9 with the 20 rad/s motor capsizes any sample ({} at F = 0.1).",
            pct_range(&small)
        ),
    );
}
