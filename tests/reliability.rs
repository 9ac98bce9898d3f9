//! The output directory is the user's data: one writer at a time, no foreign file
//! touched, every file of a run checked against run.json, every signal survived with a
//! checkpoint, resumes that skip the work already done, and limits and messages for
//! what can be known before any work.
//!
//! Signals are sent at events: the sweeps run with `ROLLCLI_TEST_PAUSE`, which holds
//! them after their first checkpoint (or before the MCAP) until a signal arrives, so no
//! test guesses how long the work takes.

use std::path::Path;
use std::process::{Child, Output};

use crate::support::{
    SMALL, Tmpfs, read_csv, rollcli, signal, spawn, tree, wait_until, write_config,
};

const FILES: [&str; 6] = [
    "summary.csv",
    "samples.csv",
    "summary.parquet",
    "samples.parquet",
    "columns.json",
    "trajectories.mcap",
];

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn ok(o: &Output) {
    assert!(
        o.status.success(),
        "rollcli failed: {}\n{}",
        o.status,
        stderr(o)
    );
}

/// Runs rollcli and checks its exit code and that stderr has every one of `messages`;
/// returns stderr.
fn expect(dir: &Path, args: &[&str], code: i32, messages: &[&str]) -> String {
    let o = rollcli(dir, args);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(code), "rollcli {args:?}:\n{err}");
    for m in messages {
        assert!(
            err.contains(m),
            "rollcli {args:?}: stderr lacks `{m}`:\n{err}"
        );
    }
    assert!(!err.contains("panicked"), "{err}");
    err
}

fn same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        assert!(
            x.is_ok() && x.as_ref().ok() == y.as_ref().ok(),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

fn run_json(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("run.json")).expect("run.json")).expect("json")
}

fn state_json(dir: &Path) -> Option<serde_json::Value> {
    let bytes = std::fs::read(dir.join(".rollcli/partial/state.json")).ok()?;
    serde_json::from_slice(&bytes).ok()
}

/// SMALL with 16 cells of 24 samples: a sweep of pieces of one cell each (with
/// ROLLCLI_SAMPLES_IN_FLIGHT = 24), so that a checkpoint lands between cells.
fn sixteen_cells(d: &Path) {
    let text = SMALL.replace("samples = 12", "samples = 24").replace(
        "amplitude = [0.0, 0.3]",
        "amplitude = { from = 0.0, to = 0.3, steps = 8 }",
    );
    assert!(text.contains("steps = 8"));
    write_config(d, &text);
}

const CELL_PIECES: [(&str, &str); 2] = [
    ("ROLLCLI_CHECKPOINT_SECONDS", "0"),
    ("ROLLCLI_SAMPLES_IN_FLIGHT", "24"),
];

/// Starts a sweep that pauses after its first checkpoint (or, with `at = "finish"`,
/// before its MCAP), and waits for that event.
fn paused(d: &Path, args: &[&str], out: &str, at: &str) -> Child {
    let mut env = CELL_PIECES.to_vec();
    env.push(("ROLLCLI_TEST_PAUSE", at));
    let child = spawn(d, args, &env);
    let out = d.join(out);
    match at {
        "finish" => wait_until("the tables to be moved into place", || {
            out.join("summary.csv").exists()
        }),
        _ => wait_until("a first checkpoint", || state_json(&out).is_some()),
    }
    child
}

fn sweep_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "sweep",
        "study.toml",
        "--quiet",
        "-o",
        out,
        "--threads",
        "2",
    ];
    v.extend_from_slice(extra);
    v
}

// ---- one writer at a time ---------------------------------------------------------------

#[test]
fn a_second_writer_exits_2_at_once_naming_the_holder_and_kill_9_leaves_no_stale_lock() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    let first = paused(
        d,
        &sweep_args("out", &["--shard", "0/2"]),
        "out",
        "checkpoint",
    );
    let before = tree(&d.join("out"));
    // The other shard, a merge and a report into the same directory: refused at once.
    let pid = format!("pid {}", first.id());
    expect(
        d,
        &sweep_args("out", &["--shard", "1/2"]),
        2,
        &["out is in use by another rollcli", &pid, "--shard 0/2"],
    );
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "part"],
    ));
    expect(
        d,
        &["merge", "part", "-o", "out", "--quiet"],
        2,
        &["in use by another rollcli", &pid],
    );
    assert_eq!(
        tree(&d.join("out")),
        before,
        "a refused writer changed the directory"
    );
    let mut first = first;
    first.kill().expect("kill -9");
    let _ = first.wait();
    // The OS released the lock with the process: the same sweep resumes.
    let o = rollcli(d, &sweep_args("out", &["--shard", "0/2", "--resume"]));
    ok(&o);
    assert_eq!(run_json(&d.join("out"))["shard"]["index"], 0);
}

