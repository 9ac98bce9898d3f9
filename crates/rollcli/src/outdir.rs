//! An output directory is the user's: rollcli writes into it only under an exclusive
//! lock, records every file it writes there, and never removes or replaces a file it
//! did not write.
//!
//! What rollcli keeps lives in `DIR/.rollcli/`:
//!
//! - `lock`: an OS advisory lock (`flock` on Unix), held while a command writes into
//!   the directory and released by the OS when the process ends, however it ends; the
//!   file names the holder (pid, host, command) for the message a second writer gets;
//! - `manifest.json`: the files rollcli wrote into the directory, each recorded before
//!   it is written, and which command wrote it;
//! - `partial/`: the checkpoint of a running sweep (see `checkpoint.rs`);
//! - `tmp/`: temporary files, renamed into place when complete; whatever a killed
//!   process left there is removed by the next one that takes the lock.
//!
//! Any other entry of the directory is foreign: rollcli leaves it as it is.

use std::collections::{BTreeMap, BTreeSet};
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::failure::Failure;
use crate::output::write_atomically;

/// The folder rollcli keeps in an output directory.
pub const META: &str = ".rollcli";

/// Which command wrote a file: a sweep's (or merge's) outputs, or a report's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// summary.csv, samples.csv, trajectories.mcap, run.json.
    Run,
    /// report.html and PNG figures.
    Report,
}

/// The files rollcli wrote into a directory.
#[derive(Debug, Default, Clone, Serialize, Deserialize)]
struct Manifest {
    files: BTreeMap<String, Kind>,
}

/// What a directory holds, read without writing anything.
#[derive(Debug)]
pub struct Survey {
    /// Entries rollcli did not write, by name.
    pub foreign: BTreeSet<String>,
}

/// Up to `n` names, quoted and joined, with the count of the others.
pub fn some_names<'a>(names: impl IntoIterator<Item = &'a String>, n: usize) -> String {
    let names: Vec<&String> = names.into_iter().collect();
    let mut s: Vec<String> = names.iter().take(n).map(|x| format!("`{x}`")).collect();
    if names.len() > n {
        s.push(format!("and {} more", names.len() - n));
    }
    s.join(", ")
}

/// Checks that `dir` can be an output directory (it does not exist, or is a directory,
/// not a dangling link), and surveys it without writing.
pub fn survey(dir: &Path) -> Result<Survey, Failure> {
    match std::fs::symlink_metadata(dir) {
        // Not there (or below a file): the writability check says what is wrong.
        Err(_) => {
            return Ok(Survey {
                foreign: BTreeSet::new(),
            });
        }
        Ok(m) if m.file_type().is_symlink() && !dir.exists() => {
            let target = std::fs::read_link(dir)
                .map(|t| t.display().to_string())
                .unwrap_or_default();
            return Err(Failure::input(format!(
                "the output path {} is a symbolic link to {target}, which does not exist; create that directory or pass another -o",
                dir.display()
            )));
        }
        Ok(_) => {}
    }
    if !dir.is_dir() {
        return Err(Failure::input(format!(
            "the output path {} is a file, not a directory",
            dir.display()
        )));
    }
    let manifest = read_manifest(dir)?;
    let entries = std::fs::read_dir(dir)
        .with_context(|| format!("cannot list the output directory {}", dir.display()))?;
    let mut foreign = BTreeSet::new();
    for e in entries {
        let e = e.with_context(|| format!("cannot list {}", dir.display()))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name != META && !manifest.files.contains_key(&name) {
            foreign.insert(name);
        }
    }
    Ok(Survey { foreign })
}

fn read_manifest(dir: &Path) -> Result<Manifest, Failure> {
    let path = dir.join(META).join("manifest.json");
    match std::fs::read(&path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(Manifest::default()),
        Err(e) => Err(Failure::Runtime(anyhow::anyhow!(
            "cannot read {}: {e}",
            path.display()
        ))),
        Ok(bytes) => serde_json::from_slice(&bytes).map_err(|e| {
            Failure::input(format!(
                "{} is damaged ({e}): rollcli cannot tell its own files in {} from others; move the directory's files you want to keep elsewhere and remove {}",
                path.display(),
                dir.display(),
                dir.join(META).display()
            ))
        }),
    }
}

