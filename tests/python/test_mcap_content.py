"""What trajectories.mcap holds: each cell's worst sample, and exactly its replay.

test_mcap.py checks the file's layout; this checks its content. A sweep of 6 cells
(drawn α(0), α'(0) and wave phase, so the samples of a cell differ; cells whose worst
sample capsizes, never settles, or settles last; the stabilizer-off comparison on)
records its worst samples with output.record_every = 7. For every cell:

- the recorded sample (channel metadata `sample`, and the `rollstab` metadata record) is
  summary.csv's worst_sample, which is also recomputed from samples.csv by the rule of
  crates/rollcore/src/stats.rs (earliest capsize, else largest final |α| among the not
  settled, else slowest to settle; ties to the lowest index);
- the channel metadata's metrics, the stabilizer-off run's `off.*` included, are that
  sample's row of samples.csv;
- every series (t, α, α', u_cmd, u, ω, sgn A, saturated, wave moment) equals the replay
  `rollcli simulate STUDY --cell C --sample J --csv F --every 7` bit for bit, and so do
  the metrics it prints. The replay with the study's default decimation (no --every)
  is the same file.

"Bit for bit" is literal: both the CSV and the JSON messages write shortest round-trip
decimals, which Python's float() parses exactly, and the floats are compared by their
IEEE bits (float.hex), so even −0.0 against 0.0 would fail. No tolerance is involved.
"""

from __future__ import annotations

import csv
import json
import math
import subprocess
from pathlib import Path
from typing import Any, Callable, Optional

import pytest
from _rollcli import find_rollcli
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader
from mcap.records import Schema

RECORD_EVERY = 7

STUDY = f"""
seed = 3
samples = 8
design = "random"

[sim]
dt = 0.01
duration = 30.0
settling_dwell = 1.0
compare_off = true

[plant]
beta = 0.1

[wave]
amplitude = [0.02, 0.09, 0.14]
omega = 0.85
phase = {{ dist = "uniform", low = 0.0, high = 6.283185307179586 }}

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 20.0
torque_scale = 1.0e6

[initial]
alpha = {{ dist = "uniform", low = -0.4, high = 0.4 }}
rate = {{ dist = "truncated_normal", mean = 0.0, std = 0.15, low = -0.3, high = 0.3 }}

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0

[[gains]]
name = "soft"
k1 = 0.3
k2 = 0.5

[output]
samples = true
trajectories = true
record_every = {RECORD_EVERY}
"""

# MCAP stream -> the fields of its messages, as named in the replay's CSV.
STREAMS = {
    "roll": ["t", "alpha", "rate"],
    "actuator": ["t", "u_cmd", "u", "omega", "sign_a", "saturated"],
    "wave": ["t", "moment"],
}
METRICS = ["capsized", "capsize_time", "diverged", "settled", "settling_time", "peak_abs_alpha",
           "rms_alpha", "saturated_fraction", "saturation_episodes", "peak_omega",
           "control_effort", "run_time", "final_alpha", "final_rate"]
OFF_METRICS = {"capsized": "capsized_off", "capsize_time": "capsize_time_off",
               "diverged": "diverged_off", "peak_abs_alpha": "peak_abs_alpha_off",
               "rms_alpha": "rms_alpha_off"}


class JsonDecoderFactory(DecoderFactory):
    def decoder_for(self, message_encoding: str, schema: Optional[Schema]) -> Optional[Callable[[bytes], Any]]:
        return json.loads if message_encoding == "json" else None


def bits(x: Any) -> Any:
    """A value's exact identity: IEEE bits for floats, else the value."""
    if isinstance(x, bool) or x is None:
        return x
    if isinstance(x, (int, float)):
        return float(x).hex()
    raise TypeError(x)


def csv_value(text: str) -> Any:
    """A CSV field: booleans, empty = undefined, else an exactly parsed float."""
    if text in ("true", "false"):
        return text == "true"
    if text == "":
        return None
    return float(text)