#[test]
fn report_refuses_a_directory_another_process_writes() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
    ));
    // Hold the directory's lock from here, as a running rollcli would.
    let lock = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(d.join("out/.rollcli/lock"))
        .expect("lock file");
    lock.lock().expect("flock");
    std::fs::write(
        d.join("out/.rollcli/lock"),
        "pid 1 on elsewhere: rollcli sweep x\n",
    )
    .expect("holder");
    let before = tree(&d.join("out"));
    expect(
        d,
        &["report", "out", "--quiet"],
        2,
        &["out is in use", "pid 1 on elsewhere"],
    );
    expect(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out", "--force"],
        2,
        &["in use"],
    );
    assert_eq!(tree(&d.join("out")), before);
    drop(lock);
    ok(&rollcli(d, &["report", "out", "--quiet"]));
}

// ---- files rollcli did not write ---------------------------------------------------------

#[test]
fn foreign_files_are_refused_without_force_and_never_removed_or_replaced() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    let out = d.join("out");
    std::fs::create_dir_all(out.join(".partial")).expect("dirs");
    std::fs::write(out.join("notes.txt"), "my notes").expect("file");
    std::fs::write(out.join(".partial/keep"), "mine").expect("file");
    std::fs::write(out.join("summary.csv"), "my,own\n1,2\n").expect("file");
    let before = tree(&out);
    expect(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
        2,
        &[
            "out holds files that rollcli did not write",
            "`.partial`",
            "`notes.txt`",
            "--force",
        ],
    );
    // Even with --force, a foreign file of a name the sweep writes is not replaced.
    expect(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out", "--force"],
        2,
        &[
            "out/summary.csv was not written by rollcli",
            "never replaces",
        ],
    );
    assert_eq!(tree(&out), before, "a refused sweep changed foreign files");
    std::fs::rename(out.join("summary.csv"), out.join("mine.csv")).expect("rename");
    let foreign = tree(&out);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out", "--force"],
    ));
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "-o",
            "out",
            "--force",
            "--set",
            "samples=8",
        ],
    ));
    let after = tree(&out);
    for (name, hash) in &foreign {
        assert_eq!(after.get(name), Some(hash), "{name} was changed or removed");
    }
}

#[test]
fn force_removes_every_file_of_the_previous_run_and_run_json_lists_exactly_its_own() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
    ));
    ok(&rollcli(d, &["report", "out", "--quiet"]));
    assert!(d.join("out/samples.csv").exists() && d.join("out/report.html").exists());
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "-o",
            "out",
            "--force",
            "--set",
            "samples=8",
            "--set",
            "output.samples=false",
            "--set",
            "output.trajectories=false",
        ],
    ));
    let out = d.join("out");
    for f in [
        "samples.csv",
        "samples.parquet",
        "trajectories.mcap",
        "report.html",
    ] {
        assert!(!out.join(f).exists(), "{f} of the previous run is left");
    }
    let files = run_json(&out)["files"].clone();
    let names: Vec<&str> = files
        .as_array()
        .expect("files")
        .iter()
        .map(|f| f["name"].as_str().expect("name"))
        .collect();
    assert_eq!(names, ["summary.csv", "summary.parquet", "columns.json"]);
    // The hash is the file's SHA-256, as sha256sum prints it.
    use sha2::{Digest, Sha256};
    let bytes = std::fs::read(out.join("summary.csv")).expect("summary");
    let sha: String = Sha256::digest(&bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect();
    assert_eq!(files[0]["sha256"], sha.as_str());
    assert_eq!(files[0]["bytes"], bytes.len() as u64);
}

