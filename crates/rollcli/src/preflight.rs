//! What can be known before any work: the MCAP's channel limit, whether the output
//! directory can be written, and whether the outputs fit in its free space. `validate`
//! and `sweep` check the same things, so a study that validates does not fail late.

use std::path::{Path, PathBuf};

use rollcore::Study;
use rollcore::columns::{sample_columns, summary_columns};

use crate::failure::Failure;

/// Channels one MCAP file can hold as the `mcap` crate writes it: channel ids are
/// `u16`, the writer hands them out from 1 and fails (or, in a debug build, overflows)
/// past 65 535, so ids 1..=65 534 are safe.
pub const MCAP_MAX_CHANNELS: u64 = u16::MAX as u64 - 1;

/// Channels per recorded cell: `/cell/N/roll`, `/cell/N/actuator`, `/cell/N/wave`.
pub const CHANNELS_PER_CELL: u64 = 3;

/// Cells whose worst sample one trajectories.mcap can record (21 844).
pub const MCAP_MAX_CELLS: u64 = MCAP_MAX_CHANNELS / CHANNELS_PER_CELL;

/// Refuses trajectories of a study with more cells than one MCAP file can hold (the
/// whole study: `merge` writes one file for all the shards).
pub fn check_mcap(path: &Path, study: &Study, trajectories: bool) -> Result<(), Failure> {
    if trajectories && study.n_cells() > MCAP_MAX_CELLS {
        return Err(Failure::input(format!(
            "{}: trajectories.mcap records each cell's worst sample on {CHANNELS_PER_CELL} channels, and one MCAP file holds at most {MCAP_MAX_CHANNELS} channels ({MCAP_MAX_CELLS} cells); the study has {} cells: turn the recording off (output.trajectories = false, no --trajectories) or split the study into smaller ones",
            path.display(),
            study.n_cells()
        )));
    }
    Ok(())
}

/// The nearest existing ancestor of `dir` (itself if it exists).
fn existing_ancestor(dir: &Path) -> PathBuf {
    let mut p = if dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        dir.to_path_buf()
    };
    loop {
        if std::fs::symlink_metadata(&p).is_ok() {
            return p;
        }
        match p.parent() {
            Some(q) if !q.as_os_str().is_empty() => p = q.to_path_buf(),
            _ => return PathBuf::from("."),
        }
    }
}

/// Refuses an output directory that cannot be created or written, without writing.
pub fn check_writable(dir: &Path) -> Result<(), Failure> {
    let at = existing_ancestor(dir);
    if !at.is_dir() {
        return Err(Failure::input(format!(
            "cannot create the output directory {}: {} is not a directory (Not a directory)",
            dir.display(),
            at.display()
        )));
    }
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let c = std::ffi::CString::new(at.as_os_str().as_bytes())
            .map_err(|_| Failure::input(format!("{} has a NUL byte", dir.display())))?;
        // SAFETY: a valid NUL-terminated path; access(2) only reads it.
        if unsafe { libc::access(c.as_ptr(), libc::W_OK | libc::X_OK) } != 0 {
            let e = std::io::Error::last_os_error();
            let what = if at == dir {
                format!("cannot write into the output directory {}", dir.display())
            } else {
                format!(
                    "cannot create the output directory {} in {}",
                    dir.display(),
                    at.display()
                )
            };
            return Err(Failure::input(format!("{what}: {e}")));
        }
    }
    Ok(())
}

/// Bytes an output table's field takes on average: a shortest round-trip f64 has up to
/// 17 significant digits (about 20 characters with sign, point and exponent), counts
/// and flags far fewer; with its comma, 16 is a typical field.
const FIELD_BYTES: f64 = 16.0;

/// Bytes trajectories.mcap takes per recorded point: three JSON messages (the roll
/// state of 3 numbers, the actuator of 6, the wave of 2: 11 numbers of about 20
/// characters and 40 of keys and braces each) with their 31-byte record headers and
/// 16-byte index entries.
const MCAP_POINT_BYTES: f64 = 11.0 * 20.0 + 3.0 * (40.0 + 31.0 + 16.0);