/// An output directory held under its lock.
pub struct OutDir {
    path: PathBuf,
    manifest: Manifest,
    /// Holds the lock until dropped (the OS releases it when the process ends).
    _lock: File,
}

/// Who holds a lock: pid, host and command line.
fn holder() -> String {
    let cmd: Vec<String> = std::env::args().map(|a| crate::shell::quote(&a)).collect();
    format!(
        "pid {} on {}: {}",
        std::process::id(),
        hostname(),
        cmd.join(" ")
    )
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "this host".to_string())
}

impl OutDir {
    /// Creates `dir` if needed and takes its lock; fails at once (bad input, exit 2)
    /// when another process holds it. Removes what killed processes left in `tmp/`.
    pub fn lock(dir: &Path) -> Result<Self, Failure> {
        let meta = dir.join(META);
        std::fs::create_dir_all(&meta)
            .with_context(|| format!("cannot create the output directory {}", dir.display()))?;
        let lock_path = meta.join("lock");
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .with_context(|| format!("cannot open {}", lock_path.display()))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut who = String::new();
                let _ = file.read_to_string(&mut who);
                let who = who.trim();
                return Err(Failure::input(format!(
                    "{} is in use by another rollcli ({}); wait for it to finish, or write elsewhere with -o",
                    dir.display(),
                    if who.is_empty() {
                        "holder unknown"
                    } else {
                        who
                    }
                )));
            }
            Err(TryLockError::Error(e)) => {
                return Err(Failure::Runtime(anyhow::anyhow!(
                    "cannot lock {}: {e}",
                    lock_path.display()
                )));
            }
        }
        let record = holder();
        file.set_len(0)
            .and_then(|()| file.seek(SeekFrom::Start(0)))
            .and_then(|_| file.write_all(format!("{record}\n").as_bytes()))
            .and_then(|()| file.flush())
            .with_context(|| format!("cannot write {}", lock_path.display()))?;
        let tmp = meta.join("tmp");
        if tmp.exists() {
            std::fs::remove_dir_all(&tmp)
                .with_context(|| format!("cannot remove the stale {}", tmp.display()))?;
        }
        std::fs::create_dir_all(&tmp)
            .with_context(|| format!("cannot create {}", tmp.display()))?;
        let manifest = read_manifest(dir)?;
        Ok(Self {
            path: dir.to_path_buf(),
            manifest,
            _lock: file,
        })
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// `name` in the directory.
    pub fn join(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Files rollcli wrote here, of `kind` (or all).
    pub fn files(&self, kind: Option<Kind>) -> Vec<String> {
        self.manifest
            .files
            .iter()
            .filter(|(_, k)| kind.is_none_or(|want| **k == want))
            .map(|(n, _)| n.clone())
            .collect()
    }

    /// Whether `name` is a file rollcli wrote here.
    pub fn owns(&self, name: &str) -> Option<Kind> {
        self.manifest.files.get(name).copied()
    }

    /// Records that rollcli is about to write `name` (before writing it, so that a
    /// kill in between leaves it recorded). Refuses a foreign file of that name.
    pub fn claim(&mut self, name: &str, kind: Kind) -> Result<(), Failure> {
        if self.manifest.files.get(name) == Some(&kind) {
            return Ok(());
        }
        if self.manifest.files.contains_key(name) {
            return Err(Failure::input(format!(
                "{} was written by a rollcli {} and is not replaced by a {}",
                self.join(name).display(),
                kind_word(self.manifest.files[name]),
                kind_word(kind)
            )));
        }
        if std::fs::symlink_metadata(self.join(name)).is_ok() {
            return Err(Failure::input(format!(
                "{} was not written by rollcli, and rollcli never replaces such a file; move it away or write elsewhere with -o",
                self.join(name).display()
            )));
        }
        self.manifest.files.insert(name.to_string(), kind);
        self.save()
    }

    /// Removes the file `name` that rollcli wrote, and its record.
    pub fn remove(&mut self, name: &str) -> Result<(), Failure> {
        if self.manifest.files.remove(name).is_none() {
            return Ok(());
        }
        let path = self.join(name);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(Failure::Runtime(anyhow::anyhow!(
                    "cannot remove {}: {e}",
                    path.display()
                )));
            }
            _ => {}
        }
        self.save()
    }

    fn save(&self) -> Result<(), Failure> {
        let path = self.path.join(META).join("manifest.json");
        write_atomically(&path, |w| {
            serde_json::to_writer_pretty(&mut *w, &self.manifest)?;
            w.write_all(b"\n")?;
            Ok(())
        })?;
        Ok(())
    }
}