#[test]
fn report_resume_and_merge_refuse_a_directory_that_mixes_two_runs() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    std::fs::write(
        d.join("other.toml"),
        SMALL.replace("seed = 11", "seed = 12"),
    )
    .expect("write");
    ok(&rollcli(d, &["sweep", "study.toml", "--quiet", "-o", "a"]));
    ok(&rollcli(d, &["sweep", "other.toml", "--quiet", "-o", "b"]));
    // What a kill during a --force run once left: new tables beside the old run.json.
    std::fs::copy(d.join("b/summary.csv"), d.join("a/summary.csv")).expect("copy");
    let before = tree(&d.join("a"));
    expect(
        d,
        &["report", "a", "--quiet"],
        2,
        &[
            "a/summary.csv is not the file run.json describes",
            "mixes files of different runs",
        ],
    );
    expect(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "a", "--resume"],
        2,
        &["is not the file run.json describes", "--force"],
    );
    assert_eq!(tree(&d.join("a")), before);
    // A shard whose table was replaced is a damaged part.
    for k in 0..2 {
        ok(&rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "--shard",
                &format!("{k}/2"),
                "-o",
                &format!("p{k}"),
            ],
        ));
    }
    std::fs::copy(d.join("p0/summary.csv"), d.join("p1/summary.csv")).expect("copy");
    expect(
        d,
        &["merge", "p0", "p1", "-o", "m", "--quiet"],
        2,
        &[
            "p1 is a damaged part (shard 1/2)",
            "summary.csv is not the file run.json describes",
        ],
    );
    assert!(!d.join("m").exists());
}

// ---- merge: damaged parts ---------------------------------------------------------------

#[test]
fn merge_refuses_damaged_parts_with_exit_2_naming_them_and_never_panics() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    let part = |k: u64, name: &str| {
        ok(&rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "--shard",
                &format!("{k}/2"),
                "-o",
                name,
            ],
        ));
    };
    part(0, "p0");
    part(1, "p1");
    // A truncated part and a header-only part.
    let bytes = std::fs::read(d.join("p1/summary.csv")).expect("summary");
    std::fs::write(d.join("p1/summary.csv"), &bytes[..bytes.len() - 20]).expect("cut");
    expect(
        d,
        &["merge", "p0", "p1", "-o", "m"],
        2,
        &["p1 is a damaged part (shard 1/2)"],
    );
    let header_end = bytes.iter().position(|&b| b == b'\n').expect("header") + 1;
    std::fs::write(d.join("p1/summary.csv"), &bytes[..header_end]).expect("header only");
    expect(
        d,
        &["merge", "p0", "p1", "-o", "m"],
        2,
        &["p1 is a damaged part"],
    );
    // Damaged run.json: shard index past the count, a count of 0, a huge count.
    part(1, "q1");
    let run = std::fs::read_to_string(d.join("q1/run.json")).expect("run.json");
    for (from, to, msg) in [
        (
            "\"index\": 1",
            "\"index\": 5",
            "shard 5/2 is not a part of a study",
        ),
        ("\"count\": 2", "\"count\": 0", "is not a part of a study"),
        (
            "\"count\": 2",
            "\"count\": 1000000000000000",
            "shard(s) 0/1000000000000000",
        ),
    ] {
        assert!(run.contains(from), "{run}");
        std::fs::write(d.join("q1/run.json"), run.replacen(from, to, 1)).expect("damage");
        let args: &[&str] = if to.contains("1000000000000000") {
            &["merge", "q1", "-o", "m"]
        } else {
            &["merge", "p0", "q1", "-o", "m"]
        };
        expect(d, args, 2, &[msg]);
    }
    assert!(!d.join("m").exists());
}

// ---- checkpoints that cannot be resumed ---------------------------------------------------

#[test]
fn a_table_shorter_than_its_checkpoint_is_refused_never_padded_and_force_starts_afresh() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    let mut child = paused(d, &sweep_args("out", &[]), "out", "checkpoint");
    signal(&child, libc::SIGTERM);
    let o = child.wait().expect("wait");
    assert_eq!(o.code(), Some(143));
    let table = d.join("out/.rollcli/partial/summary.csv");
    let bytes = std::fs::read(&table).expect("table");
    std::fs::write(&table, &bytes[..bytes.len() / 2]).expect("cut");
    let before = tree(&d.join("out"));
    expect(
        d,
        &sweep_args("out", &["--resume"]),
        2,
        &[
            "out holds a checkpoint that cannot be resumed",
            "but its checkpoint recorded",
            "--force",
        ],
    );
    assert_eq!(tree(&d.join("out")), before);
    assert_eq!(
        std::fs::read(&table).expect("table"),
        bytes[..bytes.len() / 2],
        "resume changed the table"
    );
    // A corrupt state.json: refused without --force, a fresh start with it.
    std::fs::write(d.join("out/.rollcli/partial/state.json"), "{ not json").expect("corrupt");
    expect(
        d,
        &sweep_args("out", &["--resume"]),
        2,
        &["is not a checkpoint", "--force"],
    );
    expect(
        d,
        &sweep_args("out", &[]),
        2,
        &["cannot be resumed", "--force"],
    );
    ok(&rollcli(d, &sweep_args("out", &["--force"])));
    ok(&rollcli(d, &sweep_args("clean", &[])));
    same_files(&d.join("clean"), &d.join("out"), &FILES);
    assert!(
        !std::fs::read(d.join("out/summary.csv"))
            .expect("summary")
            .contains(&0u8)
    );
}

