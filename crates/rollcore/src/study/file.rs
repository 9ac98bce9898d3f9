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
