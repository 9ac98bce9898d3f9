//! Sweeps that survive: shards merged into the files of one run, resume after kill -9 and
//! SIGINT with byte-identical results, and refusals of mismatched parts and configs.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::{SMALL, Tmpfs, rollcli, write_config};

const FILES: [&str; 3] = ["summary.csv", "samples.csv", "trajectories.mcap"];

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "rollcli failed: {}\n{}",
        o.status,
        String::from_utf8_lossy(&o.stderr)
    );
}

fn same_files(a: &Path, b: &Path) {
    for f in FILES {
        let (x, y) = (std::fs::read(a.join(f)), std::fs::read(b.join(f)));
        assert!(
            x.is_ok() && x.as_ref().ok() == y.as_ref().ok(),
            "{f} differs between {} and {}",
            a.display(),
            b.display()
        );
    }
}

#[test]
fn shards_merge_into_exactly_the_files_of_one_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "whole"],
    ));
    for k in 0..3 {
        ok(&rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "--shard",
                &format!("{k}/3"),
                "-o",
                &format!("part{k}"),
            ],
        ));
    }
    // Parts in any order.
    ok(&rollcli(
        d,
        &[
            "merge", "part2", "part0", "part1", "-o", "merged", "--quiet",
        ],
    ));
    same_files(&d.join("whole"), &d.join("merged"));
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("part1/run.json")).expect("run.json"))
            .expect("json");
    assert_eq!(run["shard"]["index"], 1);
    assert_eq!(run["shard"]["count"], 3);
}

#[test]
fn merge_refuses_foreign_overlapping_and_incomplete_parts() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    for k in 0..3 {
        ok(&rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "--shard",
                &format!("{k}/3"),
                "-o",
                &format!("p{k}"),
            ],
        ));
    }
    std::fs::write(
        d.join("other.toml"),
        SMALL.replace("seed = 11", "seed = 12"),
    )
    .expect("write");
    ok(&rollcli(
        d,
        &[
            "sweep",
            "other.toml",
            "--quiet",
            "--shard",
            "1/3",
            "-o",
            "q1",
        ],
    ));
    let cases: [(&[&str], &str); 3] = [
        (
            &["merge", "p0", "q1", "p2", "-o", "m"],
            "parts of different studies",
        ),
        (
            &["merge", "p0", "p1", "p1", "p2", "-o", "m"],
            "are both shard 1/3: the parts overlap",
        ),
        (&["merge", "p0", "p2", "-o", "m"], "shard(s) 1/3 missing"),
    ];
    for (args, msg) in cases {
        let o = rollcli(d, args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(msg), "{args:?}: {err}");
        assert!(!d.join("m").exists(), "{args:?} wrote output");
    }
}

/// A study of 64 cells × 512 samples × 1000 steps: about a second, in 16 chunks of
/// 4 cells (with ROLLCLI_SAMPLES_IN_FLIGHT = 2048, as `spawn_sweep` sets).
fn slow_study(d: &Path) {
    let text = SMALL
        .replace("samples = 12", "samples = 512")
        .replace("duration = 6.0", "duration = 2.0")
        .replace(
            "amplitude = [0.0, 0.3]",
            "amplitude = { from = 0.0, to = 0.3, steps = 32 }",
        )
        .replace(
            "trajectories = true",
            "trajectories = true\nrecord_every = 50",
        )
        .replace("record_every = 5\n", "");
    assert!(text.contains("steps = 32") && text.contains("duration = 2.0"));
    write_config(d, &text);
}

fn spawn_sweep(d: &Path, out: &str) -> std::process::Child {
    Command::new(env!("CARGO_BIN_EXE_rollcli"))
        .current_dir(d)
        .args(["sweep", "study.toml", "--quiet", "-o", out, "--resume"])
        .env("ROLLCLI_CHECKPOINT_SECONDS", "0.05")
        .env("ROLLCLI_SAMPLES_IN_FLIGHT", "2048")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rollcli starts")
}

/// Runs the slow study uninterrupted into `out`; returns how long it took on this machine.
fn whole_run(d: &Path, out: &str) -> Duration {
    let started = Instant::now();
    ok(&spawn_sweep(d, out).wait_with_output().expect("a whole run"));
    started.elapsed()
}