#[test]
fn temporary_files_a_kill_left_are_removed_by_the_next_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    let mut child = paused(d, &sweep_args("out", &[]), "out", "finish");
    child.kill().expect("kill -9");
    let _ = child.wait();
    // What a kill while writing the MCAP leaves: its temporary file.
    let tmp = d.join("out/.rollcli/tmp/.trajectories.mcap.killed.partial");
    std::fs::write(&tmp, vec![7u8; 1 << 16]).expect("stale");
    ok(&rollcli(d, &sweep_args("out", &["--resume"])));
    assert!(!tmp.exists(), "the stale temporary file is still there");
    assert!(
        std::fs::read_dir(d.join("out/.rollcli/tmp"))
            .expect("tmp")
            .next()
            .is_none()
    );
}

// ---- signals ----------------------------------------------------------------------------

#[test]
fn sigterm_sighup_and_sigint_stop_with_a_checkpoint_and_the_resume_command() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    ok(&rollcli(d, &sweep_args("clean", &[])));
    for (sig, name, code) in [
        (libc::SIGTERM, "SIGTERM", 143),
        (libc::SIGHUP, "SIGHUP", 129),
        (libc::SIGINT, "SIGINT", 130),
    ] {
        let out = format!("out-{name}");
        let child = paused(d, &sweep_args(&out, &[]), &out, "checkpoint");
        signal(&child, sig);
        let o = child.wait_with_output().expect("wait");
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(code), "{name}: {err}");
        assert!(
            err.contains(&format!("stopped by {name} after cell")),
            "{err}"
        );
        assert!(err.contains(&format!("-o {out} --resume")), "{err}");
        let state = state_json(&d.join(&out)).expect("a final checkpoint");
        assert!(state["next_cell"].as_u64().expect("next") < 16, "{state}");
        assert!(!d.join(&out).join("summary.csv").exists());
        ok(&rollcli(d, &sweep_args(&out, &["--resume"])));
        same_files(&d.join("clean"), &d.join(&out), &FILES);
    }
}

#[test]
fn a_signal_while_finishing_keeps_the_checkpoint_and_resumes_to_the_same_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(d, &sweep_args("clean", &[])));
    let child = paused(d, &sweep_args("out", &[]), "out", "finish");
    signal(&child, libc::SIGINT);
    let o = child.wait_with_output().expect("wait");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        err.contains("stopped by SIGINT while finishing") && err.contains("--resume"),
        "{err}"
    );
    assert!(!d.join("out/run.json").exists() && !d.join("out/trajectories.mcap").exists());
    // Before it is finished, report refuses it as unfinished.
    expect(d, &["report", "out"], 2, &["unfinished sweep"]);
    let o = rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "-o",
            "out",
            "--resume",
            "--threads",
            "2",
        ],
    );
    ok(&o);
    same_files(&d.join("clean"), &d.join("out"), &FILES);
    assert_eq!(run_json(&d.join("out"))["cells_computed"], 0);
}

