//! Study files: TOML text (or a TOML table, e.g. built from a Python dict) → [`StudySpec`],
//! and `key=value` overrides. Shared by every front end so their messages agree.

use serde::Deserialize;

use crate::study::StudySpec;

/// Parses study text. Errors carry TOML's line and column; `what` names the input in
/// the message for an empty one ("file", "study").
pub fn spec_from_text(text: &str, what: &str) -> Result<StudySpec, String> {
    if text.contains('\r') && !text.contains('\n') {
        return Err(format!(
            "the {what}'s lines end in a bare CR (old Mac line endings); TOML needs LF or CRLF line endings: convert it, e.g. with tr '\\r' '\\n' < OLD > NEW"
        ));
    }
    let no_content = text.lines().all(|l| {
        let l = l.trim();
        l.is_empty() || l.starts_with('#')
    });
    if no_content {
        return Err(format!(
            "the {what} is empty; a study needs at least samples, [sim], [plant], [wave], [actuator] and [[gains]] (see examples/)"
        ));
    }
    // Deserializing straight from the text keeps line and column in every error.
    let spec = toml::from_str(text).map_err(|e| toml_message(&e, text));
    if spec.is_err()
        && let Ok(table) = toml::from_str::<toml::Table>(text)
    {
        one_table_sections(&table)?;
    }
    spec
}

/// The sections of a study that are one table each (`[[gains]]` is the list).
const TABLE_SECTIONS: [&str; 9] = [
    "sim",
    "plant",
    "wave",
    "estimate",
    "actuator",
    "initial",
    "controller",
    "basin",
    "output",
];

/// Refuses `[[sim]]` and its kind (an array of tables where one table belongs), which
/// serde would report as a table given for the section's first number.
fn one_table_sections(table: &toml::Table) -> Result<(), String> {
    for key in TABLE_SECTIONS {
        if let Some(toml::Value::Array(items)) = table.get(key) {
            return Err(format!(
                "`{key}` is an array{} but is one table: write [{key}], not [[{key}]]",
                if items.iter().all(toml::Value::is_table) {
                    " of tables"
                } else {
                    ""
                }
            ));
        }
    }
    Ok(())
}

/// Reads a study from a TOML table.
pub fn spec_from_table(table: toml::Table) -> Result<StudySpec, String> {
    one_table_sections(&table)?;
    StudySpec::deserialize(toml::Value::Table(table)).map_err(|e| tidy(&plain(&e.to_string())))
}

/// Applies `overrides` (each `key=value`, see [`apply_override`]) to `table` in order and
/// reads the study. Errors: `(arg, message)`, where `arg` is the override that does not
/// apply, or the first one after which the table gives the final error (e.g. an unknown
/// key such as `wave.colour=1`); `arg` is empty when the table gives that error without
/// any override.
pub fn spec_with_overrides(
    mut table: toml::Table,
    overrides: &[String],
) -> Result<StudySpec, (String, String)> {
    let base = table.clone();
    for arg in overrides {
        apply_override(&mut table, arg).map_err(|m| (arg.clone(), m))?;
    }
    let message = match spec_from_table(table) {
        Ok(spec) => return Ok(spec),
        Err(message) => message,
    };
    // Which override brought the error: replay them and find the first after which the
    // table fails with the same message (the table as written may fail otherwise, e.g.
    // for a key an override supplies).
    let mut partial = base;
    if spec_from_table(partial.clone()).err().as_ref() == Some(&message) {
        return Err((String::new(), message));
    }
    for arg in overrides {
        // Each of them applied above, in this order, so it applies here.
        apply_override(&mut partial, arg).map_err(|m| (arg.clone(), m))?;
        if spec_from_table(partial.clone()).err().as_ref() == Some(&message) {
            return Err((arg.clone(), message));
        }
    }
    Err((String::new(), message))
}

/// Parses study text as a table (for overrides); errors as in [`spec_from_text`].
pub fn table_from_text(text: &str) -> Result<toml::Table, String> {
    toml::from_str(text).map_err(|e| toml_message(&e, text))
}

/// Characters of the offending line that an error quotes, around the error's column.
const EXCERPT_CHARS: usize = 80;

/// Characters of any line of a message; longer lines (a huge value or key quoted by
/// the parser) are cut. The longest of rollstab's own messages are a few hundred.
pub const MESSAGE_LINE_CHARS: usize = 1000;

