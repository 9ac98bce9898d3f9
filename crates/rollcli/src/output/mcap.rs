//! `trajectories.mcap`: each cell's worst sample, re-simulated with recording, as an
//! [MCAP](https://mcap.dev) file that Foxglove opens and plots.
//!
//! Layout:
//!
//! - three schemas, `jsonschema`-encoded and shared by every run: `rollstab.RollState`
//!   `{t, alpha, rate}`, `rollstab.ActuatorState` `{t, u_cmd, u, omega, sign_a, saturated}`
//!   and `rollstab.WaveMoment` `{t, moment}`;
//! - per run, three `json` channels `/cell/{cell}/roll`, `/cell/{cell}/actuator` and
//!   `/cell/{cell}/wave`, whose metadata gives the cell, the sample, the gain set, the
//!   cell's grid coordinates (`axis.{key}`) and every [`SampleMetrics`] field by name
//!   (numbers in shortest round-trip form, booleans as `true`/`false`, `None` as "";
//!   the stabilizer-off run's as `off.{field}`);
//! - one metadata record `rollstab` whose `runs` entry is a JSON array with, per run, the
//!   cell, sample, gains, axes, topics, number of points and metrics;
//! - the messages in log-time order (ties: runs in the given order, then roll, actuator,
//!   wave), so that each chunk covers a time range of its own and a reader seeking to a
//!   time opens one chunk. Log and publish times are the simulated time in nanoseconds,
//!   `round(t × 1e9)`; each message also carries the float `t`. Each run ends with its
//!   last point: t = duration, or its capsize crossing.
//!
//! The metadata record precedes the chunks; the chunks are zstd-compressed, about 1 MiB
//! uncompressed each, and none is empty. The file is written atomically: it exists only
//! once complete.

use std::collections::{BTreeMap, HashSet};
use std::io::{Seek, Write};
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use ::mcap::records::{MessageHeader, Metadata};
use ::mcap::{WriteOptions, Writer};
use anyhow::{Context, bail};
use rayon::prelude::*;
use rollcore::{SampleMetrics, Series, Study, Trajectory, record};
use serde::Serialize;
use serde_json::{Value, json};

use super::{num, write_atomically};
use crate::signals::Interrupted;

/// Name of the MCAP metadata record that lists the runs.
const METADATA_NAME: &str = "rollstab";

/// JSON Schema dialect of the schemas.
const DIALECT: &str = "https://json-schema.org/draft/2020-12/schema";

/// One recorded run: a cell's worst sample, its metrics and its trajectory.
#[derive(Debug, Clone, Copy)]
pub struct RecordedRun<'a> {
    /// Cell index (row of `summary.csv`); names the run's topics `/cell/{cell}/...`.
    pub cell: u64,
    /// Index of the recorded sample within its cell.
    pub sample: u64,
    /// Name of the cell's gain set.
    pub gains: &'a str,
    /// The cell's grid coordinates as (dotted parameter name, value).
    pub axis_values: &'a [(&'a str, f64)],
    /// Metrics of the recorded sample.
    pub metrics: &'a SampleMetrics,
    /// The recorded trajectory (all columns of equal length, finite, in time order).
    pub trajectory: &'a Trajectory,
}