#[test]
fn the_printed_resume_command_repeats_every_option_and_resumes_as_printed() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let text = SMALL
        .replace("samples = true", "samples = false")
        .replace("trajectories = true", "trajectories = false")
        .replace(
            "amplitude = [0.0, 0.3]",
            "amplitude = { from = 0.0, to = 0.3, steps = 8 }",
        );
    write_config(d, &text);
    let shaping = [
        "--set",
        "samples=24",
        "--set",
        "wave.omega=[2.0, 2.5]",
        "--samples",
        "--trajectories",
        "--shard",
        "1/2",
    ];
    let child = paused(d, &sweep_args("my out", &shaping), "my out", "checkpoint");
    signal(&child, libc::SIGINT);
    let o = child.wait_with_output().expect("wait");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(130), "{err}");
    let line = err
        .lines()
        .find(|l| l.trim_start().starts_with("rollcli sweep"))
        .unwrap_or_else(|| panic!("no resume command in:\n{err}"))
        .trim()
        .to_string();
    assert_eq!(
        line,
        "rollcli sweep study.toml -o 'my out' --set samples=24 --set 'wave.omega=[2.0, 2.5]' --samples --trajectories --shard 1/2 --resume"
    );
    // Run it as printed, by a shell, with `rollcli` on the PATH.
    let bin = d.join("bin");
    std::fs::create_dir(&bin).expect("bin");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_rollcli"), bin.join("rollcli")).expect("link");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    let o = std::process::Command::new("sh")
        .current_dir(d)
        .env("PATH", path)
        .arg("-c")
        .arg(format!("{line} --quiet"))
        .output()
        .expect("sh");
    ok(&o);
    ok(&rollcli(d, &sweep_args("clean", &shaping)));
    same_files(&d.join("clean"), &d.join("my out"), &FILES);
}

// ---- resume skips the work done ----------------------------------------------------------

/// Sweeps the 16-cell study of `d` into `clean`, then into `out` stopped by SIGTERM at its
/// first checkpoint (exit 143) and resumed (not quiet); the cells the checkpoint held and
/// the resuming run's output.
fn stopped_at_a_checkpoint_and_resumed(d: &Path) -> (u64, Output) {
    ok(&rollcli(d, &sweep_args("clean", &[])));
    let child = paused(d, &sweep_args("out", &[]), "out", "checkpoint");
    signal(&child, libc::SIGTERM);
    assert_eq!(
        child.wait_with_output().expect("wait").status.code(),
        Some(143)
    );
    let state = state_json(&d.join("out")).expect("checkpoint");
    let done = state["next_cell"].as_u64().expect("next");
    assert!((1..16).contains(&done), "{state}");
    let o = rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "-o",
            "out",
            "--resume",
            "--threads",
            "2",
        ],
    );
    ok(&o);
    (done, o)
}

#[test]
fn resume_computes_only_the_cells_after_the_checkpoint_and_says_so() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    let (done, o) = stopped_at_a_checkpoint_and_resumed(d);
    assert!(
        stderr(&o).contains(&format!("resumed: {done} of 16 cells")),
        "{}",
        stderr(&o)
    );
    let run = run_json(&d.join("out"));
    assert_eq!(run["cells_computed"], 16 - done);
    assert_eq!(run["samples_computed"], (16 - done) * 24);
    assert_eq!(run["resumed"], true);
    same_files(&d.join("clean"), &d.join("out"), &FILES);
    assert_eq!(run_json(&d.join("clean"))["cells_computed"], 16);
}

#[test]
fn one_large_cell_is_checkpointed_inside_and_resumed_from_its_saved_samples() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let text = SMALL
        .replace("samples = 12", "samples = 2000")
        .replace("amplitude = [0.0, 0.3]", "amplitude = 0.3")
        .replace("duration = 6.0", "duration = 2.0")
        .replace("[[gains]]\nname = \"weak\"\nk1 = 0.1\nk2 = 0.0\n", "");
    assert!(!text.contains("weak"));
    write_config(d, &text);
    ok(&rollcli(d, &sweep_args("clean", &[])));
    // Pieces of at most 256 samples: one more piece at most while the sweep pauses.
    let env = [
        ("ROLLCLI_CHECKPOINT_SECONDS", "0"),
        ("ROLLCLI_SAMPLES_IN_FLIGHT", "256"),
        ("ROLLCLI_TEST_PAUSE", "checkpoint"),
    ];
    let child = spawn(d, &sweep_args("out", &[]), &env);
    wait_until("a checkpoint", || state_json(&d.join("out")).is_some());
    signal(&child, libc::SIGTERM);
    assert_eq!(
        child.wait_with_output().expect("wait").status.code(),
        Some(143)
    );
    let state = state_json(&d.join("out")).expect("checkpoint");
    let saved = state["open"]["samples"]
        .as_u64()
        .expect("an unfinished cell's samples");
    assert!(
        (1..2000).contains(&saved) && state["next_cell"] == 0,
        "{state}"
    );
    ok(&rollcli(d, &sweep_args("out", &["--resume"])));
    let run = run_json(&d.join("out"));
    assert_eq!(run["samples_computed"], 2000 - saved, "{run}");
    same_files(&d.join("clean"), &d.join("out"), &FILES);
}

