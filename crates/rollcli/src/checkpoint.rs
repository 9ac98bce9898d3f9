//! Checkpoints of a running sweep, so that `--resume` finishes it after a crash.
//!
//! While a sweep runs, its tables grow in `DIR/.rollcli/partial/`. About once a second
//! of work (and when interrupted) the files are synced and `state.json` records how
//! many bytes of each are complete, with the SHA-256 of those bytes, and the first cell
//! not yet written. When the work is inside a large cell, the metrics of that cell's
//! finished samples are saved too (`open.bin`, exact binary copies of every field), so
//! that a cell of a million samples does not start over.
//!
//! Resuming checks each file against its recorded length and hash (a file shorter than
//! its checkpoint, or changed, is refused: never padded), cuts it to that length and
//! continues. Because every sample's numbers depend only on (seed, cell, sample), the
//! result is byte-identical to an uninterrupted run.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, anyhow};
use rollcore::{ExposureMetrics, MAX_LEVELS, OffMetrics, OpenCell, SampleMetrics};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::outdir::{META, hex};
use crate::output::write_atomically;

/// What a checkpoint records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct State {
    /// Hash of the resolved study (see `run.json`).
    pub config_hash: String,
    /// The shard (index, count) being computed.
    pub shard: (u64, u64),
    /// Whether samples.csv is written.
    pub samples: bool,
    /// Whether trajectories.mcap is written.
    pub trajectories: bool,
    /// First cell not yet in the files.
    pub next_cell: u64,
    /// Complete bytes of summary.csv.
    pub summary_bytes: u64,
    /// SHA-256 of those bytes.
    pub summary_sha256: String,
    /// Complete bytes of samples.csv.
    pub samples_bytes: u64,
    /// SHA-256 of those bytes.
    pub samples_sha256: String,
    /// The finished samples of cell `next_cell`, when the work was inside it.
    pub open: Option<OpenState>,
}

/// The saved samples of the unfinished cell (`open.bin`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OpenState {
    /// The cell.
    pub cell: u64,
    /// Its first samples saved.
    pub samples: u64,
    /// Bytes of `open.bin`.
    pub bytes: u64,
    /// SHA-256 of them.
    pub sha256: String,
}

/// A checkpoint that cannot be used: damaged, or not of this sweep.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct Damaged(pub String);

/// The checkpoint directory of an output directory.
pub fn partial_dir(out: &Path) -> PathBuf {
    out.join(META).join("partial")
}

/// SHA-256 of no bytes.
pub fn empty_sha256() -> String {
    hex(&Sha256::digest([]))
}

/// Reads the checkpoint of `out`, if there is one (a [`Damaged`] error if it cannot be
/// read as one).
pub fn read(out: &Path) -> anyhow::Result<Option<State>> {
    let path = partial_dir(out).join("state.json");
    // No state.json: killed before the first checkpoint, which had nothing to keep.
    if !path.exists() && std::fs::symlink_metadata(&path).is_err() {
        return Ok(None);
    }
    let mut text = String::new();
    let read = File::open(&path)
        .and_then(|f| f.take(1 << 16).read_to_string(&mut text))
        .map_err(|e| Damaged(format!("cannot read {}: {e}", path.display())));
    read?;
    let state = serde_json::from_str(&text)
        .map_err(|e| Damaged(format!("{} is not a checkpoint: {e}", path.display())))?;
    Ok(Some(state))
}

/// Records `state` (after syncing the files it describes).
pub fn write(out: &Path, state: &State) -> anyhow::Result<()> {
    write_atomically(&partial_dir(out).join("state.json"), |w| {
        serde_json::to_writer(&mut *w, state)?;
        Ok(())
    })
}

/// A file in the checkpoint, opened fresh (`keep == 0`) or checked against its
/// checkpointed length and hash and cut back to them; returns it with the hash state
/// of its kept bytes.
fn open_checked(path: &Path, keep: u64, keep_sha: &str) -> anyhow::Result<(File, Sha256)> {
    let mut f = OpenOptions::new()
        .create(true)
        .read(true)
        .write(true)
        .truncate(false)
        .open(path)
        .with_context(|| format!("cannot open {}", path.display()))?;
    let len = f
        .metadata()
        .with_context(|| format!("cannot stat {}", path.display()))?
        .len();
    if len < keep {
        return Err(Damaged(format!(
            "{} has {len} bytes but its checkpoint recorded {keep}: the checkpoint is damaged",
            path.display()
        ))
        .into());
    }
    let mut hasher = Sha256::new();
    let mut left = keep;
    let mut buf = vec![0u8; 1 << 20];
    while left > 0 {
        let n = (left as usize).min(buf.len());
        f.read_exact(&mut buf[..n])
            .with_context(|| format!("cannot read {}", path.display()))?;
        hasher.update(&buf[..n]);
        left -= n as u64;
    }
    if hex(&hasher.clone().finalize()) != keep_sha {
        return Err(Damaged(format!(
            "the first {keep} bytes of {} differ from those its checkpoint recorded: the checkpoint is damaged",
            path.display()
        ))
        .into());
    }
    f.set_len(keep)
        .with_context(|| format!("cannot truncate {}", path.display()))?;
    f.seek(SeekFrom::End(0))
        .with_context(|| format!("cannot seek in {}", path.display()))?;
    Ok((f, hasher))
}

