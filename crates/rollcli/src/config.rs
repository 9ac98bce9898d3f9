//! Reading a study file: TOML → [`StudySpec`] → validated [`Study`].
//!
//! All validation happens here, before any work starts. Errors name the file, the key,
//! the value and what was expected; TOML errors carry line and column.

use std::io::Read;
use std::path::{Path, PathBuf};

use rollcore::studyfile;
use rollcore::{ParamError, Study, StudySpec};

use crate::failure::Failure;

/// A study file that cannot be used (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file cannot be read.
    #[error("cannot read the study file {path}: {cause}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why (in the message, not as a chained source, so it is printed once).
        cause: std::io::Error,
    },
    /// Not TOML, or not of the study's schema (unknown key, wrong type, missing key).
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with line and column.
        message: String,
    },
    /// A `--set key=value` that does not apply.
    #[error("--set {arg}: {message}")]
    Override {
        /// The argument as given.
        arg: String,
        /// Why it does not apply.
        message: String,
    },
    /// A value outside the model's domain.
    #[error("{path}{with}: {cause}")]
    Invalid {
        /// The file.
        path: PathBuf,
        /// " with --set ..." when overrides were applied, else empty.
        with: String,
        /// The violated rule.
        cause: ParamError,
    },
}

/// The largest study file read: a study is a few kilobytes of TOML, and `/dev/zero` or
/// a log given by mistake must not be read until memory runs out.
pub const MAX_STUDY_BYTES: u64 = 16 << 20;

/// Reads a study file of at most [`MAX_STUDY_BYTES`] as UTF-8 text.
fn read_text(path: &Path) -> Result<String, ConfigError> {
    let read = |cause| ConfigError::Read {
        path: path.into(),
        cause,
    };
    let mut bytes = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_STUDY_BYTES + 1).read_to_end(&mut bytes))
        .map_err(read)?;
    if bytes.len() as u64 > MAX_STUDY_BYTES {
        return Err(ConfigError::Parse {
            path: path.into(),
            message: format!(
                "the file is larger than {} MiB; a study file is a few kilobytes of TOML (see examples/)",
                MAX_STUDY_BYTES >> 20
            ),
        });
    }
    String::from_utf8(bytes).map_err(|e| {
        read(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!(
                "stream did not contain valid UTF-8 (at byte {})",
                e.utf8_error().valid_up_to()
            ),
        ))
    })
}

/// Reads, overrides (`key=value` pairs) and validates a study file.
pub fn load(path: &Path, overrides: &[String]) -> Result<Study, ConfigError> {
    load_with(path, overrides, |_| {})
}

/// [`load`], with `flags` applying the command line's own options to the study (e.g.
/// `--samples` sets `output.samples`) before it is validated, so that the resolved study
/// says everything that shaped the run.
pub fn load_with(
    path: &Path,
    overrides: &[String],
    flags: impl FnOnce(&mut StudySpec),
) -> Result<Study, ConfigError> {
    let text = read_text(path)?;
    let mut spec = parse(&text, path, overrides)?;
    flags(&mut spec);
    // A GZ table in a CSV file is read relative to the study file and put inline.
    if let Some(csv) = studyfile::gz_csv(&spec).map(str::to_owned) {
        let file = path.parent().unwrap_or(Path::new("")).join(&csv);
        let parse_err = |message: String| ConfigError::Parse {
            path: path.into(),
            message,
        };
        let table = std::fs::read_to_string(&file).map_err(|e| {
            parse_err(format!(
                "ship.gz.csv = \"{csv}\": cannot read {}: {e}",
                file.display()
            ))
        })?;
        studyfile::inline_gz_csv(&mut spec, &table, &csv).map_err(parse_err)?;
    }
    let with = if overrides.is_empty() {
        String::new()
    } else {
        format!(" with --set {}", overrides.join(" --set "))
    };
    Study::new(spec).map_err(|cause| ConfigError::Invalid {
        path: path.into(),
        with,
        cause,
    })
}

/// Refuses a study whose cells in flight would not fit in the memory available now.
pub fn check_memory(path: &Path, study: &Study, trajectories: bool) -> Result<(), Failure> {
    match rollcore::memory_shortfall(study, trajectories, rollcore::available_memory()) {
        Some(why) => Err(Failure::input(format!("{}: {why}", path.display()))),
        None => Ok(()),
    }
}

/// Parses study text; `path` only labels errors.
pub fn parse(text: &str, path: &Path, overrides: &[String]) -> Result<StudySpec, ConfigError> {
    let parse_err = |message: String| ConfigError::Parse {
        path: path.into(),
        message,
    };
    if overrides.is_empty() {
        return studyfile::spec_from_text(text, "file").map_err(parse_err);
    }
    // Check the text as a whole first (emptiness, line and column), then override.
    studyfile::spec_from_text(text, "file").map_err(parse_err)?;
    let table = studyfile::table_from_text(text).map_err(parse_err)?;
    studyfile::spec_with_overrides(table, overrides).map_err(|(arg, message)| {
        if arg.is_empty() {
            parse_err(format!("after --set: {message}"))
        } else {
            ConfigError::Override {
                arg: printable(&arg),
                message,
            }
        }
    })
}

/// An override as the user typed it, with control characters escaped so that a message
/// quoting it cannot move the cursor or ring the terminal.
fn printable(arg: &str) -> String {
    arg.chars()
        .map(|c| {
            if c.is_control() {
                c.escape_default().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
samples = 4
[sim]
dt = 0.001
duration = 1.0
[plant]
beta = 0.5
[wave]
amplitude = 1.0
omega = 10.0
[actuator]
mass = 15
arm = 3
eccentricity = 1
omega_max = 0.15
[[gains]]
name = "paper"
k1 = 2
k2 = 3
"#;

    fn p(text: &str, sets: &[&str]) -> Result<StudySpec, ConfigError> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        parse(text, Path::new("study.toml"), &sets)
    }

    #[test]
    fn overrides_reach_nested_keys_and_list_entries() {
        let s = p(
            BASE,
            &[
                "wave.omega=[0.6, 0.8]",
                "gains.0.k1=4",
                "samples=9",
                "sim.control_period=0.01",
            ],
        )
        .unwrap();
        assert_eq!(s.wave.omega, Some(rollcore::Param::List(vec![0.6, 0.8])));
        assert_eq!(s.gains[0].k1, 4.0);
        assert_eq!(s.samples, 9);
        assert_eq!(s.sim.control_period, Some(0.01));
    }

    #[test]
    fn bad_overrides_say_what_is_wrong() {
        let e = p(BASE, &["wave.omega"]).unwrap_err().to_string();
        assert!(e.contains("key=value"), "{e}");
        let e = p(BASE, &["gains.3.k1=1"]).unwrap_err().to_string();
        assert!(e.contains("no index 3"), "{e}");
        let e = p(BASE, &["wave.colour=1"]).unwrap_err().to_string();
        assert!(e.contains("unknown field") && e.contains("colour"), "{e}");
    }

    #[test]
    fn unknown_keys_are_errors_with_line_and_column() {
        let e = p(&format!("{BASE}\n[output]\nsample = true\n"), &[])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("line 22, column 1") && e.contains("unknown field `sample`"),
            "{e}"
        );
    }
}
