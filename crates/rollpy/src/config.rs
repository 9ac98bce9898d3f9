//! A study from Python: TOML text or a dict of the CLI's schema → validated [`Study`].
//!
//! The same steps as `rollcli`'s `config.rs`: TOML text is deserialized straight into a
//! [`StudySpec`] (errors keep line and column), a dict is turned into a TOML table and
//! deserialized from it (as `rollcli --set` does), then [`Study::new`] validates it.

use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use rollcore::studyfile;
use rollcore::{ParamError, Study, StudySpec};

pyo3::create_exception!(
    rollpy,
    ConfigError,
    PyValueError,
    "A study or parameter that cannot be used. The message names the key, the value and \
     what was expected; the attributes `key`, `value` and `expected` hold them (None when \
     the error is not about one value, e.g. a TOML syntax error)."
);

/// A [`ConfigError`] with its message and the key, value and expectation when known.
pub fn config_error(
    py: Python<'_>,
    message: String,
    key: Option<String>,
    value: Option<Py<PyAny>>,
    expected: Option<String>,
) -> PyErr {
    let err = ConfigError::new_err(message);
    let v = err.value(py);
    // Setting attributes on a fresh exception instance cannot fail in practice; if it
    // did, the message still says everything.
    let _ = v.setattr("key", key);
    let _ = v.setattr("value", value);
    let _ = v.setattr("expected", expected);
    err
}

/// A [`ConfigError`] from a core [`ParamError`], prefixed with `label: `.
pub fn param_error(py: Python<'_>, label: &str, e: &ParamError) -> PyErr {
    param_error_message(py, format!("{label}{e}"), e)
}

/// A [`ConfigError`] with this message and the key, value and expectation of `e`.
pub fn param_error_message(py: Python<'_>, message: String, e: &ParamError) -> PyErr {
    let (key, value, expected): (Option<String>, Option<Py<PyAny>>, Option<String>) = match e {
        ParamError::OutOfRange {
            name,
            value,
            expected,
        } => (
            Some(name.clone()),
            Some(PyFloat::new(py, *value).into_any().unbind()),
            Some(expected.clone()),
        ),
        ParamError::Invalid {
            name,
            value,
            expected,
        } => (
            Some(name.clone()),
            Some(PyString::new(py, value).into_any().unbind()),
            Some(expected.clone()),
        ),
        ParamError::UnstableGains { k1, .. } => (
            Some("gains".to_string()),
            Some(PyFloat::new(py, *k1).into_any().unbind()),
            Some("beta + k1 > 0 and 1 + k2 > 0".to_string()),
        ),
        ParamError::Missing { name, expected } => {
            (Some(name.clone()), None, Some(expected.clone()))
        }
        ParamError::NotMultipleOfStep { name, value, dt } => (
            Some(name.clone()),
            Some(PyFloat::new(py, *value).into_any().unbind()),
            Some(format!("a whole multiple of dt = {dt}")),
        ),
        _ => (None, None, None),
    };
    config_error(py, message, key, value, expected)
}

/// `"{label}: "`, or nothing when there is no label.
fn prefix(label: Option<&str>) -> String {
    label.map_or(String::new(), |l| format!("{l}: "))
}

/// Parses TOML text or a dict (`config`) into a validated study. `label` (the file's
/// path, if any) starts every message, as in the CLI.
pub fn load(py: Python<'_>, config: &Bound<'_, PyAny>, label: Option<&str>) -> PyResult<Study> {
    load_with(py, config, label, &[], |_| {})
}

/// [`load`] with `key=value` overrides `sets` (as `rollcli --set`) and `flags` applying
/// the call's own options to the study before it is validated.
pub fn load_with(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
    label: Option<&str>,
    sets: &[String],
    flags: impl FnOnce(&mut StudySpec),
) -> PyResult<Study> {
    let mut spec = load_spec(py, config, label, sets)?;
    flags(&mut spec);
    let pre = prefix(label);
    Study::new(spec).map_err(|e| param_error(py, &pre, &e))
}