#[test]
fn resume_of_a_finished_sweep_succeeds_and_changes_nothing() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
    ));
    let before = tree(&d.join("out"));
    expect(
        d,
        &["sweep", "study.toml", "-o", "out", "--resume"],
        0,
        &["already holds this sweep, complete"],
    );
    assert_eq!(tree(&d.join("out")), before);
    expect(
        d,
        &[
            "sweep",
            "study.toml",
            "-o",
            "out",
            "--resume",
            "--set",
            "seed=3",
        ],
        2,
        &["holds a finished sweep, but not this one", "--force"],
    );
    assert_eq!(tree(&d.join("out")), before);
}

#[test]
fn shards_killed_and_requeued_with_resume_merge_into_the_files_of_one_run() {
    // The SLURM recipe: each task runs `sweep --shard K/N -o parts/K --resume`; a task
    // killed and requeued continues, a finished task resubmitted succeeds at once.
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    ok(&rollcli(d, &sweep_args("whole", &[])));
    let task = |k: u64| {
        let out = format!("parts/{k}");
        let shard = format!("{k}/2");
        (out, shard)
    };
    for k in 0..2 {
        let (out, shard) = task(k);
        let args = sweep_args(&out, &["--shard", &shard, "--resume"]);
        let mut child = paused(d, &args, &out, "checkpoint");
        child.kill().expect("kill -9");
        let _ = child.wait();
        let done = state_json(&d.join(&out)).expect("checkpoint")["next_cell"]
            .as_u64()
            .expect("next");
        ok(&rollcli(d, &args));
        let run = run_json(&d.join(&out));
        let (first, end) = (
            run["cell_range"][0].as_u64().expect("a"),
            run["cell_range"][1].as_u64().expect("b"),
        );
        assert_eq!(run["cells_computed"].as_u64(), Some(end - done), "{run}");
        assert!(done > first, "the kill came before the first checkpoint");
        expect(d, &args, 0, &[]);
    }
    ok(&rollcli(
        d,
        &["merge", "parts/1", "parts/0", "-o", "merged", "--quiet"],
    ));
    same_files(&d.join("whole"), &d.join("merged"), &FILES);
}

// ---- full disk ---------------------------------------------------------------------------

#[test]
fn outputs_larger_than_the_free_space_are_refused_before_any_work_with_the_figures() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, &SMALL.replace("samples = 12", "samples = 400"));
    let mnt = d.join("small");
    let Some(_fs) = Tmpfs::mount(&mnt, "size=64k", "the full-disk checks") else {
        return;
    };
    let out = mnt.join("out");
    let out = out.to_str().expect("utf-8");
    let msg = [
        "the outputs need about",
        "samples.csv",
        "KiB free",
        "free some space",
    ];
    let e = expect(d, &["sweep", "study.toml", "--quiet", "-o", out], 2, &msg);
    assert_eq!(
        e,
        stderr(&rollcli(d, &["validate", "study.toml", "-o", out]))
    );
    assert!(!Path::new(out).exists(), "the refused sweep wrote {out}");
}

#[test]
fn a_disk_that_fills_during_the_sweep_fails_with_exit_1_and_resume_finishes_it() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    ok(&rollcli(d, &sweep_args("clean", &[])));
    let mnt = d.join("disk");
    let Some(_fs) = Tmpfs::mount(&mnt, "size=8m", "the full-disk checks") else {
        return;
    };
    let out = mnt.join("out");
    let out_s = out.to_str().expect("utf-8").to_string();
    let go = d.join("go");
    let mut env = CELL_PIECES.to_vec();
    env.push(("ROLLCLI_TEST_PAUSE", "checkpoint"));
    let go_s = go.to_str().expect("utf-8").to_string();
    env.push(("ROLLCLI_TEST_PAUSE_UNTIL", &go_s));
    let child = spawn(d, &sweep_args(&out_s, &[]), &env);
    wait_until("a first checkpoint", || state_json(&out).is_some());
    // Fill the disk to the last byte while the sweep waits, then let it go on.
    let ballast = mnt.join("ballast");
    {
        use std::io::Write;
        let mut f = std::fs::File::create(&ballast).expect("ballast");
        for size in [64 << 10, 4 << 10, 1] {
            let block = vec![0u8; size];
            while f.write_all(&block).is_ok() {}
        }
    }
    std::fs::write(&go, "").expect("go");
    let o = child.wait_with_output().expect("wait");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.starts_with("error: ") && err.contains("No space left on device"),
        "{err}"
    );
    assert!(!out.join("summary.csv").exists() && !out.join("run.json").exists());
    let done = state_json(&out).expect("checkpoint")["next_cell"]
        .as_u64()
        .expect("next");
    assert!((1..16).contains(&done));
    std::fs::remove_file(&ballast).expect("free the space");
    ok(&rollcli(d, &sweep_args(&out_s, &["--resume"])));
    same_files(&d.join("clean"), &out, &FILES);
    assert_eq!(run_json(&out)["cells_computed"].as_u64(), Some(16 - done));
}

