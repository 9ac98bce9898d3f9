//! Study files: TOML text (or a TOML table, e.g. built from a Python dict) → [`StudySpec`],
//! and `key=value` overrides. Shared by every front end so their messages agree.

use serde::Deserialize;

use crate::study::StudySpec;

/// Parses study text. Errors carry TOML's line and column; `what` names the input in
/// the message for an empty one ("file", "study").
pub fn spec_from_text(text: &str, what: &str) -> Result<StudySpec, String> {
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
    toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())
}

/// Reads a study from a TOML table.
pub fn spec_from_table(table: toml::Table) -> Result<StudySpec, String> {
    StudySpec::deserialize(toml::Value::Table(table))
        .map_err(|e| e.to_string().trim_end().to_string())
}

/// Parses study text as a table (for overrides); errors as in [`spec_from_text`].
pub fn table_from_text(text: &str) -> Result<toml::Table, String> {
    toml::from_str(text).map_err(|e| e.to_string().trim_end().to_string())
}

/// Applies `key=value`: a dotted key (`wave.omega`, `gains.0.k1`) and a TOML value.
pub fn apply_override(table: &mut toml::Table, arg: &str) -> Result<(), String> {
    let (key, value) = arg
        .split_once('=')
        .ok_or_else(|| "expected key=value, e.g. wave.omega=0.8".to_string())?;
    let (key, value) = (key.trim(), value.trim());
    let parsed: toml::Table = toml::from_str(&format!("v = {value}"))
        .map_err(|_| format!("`{value}` is not a TOML value (strings need quotes)"))?;
    let value = parsed
        .get("v")
        .cloned()
        .ok_or_else(|| "missing value".to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        return Err(format!("`{key}` is not a dotted key"));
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