/// Writes `runs` to the MCAP file `path` (see the module documentation for the layout).
///
/// The file appears at `path` only once complete. Fails, without creating or changing
/// `path`, when two runs share a cell, when a trajectory's columns differ in length or
/// hold a non-finite value, or when writing fails.
pub fn write_mcap(path: &Path, runs: &[RecordedRun<'_>]) -> anyhow::Result<()> {
    write_mcap_stoppable(path, runs, None)
}

/// [`write_mcap`], ended early with an [`Interrupted`] error when `stop` is raised.
fn write_mcap_stoppable(
    path: &Path,
    runs: &[RecordedRun<'_>],
    stop: Option<&AtomicBool>,
) -> anyhow::Result<()> {
    let mut cells = HashSet::new();
    for run in runs {
        if !cells.insert(run.cell) {
            bail!(
                "cannot write {}: cell {} is recorded twice",
                path.display(),
                run.cell
            );
        }
        check_trajectory(run.trajectory)
            .with_context(|| format!("cannot write {}: cell {}", path.display(), run.cell))?;
    }
    write_atomically(path, |w| write_runs(w, runs, stop)).map_err(|e| {
        if e.downcast_ref::<Interrupted>().is_some() {
            e
        } else {
            e.context(format!("cannot write the MCAP file {}", path.display()))
        }
    })
}

/// Checks that every series has one entry per point and that every number is finite.
fn check_trajectory(tr: &Trajectory) -> anyhow::Result<()> {
    let n = tr.t.len();
    for (name, series) in tr.series() {
        if series.len() != n {
            bail!(
                "trajectory column `{name}` has {} points, `t` has {n}",
                series.len()
            );
        }
        if let Series::Float(col) = series
            && let Some(i) = col.iter().position(|x| !x.is_finite())
        {
            bail!(
                "trajectory column `{name}` is not finite at point {i}: {}",
                col[i]
            );
        }
    }
    Ok(())
}

/// The grid coordinates of `cell` as (dotted parameter name, value).
pub fn cell_axis_values(study: &Study, cell: u64) -> Vec<(&'static str, f64)> {
    study
        .axes()
        .iter()
        .map(|a| a.key)
        .zip(study.cell_values(&study.cell(cell)))
        .collect()
}

/// Re-simulates each cell's worst sample, (cell, sample) in `worst`, with recording on
/// `pool`, and writes them to the MCAP file `path`. Raising `stop` ends it early with
/// an [`Interrupted`] error, writing nothing.
pub fn write_worst(
    study: &Study,
    path: &Path,
    worst: &[(u64, usize)],
    pool: &rayon::ThreadPool,
    stop: Option<&AtomicBool>,
) -> anyhow::Result<()> {
    let every = study.spec().output.record_every;
    let stopped = || stop.is_some_and(|s| s.load(Ordering::Relaxed));
    let recorded: Vec<_> = pool.install(|| {
        worst
            .par_iter()
            .map(|&(cell, i)| {
                if stopped() {
                    return None;
                }
                let p = study.cell_samples(cell).params.get(i).copied()?;
                Some(record(study.kernel(), study.sim(), &p, every))
            })
            .collect()
    });
    if stopped() {
        return Err(Interrupted.into());
    }
    let Some(recorded) = recorded.into_iter().collect::<Option<Vec<_>>>() else {
        bail!(
            "cannot write {}: a worst sample index is outside its cell",
            path.display()
        );
    };
    let axes: Vec<_> = worst
        .iter()
        .map(|&(cell, _)| cell_axis_values(study, cell))
        .collect();
    let runs: Vec<RecordedRun<'_>> = worst
        .iter()
        .zip(&recorded)
        .zip(&axes)
        .map(|((&(cell, i), (m, t)), axis_values)| RecordedRun {
            cell,
            sample: i as u64,
            gains: &study.gain_sets()[study.cell(cell).gains].name,
            axis_values,
            metrics: m,
            trajectory: t,
        })
        .collect();
    write_mcap_stoppable(path, &runs, stop)
}

/// Simulated time in nanoseconds, the MCAP log and publish time.
fn nanos(t: f64) -> u64 {
    // `as` saturates: a negative time would be 0, never wrap.
    (t * 1e9).round() as u64
}

/// The three streams of a run, in the order their messages are written at each point.
#[derive(Clone, Copy)]
enum Stream {
    Roll,
    Actuator,
    Wave,
}

const STREAMS: [Stream; 3] = [Stream::Roll, Stream::Actuator, Stream::Wave];

impl Stream {
    fn topic(self, cell: u64) -> String {
        format!("/cell/{cell}/{}", self.suffix())
    }

    fn suffix(self) -> &'static str {
        match self {
            Stream::Roll => "roll",
            Stream::Actuator => "actuator",
            Stream::Wave => "wave",
        }
    }

    fn schema_name(self) -> &'static str {
        match self {
            Stream::Roll => "rollstab.RollState",
            Stream::Actuator => "rollstab.ActuatorState",
            Stream::Wave => "rollstab.WaveMoment",
        }
    }

    /// The JSON Schema of the stream's messages.
    fn schema(self) -> Value {
        let number = |d: &str| json!({ "type": "number", "description": d });
        let t = number("Simulated time (the log time is round(t * 1e9) ns)");
        let (description, properties) = match self {
            Stream::Roll => (
                "Roll state of the ship",
                json!({
                    "t": t,
                    "alpha": number("Roll angle alpha"),
                    "rate": number("Roll rate alpha'"),
                }),
            ),
            Stream::Actuator => (
                "Unbalanced-mass actuator",
                json!({
                    "t": t,
                    "u_cmd": number("Commanded torque u_cmd of the control law (15)"),
                    "u": number("Delivered torque u (plant units)"),
                    "omega": number("Rotor speed omega (rad/s), clamped to omega_max"),
                    "sign_a": number("sgn A of (19): -1, 0 or 1"),
                    "saturated": {
                        "type": "boolean",
                        "description": "The command was beyond the actuator's reach",
                    },
                }),
            ),
            Stream::Wave => (
                "Wave moment acting on the ship",
                json!({
                    "t": t,
                    "moment": number("True wave moment F r(t) sin(Omega t + phi0)"),
                }),
            ),
        };
        let required: Vec<&String> = properties
            .as_object()
            .map(|o| o.keys().collect())
            .unwrap_or_default();
        json!({
            "$schema": DIALECT,
            "title": self.schema_name(),
            "description": description,
            "type": "object",
            "properties": properties,
            "required": required,
            "additionalProperties": false,
        })
    }
}

