//! Writers for a sweep's files. Each file is written to a temporary name in its
//! directory (in a directory rollcli manages, in its `.rollcli/tmp/`) and renamed when
//! complete, so a file that exists is a whole file.

pub mod csv;
pub mod json;
pub mod mcap;
pub mod parquet;

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::Context;

/// A file being written under a temporary name beside its final path; it appears under
/// the final name only on [`AtomicFile::commit`], and vanishes if dropped before.
pub struct AtomicFile {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl AtomicFile {
    /// Starts writing `path`.
    pub fn create(path: &Path) -> anyhow::Result<Self> {
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let prefix = format!(".{name}.");
        // In a directory rollcli manages, temporary files go where the next run that
        // takes the directory's lock removes what a killed one left.
        let managed = dir.join(crate::outdir::META).join("tmp");
        let dir = if managed.is_dir() {
            managed.as_path()
        } else {
            dir
        };
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".partial");
        // An ordinary file (0644 less the umask), not tempfile's private 0600.
        #[cfg(unix)]
        builder.permissions(std::os::unix::fs::PermissionsExt::from_mode(0o644));
        let tmp = builder
            .tempfile_in(dir)
            .with_context(|| format!("cannot create a temporary file in {}", dir.display()))?;
        Ok(Self {
            tmp,
            path: path.to_path_buf(),
        })
    }

    /// The temporary file.
    pub fn file(&mut self) -> &mut File {
        self.tmp.as_file_mut()
    }

    /// Syncs the file and renames it to its final path.
    pub fn commit(self) -> anyhow::Result<()> {
        let path = self.path;
        self.tmp
            .as_file()
            .sync_all()
            .with_context(|| format!("cannot write {}", path.display()))?;
        self.tmp
            .persist(&path)
            .with_context(|| format!("cannot move the finished file to {}", path.display()))?;
        Ok(())
    }
}

/// Writes `path` atomically: `f` fills a temporary file beside it, which is flushed,
/// synced and renamed over `path` only if `f` succeeds.
pub fn write_atomically<T>(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<&mut File>) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let mut out = AtomicFile::create(path)?;
    let value = {
        let mut w = BufWriter::new(out.file());
        let value = f(&mut w)?;
        w.flush()
            .with_context(|| format!("cannot write {}", path.display()))?;
        value
    };
    out.commit()?;
    Ok(value)
}

/// Formats a number so that it reads back as the same f64 (shortest round trip).
pub fn num(x: f64) -> String {
    format!("{x:?}")
}