/// A table being written in the checkpoint: CSV bytes formatted elsewhere, appended
/// here, hashed as they go.
pub struct Table {
    w: BufWriter<File>,
    path: PathBuf,
    hasher: Sha256,
    len: u64,
}

impl Table {
    /// Opens `path` cut back to its checkpointed `keep` bytes (checked against their
    /// hash), or fresh with `header`.
    pub fn open(
        path: PathBuf,
        keep: u64,
        keep_sha: &str,
        header: &[String],
    ) -> anyhow::Result<Self> {
        let (file, hasher) = if keep == 0 {
            let f =
                File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
            (f, Sha256::new())
        } else {
            open_checked(&path, keep, keep_sha)?
        };
        let mut t = Self {
            w: BufWriter::with_capacity(1 << 20, file),
            path,
            hasher,
            len: keep,
        };
        if keep == 0 {
            let mut h = crate::output::csv::in_memory();
            h.write_record(header)?;
            t.append(
                &h.into_inner()
                    .map_err(|e| anyhow!("cannot format the header: {e}"))?,
            )?;
        }
        Ok(t)
    }

    /// Appends formatted rows.
    pub fn append(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        self.hasher.update(bytes);
        self.len += bytes.len() as u64;
        self.w
            .write_all(bytes)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }

    /// Flushes and syncs; returns the length and the SHA-256 of the content.
    pub fn sync(&mut self) -> anyhow::Result<(u64, String)> {
        self.w
            .flush()
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        self.w
            .get_ref()
            .sync_data()
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        Ok((self.len, hex(&self.hasher.clone().finalize())))
    }
}

/// The finished samples of the unfinished cell, saved at checkpoints (`open.bin`).
pub struct Spill {
    file: File,
    path: PathBuf,
    cell: Option<u64>,
    samples: u64,
    bytes: u64,
    hasher: Sha256,
}

impl Spill {
    /// Opens `open.bin` of the checkpoint of `out`, continuing `resumed` (already
    /// checked by [`read_open`]) or empty.
    pub fn open(out: &Path, resumed: Option<&OpenState>) -> anyhow::Result<Self> {
        let path = partial_dir(out).join("open.bin");
        let (file, hasher) = match resumed {
            Some(o) => open_checked(&path, o.bytes, &o.sha256)?,
            None => {
                let f = File::create(&path)
                    .with_context(|| format!("cannot create {}", path.display()))?;
                (f, Sha256::new())
            }
        };
        Ok(Self {
            file,
            path,
            cell: resumed.map(|o| o.cell),
            samples: resumed.map_or(0, |o| o.samples),
            bytes: resumed.map_or(0, |o| o.bytes),
            hasher,
        })
    }

    /// Saves the samples of `metrics` (those of cell `cell` so far) not yet saved, and
    /// syncs; returns what the checkpoint records.
    pub fn save(&mut self, cell: u64, metrics: &[SampleMetrics]) -> anyhow::Result<OpenState> {
        if self.cell != Some(cell) || metrics.len() < self.samples as usize {
            self.clear()?;
            self.cell = Some(cell);
        }
        let mut bytes = Vec::with_capacity(RECORD * (metrics.len() - self.samples as usize));
        for m in &metrics[self.samples as usize..] {
            encode(m, &mut bytes);
        }
        self.file
            .write_all(&bytes)
            .and_then(|()| self.file.sync_data())
            .with_context(|| format!("cannot write {}", self.path.display()))?;
        self.hasher.update(&bytes);
        self.bytes += bytes.len() as u64;
        self.samples = metrics.len() as u64;
        Ok(OpenState {
            cell,
            samples: self.samples,
            bytes: self.bytes,
            sha256: hex(&self.hasher.clone().finalize()),
        })
    }