/// toml's message, with the offending line cut to an excerpt around the error (a line
/// of a hundred megabytes must not come back on stderr), serde's names of TOML types
/// in TOML's words, and control characters escaped.
fn toml_message(e: &toml::de::Error, text: &str) -> String {
    let mut full = e.to_string();
    let Some(span) = e.span() else {
        return tidy(&plain(&full));
    };
    // serde sees a TOML date-time as a table of one private key.
    let spanned = text.get(span.clone()).unwrap_or("");
    let what = if spanned.starts_with(|c: char| c.is_ascii_digit()) {
        "a date-time"
    } else {
        "a table"
    };
    full = full.replace("invalid type: map,", &format!("invalid type: {what},"));
    let start = span.start.min(text.len());
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[line_start..]
        .find('\n')
        .map_or(text.len(), |i| line_start + i);
    let line = &text[line_start..line_end];
    if line.chars().count() <= EXCERPT_CHARS && !line.chars().any(char::is_control) {
        return tidy(&plain(&full));
    }
    // toml's layout, the line replaced by an excerpt of it.
    let line_num = text[..line_start].matches('\n').count() + 1;
    let chars: Vec<char> = line.chars().collect();
    let column = text[line_start..start].chars().count();
    let from = column.saturating_sub(EXCERPT_CHARS / 2);
    let to = (from + EXCERPT_CHARS).min(chars.len());
    let mut excerpt: String = chars[from..to].iter().collect::<String>();
    excerpt = escape_controls(&excerpt);
    let lead = if from > 0 { "…" } else { "" };
    let tail = if to < chars.len() {
        format!("… ({} characters in all)", chars.len())
    } else {
        String::new()
    };
    let caret_at = escape_controls(&chars[from..column.min(to)].iter().collect::<String>())
        .chars()
        .count()
        + lead.chars().count();
    let width = text[start..span.end.min(text.len()).max(start)]
        .chars()
        .count()
        .clamp(1, (to.saturating_sub(column)).max(1));
    let gutter = " ".repeat(line_num.to_string().len() + 1);
    tidy(&plain(&format!(
        "TOML parse error at line {line_num}, column {}\n{gutter}|\n{line_num} | {lead}{excerpt}{tail}\n{gutter}| {}{}\n{}",
        column + 1,
        " ".repeat(caret_at),
        "^".repeat(width),
        e.message()
    )))
}

/// serde's names of the types a value can have, where TOML calls them otherwise: a
/// table is a "map", an array of tables a "sequence", a date-time a map of one
/// private key.
fn plain(message: &str) -> String {
    message
        .replace(
            "invalid type: map, expected struct",
            "invalid type: a table (or a date-time), expected the table",
        )
        .replace(
            "invalid type: map, expected",
            "invalid type: a table or a date-time, expected",
        )
        .replace(
            "invalid type: sequence, expected struct",
            "invalid type: an array (e.g. [[...]], an array of tables), expected the table",
        )
        .replace(
            "invalid type: sequence, expected",
            "invalid type: an array, expected",
        )
}

/// `s` with control characters (other than line breaks) written as `\u{..}` escapes.
pub fn escape_controls(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_control() && c != '\n' {
                c.escape_unicode().to_string()
            } else {
                c.to_string()
            }
        })
        .collect()
}