/// Expected sizes of the outputs of `cells` cells, in bytes.
#[derive(Debug, Clone, Copy)]
pub struct OutputSize {
    /// summary.csv.
    pub summary: f64,
    /// samples.csv (0 when not written).
    pub samples: f64,
    /// trajectories.mcap (0 when not written).
    pub mcap: f64,
}

impl OutputSize {
    /// All of them.
    pub fn total(&self) -> f64 {
        self.summary + self.samples + self.mcap
    }
}

/// Expected sizes of the outputs of `cells` cells of `study`; `mcap_cells` recorded.
pub fn estimate(study: &Study, cells: u64, samples: bool, mcap_cells: Option<u64>) -> OutputSize {
    let per_cell = study.samples_per_cell() as f64;
    let summary = (cells as f64 + 1.0) * summary_columns(study).len() as f64 * FIELD_BYTES;
    let samples = if samples {
        // The rows of the cells, and the saved samples of one unfinished cell.
        cells as f64 * per_cell * sample_columns(study).len() as f64 * FIELD_BYTES
            + per_cell * 117.0
    } else {
        0.0
    };
    let points = (study.run_steps() / study.spec().output.record_every.max(1) + 1) as f64;
    let mcap = mcap_cells.map_or(0.0, |n| n as f64 * points * MCAP_POINT_BYTES);
    OutputSize {
        summary,
        samples,
        mcap,
    }
}

/// Bytes free for an unprivileged writer on the file system of `dir` (or of its
/// nearest existing ancestor); None where unknown.
pub fn free_bytes(dir: &Path) -> Option<f64> {
    #[cfg(unix)]
    {
        use std::os::unix::ffi::OsStrExt;
        let at = existing_ancestor(dir);
        let c = std::ffi::CString::new(at.as_os_str().as_bytes()).ok()?;
        // SAFETY: statvfs(3) fills the zeroed struct from a valid NUL-terminated path.
        let mut st: libc::statvfs = unsafe { std::mem::zeroed() };
        if unsafe { libc::statvfs(c.as_ptr(), &mut st) } != 0 {
            return None;
        }
        #[allow(clippy::unnecessary_cast)]
        Some(st.f_bavail as f64 * st.f_frsize as f64)
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        None
    }
}

/// Sizes in words: "1.2 GiB".
pub fn bytes_text(b: f64) -> String {
    const UNITS: [&str; 5] = ["bytes", "KiB", "MiB", "GiB", "TiB"];
    let mut x = b.max(0.0);
    let mut u = 0;
    while x >= 1024.0 && u + 1 < UNITS.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 {
        format!("{x:.0} bytes")
    } else {
        format!("{x:.1} {}", UNITS[u])
    }
}

/// Refuses outputs that would not fit in the free space of `dir`'s file system;
/// returns a warning when they would take most of it.
pub fn check_space(dir: &Path, size: &OutputSize) -> Result<Option<String>, Failure> {
    let Some(free) = free_bytes(dir) else {
        return Ok(None);
    };
    let need = size.total();
    let parts = {
        let mut p = vec![format!("summary.csv {}", bytes_text(size.summary))];
        if size.samples > 0.0 {
            p.push(format!("samples.csv {}", bytes_text(size.samples)));
        }
        if size.mcap > 0.0 {
            p.push(format!("trajectories.mcap {}", bytes_text(size.mcap)));
        }
        p.join(", ")
    };
    let what = format!(
        "the outputs need about {} ({parts}) and {} has {} free",
        bytes_text(need),
        existing_ancestor(dir).display(),
        bytes_text(free)
    );
    if need > free {
        return Err(Failure::input(format!(
            "{what}: free some space, write elsewhere with -o, or drop samples.csv or trajectories.mcap"
        )));
    }
    Ok((need > 0.5 * free).then(|| format!("{what}: they will take most of it")))
}