#[test]
fn kill_9_at_random_moments_then_resume_gives_the_files_of_an_uninterrupted_run() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    slow_study(d);
    let full = whole_run(d, "clean");
    // Kill at pseudo-random moments within a run (a fixed LCG, so failures reproduce),
    // resume, and kill again, until five kills have landed in the middle of the work.
    let mut seed: u64 = 0x2545_f491_4f6c_dd1d;
    let (mut kills, mut cycles) = (0, 0);
    while kills < 5 && cycles < 40 {
        cycles += 1;
        seed = seed
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        let wait = full.mul_f64(0.1 + 0.5 * ((seed >> 11) as f64 / (1u64 << 53) as f64));
        let mut child = spawn_sweep(d, "killed");
        std::thread::sleep(wait);
        let running = child.try_wait().expect("status").is_none();
        if running {
            child.kill().expect("kill -9");
            kills += 1;
        }
        let _ = child.wait();
        if !running {
            // It finished first (the work left was shorter than the wait): check it, and
            // start the chain of kills over.
            same_files(&d.join("clean"), &d.join("killed"));
            std::fs::remove_dir_all(d.join("killed")).expect("start over");
            continue;
        }
        // A final file appears only complete (it may, if the kill came while the
        // finished tables were being moved into place and before run.json).
        for f in ["summary.csv", "samples.csv"] {
            if let Ok(bytes) = std::fs::read(d.join("killed").join(f)) {
                let clean = std::fs::read(d.join("clean").join(f)).expect("clean");
                assert!(bytes == clean, "{f} is incomplete");
            }
        }
    }
    assert!(kills >= 5, "only {kills} kills landed in {cycles} runs");
    if !d.join("killed/run.json").exists() {
        ok(&spawn_sweep(d, "killed").wait_with_output().expect("resume"));
    }
    same_files(&d.join("clean"), &d.join("killed"));
    assert!(
        !d.join("killed/.rollcli/partial").exists(),
        "the checkpoint was not cleaned up"
    );
}

#[test]
fn sigint_stops_within_a_second_keeps_the_checkpoint_and_exits_130() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    slow_study(d);
    let full = whole_run(d, "first");
    let child = spawn_sweep(d, "out");
    std::thread::sleep(full.mul_f64(0.4));
    let sent = Instant::now();
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(kill.success());
    let o = child.wait_with_output().expect("wait");
    let took = sent.elapsed();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(took < Duration::from_secs(1), "took {took:?} to stop");
    assert!(err.contains("--resume"), "{err}");
    assert!(
        d.join("out/.rollcli/partial/state.json").exists() && !d.join("out/summary.csv").exists()
    );
    // Without --resume or --force, an interrupted sweep is not overwritten.
    let o = rollcli(d, &["sweep", "study.toml", "--quiet", "-o", "out"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("holds an interrupted sweep; pass --resume")
    );
    // A changed study cannot resume it.
    std::fs::write(
        d.join("changed.toml"),
        std::fs::read_to_string(d.join("study.toml"))
            .expect("read")
            .replace("seed = 11", "seed = 99"),
    )
    .expect("write");
    let o = rollcli(
        d,
        &["sweep", "changed.toml", "--quiet", "-o", "out", "--resume"],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("different study"));
    ok(&spawn_sweep(d, "out").wait_with_output().expect("resume"));
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "clean"],
    ));
    same_files(&d.join("clean"), &d.join("out"));
}

#[test]
fn a_full_or_read_only_disk_is_refused_before_any_work_and_leaves_no_final_file() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, &SMALL.replace("samples = 12", "samples = 400"));
    for (opts, msg) in [
        ("size=64k", "the outputs need about"),
        ("ro,size=1m", "Read-only file system"),
    ] {
        let mnt = d.join(format!("disk-{}", opts.len()));
        let Some(_fs) = Tmpfs::mount(&mnt, opts, "the full-disk and read-only-disk checks") else {
            return;
        };
        let out = mnt.join("out");
        let o = rollcli(
            d,
            &[
                "sweep",
                "study.toml",
                "--quiet",
                "-o",
                out.to_str().expect("utf-8"),
            ],
        );
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{opts}: {err}");
        assert!(
            err.starts_with("error: ") && err.contains(msg),
            "{opts}: {err}"
        );
        assert!(
            !out.exists(),
            "{opts}: the refused sweep wrote {}",
            out.display()
        );
    }
}