/// The study (TOML text or a dict) as written, with the overrides `sets` applied and a
/// GZ table in a CSV file (`ship.gz.csv`) read and put inline: relative to the study
/// file (its label), else to the working directory.
pub fn load_spec(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
    label: Option<&str>,
    sets: &[String],
) -> PyResult<StudySpec> {
    let mut spec = spec_with_sets(py, config, label, sets)?;
    let pre = prefix(label);
    let parse = |message: String| config_error(py, format!("{pre}{message}"), None, None, None);
    if let Some(csv) = studyfile::gz_csv(&spec).map(str::to_owned) {
        let base = label
            .map(std::path::Path::new)
            .filter(|p| p.is_file())
            .and_then(std::path::Path::parent)
            .unwrap_or(std::path::Path::new(""));
        let file = base.join(&csv);
        let table = std::fs::read_to_string(&file).map_err(|e| {
            parse(format!(
                "ship.gz.csv = \"{csv}\": cannot read {}: {e}",
                file.display()
            ))
        })?;
        studyfile::inline_gz_csv(&mut spec, &table, &csv).map_err(parse)?;
    }
    Ok(spec)
}

/// The study (TOML text or a dict) as written, with the overrides `sets` applied.
fn spec_with_sets(
    py: Python<'_>,
    config: &Bound<'_, PyAny>,
    label: Option<&str>,
    sets: &[String],
) -> PyResult<StudySpec> {
    let pre = prefix(label);
    let parse = |message: String| config_error(py, format!("{pre}{message}"), None, None, None);
    let table = if let Ok(text) = config.cast::<PyString>() {
        let text = text.to_cow()?;
        let what = if label.is_some() { "file" } else { "study" };
        // Checked as a whole first (emptiness, line and column).
        let spec = studyfile::spec_from_text(&text, what).map_err(parse)?;
        if sets.is_empty() {
            return Ok(spec);
        }
        studyfile::table_from_text(&text).map_err(parse)?
    } else if let Ok(dict) = config.cast::<PyDict>() {
        to_table(dict, "")?
    } else {
        return Err(PyTypeError::new_err(format!(
            "config must be a path, a TOML string or a dict, not {}",
            config.get_type().name()?
        )));
    };
    studyfile::spec_with_overrides(table, sets).map_err(|(arg, message)| {
        if arg.is_empty() {
            let after = if sets.is_empty() { "" } else { "after set: " };
            parse(format!("{after}{message}"))
        } else {
            let key = arg.split_once('=').map(|(k, _)| k.trim().to_string());
            config_error(py, format!("set {arg}: {message}"), key, None, None)
        }
    })
}

fn to_table(dict: &Bound<'_, PyDict>, path: &str) -> PyResult<toml::Table> {
    let mut table = toml::Table::new();
    for (k, v) in dict.iter() {
        let Ok(key) = k.cast::<PyString>() else {
            return Err(PyTypeError::new_err(format!(
                "config keys must be strings, not {} ({}) in {}",
                k.get_type().name()?,
                k.repr()?,
                if path.is_empty() { "the study" } else { path }
            )));
        };
        let key = key.to_str()?.to_string();
        let sub = if path.is_empty() {
            key.clone()
        } else {
            format!("{path}.{key}")
        };
        if v.is_none() {
            // An absent key: the default applies (TOML has no null).
            continue;
        }
        table.insert(key, to_toml(&v, &sub)?);
    }
    Ok(table)
}

/// A Python value as a TOML value: dicts, lists and tuples, bool, int, float and str.
fn to_toml(v: &Bound<'_, PyAny>, path: &str) -> PyResult<toml::Value> {
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        return match v.extract::<i64>() {
            Ok(i) => Ok(toml::Value::Integer(i)),
            Err(_) => Ok(toml::Value::Float(v.extract::<f64>()?)),
        };
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.to_str()?.to_string()));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        return Ok(toml::Value::Table(to_table(d, path)?));
    }
    let items: Option<Vec<Bound<'_, PyAny>>> = if let Ok(l) = v.cast::<PyList>() {
        Some(l.iter().collect())
    } else if let Ok(t) = v.cast::<PyTuple>() {
        Some(t.iter().collect())
    } else {
        None
    };
    if let Some(items) = items {
        let values = items
            .iter()
            .enumerate()
            .map(|(i, x)| to_toml(x, &format!("{path}.{i}")))
            .collect::<PyResult<Vec<_>>>()?;
        return Ok(toml::Value::Array(values));
    }
    Err(PyTypeError::new_err(format!(
        "config key {path}: a {} ({}) is not a study value; expected a number, a bool, a string, a list or a dict",
        v.get_type().name()?,
        v.repr()?
    )))
}