/// Message of a `/cell/{cell}/roll` channel.
#[derive(Serialize)]
struct RollMsg {
    t: f64,
    alpha: f64,
    rate: f64,
}

/// Message of a `/cell/{cell}/actuator` channel.
#[derive(Serialize)]
struct ActuatorMsg {
    t: f64,
    u_cmd: f64,
    u: f64,
    omega: f64,
    sign_a: f64,
    saturated: bool,
}

/// Message of a `/cell/{cell}/wave` channel.
#[derive(Serialize)]
struct WaveMsg {
    t: f64,
    moment: f64,
}

/// The JSON message of `stream` at point `i` of `tr`.
fn message(stream: Stream, tr: &Trajectory, i: usize) -> serde_json::Result<Vec<u8>> {
    let t = tr.t[i];
    match stream {
        Stream::Roll => serde_json::to_vec(&RollMsg {
            t,
            alpha: tr.alpha[i],
            rate: tr.rate[i],
        }),
        Stream::Actuator => serde_json::to_vec(&ActuatorMsg {
            t,
            u_cmd: tr.u_cmd[i],
            u: tr.u[i],
            omega: tr.omega[i],
            sign_a: tr.sign_a[i],
            saturated: tr.saturated[i],
        }),
        Stream::Wave => serde_json::to_vec(&WaveMsg {
            t,
            moment: tr.moment[i],
        }),
    }
}

/// The metrics as (field name, text): numbers in shortest round-trip form, booleans as
/// `true`/`false`, `None` as "". Follows the fields of [`SampleMetrics`] by construction.
fn metric_texts(m: &SampleMetrics) -> anyhow::Result<Vec<(String, String)>> {
    let Value::Object(fields) = serde_json::to_value(m)? else {
        bail!("SampleMetrics did not serialize to a JSON object");
    };
    let mut out = Vec::new();
    flatten("", fields, &mut out);
    Ok(out)
}

/// Appends the fields of `object` as (dotted name, text); a nested object (the
/// stabilizer-off run's `off`) gives `off.capsized`, `off.rms_alpha`, ...
fn flatten(prefix: &str, object: serde_json::Map<String, Value>, out: &mut Vec<(String, String)>) {
    for (k, v) in object {
        let name = format!("{prefix}{k}");
        let text = match v {
            Value::Object(inner) => {
                flatten(&format!("{name}."), inner, out);
                continue;
            }
            Value::Null => String::new(),
            Value::Bool(b) => b.to_string(),
            Value::Number(x) => match (x.as_u64(), x.as_i64(), x.as_f64()) {
                (Some(u), _, _) => u.to_string(),
                (_, Some(i), _) => i.to_string(),
                (_, _, Some(f)) => num(f),
                _ => x.to_string(),
            },
            other => other.to_string(),
        };
        out.push((name, text));
    }
}

/// Metadata of each of a run's channels.
fn channel_metadata(run: &RecordedRun<'_>) -> anyhow::Result<BTreeMap<String, String>> {
    let mut md = BTreeMap::new();
    md.insert("cell".to_owned(), run.cell.to_string());
    md.insert("sample".to_owned(), run.sample.to_string());
    md.insert("gains".to_owned(), run.gains.to_owned());
    for &(key, value) in run.axis_values {
        md.insert(format!("axis.{key}"), num(value));
    }
    md.extend(metric_texts(run.metrics)?);
    Ok(md)
}