#[test]
fn a_sweep_killed_while_moving_its_finished_tables_into_place_resumes_to_the_same_files() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, SMALL);
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "done"],
    ));
    // The state such a kill leaves: every cell checkpointed, the tables already moved to
    // their final names, no MCAP and no run.json yet.
    let run: serde_json::Value =
        serde_json::from_slice(&std::fs::read(d.join("done/run.json")).expect("run.json"))
            .expect("json");
    let killed = d.join("killed");
    let len = |f: &str| {
        std::fs::metadata(d.join("done").join(f))
            .expect("file")
            .len()
    };
    let sha = |f: &str| {
        use sha2::{Digest, Sha256};
        let bytes = std::fs::read(d.join("done").join(f)).expect("file");
        Sha256::digest(&bytes)
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect::<String>()
    };
    let state = serde_json::json!({
        "config_hash": run["config_hash"], "shard": [0, 1], "samples": true, "trajectories": true,
        "next_cell": run["cells"], "summary_bytes": len("summary.csv"), "summary_sha256": sha("summary.csv"),
        "samples_bytes": len("samples.csv"), "samples_sha256": sha("samples.csv"), "open": null,
    });
    std::fs::create_dir_all(killed.join(".rollcli/partial")).expect("dirs");
    std::fs::write(
        killed.join(".rollcli/partial/state.json"),
        state.to_string(),
    )
    .expect("state");
    let manifest = serde_json::json!({ "files": {
        "summary.csv": "run", "samples.csv": "run", "trajectories.mcap": "run", "run.json": "run",
    }});
    std::fs::write(killed.join(".rollcli/manifest.json"), manifest.to_string()).expect("manifest");
    for f in ["summary.csv", "samples.csv"] {
        std::fs::copy(d.join("done").join(f), killed.join(f)).expect("copy");
    }
    ok(&rollcli(
        d,
        &["sweep", "study.toml", "--quiet", "-o", "killed", "--resume"],
    ));
    same_files(&d.join("done"), &killed);
    assert!(killed.join("run.json").exists() && !killed.join(".rollcli/partial").exists());
}

/// A `[rare]` study of three cells: the escape equation (β = 0.1, stabilizer off) under
/// white noise at barriers ΔU/kT = 5, 6, 7 (`cells` noise levels from there on), by
/// splitting with N = 16, k = 3 and `runs` runs per cell.
fn rare_study(cells: usize, runs: u32) -> String {
    let s0: Vec<String> = (0..cells)
        .map(|i| {
            format!(
                "{:?}",
                0.1 / (6.0 * std::f64::consts::PI * (5.0 + i as f64))
            )
        })
        .collect();
    format!(
        "seed = 11\nsamples = 16\n[sim]\ndt = 0.05\nduration = 40.0\n[plant]\nbeta = 0.1\n\
         [wave]\nspectrum = \"white_noise\"\ns0 = [{}]\n\
         [actuator]\nmass = 15.0\narm = 3.0\neccentricity = 1.0\nomega_max = 50.0\n\
         [initial]\nalpha = 0.0\n\
         [[gains]]\nname = \"off\"\nk1 = 0.0\nk2 = 0.0\nlaw = \"off\"\n\
         [rare]\nruns = {runs}\nblock = 1\nkill = 3\n",
        s0.join(", ")
    )
}

/// A subset-simulation study of three cells: the escape equation in a Gaussian-amplitude
/// JONSWAP sea of 16 components at three significant amplitudes.
fn subset_study() -> String {
    "seed = 5\nsamples = 40\n[sim]\ndt = 0.04\nduration = 60.0\n[plant]\nbeta = 0.1\n\
     [wave]\nspectrum = \"jonswap\"\nmodel = \"random_amplitude\"\ncomponents = 16\n\
     amplitude = [0.07, 0.08, 0.09]\nomega = 0.9\n\
     [actuator]\nmass = 15.0\narm = 3.0\neccentricity = 1.0\nomega_max = 10.0\n\
     [initial]\nalpha = 0.0\n\
     [[gains]]\nname = \"off\"\nk1 = 0.0\nk2 = 0.0\nlaw = \"off\"\n\
     [rare]\nmethod = \"subset\"\nruns = 4\nblock = 2\np0 = 0.25\n"
        .to_string()
}

fn run_json(dir: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(dir.join("run.json")).expect("run.json"))
        .expect("run.json parses")
}