// ---- limits known before any work --------------------------------------------------------

#[test]
fn more_cells_than_one_mcap_file_holds_are_refused_by_validate_and_sweep_before_any_work() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // 2 gain sets × 10 923 amplitudes = 21 846 cells of one sample; 21 844 fit.
    for (steps, code) in [(10_923, 2), (10_922, 0)] {
        let text = SMALL
            .replace("samples = 12", "samples = 1")
            .replace("duration = 6.0", "duration = 0.02")
            .replace(
                "amplitude = [0.0, 0.3]",
                &format!("amplitude = {{ from = 0.0, to = 0.3, steps = {steps} }}"),
            );
        write_config(d, &text);
        let msg: &[&str] = if code == 2 {
            &[
                "at most 65534 channels (21844 cells)",
                "the study has 21846 cells",
                "output.trajectories = false",
            ]
        } else {
            &[]
        };
        let e = expect(d, &["validate", "study.toml"], code, msg);
        if code == 2 {
            let s = expect(d, &["sweep", "study.toml", "--quiet", "-o", "out"], 2, msg);
            assert_eq!(e, s);
            assert!(!d.join("out").exists());
        }
    }
}

#[test]
fn threads_beyond_eight_per_core_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    write_config(dir.path(), SMALL);
    expect(
        dir.path(),
        &["sweep", "study.toml", "--quiet", "--threads", "65535"],
        2,
        &[
            "invalid value '65535' for '--threads <THREADS>'",
            "at most 8 threads per core",
        ],
    );
    assert!(!dir.path().join("study").exists());
}

#[test]
fn study_files_are_read_up_to_16_mib_and_errors_quote_an_excerpt_of_a_line() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    expect(
        d,
        &["validate", "/dev/zero"],
        2,
        &["/dev/zero: the file is larger than 16 MiB"],
    );
    // A 20 MB line: the message quotes 80 characters of it.
    let line = format!(
        "{}samples = {}\n",
        SMALL.replace("samples = 12\n", ""),
        "x".repeat(20 << 20)
    );
    write_config(d, &line);
    expect(d, &["validate", "study.toml"], 2, &["larger than 16 MiB"]);
    let line = format!(
        "{}samples = {}\n",
        SMALL.replace("samples = 12\n", ""),
        "x".repeat(1 << 20)
    );
    write_config(d, &line);
    let e = expect(
        d,
        &["validate", "study.toml"],
        2,
        &["TOML parse error at line", "(1048586 characters in all)"],
    );
    assert!(e.len() < 1000, "{} bytes of stderr", e.len());
}

#[test]
fn the_messages_of_odd_input_say_what_is_wrong() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    // CR-only line endings.
    write_config(d, &SMALL.replace('\n', "\r"));
    expect(
        d,
        &["validate", "study.toml"],
        2,
        &["bare CR (old Mac line endings)"],
    );
    // A study file without an extension, whose default output directory is a file.
    std::fs::write(d.join("mystudy"), SMALL).expect("write");
    std::fs::create_dir(d.join("runs")).expect("mkdir");
    std::fs::write(d.join("runs/mystudy"), "").expect("write");
    expect(
        d,
        &["sweep", "mystudy", "--quiet"],
        2,
        &[
            "the default output directory runs/mystudy",
            "is an existing file",
            "-o DIR",
        ],
    );
    write_config(d, SMALL);
    // --set beyond TOML's integers, and a --set with a line break.
    expect(
        d,
        &[
            "validate",
            "study.toml",
            "--set",
            "seed=18446744073709551615",
        ],
        2,
        &["`18446744073709551615` is beyond TOML's integers"],
    );
    expect(
        d,
        &["validate", "study.toml", "--set", "seed=3\nsamples=99"],
        2,
        &["--set seed=3\\nsamples=99", "holds more than one value"],
    );
    // A control character in a key is escaped, never printed raw.
    write_config(
        d,
        &SMALL.replace("[plant]\n", "[plant]\n\"a\u{1b}[31m\" = 1\n"),
    );
    let e = expect(
        d,
        &["validate", "study.toml"],
        2,
        &["TOML parse error at line", "\\u{1b}[31m"],
    );
    assert!(!e.contains('\u{1b}'), "{e}");
    write_config(d, SMALL);
    // A dangling symbolic link as -o.
    std::os::unix::fs::symlink(d.join("nowhere/at/all"), d.join("link")).expect("link");
    expect(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "link"],
        2,
        &[
            "the output path link is a symbolic link to",
            "which does not exist",
        ],
    );
    // report -o naming the sweep's directory: once, exit 2.
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "out"],
    ));
    let e = expect(
        d,
        &["report", "out", "-o", "out"],
        2,
        &["-o out is a directory", "out/report.html"],
    );
    assert_eq!(e.matches("is a directory").count(), 1, "{e}");
}