/// The `rollstab` metadata record: the list of runs as JSON.
fn runs_metadata(runs: &[RecordedRun<'_>]) -> anyhow::Result<Metadata> {
    let list = runs
        .iter()
        .map(|run| -> anyhow::Result<Value> {
            let axes: serde_json::Map<String, Value> = run
                .axis_values
                .iter()
                .map(|&(k, v)| (k.to_owned(), Value::from(v)))
                .collect();
            let topics: serde_json::Map<String, Value> = STREAMS
                .iter()
                .map(|s| (s.suffix().to_owned(), Value::from(s.topic(run.cell))))
                .collect();
            Ok(json!({
                "cell": run.cell,
                "sample": run.sample,
                "gains": run.gains,
                "axes": axes,
                "topics": topics,
                "points": run.trajectory.len(),
                "metrics": serde_json::to_value(run.metrics)?,
            }))
        })
        .collect::<anyhow::Result<Vec<Value>>>()?;
    let mut metadata = BTreeMap::new();
    metadata.insert("runs".to_owned(), serde_json::to_string(&list)?);
    Ok(Metadata {
        name: METADATA_NAME.to_owned(),
        metadata,
    })
}

/// Target uncompressed size of a chunk; a chunk closes at the first new log time past it.
const CHUNK_BYTES: usize = 1 << 20;

/// The order of the messages: by log time, then run, then stream, so that chunks cover
/// disjoint time ranges (a reader seeking to a time opens one chunk). Yields (run, point)
/// with a k-way merge over the runs' points, in O(runs) memory.
fn in_time_order(runs: &[RecordedRun<'_>]) -> impl Iterator<Item = (usize, usize)> {
    use std::cmp::Reverse;
    use std::collections::BinaryHeap;
    let mut heap: BinaryHeap<Reverse<(u64, usize, usize)>> = runs
        .iter()
        .enumerate()
        .filter(|(_, r)| !r.trajectory.is_empty())
        .map(|(k, r)| Reverse((nanos(r.trajectory.t[0]), k, 0)))
        .collect();
    std::iter::from_fn(move || {
        let Reverse((_, k, i)) = heap.pop()?;
        let tr = runs[k].trajectory;
        if i + 1 < tr.len() {
            heap.push(Reverse((nanos(tr.t[i + 1]), k, i + 1)));
        }
        Some((k, i))
    })
}

/// Writes the whole MCAP file to `w` and finishes it (checking the error that a drop of
/// the writer would swallow).
///
/// The metadata record comes first (outside any chunk), then the chunks: zstd-compressed,
/// each opened by the schemas and channels it first uses and holding messages of a time
/// range of its own, never empty.
fn write_runs<W: Write + Seek>(
    w: W,
    runs: &[RecordedRun<'_>],
    stop: Option<&AtomicBool>,
) -> anyhow::Result<()> {
    let options = WriteOptions::new()
        .compression(Some(::mcap::Compression::Zstd))
        // Chunks are closed here, between log times (see CHUNK_BYTES).
        .chunk_size(None)
        .library(format!(
            "rollcli/{} ({})",
            env!("CARGO_PKG_VERSION"),
            ::mcap::LIBRARY_IDENTIFIER
        ));
    let mut writer = Writer::with_options(w, options).context("cannot start the MCAP file")?;

    writer
        .write_metadata(&runs_metadata(runs)?)
        .context("cannot write the MCAP metadata")?;
    if runs.iter().all(|r| r.trajectory.is_empty()) {
        // No message: no schema or channel either, which would make a chunk of their own.
        writer.finish().context("cannot finish the MCAP file")?;
        return Ok(());
    }

    let mut schema_ids = [0u16; 3];
    for (id, stream) in schema_ids.iter_mut().zip(STREAMS) {
        let data = serde_json::to_vec(&stream.schema())?;
        *id = writer
            .add_schema(stream.schema_name(), "jsonschema", &data)
            .context("cannot add an MCAP schema")?;
    }
    if runs.len() as u64 > crate::preflight::MCAP_MAX_CELLS {
        bail!(
            "{} runs need {} channels, more than one MCAP file holds ({})",
            runs.len(),
            runs.len() as u64 * crate::preflight::CHANNELS_PER_CELL,
            crate::preflight::MCAP_MAX_CHANNELS
        );
    }
    let mut channels = Vec::with_capacity(runs.len());
    for run in runs {
        let md = channel_metadata(run)?;
        let mut ids = [0u16; 3];
        for ((id, stream), &schema) in ids.iter_mut().zip(STREAMS).zip(&schema_ids) {
            *id = writer
                .add_channel(schema, &stream.topic(run.cell), "json", &md)
                .context("cannot add an MCAP channel")?;
        }
        channels.push(ids);
    }

    let mut in_chunk = 0usize;
    let mut last_time = None;
    for (k, i) in in_time_order(runs) {
        let (run, ids) = (&runs[k], &channels[k]);
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(Interrupted.into());
        }
        let tr = run.trajectory;
        let time = nanos(tr.t[i]);
        if in_chunk >= CHUNK_BYTES && last_time.is_some_and(|t| t < time) {
            writer.flush().context("cannot write an MCAP chunk")?;
            in_chunk = 0;
        }
        last_time = Some(time);
        for (&channel_id, stream) in ids.iter().zip(STREAMS) {
            let header = MessageHeader {
                channel_id,
                // The point's index within the run (wraps past 2³² points).
                sequence: i as u32,
                log_time: time,
                publish_time: time,
            };
            let data = message(stream, tr, i)?;
            in_chunk += data.len() + 31;
            writer
                .write_to_known_channel(&header, &data)
                .with_context(|| format!("cannot write an MCAP message of cell {}", run.cell))?;
        }
    }

    writer.finish().context("cannot finish the MCAP file")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use ::mcap::MessageStream;
    use rollcore::{Kernel, SampleParams, SimSettings};
    use serde_json::Value;

    use super::*;

    struct Owned {
        cell: u64,
        sample: u64,
        gains: &'static str,
        axes: Vec<(&'static str, f64)>,
        metrics: SampleMetrics,
        trajectory: Trajectory,
    }

    impl Owned {
        fn run(&self) -> RecordedRun<'_> {
            RecordedRun {
                cell: self.cell,
                sample: self.sample,
                gains: self.gains,
                axis_values: &self.axes,
                metrics: &self.metrics,
                trajectory: &self.trajectory,
            }
        }
    }

    /// Two runs: the paper's case recorded every 10th point (100 points and the end), and
    /// a weak, saturating actuator recorded every 7th point (143 points and the end).
    fn two_runs() -> Vec<Owned> {
        let sim = SimSettings::new(1e-3, 1.0);
        let (m1, t1) = rollcore::record(
            Kernel::Paper,
            &sim,
            &SampleParams::paper_case(1.0, 15.0, 0.5),
            10,
        );
        let mut weak = SampleParams::paper_case(0.5, 1.0, 0.2);
        weak.actuator.omega_max = 0.05;
        let (m2, t2) = rollcore::record(Kernel::Paper, &sim, &weak, 7);
        vec![
            Owned {
                cell: 3,
                sample: 11,
                gains: "paper",
                axes: vec![("plant.beta", 1.0), ("wave.omega", 15.0)],
                metrics: m1,
                trajectory: t1,
            },
            Owned {
                cell: 8,
                sample: 0,
                gains: "weak",
                axes: vec![("plant.beta", 0.5), ("wave.omega", 1.0)],
                metrics: m2,
                trajectory: t2,
            },
        ]
    }

    /// The fields of a flat JSON object as raw text. The exact checks parse the text with
    /// `str::parse`, which is correctly rounded (as is Python's `json.loads`), whereas
    /// serde_json's parser is correctly rounded only with its `float_roundtrip` feature.
    fn raw_fields(data: &[u8]) -> BTreeMap<String, String> {
        let text = std::str::from_utf8(data).expect("UTF-8");
        let inner = text
            .strip_prefix('{')
            .and_then(|s| s.strip_suffix('}'))
            .expect("an object");
        inner
            .split(',')
            .map(|kv| {
                let (k, v) = kv.split_once(':').expect("key:value");
                (k.trim_matches('"').to_owned(), v.to_owned())
            })
            .collect()
    }

    /// The exact f64 of field `key`.
    fn f(fields: &BTreeMap<String, String>, key: &str) -> f64 {
        fields[key]
            .parse()
            .unwrap_or_else(|e| panic!("{key} = {} is not a number: {e}", fields[key]))
    }

    #[test]
    fn the_off_runs_metrics_are_flattened_into_dotted_fields() -> anyhow::Result<()> {
        let sim = SimSettings::new(1e-3, 1.0);
        let (mut m, _) = rollcore::record(
            Kernel::Paper,
            &sim,
            &SampleParams::paper_case(1.0, 15.0, 0.5),
            10,
        );
        m.off = Some(rollcore::OffMetrics {
            capsized: true,
            capsize_time: Some(0.25),
            diverged: false,
            peak_abs_alpha: 1.0,
            rms_alpha: 0.5,
        });
        let texts: BTreeMap<String, String> = metric_texts(&m)?.into_iter().collect();
        assert_eq!(texts["off.capsized"], "true");
        assert_eq!(texts["off.capsize_time"], "0.25");
        assert_eq!(texts["off.rms_alpha"], "0.5");
        assert!(!texts.contains_key("off"));
        assert_eq!(texts["capsized"], "false");
        Ok(())
    }

    #[test]
    fn two_runs_read_back_exactly() -> anyhow::Result<()> {
        let owned = two_runs();
        assert_eq!(owned[0].trajectory.len(), 101);
        assert_eq!(owned[1].trajectory.len(), 144);
        assert!(owned[1].trajectory.saturated.iter().any(|&s| s));
        assert!(owned[1].trajectory.saturated.iter().any(|&s| !s));
        let runs: Vec<RecordedRun<'_>> = owned.iter().map(Owned::run).collect();
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("trajectories.mcap");
        write_mcap(&path, &runs)?;
        let buf = std::fs::read(&path)?;

        // Messages: file order is runs in order, points in time order, roll/actuator/wave.
        type Decoded = (u64, u64, Value, BTreeMap<String, String>);
        let mut per_topic: BTreeMap<String, Vec<Decoded>> = BTreeMap::new();
        let mut order = Vec::new();
        for msg in MessageStream::new(&buf)? {
            let msg = msg?;
            let ch = &msg.channel;
            assert_eq!(ch.message_encoding, "json");
            let schema = ch.schema.as_ref().expect("every channel has a schema");
            assert_eq!(schema.encoding, "jsonschema");
            let value: Value = serde_json::from_slice(&msg.data)?;
            // Every message has exactly the schema's properties.
            let schema_json: Value = serde_json::from_slice(&schema.data)?;
            let mut props: Vec<&String> = schema_json["properties"]
                .as_object()
                .expect("properties")
                .keys()
                .collect();
            let mut keys: Vec<&String> = value.as_object().expect("object").keys().collect();
            props.sort();
            keys.sort();
            assert_eq!(props, keys, "{}", ch.topic);
            order.push((ch.topic.clone(), msg.sequence));
            per_topic.entry(ch.topic.clone()).or_default().push((
                msg.log_time,
                msg.publish_time,
                value,
                raw_fields(&msg.data),
            ));
        }
        // Log-time order; at equal times runs in order, then roll, actuator, wave.
        let mut points = Vec::new();
        for (k, o) in owned.iter().enumerate() {
            for i in 0..o.trajectory.len() {
                points.push(((o.trajectory.t[i] * 1e9).round() as u64, k, i));
            }
        }
        points.sort_unstable();
        let mut expected_order = Vec::new();
        for &(_, k, i) in &points {
            for s in ["roll", "actuator", "wave"] {
                expected_order.push((format!("/cell/{}/{s}", owned[k].cell), i as u32));
            }
        }
        assert_eq!(order, expected_order);
        let topics: Vec<&String> = per_topic.keys().collect();
        assert_eq!(
            topics,
            [
                "/cell/3/actuator",
                "/cell/3/roll",
                "/cell/3/wave",
                "/cell/8/actuator",
                "/cell/8/roll",
                "/cell/8/wave"
            ]
        );

        for o in &owned {
            let tr = &o.trajectory;
            let roll = &per_topic[&format!("/cell/{}/roll", o.cell)];
            let act = &per_topic[&format!("/cell/{}/actuator", o.cell)];
            let wave = &per_topic[&format!("/cell/{}/wave", o.cell)];
            assert_eq!(roll.len(), tr.len());
            assert_eq!(act.len(), tr.len());
            assert_eq!(wave.len(), tr.len());
            for i in 0..tr.len() {
                let ns = (tr.t[i] * 1e9).round() as u64;
                for (log, publish, v, raw) in [&roll[i], &act[i], &wave[i]] {
                    assert_eq!((*log, *publish), (ns, ns));
                    assert!(v["t"].is_number());
                    assert_eq!(f(raw, "t").to_bits(), tr.t[i].to_bits());
                }
                let (r, a, w) = (&roll[i].3, &act[i].3, &wave[i].3);
                assert_eq!(f(r, "alpha").to_bits(), tr.alpha[i].to_bits());
                assert_eq!(f(r, "rate").to_bits(), tr.rate[i].to_bits());
                assert_eq!(f(a, "u_cmd").to_bits(), tr.u_cmd[i].to_bits());
                assert_eq!(f(a, "u").to_bits(), tr.u[i].to_bits());
                assert_eq!(f(a, "omega").to_bits(), tr.omega[i].to_bits());
                assert!(act[i].2["sign_a"].is_number());
                assert_eq!(f(a, "sign_a"), tr.sign_a[i]);
                assert_eq!(act[i].2["saturated"], Value::Bool(tr.saturated[i]));
                assert_eq!(f(w, "moment").to_bits(), tr.moment[i].to_bits());
            }
        }

        // Summary: three schemas, three channels per run with the run's metadata.
        let summary = ::mcap::Summary::read(&buf)?.expect("a summary section");
        assert_eq!(summary.schemas.len(), 3);
        let mut names: Vec<&str> = summary.schemas.values().map(|s| s.name.as_str()).collect();
        names.sort_unstable();
        assert_eq!(
            names,
            [
                "rollstab.ActuatorState",
                "rollstab.RollState",
                "rollstab.WaveMoment"
            ]
        );
        assert_eq!(summary.channels.len(), 6);
        let stats = summary.stats.as_ref().expect("statistics");
        assert_eq!(stats.message_count, 3 * (101 + 144));
        for ch in summary.channels.values() {
            let o = owned
                .iter()
                .find(|o| ch.topic.starts_with(&format!("/cell/{}/", o.cell)))
                .expect("a known cell");
            let md = &ch.metadata;
            assert_eq!(md["cell"], o.cell.to_string());
            assert_eq!(md["sample"], o.sample.to_string());
            assert_eq!(md["gains"], o.gains);
            for (k, v) in &o.axes {
                assert_eq!(md[&format!("axis.{k}")].parse::<f64>()?, *v);
            }
            assert_eq!(md["capsized"], o.metrics.capsized.to_string());
            assert_eq!(md["settled"], o.metrics.settled.to_string());
            assert_eq!(
                md["settling_time"],
                o.metrics.settling_time.map(num).unwrap_or_default()
            );
            assert_eq!(md["capsize_time"], "");
            assert_eq!(md["run_time"].parse::<f64>()?, o.metrics.run_time);
            assert_eq!(
                md["peak_abs_alpha"].parse::<f64>()?,
                o.metrics.peak_abs_alpha
            );
            assert_eq!(
                md["saturation_episodes"],
                o.metrics.saturation_episodes.to_string()
            );
        }

        // The `rollstab` metadata record lists the runs in order.
        assert_eq!(summary.metadata_indexes.len(), 1);
        let index = &summary.metadata_indexes[0];
        assert_eq!(index.name, "rollstab");
        let record = ::mcap::read::metadata(&buf, index)?;
        let text = &record.metadata["runs"];
        let list: Value = serde_json::from_str(text)?;
        let list = list.as_array().expect("an array of runs");
        assert_eq!(list.len(), 2);
        for (entry, o) in list.iter().zip(&owned) {
            assert_eq!(entry["cell"], o.cell);
            assert_eq!(entry["sample"], o.sample);
            assert_eq!(entry["gains"], o.gains);
            assert_eq!(entry["points"], o.trajectory.len());
            assert_eq!(entry["topics"]["roll"], format!("/cell/{}/roll", o.cell));
            assert_eq!(entry["axes"]["wave.omega"], o.axes[1].1);
            // The metrics, exactly: their JSON text is in the record.
            let metrics = serde_json::to_string(&serde_json::to_value(o.metrics)?)?;
            assert!(text.contains(&format!("\"metrics\":{metrics}")), "{text}");
        }
        Ok(())
    }

    #[test]
    fn output_is_deterministic() -> anyhow::Result<()> {
        let owned = two_runs();
        let runs: Vec<RecordedRun<'_>> = owned.iter().map(Owned::run).collect();
        let dir = tempfile::tempdir()?;
        let (a, b) = (dir.path().join("a.mcap"), dir.path().join("b.mcap"));
        write_mcap(&a, &runs)?;
        write_mcap(&b, &runs)?;
        assert_eq!(std::fs::read(a)?, std::fs::read(b)?);
        Ok(())
    }

    #[test]
    fn chunks_are_zstd_never_empty_and_cover_disjoint_times() -> anyhow::Result<()> {
        // Two runs recorded at every step (about 3 MB of messages: several chunks).
        let sim = SimSettings::new(1e-3, 5.0);
        let runs_owned: Vec<Owned> = [(1.0, 15.0), (0.5, 10.0)]
            .into_iter()
            .enumerate()
            .map(|(k, (beta, omega))| {
                let p = SampleParams::paper_case(beta, omega, 1.0);
                let (metrics, trajectory) = rollcore::record(Kernel::Paper, &sim, &p, 1);
                Owned {
                    cell: k as u64,
                    sample: 0,
                    gains: "paper",
                    axes: vec![],
                    metrics,
                    trajectory,
                }
            })
            .collect();
        let runs: Vec<RecordedRun<'_>> = runs_owned.iter().map(Owned::run).collect();
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("t.mcap");
        write_mcap(&path, &runs)?;
        let buf = std::fs::read(&path)?;
        let summary = ::mcap::Summary::read(&buf)?.expect("a summary section");
        let mut chunks = summary.chunk_indexes.clone();
        assert!(chunks.len() >= 2, "{} chunks", chunks.len());
        chunks.sort_by_key(|c| c.message_start_time);
        let mut total = 0;
        for (k, c) in chunks.iter().enumerate() {
            assert_eq!(c.compression, "zstd");
            assert!(c.compressed_size < c.uncompressed_size);
            // The indexed reader's view of the chunk: its message indexes, then messages.
            let indexes = summary.read_message_indexes(&buf, c)?;
            let n: usize = indexes.values().map(Vec::len).sum();
            assert!(n > 0, "chunk {k} is empty");
            let mut times = Vec::new();
            for m in summary.stream_chunk(&buf, c)? {
                times.push(m?.log_time);
            }
            assert_eq!(times.len(), n);
            assert!(
                times.windows(2).all(|w| w[0] <= w[1]),
                "chunk {k} out of order"
            );
            assert_eq!(
                (times[0], times[n - 1]),
                (c.message_start_time, c.message_end_time)
            );
            if let Some(next) = chunks.get(k + 1) {
                assert!(
                    c.message_end_time < next.message_start_time,
                    "chunks {k}, {} overlap",
                    k + 1
                );
            }
            total += n;
        }
        let points: usize = runs_owned.iter().map(|o| o.trajectory.len()).sum();
        assert_eq!(total, 3 * points);
        // The sans-io indexed reader, in log-time order, reads every message.
        let mut reader = ::mcap::sans_io::IndexedReader::new(&summary)?;
        let mut read = 0;
        while let Some(event) = reader.next_event() {
            match event? {
                ::mcap::sans_io::IndexedReadEvent::ReadChunkRequest { offset, length } => {
                    let at = offset as usize;
                    reader.insert_chunk_record_data(offset, &buf[at..at + length])?;
                }
                ::mcap::sans_io::IndexedReadEvent::Message { .. } => read += 1,
            }
        }
        assert_eq!(read, 3 * points);
        Ok(())
    }

    #[test]
    fn no_runs_give_a_valid_empty_file() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("empty.mcap");
        write_mcap(&path, &[])?;
        let buf = std::fs::read(&path)?;
        assert_eq!(MessageStream::new(&buf)?.count(), 0);
        let summary = ::mcap::Summary::read(&buf)?.expect("a summary section");
        assert!(
            summary.chunk_indexes.is_empty(),
            "no chunk without a message"
        );
        let record = ::mcap::read::metadata(&buf, &summary.metadata_indexes[0])?;
        assert_eq!(record.metadata["runs"], "[]");
        Ok(())
    }

    #[test]
    fn a_missing_directory_fails_and_leaves_nothing() -> anyhow::Result<()> {
        let owned = two_runs();
        let runs: Vec<RecordedRun<'_>> = owned.iter().map(Owned::run).collect();
        let dir = tempfile::tempdir()?;
        let missing = dir.path().join("no_such_dir");
        let err = write_mcap(&missing.join("trajectories.mcap"), &runs);
        assert!(err.is_err());
        assert!(!missing.exists());
        assert_eq!(std::fs::read_dir(dir.path())?.count(), 0);
        Ok(())
    }

    #[test]
    fn invalid_runs_fail_and_leave_nothing() -> anyhow::Result<()> {
        let owned = two_runs();
        let dir = tempfile::tempdir()?;
        let path = dir.path().join("trajectories.mcap");

        let twice = [owned[0].run(), owned[0].run()];
        let err = write_mcap(&path, &twice).expect_err("a cell recorded twice");
        assert!(
            format!("{err:#}").contains("cell 3 is recorded twice"),
            "{err:#}"
        );

        let mut short = owned[1].trajectory.clone();
        short.omega.pop();
        let run = RecordedRun {
            trajectory: &short,
            ..owned[1].run()
        };
        let err = write_mcap(&path, &[owned[0].run(), run]).expect_err("ragged columns");
        assert!(format!("{err:#}").contains("`omega`"), "{err:#}");

        let mut nan = owned[1].trajectory.clone();
        nan.alpha[5] = f64::NAN;
        let run = RecordedRun {
            trajectory: &nan,
            ..owned[1].run()
        };
        let err = write_mcap(&path, &[run]).expect_err("a NaN");
        assert!(
            format!("{err:#}").contains("not finite at point 5"),
            "{err:#}"
        );

        assert_eq!(std::fs::read_dir(dir.path())?.count(), 0);
        Ok(())
    }
}
