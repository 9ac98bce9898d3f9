//! Reading a study file: TOML → [`StudySpec`] → validated [`Study`].
//!
//! All validation happens here, before any work starts. Errors name the file, the key,
//! the value and what was expected; TOML errors carry line and column.

use std::path::{Path, PathBuf};

use rollcore::{ParamError, Study, StudySpec};
use serde::Deserialize;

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

/// Reads, overrides (`key=value` pairs) and validates a study file.
pub fn load(path: &Path, overrides: &[String]) -> Result<Study, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|cause| ConfigError::Read {
        path: path.into(),
        cause,
    })?;
    let spec = parse(&text, path, overrides)?;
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

/// Parses study text; `path` only labels errors.
pub fn parse(text: &str, path: &Path, overrides: &[String]) -> Result<StudySpec, ConfigError> {
    let parse_err = |e: toml::de::Error| ConfigError::Parse {
        path: path.into(),
        message: e.to_string().trim_end().to_string(),
    };
    let no_content = text.lines().all(|l| {
        let l = l.trim();
        l.is_empty() || l.starts_with('#')
    });
    if no_content {
        return Err(ConfigError::Parse {
            path: path.into(),
            message: "the file is empty; a study needs at least samples, [sim], [plant], [wave], [actuator] and [[gains]] (see examples/)".into(),
        });
    }
    if overrides.is_empty() {
        // Deserializing straight from the text keeps line and column in every error.
        return toml::from_str(text).map_err(parse_err);
    }
    let mut table: toml::Table = toml::from_str(text).map_err(parse_err)?;
    for arg in overrides {
        apply_override(&mut table, arg)?;
    }
    StudySpec::deserialize(toml::Value::Table(table)).map_err(|e| ConfigError::Parse {
        path: path.into(),
        message: format!("after --set: {}", e.to_string().trim_end()),
    })
}

/// Applies `key=value`: a dotted key (`wave.omega`, `gains.0.k1`) and a TOML value.
fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), ConfigError> {
    let fail = |message: String| ConfigError::Override {
        arg: arg.into(),
        message,
    };
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| fail("expected key=value, e.g. wave.omega=0.8".into()))?;
    let (key, value) = (key.trim(), value.trim());
    let parsed: toml::Table = toml::from_str(&format!("v = {value}")).map_err(|_| {
        fail(format!(
            "`{value}` is not a TOML value (strings need quotes)"
        ))
    })?;
    let value = parsed
        .get("v")
        .cloned()
        .ok_or_else(|| fail("missing value".into()))?;
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(fail(format!("`{key}` is not a dotted key")));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &parts, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result.map_err(fail)
}

/// Sets `parts` (table keys, or indices into lists) below `node`, creating tables.
fn set_path(node: &mut toml::Value, parts: &[&str], value: toml::Value) -> Result<(), String> {
    let Some((first, rest)) = parts.split_first() else {
        *node = value;
        return Ok(());
    };
    let child = match node {
        toml::Value::Table(t) => t
            .entry((*first).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new())),
        toml::Value::Array(items) => {
            let len = items.len();
            let idx: usize = first
                .parse()
                .map_err(|_| format!("a list needs an index here, not `{first}`"))?;
            items
                .get_mut(idx)
                .ok_or_else(|| format!("the list has {len} entries, no index {idx}"))?
        }
        _ => return Err(format!("cannot set `{first}` inside a plain value")),
    };
    set_path(child, rest, value)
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
        assert_eq!(s.wave.omega, rollcore::study::Param::List(vec![0.6, 0.8]));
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
