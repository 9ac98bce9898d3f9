//! The self-contained HTML report: inline SVG figures, inline CSS, no script and no
//! external resource. The document is also well-formed XML (every element closed, only
//! XML's predefined entities), so any XML parser can check it.

use std::fmt::Write as _;

use serde_json::Value;

use super::data::Summary;
use super::units;

/// Escapes text for XML/HTML content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '&' => out.push_str("&amp;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            // Characters XML 1.0 forbids (C0 controls other than tab and newlines).
            c if (c as u32) < 0x20 && !matches!(c, '\t' | '\n' | '\r') => out.push('\u{fffd}'),
            c => out.push(c),
        }
    }
    out
}

/// A figure ready for the page.
pub struct PageFigure<'a> {
    /// Anchor.
    pub id: &'a str,
    /// Title.
    pub title: &'a str,
    /// What the figure averages over or fixes.
    pub subtitle: &'a str,
    /// Caption.
    pub caption: &'a str,
    /// The SVG document.
    pub svg: &'a str,
}

/// Everything on the page.
pub struct Page<'a> {
    /// Heading: what was reported.
    pub heading: &'a str,
    /// `run.json`.
    pub run: Option<&'a Value>,
    /// The heatmaps' axes and reduction, in words.
    pub selection: &'a str,
    /// Notes (missing files, what could not be drawn).
    pub notes: &'a [String],
    /// The figures.
    pub figures: &'a [PageFigure<'a>],
    /// The table of cells.
    pub summary: &'a Summary,
}