fn kind_word(k: Kind) -> &'static str {
    match k {
        Kind::Run => "sweep",
        Kind::Report => "report",
    }
}

/// SHA-256 of a file's content and its size; stops early when `stop` is raised.
pub fn hash_file(
    path: &Path,
    stop: Option<&std::sync::atomic::AtomicBool>,
) -> anyhow::Result<(u64, String)> {
    let mut f = File::open(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut total = 0u64;
    loop {
        if stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed)) {
            return Err(crate::signals::Interrupted.into());
        }
        let n = f
            .read(&mut buf)
            .with_context(|| format!("cannot read {}", path.display()))?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
        total += n as u64;
    }
    Ok((total, hex(&h.finalize())))
}

/// Lowercase hex digits of `bytes`.
pub fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// `--resume` of a finished sweep in `dir`: a success when its run.json is of the study
/// `hash`, shard `shard` (index, count) and files `outputs` (run.json aside), and its
/// files are those run.json describes. Otherwise an input error saying which of the
/// three differs, or which file, and that `--force` replaces it.
pub fn check_finished_run(
    dir: &Path,
    hash: &str,
    shard: (u64, u64),
    outputs: &[&str],
) -> Result<(), Failure> {
    let path = dir.join("run.json");
    let info: rollcore::RunInfo = std::fs::read(&path)
        .map_err(anyhow::Error::from)
        .and_then(|b| serde_json::from_slice(&b).map_err(anyhow::Error::from))
        .map_err(|e| {
            Failure::input(format!(
                "{}: not a run.json ({e}); pass --force to compute the sweep again",
                path.display()
            ))
        })?;
    let theirs = info.shard.map(|s| (s.index, s.count));
    let differs = if info.config_hash != hash {
        format!(
            "of a different study (config hash {} there, {hash} here)",
            info.config_hash
        )
    } else if theirs != Some(shard) {
        let (k, n) = theirs.unwrap_or((0, 1));
        format!("of shard {k}/{n}")
    } else if info.outputs != outputs {
        format!("with the files {}", info.outputs.join(", "))
    } else {
        String::new()
    };
    if !differs.is_empty() {
        return Err(Failure::input(format!(
            "{} holds a finished sweep, but not this one: it is {differs}; pass --force to replace it or -o to choose another directory",
            dir.display()
        )));
    }
    verify_run(dir, &info, false)
        .map_err(|why| Failure::input(format!("{why}; pass --force to compute the sweep again")))
}

/// Checks the files that `run.json` lists against the directory: each present (unless
/// `allow_missing`) with its size and hash, and no other file of a run beside them. The
/// error says which file does not belong.
pub fn verify_run(dir: &Path, info: &rollcore::RunInfo, allow_missing: bool) -> Result<(), String> {
    if info.files.is_empty() {
        return Err(format!(
            "{}/run.json lists no files with hashes (an older rollcli wrote it), so its files cannot be told from another run's; sweep again",
            dir.display()
        ));
    }
    for f in &info.files {
        let path = dir.join(&f.name);
        if allow_missing && !path.exists() {
            continue;
        }
        match hash_file(&path, None) {
            Err(e) => return Err(format!("{e:#}: run.json lists it")),
            Ok((bytes, sha)) if bytes != f.bytes || sha != f.sha256 => {
                return Err(format!(
                    "{} is not the file run.json describes ({bytes} bytes with SHA-256 {}…, run.json says {} bytes with {}…): the directory mixes files of different runs, or one was changed",
                    path.display(),
                    &sha[..12],
                    f.bytes,
                    f.sha256.get(..12).unwrap_or(&f.sha256)
                ));
            }
            Ok(_) => {}
        }
    }
    for name in RUN_FILES {
        if name != "run.json"
            && !info.files.iter().any(|f| f.name == name)
            && dir.join(name).exists()
        {
            return Err(format!(
                "{} is not a file of the run that run.json describes: the directory mixes files of different runs",
                dir.join(name).display()
            ));
        }
    }
    Ok(())
}

/// The files of a sweep's run.
pub const RUN_FILES: [&str; 4] = [
    "summary.csv",
    "samples.csv",
    "trajectories.mcap",
    "run.json",
];