    /// Forgets the saved samples (their cell is finished).
    pub fn clear(&mut self) -> anyhow::Result<()> {
        if self.bytes > 0 {
            self.file
                .set_len(0)
                .and_then(|()| self.file.seek(SeekFrom::Start(0)).map(|_| ()))
                .with_context(|| format!("cannot truncate {}", self.path.display()))?;
        }
        self.cell = None;
        self.samples = 0;
        self.bytes = 0;
        self.hasher = Sha256::new();
        Ok(())
    }
}

/// Reads the saved samples of the unfinished cell, checked against the checkpoint.
pub fn read_open(out: &Path, o: &OpenState) -> anyhow::Result<OpenCell> {
    let path = partial_dir(out).join("open.bin");
    let damaged = |why: String| {
        Damaged(format!(
            "{}: {why}: the checkpoint is damaged",
            path.display()
        ))
    };
    let mut bytes = Vec::new();
    File::open(&path)
        .and_then(|f| f.take(o.bytes).read_to_end(&mut bytes))
        .map_err(|e| damaged(e.to_string()))?;
    if bytes.len() as u64 != o.bytes || hex(&Sha256::digest(&bytes)) != o.sha256 {
        return Err(damaged(format!("not the {} bytes recorded", o.bytes)).into());
    }
    let mut at = &bytes[..];
    let mut metrics = Vec::with_capacity(o.samples as usize);
    while !at.is_empty() {
        metrics.push(decode(&mut at).ok_or_else(|| damaged("a record is cut".into()))?);
    }
    if metrics.len() as u64 != o.samples {
        return Err(damaged(format!("{} samples, not {}", metrics.len(), o.samples)).into());
    }
    Ok(OpenCell {
        index: o.cell,
        metrics,
    })
}

/// Bytes of one encoded sample: 6 flags, 3 optional numbers (a presence byte and 8
/// bytes), 10 numbers and a 4-byte count.
const RECORD: usize = 6 + 3 * 9 + 10 * 8 + 4 + (3 + 8 + 8 * MAX_LEVELS);

fn put_f64(out: &mut Vec<u8>, x: f64) {
    out.extend_from_slice(&x.to_bits().to_le_bytes());
}

fn put_opt(out: &mut Vec<u8>, x: Option<f64>) {
    out.push(u8::from(x.is_some()));
    put_f64(out, x.unwrap_or(0.0));
}

/// Appends the exact bits of every field of `m` (a new field of [`SampleMetrics`] is a
/// compile error here: the patterns are exhaustive).
fn encode(m: &SampleMetrics, out: &mut Vec<u8>) {
    let SampleMetrics {
        capsized,
        capsize_time,
        diverged,
        settled,
        settling_time,
        peak_abs_alpha,
        rms_alpha,
        saturated_fraction,
        saturation_episodes,
        peak_omega,
        control_effort,
        run_time,
        final_alpha,
        final_rate,
        off,
        exposure,
    } = *m;
    out.extend_from_slice(&[u8::from(capsized), u8::from(diverged), u8::from(settled)]);
    put_opt(out, capsize_time);
    put_opt(out, settling_time);
    for x in [
        peak_abs_alpha,
        rms_alpha,
        saturated_fraction,
        peak_omega,
        control_effort,
        run_time,
        final_alpha,
        final_rate,
    ] {
        put_f64(out, x);
    }
    out.extend_from_slice(&saturation_episodes.to_le_bytes());
    out.push(u8::from(off.is_some()));
    let OffMetrics {
        capsized,
        capsize_time,
        diverged,
        peak_abs_alpha,
        rms_alpha,
    } = off.unwrap_or(OffMetrics {
        capsized: false,
        capsize_time: None,
        diverged: false,
        peak_abs_alpha: 0.0,
        rms_alpha: 0.0,
    });
    out.extend_from_slice(&[u8::from(capsized), u8::from(diverged)]);
    put_opt(out, capsize_time);
    put_f64(out, peak_abs_alpha);
    put_f64(out, rms_alpha);
    out.push(u8::from(exposure.is_some()));
    let ExposureMetrics {
        exposure_time,
        capsized,
        burn_in_capsize,
        upcrossings,
    } = exposure.unwrap_or(ExposureMetrics {
        exposure_time: 0.0,
        capsized: false,
        burn_in_capsize: false,
        upcrossings: [0.0; MAX_LEVELS],
    });
    out.extend_from_slice(&[u8::from(capsized), u8::from(burn_in_capsize)]);
    put_f64(out, exposure_time);
    for x in upcrossings {
        put_f64(out, x);
    }
}