/// Every file that `whole`'s run.json lists has the same bytes in `other`, and `other`'s
/// run.json lists the same files with the same hashes.
fn same_rare_files(whole: &Path, other: &Path) {
    let (w, o) = (run_json(whole), run_json(other));
    assert_eq!(w["files"], o["files"], "the files' sizes and hashes");
    let files = w["files"].as_array().expect("files");
    assert!(files.len() >= 10, "{files:?}");
    for f in files {
        let name = f["name"].as_str().expect("name");
        let (x, y) = (
            std::fs::read(whole.join(name)),
            std::fs::read(other.join(name)),
        );
        assert!(
            x.is_ok() && x.as_ref().ok() == y.as_ref().ok(),
            "{name} differs between {} and {}",
            whole.display(),
            other.display()
        );
    }
    for k in ["capsized", "sample_steps", "cells", "config_hash"] {
        assert_eq!(w[k], o[k], "run.json {k}");
    }
}

/// The cells of a table's rows (its first column).
fn cells_of(path: &Path) -> Vec<u64> {
    let (_, rows) = crate::support::read_csv(path);
    rows.iter().map(|r| r[0].parse().expect("a cell")).collect()
}

/// The shards of a `[rare]` study (one thread each) merge into exactly the files of one
/// run of it (two threads): the four tables, their Parquet copies, the column dictionary
/// and trajectories.mcap, whose capsizing paths merge replays from paths.csv.
fn rare_shards_merge_into_the_files_of_one_run(text: &str) {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, text);
    let sweep = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            out,
        ];
        args.extend(extra);
        ok(&rollcli(d, &args));
    };
    sweep("whole", &["--threads", "2"]);
    sweep("part0", &["--threads", "1", "--shard", "0/2"]);
    sweep("part1", &["--threads", "1", "--shard", "1/2"]);
    // shard_cells(3, k, 2): cells 0..1 and 1..3.
    assert_eq!(cells_of(&d.join("part0/summary.csv")), vec![0]);
    assert_eq!(cells_of(&d.join("part1/summary.csv")), vec![1, 2]);
    assert_eq!(run_json(&d.join("part1"))["shard"]["first_cell"], 1);
    let mut with_paths = cells_of(&d.join("whole/paths.csv"));
    with_paths.dedup();
    assert_eq!(with_paths, vec![0, 1, 2], "every cell has a capsizing path");
    ok(&rollcli(
        d,
        &["merge", "part1", "part0", "-o", "merged", "--quiet"],
    ));
    same_rare_files(&d.join("whole"), &d.join("merged"));
    assert_eq!(run_json(&d.join("merged"))["shard"]["count"], 1);
    // A part whose table changed after its run is refused, naming it.
    let runs = d.join("part0/runs.csv");
    let mut bytes = std::fs::read(&runs).expect("runs.csv");
    let last = bytes.len() - 2;
    bytes[last] = if bytes[last] == b'1' { b'2' } else { b'1' };
    std::fs::write(&runs, bytes).expect("changed");
    let o = rollcli(d, &["merge", "part0", "part1", "-o", "bad", "--quiet"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("damaged part") && err.contains("runs.csv"),
        "{err}"
    );
    assert!(!d.join("bad/run.json").exists());
}

#[test]
fn splitting_shards_merge_into_exactly_the_files_of_one_run() {
    rare_shards_merge_into_the_files_of_one_run(&rare_study(3, 4));
}

#[test]
fn subset_simulation_shards_merge_into_exactly_the_files_of_one_run() {
    rare_shards_merge_into_the_files_of_one_run(&subset_study());
}