/// A message fit for a terminal: control characters escaped, trailing blank space
/// dropped, and every line cut to [`MESSAGE_LINE_CHARS`].
pub fn tidy(message: &str) -> String {
    escape_controls(message.trim_end())
        .lines()
        .map(|l| {
            let n = l.chars().count();
            if n <= MESSAGE_LINE_CHARS {
                l.to_string()
            } else {
                let cut: String = l.chars().take(MESSAGE_LINE_CHARS).collect();
                format!("{cut}… ({n} characters in all)")
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Applies `key=value`: a dotted key (`wave.omega`, `gains.0.k1`) and a TOML value.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), String> {
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| "expected key=value, e.g. wave.omega=0.8".to_string())?;
    let (key, value) = (key.trim(), value.trim());
    let shown = tidy(&value.replace('\n', "\\n").replace('\r', "\\r"));
    let parsed: toml::Table = toml::from_str(&format!("v = {value}")).map_err(|e| {
        let digits = value.strip_prefix(['-', '+']).unwrap_or(value).replace('_', "");
        if !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()) {
            format!(
                "`{shown}` is beyond TOML's integers, which run from -9223372036854775808 to 9223372036854775807"
            )
        } else if value.chars().all(|c| c.is_alphanumeric() || c == '_' || c == '-') {
            format!("`{shown}` is not a TOML value (strings need quotes)")
        } else {
            let why = e.message().lines().next().unwrap_or("").trim().to_string();
            format!("`{shown}` is not a TOML value: {}", tidy(&why))
        }
    })?;
    if parsed.len() != 1 {
        return Err(format!(
            "`{shown}` holds more than one value (a line break?); give one KEY=VALUE per --set"
        ));
    }
    let value = parsed
        .get("v")
        .cloned()
        .ok_or_else(|| "missing value".to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{}` is not a dotted key", tidy(key)));
    }
    let mut root = toml::Value::Table(std::mem::take(table));
    let result = set_path(&mut root, &parts, value);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    result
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

/// The CSV file a study names for its ship's GZ table (`ship.gz.csv`), as written.
pub fn gz_csv(spec: &StudySpec) -> Option<&str> {
    spec.ship.as_ref()?.gz.as_ref()?.csv.as_deref()
}

/// Puts the GZ table of CSV `text` (a header `angle_deg,gz_m`, then one row per node;
/// `#` starts a comment) inline in place of `ship.gz.csv`, so the resolved study (and
/// `run.json`) holds the table itself. `name` labels errors, which give the line.
pub fn inline_gz_csv(spec: &mut StudySpec, text: &str, name: &str) -> Result<(), String> {
    let Some(gz) = spec.ship.as_mut().and_then(|s| s.gz.as_mut()) else {
        return Ok(());
    };
    let (angles, values) = gz_table_from_csv(text, name)?;
    gz.csv = None;
    gz.angle_deg = Some(angles);
    gz.gz_m = Some(values);
    Ok(())
}

/// The columns `angle_deg` and `gz_m` of a CSV table.
pub fn gz_table_from_csv(text: &str, name: &str) -> Result<(Vec<f64>, Vec<f64>), String> {
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((hl, header)) = rows.next() else {
        return Err(format!(
            "ship.gz.csv = \"{name}\": the file has no table (expected a header angle_deg,gz_m and one row per node)"
        ));
    };
    let cols: Vec<&str> = header.split(',').map(str::trim).collect();
    let (Some(ia), Some(ig)) = (
        cols.iter().position(|c| *c == "angle_deg"),
        cols.iter().position(|c| *c == "gz_m"),
    ) else {
        return Err(format!(
            "ship.gz.csv = \"{name}\", line {hl}: the header `{header}` lacks angle_deg and gz_m (degrees and metres)"
        ));
    };
    let (mut angles, mut values) = (Vec::new(), Vec::new());
    for (line, row) in rows {
        let fields: Vec<&str> = row.split(',').map(str::trim).collect();
        let field = |i: usize, what: &str| -> Result<f64, String> {
            let f = fields.get(i).copied().unwrap_or("");
            f.parse::<f64>().map_err(|_| {
                format!("ship.gz.csv = \"{name}\", line {line}: {what} `{f}` is not a number")
            })
        };
        if fields.len() != cols.len() {
            return Err(format!(
                "ship.gz.csv = \"{name}\", line {line}: {} fields, but the header has {}",
                fields.len(),
                cols.len()
            ));
        }
        angles.push(field(ia, "angle_deg")?);
        values.push(field(ig, "gz_m")?);
    }
    Ok((angles, values))
}

/// A what-if on a replayed sample: the sample's grid point and draws, with only what
/// `key=value` overrides set changed (see [`what_if`]).
#[derive(Debug, Clone)]
pub struct WhatIf {
    /// A study of one sample per gain set, every parameter fixed: the replayed sample's
    /// grid point and draws, with the overrides applied.
    pub study: crate::Study,
    /// The what-if's cell in `study` (the replayed cell's gain set).
    pub cell: u64,
    /// The sample to run: the replay's, with the overrides (and the replayed sample's
    /// random streams, e.g. of an irregular sea or measurement noise).
    pub params: crate::SampleParams,
    /// The grid point it runs: each axis of the replayed study with its value here (the
    /// cell's, unless an override set it).
    pub point: Vec<(&'static str, f64)>,
}

/// Keys a what-if cannot set: they choose which samples are drawn, not what one does.
const DRAW_KEYS: [&str; 4] = ["seed", "samples", "design", "basin"];

/// The what-if `overrides` on sample `sample` of cell `cell` of `base`: every grid axis
/// is fixed at the cell's value, every drawn parameter at the sample's draw (and a
/// safe-basin sample's initial state at its grid point), then the overrides apply, so
/// that only what they set changes. Refuses an override that would draw samples or make
/// a grid, with a message saying why. Errors: the key=value and why.
pub fn what_if(
    base: &crate::Study,
    cell: u64,
    sample: u64,
    overrides: &[String],
) -> Result<WhatIf, (String, String)> {
    let general = |m: String| (String::new(), m);
    let p0 = base
        .sample_at(cell, sample)
        .map_err(|e| general(e.to_string()))?;
    let c = base.cell(cell);
    let mut table = toml::Table::try_from(base.spec())
        .map_err(|e| general(format!("cannot copy the study: {e}")))?;
    let mut fix = |key: &str, value: f64| {
        apply_override(&mut table, &format!("{key}={value:?}"))
            .map_err(|m| general(format!("cannot fix {key}: {m}")))
    };
    for (axis, value) in base.axes().iter().zip(base.cell_values(&c)) {
        fix(axis.key, value)?;
    }
    let samples = base.cell_samples(cell);
    let dims = base.dims();
    let row = &samples.draws[sample as usize * dims.len()..(sample as usize + 1) * dims.len()];
    for (key, &value) in dims.iter().zip(row) {
        fix(key, value)?;
    }
    table.remove("basin");
    table.insert("samples".into(), toml::Value::Integer(1));
    for arg in overrides {
        let key = arg.split_once('=').map_or(arg.as_str(), |(k, _)| k).trim();
        let root = key.split('.').next().unwrap_or(key);
        if DRAW_KEYS.contains(&root) {
            return Err((
                arg.clone(),
                format!(
                    "a what-if on a replay keeps the sample's draws; `{root}` would draw other samples (sweep with --set {arg} instead)"
                ),
            ));
        }
    }
    let spec = spec_with_overrides(table, overrides).map_err(|(arg, m)| {
        if arg.is_empty() {
            general(format!("after --set: {m}"))
        } else {
            (arg, m)
        }
    })?;
    let gains_before: Vec<&str> = base.gain_sets().iter().map(|g| g.name.as_str()).collect();
    let study = crate::Study::new(spec).map_err(|e| general(e.to_string()))?;
    let gains_after: Vec<&str> = study.gain_sets().iter().map(|g| g.name.as_str()).collect();
    let single = study.n_cells() == gains_after.len() as u64 && study.dims().is_empty();
    if !single || gains_after != gains_before {
        let what = if study.dims().is_empty() {
            "a grid of values or other gain sets"
        } else {
            "a distribution"
        };
        return Err((
            overrides.join(" --set "),
            format!(
                "a what-if on a replay sets single values, and this sets {what}; sweep with these --set options instead"
            ),
        ));
    }
    let mut params = study
        .sample_at(c.gains as u64, 0)
        .map_err(|e| general(e.to_string()))?;
    params.extras.key = p0.extras.key;
    let point = base
        .axes()
        .iter()
        .zip(base.cell_values(&c))
        .map(|(axis, value)| {
            let now = crate::study::params::find(axis.key)
                .and_then(|d| (d.read)(study.spec()))
                .and_then(|p| match p {
                    crate::Param::Fixed(v) => Some(*v),
                    _ => None,
                });
            (axis.key, now.unwrap_or(value))
        })
        .collect();
    Ok(WhatIf {
        study,
        cell: c.gains as u64,
        params,
        point,
    })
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

    fn with(text: &str, sets: &[&str]) -> Result<StudySpec, (String, String)> {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        spec_with_overrides(table_from_text(text).unwrap(), &sets)
    }

    #[test]
    fn the_override_that_brings_an_unknown_key_is_named() {
        let (arg, m) = with(BASE, &["samples=3", "wave.colour=1", "sim.dt=0.01"]).unwrap_err();
        assert_eq!(arg, "wave.colour=1");
        assert!(m.contains("unknown field `colour`"), "{m}");
        let (arg, m) = with(BASE, &["samples=\"3\""]).unwrap_err();
        assert_eq!(arg, "samples=\"3\"");
        assert!(m.contains("invalid type"), "{m}");
    }

    #[test]
    fn an_override_that_supplies_a_missing_key_is_not_blamed() {
        let without_samples = BASE.replacen("samples = 4", "", 1);
        assert!(with(&without_samples, &["samples=3"]).is_ok());
        let (arg, _) = with(&without_samples, &["samples=3", "plant.colour=1"]).unwrap_err();
        assert_eq!(arg, "plant.colour=1");
        // The table as written fails with the final error: no override is to blame.
        let (arg, m) = with(&without_samples, &["sim.dt=0.01"]).unwrap_err();
        assert_eq!(arg, "");
        assert!(m.contains("missing field `samples`"), "{m}");
    }

    #[test]
    fn an_override_that_does_not_apply_is_named() {
        let (arg, m) = with(BASE, &["gains.3.k1=1"]).unwrap_err();
        assert_eq!(arg, "gains.3.k1=1");
        assert!(m.contains("no index 3"), "{m}");
        assert!(with(BASE, &["wave.omega=0.8"]).is_ok());
    }
}