def read_rows(path: Path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mcap_content")
    study = tmp / "study.toml"
    study.write_text(STUDY)
    out = tmp / "out"
    cmd = [str(find_rollcli()), "sweep", str(study), "-o", str(out), "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    if proc.returncode != 0:
        pytest.fail(f"$ {' '.join(cmd)}\nexit {proc.returncode}\n{proc.stderr}")
    summary = {int(r["cell"]): r for r in read_rows(out / "summary.csv")}
    samples: dict[int, list[dict]] = {}
    for r in read_rows(out / "samples.csv"):
        samples.setdefault(int(r["cell"]), []).append(r)
    for rows in samples.values():
        rows.sort(key=lambda r: int(r["sample"]))
    channels: dict[str, dict] = {}
    with (out / "trajectories.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[JsonDecoderFactory()])
        info = reader.get_summary()
        assert info is not None
        for ch in info.channels.values():
            channels[ch.topic] = {"metadata": dict(ch.metadata), "messages": []}
        for _schema, channel, _message, decoded in reader.iter_decoded_messages(log_time_order=False):
            channels[channel.topic]["messages"].append(decoded)
        runs = json.loads({m.name: dict(m.metadata) for m in reader.iter_metadata()}["rollstab"]["runs"])
    return study, tmp, summary, samples, channels, runs


def recomputed_worst(rows: list[dict]) -> int:
    def key(r):
        if r["capsized"] == "true":
            return (2, -float(r["capsize_time"]))
        if r["settled"] == "false":
            return (1, abs(float(r["final_alpha"])))
        return (0, float(r["settling_time"]))
    best = max(key(r) for r in rows)
    return min(int(r["sample"]) for r in rows if key(r) == best)


def replay(study: Path, tmp: Path, cell: int, sample: int, every: Optional[int]) -> tuple[dict, list[dict]]:
    path = tmp / f"replay_{cell}_{sample}_{every}.csv"
    cmd = [str(find_rollcli()), "simulate", str(study), "--cell", str(cell), "--sample", str(sample),
           "--csv", str(path)]
    if every is not None:
        cmd += ["--every", str(every)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    if proc.returncode != 0:
        pytest.fail(f"$ {' '.join(cmd)}\nexit {proc.returncode}\n{proc.stderr}")
    return json.loads(proc.stdout)["metrics"], read_rows(path)


def test_the_recorded_sample_is_the_summarys_worst_sample(sweep):
    _, _, summary, samples, channels, runs = sweep
    assert sorted(summary) == sorted(samples) == list(range(6))
    classes = set()
    for cell, row in summary.items():
        worst = int(row["worst_sample"])
        assert worst == recomputed_worst(samples[cell]), cell
        for stream in STREAMS:
            md = channels[f"/cell/{cell}/{stream}"]["metadata"]
            assert int(md["cell"]) == cell and int(md["sample"]) == worst, (cell, stream, md["sample"], worst)
        w = samples[cell][worst]
        classes.add("capsized" if w["capsized"] == "true" else ("unsettled" if w["settled"] == "false" else "settled"))
    assert classes == {"capsized", "unsettled", "settled"}, classes
    assert [(r["cell"], r["sample"]) for r in runs] == [(c, int(summary[c]["worst_sample"])) for c in sorted(summary)]
    # The worst is not simply the first or the last sample everywhere.
    assert len({int(r["worst_sample"]) for r in summary.values()}) >= 3


def test_the_channel_metadata_holds_that_samples_metrics(sweep):
    _, _, summary, samples, channels, runs = sweep
    for cell, row in summary.items():
        worst = int(row["worst_sample"])
        sample_row = samples[cell][worst]
        md = channels[f"/cell/{cell}/roll"]["metadata"]
        for name in METRICS:
            assert bits(csv_value(md[name])) == bits(csv_value(sample_row[name])), (cell, name)
        for name, column in OFF_METRICS.items():
            assert bits(csv_value(md[f"off.{name}"])) == bits(csv_value(sample_row[column])), (cell, name)
        listed = next(r for r in runs if r["cell"] == cell)["metrics"]
        for name in METRICS:
            assert bits(listed[name]) == bits(csv_value(sample_row[name])), (cell, name)


def test_every_series_is_the_replay_bit_for_bit(sweep):
    study, tmp, summary, samples, channels, _ = sweep
    for cell, row in summary.items():
        worst = int(row["worst_sample"])
        metrics, points = replay(study, tmp, cell, worst, RECORD_EVERY)
        assert points, f"cell {cell}: the replay recorded nothing"
        # Recorded at n = 0, K, 2K, ... of the replay's run, and at its last point (the
        # end, or the capsize crossing) when that is not one of them.
        every_point = replay(study, tmp, cell, worst, 1)[1]
        kept = every_point[::RECORD_EVERY]
        if (len(every_point) - 1) % RECORD_EVERY != 0:
            kept.append(every_point[-1])
        assert [bits(float(p["t"])) for p in points] == [bits(float(q["t"])) for q in kept]
        for stream, fields in STREAMS.items():
            messages = channels[f"/cell/{cell}/{stream}"]["messages"]
            assert len(messages) == len(points), (cell, stream, len(messages), len(points))
            for i, (msg, point) in enumerate(zip(messages, points)):
                for name in fields:
                    assert bits(msg[name]) == bits(csv_value(point[name])), (cell, stream, i, name, msg[name], point[name])
        # The replay's metrics are the recorded run's (and samples.csv's) too.
        md = channels[f"/cell/{cell}/roll"]["metadata"]
        for name in METRICS:
            assert bits(metrics[name]) == bits(csv_value(md[name])), (cell, name)


def test_the_default_decimation_of_a_replay_is_record_every(sweep):
    study, tmp, summary, *_ = sweep
    for cell, row in summary.items():
        worst = int(row["worst_sample"])
        assert replay(study, tmp, cell, worst, None)[1] == replay(study, tmp, cell, worst, RECORD_EVERY)[1]


def test_the_series_are_not_trivial(sweep):
    """Saturation switches on and off and the roll moves, so equal series mean something."""
    _, _, summary, _, channels, _ = sweep
    saturating = 0
    for cell in summary:
        act = channels[f"/cell/{cell}/actuator"]["messages"]
        roll = channels[f"/cell/{cell}/roll"]["messages"]
        sat = {m["saturated"] for m in act}
        saturating += sat == {True, False}
        alphas = [m["alpha"] for m in roll]
        assert max(alphas) - min(alphas) > 0.01 and len(roll) > 10
        assert all(math.isfinite(m["moment"]) for m in channels[f"/cell/{cell}/wave"]["messages"])
    assert saturating >= 2