/// kill -9 of a `[rare]` sweep once its first cell is saved leaves a checkpoint; `--resume`
/// computes only the cells not saved (run.json's `cells_computed`) and writes the files of
/// an uninterrupted run. The kill waits for the checkpoint file, not for a time.
#[test]
fn a_killed_rare_sweep_resumes_computing_only_the_cells_not_saved() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    let cells = 6;
    write_config(d, &rare_study(cells, 8));
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            "whole",
        ],
    ));
    let partial = d.join("killed/.rollcli/partial");
    let saved = |p: &Path| -> usize {
        std::fs::read_dir(p).map_or(0, |r| {
            r.filter_map(Result::ok)
                .filter(|e| {
                    let n = e.file_name().to_string_lossy().into_owned();
                    n.starts_with("cell-") && n.ends_with(".cbor")
                })
                .count()
        })
    };
    // Until a kill lands between the first saved cell and the end (a run that finished
    // first is started over): at most five tries.
    let mut landed = false;
    for _ in 0..5 {
        let mut child = Command::new(env!("CARGO_BIN_EXE_rollcli"))
            .current_dir(d)
            .args(["sweep", "study.toml", "--quiet", "--trajectories"])
            .args(["-o", "killed", "--force", "--threads", "1"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("rollcli starts");
        while saved(&partial) == 0 && child.try_wait().expect("wait").is_none() {
            std::thread::sleep(Duration::from_millis(2));
        }
        let _ = child.kill();
        let _ = child.wait();
        if !d.join("killed/run.json").exists() && saved(&partial) > 0 {
            landed = true;
            break;
        }
    }
    assert!(landed, "no kill landed inside the sweep in five tries");
    let kept = saved(&partial);
    assert!(kept < cells, "{kept} cells saved");
    // Without --resume the checkpoint is neither used nor lost.
    let o = rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            "killed",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--resume"));
    // Another shard's resume is refused.
    let o = rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            "killed",
            "--resume",
            "--shard",
            "0/2",
        ],
    );
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("shard 0/1"), "{err}");
    assert_eq!(saved(&partial), kept);
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            "killed",
            "--resume",
            "--threads",
            "2",
        ],
    ));
    same_rare_files(&d.join("whole"), &d.join("killed"));
    let info = run_json(&d.join("killed"));
    assert_eq!(info["resumed"], true);
    assert_eq!(info["cells_computed"], (cells - kept) as u64);
    assert!(
        !partial.exists(),
        "the checkpoint is removed when the sweep is done"
    );
    // A resume of the finished sweep has nothing to do and succeeds.
    ok(&rollcli(
        d,
        &[
            "sweep",
            "study.toml",
            "--quiet",
            "--trajectories",
            "-o",
            "killed",
            "--resume",
        ],
    ));
    // One with another shard, or another study (without --trajectories: the outputs are
    // part of the resolved study), is refused, saying which differs.
    for (extra, differs) in [
        (&["--trajectories", "--shard", "0/2"][..], "of shard 0/1"),
        (&[][..], "of a different study (config hash"),
    ] {
        let mut args = vec!["sweep", "study.toml", "--quiet", "-o", "killed", "--resume"];
        args.extend(extra);
        let o = rollcli(d, &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {err}");
        assert!(
            err.contains("holds a finished sweep, but not this one") && err.contains(differs),
            "{extra:?}: {err}"
        );
    }
}

/// SIGINT to a `[rare]` sweep once its first cell is saved: exit 130, the checkpoint
/// kept, and the printed resume command (with every option that shapes the output), run
/// as printed by a shell, finishes it to the files of an uninterrupted run.
#[test]
fn a_signalled_rare_sweep_prints_its_resume_command_and_resumes_as_printed() {
    let dir = tempfile::tempdir().expect("tmp");
    let d = dir.path();
    write_config(d, &rare_study(6, 8));
    let shaping = ["--set", "rare.kill=3", "--trajectories", "--shard", "1/2"];
    let mut args = vec!["sweep", "study.toml", "--quiet", "-o", "whole"];
    args.extend(shaping);
    ok(&rollcli(d, &args));
    let partial = d.join("my out/.rollcli/partial");
    let child = Command::new(env!("CARGO_BIN_EXE_rollcli"))
        .current_dir(d)
        .args(["sweep", "study.toml", "-o", "my out", "--threads", "1"])
        .args(shaping)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("rollcli starts");
    // Shard 1/2 of 6 cells is cells 3..6: the first saved is cell 3.
    let first = partial.join("cell-3.cbor");
    let mut child = child;
    while !first.exists() && child.try_wait().expect("wait").is_none() {
        std::thread::sleep(Duration::from_millis(2));
    }
    let sent = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill -INT");
    assert!(sent.success());
    let o = child.wait_with_output().expect("wait");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{err}");
    assert!(
        first.exists() && !d.join("my out/summary.csv").exists(),
        "{err}"
    );
    let line = err
        .lines()
        .find(|l| l.trim_start().starts_with("rollcli sweep"))
        .unwrap_or_else(|| panic!("no resume command in:\n{err}"))
        .trim()
        .to_string();
    assert_eq!(
        line,
        "rollcli sweep study.toml -o 'my out' --set rare.kill=3 --trajectories --shard 1/2 --resume"
    );
    let bin = d.join("bin");
    std::fs::create_dir(&bin).expect("bin");
    std::os::unix::fs::symlink(env!("CARGO_BIN_EXE_rollcli"), bin.join("rollcli")).expect("link");
    let path = format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    ok(&Command::new("sh")
        .current_dir(d)
        .env("PATH", path)
        .arg("-c")
        .arg(format!("{line} --quiet"))
        .output()
        .expect("sh"));
    same_rare_files(&d.join("whole"), &d.join("my out"));
    assert_eq!(run_json(&d.join("my out"))["resumed"], true);
}