const STYLE: &str = "
body { font-family: 'DejaVu Sans', Verdana, sans-serif; margin: 1.5em auto; max-width: 1160px; color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.2em; }
h2 { font-size: 1.25em; margin-top: 1.8em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; font-size: 0.85em; }
th, td { border: 1px solid #ddd; padding: 2px 6px; text-align: right; white-space: nowrap; }
th { background: #f3f3f3; position: sticky; top: 0; }
td.text, th.text { text-align: left; }
table.facts td { text-align: left; white-space: normal; }
table.facts th { text-align: left; position: static; }
.cells { overflow-x: auto; max-height: 40em; overflow-y: auto; }
figure { margin: 1.5em 0; }
figure svg { max-width: 100%; height: auto; }
figcaption { font-size: 0.9em; color: #444; max-width: 60em; }
ul.notes li { color: #8a4b00; }
@media print { .cells { max-height: none; overflow: visible; } }
pre { background: #f7f7f7; padding: 0.6em; font-size: 0.8em; overflow-x: auto; }
";

/// A number as text: integers as they are, others to 4 significant digits.
fn number(v: &Value) -> String {
    match v {
        Value::Number(n) if n.is_f64() => n.as_f64().map_or_else(|| n.to_string(), sig4),
        Value::String(s) => s.clone(),
        Value::Null => "–".to_owned(),
        other => other.to_string(),
    }
}

/// `x` to 4 significant digits, without trailing zeros.
pub fn sig4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    if x.abs() < 1e-4 || x.abs() >= 1e9 {
        return format!("{x:.3e}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 12) as usize;
    let s = format!("{x:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        s
    }
}

/// A study value as written: a number, a list (a grid), a range or a distribution.
fn param_text(v: &Value) -> String {
    match v {
        Value::Object(o) if o.contains_key("dist") => {
            let name = o.get("dist").and_then(Value::as_str).unwrap_or("?");
            let args: Vec<String> = o
                .iter()
                .filter(|(k, _)| k.as_str() != "dist")
                .map(|(k, v)| format!("{k} = {}", number(v)))
                .collect();
            format!("{name} ({}), drawn per sample", args.join(", "))
        }
        Value::Object(o) if o.contains_key("steps") => {
            let get = |k: &str| o.get(k).map_or_else(String::new, number);
            format!(
                "grid of {} values from {} to {}",
                get("steps"),
                get("from"),
                get("to")
            )
        }
        Value::Array(items) => format!(
            "grid [{}]",
            items.iter().map(number).collect::<Vec<_>>().join(", ")
        ),
        Value::Object(_) => v.to_string(),
        other => number(other),
    }
}

/// The study's physical settings, first: the step and duration, the settling band, the
/// capsize threshold, every parameter as written (fixed, grid or distribution), the gain
/// sets, the samples; then what the outputs were.
fn settings(out: &mut String, config: &Value) {
    let mut rows: Vec<(String, String)> = Vec::new();
    let sim = &config["sim"];
    let n = |v: &Value| number(v);
    rows.push((
        "RK4 step dt, duration".into(),
        format!("{}, {} (1/ω0)", n(&sim["dt"]), n(&sim["duration"])),
    ));
    let band = match (sim.get("settling_band"), sim.get("settling_relative")) {
        (Some(b), _) => format!("|α| ≤ {}", n(b)),
        (None, Some(r)) => format!("|α| ≤ {} × √(α0² + α'0²)", n(r)),
        _ => "|α| ≤ 0.01".into(),
    };
    rows.push((
        "settling band, dwell".into(),
        format!(
            "{band}, dwell {}",
            sim.get("settling_dwell").map_or("0".into(), n)
        ),
    ));
    rows.push((
        "capsize threshold".into(),
        format!("α > {}", sim.get("capsize_threshold").map_or("1".into(), n)),
    ));
    if let Some(p) = sim.get("control_period") {
        rows.push(("control period (digital controller)".into(), n(p)));
    }
    if sim.get("compare_off").and_then(Value::as_bool) == Some(true) {
        rows.push(("stabilizer-off comparison".into(), "yes".into()));
    }
    for section in [
        "plant",
        "wave",
        "estimate",
        "actuator",
        "initial",
        "controller",
        "basin",
    ] {
        let Some(Value::Object(o)) = config.get(section) else {
            continue;
        };
        for (key, value) in o {
            let name = format!("{section}.{key}");
            let label = units::title(&name);
            let shown = if label == name {
                name.clone()
            } else {
                format!("{name}: {label}")
            };
            rows.push((shown, param_text(value)));
        }
    }
    if let Some(Value::Array(gains)) = config.get("gains") {
        for g in gains {
            let name = g.get("name").and_then(Value::as_str).unwrap_or("?");
            let law = g
                .get("law")
                .and_then(Value::as_str)
                .map_or(String::new(), |l| format!(", law {l}"));
            rows.push((
                format!("gain set {name}"),
                format!("k1 = {}, k2 = {}{law}", n(&g["k1"]), n(&g["k2"])),
            ));
        }
    }
    rows.push((
        "samples per cell, design, seed".into(),
        format!(
            "{}, {}, {}",
            n(&config["samples"]),
            config
                .get("design")
                .and_then(Value::as_str)
                .unwrap_or("random"),
            n(&config["seed"])
        ),
    ));
    out.push_str("<table class=\"facts\" id=\"settings\"><tbody>\n");
    for (k, v) in rows {
        let _ = writeln!(
            out,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(&k),
            escape(&v)
        );
    }
    out.push_str("</tbody></table>\n");
}

/// The run's metadata, in the order a reader wants it (what ran, how big, the outcome,
/// how fast), then anything else.
const RUN_ORDER: [&str; 20] = [
    "config_path",
    "cells",
    "cell_range",
    "shard",
    "resumed",
    "samples_per_cell",
    "steps_per_sample",
    "axes",
    "sampled",
    "capsized",
    "diverged",
    "sample_steps",
    "wall_seconds",
    "sample_steps_per_second",
    "threads",
    "isa",
    "outputs",
    "tool",
    "version",
    "config_hash",
];

fn facts(out: &mut String, run: &Value) {
    let Some(obj) = run.as_object() else {
        return;
    };
    if let Some(config) = obj.get("config") {
        settings(out, config);
    }
    let mut keys: Vec<&String> = RUN_ORDER
        .iter()
        .filter_map(|k| obj.get_key_value(*k).map(|(k, _)| k))
        .collect();
    keys.extend(
        obj.keys()
            .filter(|k| !RUN_ORDER.contains(&k.as_str()) && k.as_str() != "config"),
    );
    out.push_str("<h3>The run</h3>\n<table class=\"facts\" id=\"run\"><tbody>\n");
    for key in keys {
        let value = &obj[key];
        let text = match (key.as_str(), value) {
            ("axes", Value::Array(axes)) => axes
                .iter()
                .map(|a| {
                    let key = a.get("key").and_then(Value::as_str).unwrap_or("?");
                    let values: Vec<String> = a
                        .get("values")
                        .and_then(Value::as_array)
                        .map(|v| v.iter().map(number).collect())
                        .unwrap_or_default();
                    format!("{} [{}]: {}", key, units::title(key), values.join(", "))
                })
                .collect::<Vec<_>>()
                .join("; "),
            (_, Value::Array(items)) => items.iter().map(number).collect::<Vec<_>>().join(", "),
            (_, Value::Object(_)) => value.to_string(),
            (_, v) => number(v),
        };
        let _ = writeln!(
            out,
            "<tr><th>{}</th><td>{}</td></tr>",
            escape(key),
            escape(&text)
        );
    }
    out.push_str("</tbody></table>\n");
    if let Some(config) = obj.get("config") {
        let pretty = serde_json::to_string_pretty(config).unwrap_or_default();
        let _ = writeln!(
            out,
            "<details><summary>The resolved study (run.json)</summary><pre>{}</pre></details>",
            escape(&pretty)
        );
    }
}

fn cells(out: &mut String, s: &Summary) {
    let cell_col = s.cell_column();
    let text_cols: Vec<bool> = (0..s.header.len())
        .map(|c| s.column(&s.header[c]).is_none())
        .collect();
    out.push_str("<div class=\"cells\"><table id=\"cell-table\"><thead><tr>");
    for (c, h) in s.header.iter().enumerate() {
        let unit = units::unit(h);
        let tip = if unit.is_empty() {
            units::label(h)
        } else {
            format!("{} ({unit})", units::label(h))
        };
        let _ = write!(
            out,
            "<th{} title=\"{}\">{}</th>",
            if text_cols[c] { " class=\"text\"" } else { "" },
            escape(&tip),
            escape(h)
        );
    }
    out.push_str("</tr></thead>\n<tbody>\n");
    for row in &s.rows {
        let _ = write!(out, "<tr id=\"cell-{}\">", escape(&row[cell_col]));
        for (c, field) in row.iter().enumerate() {
            let shown = match field.parse::<f64>() {
                Ok(x) if !text_cols[c] && field.contains(['.', 'e', 'E']) => sig4(x),
                _ => field.clone(),
            };
            let _ = write!(
                out,
                "<td{}>{}</td>",
                if text_cols[c] { " class=\"text\"" } else { "" },
                escape(&shown)
            );
        }
        out.push_str("</tr>\n");
    }
    out.push_str("</tbody></table></div>\n");
}

/// The whole document.
pub fn document(p: &Page<'_>) -> String {
    let mut out = String::with_capacity(1 << 20);
    out.push_str("<!DOCTYPE html>\n<html xmlns=\"http://www.w3.org/1999/xhtml\" lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n");
    out.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\"/>\n");
    let _ = writeln!(out, "<title>{}</title>", escape(p.heading));
    let _ = writeln!(out, "<style>{STYLE}</style>\n</head>\n<body>");
    let _ = writeln!(out, "<h1>{}</h1>", escape(p.heading));
    out.push_str("<p>Units: the roll angle α is in units of the angle of vanishing stability φv, time in 1/ω0 (ω0 the natural roll frequency), wave moments and torques in plant units; the actuator's speeds are in rad/s, masses in kg, lengths in m.</p>\n");
    if let Some(ship) = p.run.and_then(super::units::ShipUnits::from_run) {
        let _ = writeln!(
            out,
            "<p>This study's ship (<code>[ship]</code>): φv = {}°, 1/ω0 = {} s. The figures give both; the tables have columns in degrees and seconds beside those in plant units (names ending in <code>_deg</code>, <code>_s</code>).</p>",
            sig4(ship.angle_deg),
            sig4(ship.time_s)
        );
    }

    out.push_str("<h2 id=\"study\">The study</h2>\n");
    match p.run {
        Some(run) => facts(&mut out, run),
        None => out.push_str("<p>No run.json: the study's settings are unknown.</p>\n"),
    }
    let _ = writeln!(out, "<p>{}</p>", escape(p.selection));
    if !p.notes.is_empty() {
        out.push_str("<h2 id=\"notes\">Notes</h2>\n<ul class=\"notes\">\n");
        for n in p.notes {
            let _ = writeln!(out, "<li>{}</li>", escape(n));
        }
        out.push_str("</ul>\n");
    }

    out.push_str("<h2 id=\"figures\">Figures</h2>\n");
    if p.figures.is_empty() {
        out.push_str("<p>No figure could be drawn (see the notes).</p>\n");
    }
    for f in p.figures {
        let subtitle = if f.subtitle.is_empty() {
            String::new()
        } else {
            format!(" {}.", escape(f.subtitle))
        };
        let _ = writeln!(
            out,
            "<figure id=\"{}\">\n{}\n<figcaption><b>{}.</b>{subtitle} {}</figcaption>\n</figure>",
            escape(f.id),
            f.svg.trim(),
            escape(f.title),
            escape(f.caption)
        );
    }

    let _ = writeln!(
        out,
        "<h2 id=\"cells\">The cells ({})</h2>\n<p>One row per cell of summary.csv, as written (numbers to 4 significant digits; hover over a heading for its meaning and unit).</p>",
        p.summary.len()
    );
    cells(&mut out, p.summary);
    out.push_str("</body>\n</html>\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn escaping_covers_markup_quotes_and_control_characters() {
        assert_eq!(
            escape("a<b>&\"'\u{1}"),
            "a&lt;b&gt;&amp;&quot;&#39;\u{fffd}"
        );
    }

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(sig4(0.123456), "0.1235");
        assert_eq!(sig4(31.4), "31.4");
        assert_eq!(sig4(12345.6), "12346");
        assert_eq!(sig4(0.0), "0");
        assert_eq!(sig4(2.5e-7), "2.500e-7");
    }
}