/// Reads one record written by [`encode`]; None if cut or malformed.
fn decode(at: &mut &[u8]) -> Option<SampleMetrics> {
    fn take<'a>(at: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
        let (head, rest) = at.split_at_checked(n)?;
        *at = rest;
        Some(head)
    }
    fn flag(at: &mut &[u8]) -> Option<bool> {
        match take(at, 1)?[0] {
            0 => Some(false),
            1 => Some(true),
            _ => None,
        }
    }
    fn num(at: &mut &[u8]) -> Option<f64> {
        Some(f64::from_bits(u64::from_le_bytes(
            take(at, 8)?.try_into().ok()?,
        )))
    }
    fn opt(at: &mut &[u8]) -> Option<Option<f64>> {
        let some = flag(at)?;
        let x = num(at)?;
        Some(some.then_some(x))
    }
    let (capsized, diverged, settled) = (flag(at)?, flag(at)?, flag(at)?);
    let (capsize_time, settling_time) = (opt(at)?, opt(at)?);
    let mut x = [0.0; 8];
    for v in &mut x {
        *v = num(at)?;
    }
    let saturation_episodes = u32::from_le_bytes(take(at, 4)?.try_into().ok()?);
    let has_off = flag(at)?;
    let off = OffMetrics {
        capsized: flag(at)?,
        diverged: flag(at)?,
        capsize_time: opt(at)?,
        peak_abs_alpha: num(at)?,
        rms_alpha: num(at)?,
    };
    let has_exposure = flag(at)?;
    let (capsized_after_burn_in, burn_in_capsize) = (flag(at)?, flag(at)?);
    let exposure_time = num(at)?;
    let mut upcrossings = [0.0; MAX_LEVELS];
    for v in &mut upcrossings {
        *v = num(at)?;
    }
    let exposure = ExposureMetrics {
        exposure_time,
        capsized: capsized_after_burn_in,
        burn_in_capsize,
        upcrossings,
    };
    Some(SampleMetrics {
        capsized,
        capsize_time,
        diverged,
        settled,
        settling_time,
        peak_abs_alpha: x[0],
        rms_alpha: x[1],
        saturated_fraction: x[2],
        saturation_episodes,
        peak_omega: x[3],
        control_effort: x[4],
        run_time: x[5],
        final_alpha: x[6],
        final_rate: x[7],
        off: has_off.then_some(off),
        exposure: has_exposure.then_some(exposure),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(k: f64, off: bool) -> SampleMetrics {
        SampleMetrics {
            capsized: k > 1.0,
            capsize_time: (k > 1.0).then_some(k * 0.1),
            diverged: false,
            settled: k <= 1.0,
            settling_time: (k <= 1.0).then_some(1.0 / 3.0 + k),
            peak_abs_alpha: k * std::f64::consts::PI,
            rms_alpha: -0.0,
            saturated_fraction: 1e-300,
            saturation_episodes: 7 + k as u32,
            peak_omega: f64::MAX,
            control_effort: f64::MIN_POSITIVE,
            run_time: 20.0,
            final_alpha: -k,
            final_rate: 5e-324,
            off: off.then_some(OffMetrics {
                capsized: true,
                capsize_time: Some(3.25),
                diverged: true,
                peak_abs_alpha: 1.5,
                rms_alpha: 0.1 + k,
            }),
            exposure: off.then_some(ExposureMetrics {
                exposure_time: 17.5 - k,
                capsized: k > 1.0,
                burn_in_capsize: false,
                upcrossings: std::array::from_fn(|i| (i as f64 + 1.0) * k),
            }),
        }
    }

    #[test]
    fn saved_samples_read_back_bit_for_bit() {
        let metrics: Vec<SampleMetrics> =
            (0..5).map(|k| sample(k as f64 * 0.7, k % 2 == 1)).collect();
        let mut bytes = Vec::new();
        for m in &metrics {
            let before = bytes.len();
            encode(m, &mut bytes);
            assert_eq!(bytes.len() - before, RECORD);
        }
        let mut at = &bytes[..];
        let back: Vec<SampleMetrics> =
            std::iter::from_fn(|| (!at.is_empty()).then(|| decode(&mut at)))
                .map(|m| m.expect("decodes"))
                .collect();
        // PartialEq on f64 would call -0.0 == 0.0: compare the bits of every field.
        assert_eq!(format!("{back:?}"), format!("{metrics:?}"));
        assert_eq!(back[0].rms_alpha.to_bits(), (-0.0f64).to_bits());
        let mut cut = &bytes[..RECORD - 1];
        assert!(decode(&mut cut).is_none());
    }
}