// ---- the soak, small ---------------------------------------------------------------------

#[test]
fn random_kills_and_signals_then_resume_end_byte_identical() {
    // scripts/soak.sh runs this loop for 50+ cycles at random moments; here a few,
    // each at a checkpoint (an event), with a signal from a fixed pseudo-random order.
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    sixteen_cells(d);
    ok(&rollcli(d, &sweep_args("clean", &[])));
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let signals = [libc::SIGKILL, libc::SIGTERM, libc::SIGINT, libc::SIGHUP];
    for cycle in 0..4 {
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let sig = signals[((seed >> 33) % 4) as usize];
        let before = state_json(&d.join("out"));
        let env = CELL_PIECES.to_vec();
        let child = spawn(d, &sweep_args("out", &["--resume"]), &env);
        wait_until("a new checkpoint", || {
            let now = state_json(&d.join("out"));
            now.is_some() && now != before || d.join("out/run.json").exists()
        });
        if d.join("out/run.json").exists() {
            let _ = child.wait_with_output();
            break;
        }
        signal(&child, sig);
        let o = child.wait_with_output().expect("wait");
        if !o.status.success() {
            // Stopped (or killed) mid-run: a final file appears only complete.
            for f in ["summary.csv", "samples.csv"] {
                if let Ok(b) = std::fs::read(d.join("out").join(f)) {
                    assert_eq!(
                        b,
                        std::fs::read(d.join("clean").join(f)).expect("clean"),
                        "cycle {cycle}: {f}"
                    );
                }
            }
        }
    }
    ok(&rollcli(d, &sweep_args("out", &["--resume"])));
    same_files(&d.join("clean"), &d.join("out"), &FILES);
    let (_, rows) = read_csv(&d.join("out/summary.csv"));
    assert_eq!(rows.len(), 16);
}

#[test]
fn a_sequential_study_stopped_at_a_checkpoint_resumes_to_the_files_of_one_run() {
    // Cells of a sequential study end where their rule stops them, so its checkpoints
    // fall between whole cells; the resumed run must still be the uninterrupted one.
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let text = SMALL
        .replace("design = \"latin\"", "design = \"random\"")
        .replace("samples = 12", "samples = 256")
        .replace(
            "amplitude = [0.0, 0.3]",
            "amplitude = { from = 0.0, to = 0.3, steps = 8 }",
        )
        .replace(
            "[[gains]]\nname = \"paper\"",
            "[sampling]\nabsolute_half_width = 0.2\nblock = 16\n\n[[gains]]\nname = \"paper\"",
        );
    assert!(text.contains("[sampling]") && text.contains("steps = 8"));
    write_config(d, &text);
    let (done, o) = stopped_at_a_checkpoint_and_resumed(d);
    assert!(
        stderr(&o).contains(&format!(
            "resumed: {done} of 16 cells came from the checkpoint"
        )),
        "{}",
        stderr(&o)
    );
    let run = run_json(&d.join("out"));
    assert_eq!(run["cells_computed"], 16 - done);
    assert_eq!(run["resumed"], true);
    same_files(&d.join("clean"), &d.join("out"), &FILES);
    // The rule stopped cells early: fewer samples than the budget of 256 each.
    let (_, rows) = read_csv(&d.join("clean").join("samples.csv"));
    assert!(rows.len() < 16 * 256, "{} samples", rows.len());
}
