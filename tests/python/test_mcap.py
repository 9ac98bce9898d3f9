"""End to end: `rollcli sweep` writes trajectories.mcap, read with the official `mcap` reader.

The sweep runs on a study written here (2 gain sets x 2 wave amplitudes = 4 cells, some of
whose worst samples capsize). Each cell's worst sample must be in the file as three `json`
channels with `jsonschema` schemas, starting at that sample's initial state, recorded at
sample points n = 0, k, 2k, ... < steps_run and ending with the run's last point (its end,
or its capsize crossing). Messages are in log-time order, in zstd chunks of their own time
ranges.

The binary is $ROLLCLI, else target/release/rollcli, else target/debug/rollcli under the
repository root (or $CARGO_TARGET_DIR). A missing binary fails the tests: it never skips.
"""

from __future__ import annotations

import csv
import json
import math
import os
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Optional

import pytest
from _rollcli import find_rollcli
from mcap.decoder import DecoderFactory
from mcap.reader import make_reader
from mcap.records import Schema

REPO = Path(__file__).resolve().parents[2]
EXE = ".exe" if os.name == "nt" else ""

DT = 0.01
DURATION = 30.0
RECORD_EVERY = 7  # not a divisor of the step count: exercises the ceil
SAMPLES = 6
GAINS = [("soft", 0.2, 0.2), ("stiff", 2.0, 3.0)]
AMPLITUDES = [0.05, 0.25]
FIXED_ALPHA = 0.3
STREAMS = ("roll", "actuator", "wave")
FIELDS = {
    "roll": {"t", "alpha", "rate"},
    "actuator": {"t", "u_cmd", "u", "omega", "sign_a", "saturated"},
    "wave": {"t", "moment"},
}


def study_toml(initial_alpha: str) -> str:
    gains = "\n".join(
        f'[[gains]]\nname = "{name}"\nk1 = {k1}\nk2 = {k2}\n' for name, k1, k2 in GAINS
    )
    return f"""\
seed = 7
samples = {SAMPLES}
design = "random"

[sim]
dt = {DT}
duration = {DURATION}

[plant]
beta = 0.1

[wave]
amplitude = {json.dumps(AMPLITUDES)}
omega = 0.85

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 0.02

[initial]
alpha = {initial_alpha}

{gains}
[output]
samples = true
trajectories = true
record_every = {RECORD_EVERY}
"""


# The initial roll angle either drawn per sample or fixed.
CONFIGS = {
    "drawn_alpha": ('{ dist = "uniform", low = 0.05, high = 0.6 }', None),
    "fixed_alpha": (repr(FIXED_ALPHA), FIXED_ALPHA),
}


class JsonDecoderFactory(DecoderFactory):
    """Decodes `json` messages with json.loads (exact for floats)."""

    def decoder_for(
        self, message_encoding: str, schema: Optional[Schema]
    ) -> Optional[Callable[[bytes], Any]]:
        if message_encoding == "json":
            return json.loads
        return None


@dataclass
class Channel:
    topic: str
    message_encoding: str
    schema_name: str
    schema_encoding: str
    schema: dict
    metadata: dict
    messages: list = field(default_factory=list)  # (log_time, publish_time, sequence, decoded)


@dataclass
class Sweep:
    name: str
    fixed_alpha: Optional[float]
    out: Path
    samples: dict  # (cell, sample) -> row of samples.csv
    channels: dict  # topic -> Channel
    file_order: list  # topics of the messages in file order
    metadata: dict  # name -> {key: value} of the MCAP metadata records


@pytest.fixture(scope="module", params=sorted(CONFIGS))
def sweep(request, tmp_path_factory) -> Sweep:
    name = request.param
    initial_alpha, fixed_alpha = CONFIGS[name]
    exe = find_rollcli()
    tmp = tmp_path_factory.mktemp(name)
    config = tmp / "tiny.toml"
    config.write_text(study_toml(initial_alpha))
    out = tmp / "out"
    cmd = [str(exe), "sweep", str(config), "-o", str(out), "--quiet"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    report = f"$ {' '.join(cmd)}\nexit {proc.returncode}\nstdout:\n{proc.stdout}\nstderr:\n{proc.stderr}"
    if proc.returncode != 0:
        pytest.fail(f"rollcli sweep failed\n{report}")
    mcap_path = out / "trajectories.mcap"
    csv_path = out / "samples.csv"
    for path in (mcap_path, csv_path):
        if not path.is_file():
            pytest.fail(f"rollcli sweep did not write {path}\n{report}")

    with csv_path.open(newline="") as f:
        rows = list(csv.DictReader(f))
    for col in ("cell", "sample", "run_time"):
        assert rows and col in rows[0], f"samples.csv has no column `{col}`"
    samples = {(int(r["cell"]), int(r["sample"])): r for r in rows}

    channels: dict[str, Channel] = {}
    file_order = []
    with mcap_path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "the MCAP file has no summary section"
        for ch in summary.channels.values():
            assert ch.topic not in channels, f"topic {ch.topic} on two channels"
            schema = summary.schemas.get(ch.schema_id)
            assert schema is not None, f"channel {ch.topic} has no schema"
            channels[ch.topic] = Channel(
                topic=ch.topic,
                message_encoding=ch.message_encoding,
                schema_name=schema.name,
                schema_encoding=schema.encoding,
                schema=json.loads(schema.data),
                metadata=dict(ch.metadata),
            )
        for _schema, channel, message, decoded in reader.iter_decoded_messages(
            log_time_order=False
        ):
            channels[channel.topic].messages.append(
                (message.log_time, message.publish_time, message.sequence, decoded)
            )
            file_order.append(channel.topic)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return Sweep(name, fixed_alpha, out, samples, channels, file_order, metadata)


def cells_of(s: Sweep) -> list[int]:
    return sorted({cell for cell, _ in s.samples})


def nanos(t: float) -> int:
    """round(t * 1e9) with ties away from zero, as Rust's f64::round."""
    return math.floor(t * 1e9 + 0.5)


def worst(s: Sweep, cell: int) -> tuple[dict, dict]:
    """The channel metadata of the cell's recorded run and its row of samples.csv."""
    md = s.channels[f"/cell/{cell}/roll"].metadata
    assert int(md["cell"]) == cell
    key = (cell, int(md["sample"]))
    assert key in s.samples, f"cell {cell}: recorded sample {key[1]} is not in samples.csv"
    return md, s.samples[key]


def test_every_cell_has_its_three_topics(sweep: Sweep):
    cells = cells_of(sweep)
    assert cells == list(range(len(GAINS) * len(AMPLITUDES)))
    assert all(
        sum(1 for c, _ in sweep.samples if c == cell) == SAMPLES for cell in cells
    )
    expected = {f"/cell/{c}/{s}" for c in cells for s in STREAMS}
    assert set(sweep.channels) == expected


def test_schemas_are_jsonschema_and_messages_json(sweep: Sweep):
    names = {}
    for topic, ch in sweep.channels.items():
        stream = topic.rsplit("/", 1)[1]
        assert ch.message_encoding == "json", topic
        assert ch.schema_encoding == "jsonschema", topic
        assert ch.schema["type"] == "object", topic
        assert set(ch.schema["properties"]) == FIELDS[stream], topic
        names.setdefault(stream, set()).add(ch.schema_name)
        assert ch.messages, f"{topic} has no messages"
        for *_, msg in ch.messages:
            assert set(msg) == FIELDS[stream], topic
            for key, value in msg.items():
                if key == "saturated":
                    assert isinstance(value, bool), (topic, key, value)
                else:
                    assert isinstance(value, (int, float)) and not isinstance(value, bool)
                    assert math.isfinite(value), (topic, key, value)
    # One schema per message type, shared by every cell.
    assert all(len(v) == 1 for v in names.values()), names


def test_channel_metadata_identifies_the_run(sweep: Sweep):
    names = [g[0] for g in GAINS]
    for cell in cells_of(sweep):
        md, row = worst(sweep, cell)
        for stream in STREAMS:
            assert sweep.channels[f"/cell/{cell}/{stream}"].metadata == md
        # Gain set slowest, the amplitude axis fastest.
        assert md["gains"] == names[cell // len(AMPLITUDES)]
        assert float(md["axis.wave.amplitude"]) == AMPLITUDES[cell % len(AMPLITUDES)]
        # The re-simulated sample has the sweep's metrics bit for bit.
        assert float(md["run_time"]) == float(row["run_time"])
        assert md["capsized"] in ("true", "false")
    capsized = [worst(sweep, c)[0]["capsized"] == "true" for c in cells_of(sweep)]
    assert any(capsized) and not all(capsized), "the study should mix capsizes and not"


def test_runs_start_at_the_sample_initial_state(sweep: Sweep):
    for cell in cells_of(sweep):
        _, row = worst(sweep, cell)
        log_time, _, _, first = sweep.channels[f"/cell/{cell}/roll"].messages[0]
        assert log_time == 0 and first["t"] == 0.0
        if "initial.alpha" in row:
            alpha0 = float(row["initial.alpha"])
        else:
            assert sweep.fixed_alpha is not None, "samples.csv lacks the drawn initial.alpha"
            alpha0 = sweep.fixed_alpha
        if sweep.fixed_alpha is not None:
            assert alpha0 == sweep.fixed_alpha
        assert first["alpha"] == alpha0, (cell, first, alpha0)
        assert first["rate"] == 0.0


def test_roll_message_count_follows_record_every(sweep: Sweep):
    for cell in cells_of(sweep):
        md, row = worst(sweep, cell)
        x = float(row["run_time"]) / DT
        if md["capsized"] == "true":
            # run_time = (stop_n + frac) dt with frac in [0, 1] and steps_run = stop_n + 1.
            steps_run = {round(x), round(x) + 1}
        else:
            steps_run = {round(x)}
        # The regular points, then the run's last point.
        counts = {math.ceil(s / RECORD_EVERY) + 1 for s in steps_run}
        roll = sweep.channels[f"/cell/{cell}/roll"].messages
        assert len(roll) in counts, (cell, len(roll), counts)
        for stream in ("actuator", "wave"):
            assert len(sweep.channels[f"/cell/{cell}/{stream}"].messages) == len(roll)
        # The points are n = 0, k, 2k, ...: t = n dt; the last is the end of the run.
        for i, (*_, msg) in enumerate(roll[:-1]):
            assert math.isclose(msg["t"], i * RECORD_EVERY * DT, rel_tol=0, abs_tol=1e-9)
        last = roll[-1][3]
        assert last["t"] == float(row["run_time"]), (cell, last)
        if md["capsized"] == "true":
            assert last["alpha"] == 1.0, "a capsize ends at its crossing of the threshold"
        else:
            assert last["alpha"] == float(row["final_alpha"])


def test_times_and_order_are_deterministic(sweep: Sweep):
    # File order: log time, then cells in order, then roll/actuator/wave at each point.
    keyed = [
        (m[0], c, k, f"/cell/{c}/{s}")
        for c in cells_of(sweep)
        for k, s in enumerate(STREAMS)
        for m in sweep.channels[f"/cell/{c}/{s}"].messages
    ]
    expected = [topic for *_, topic in sorted(keyed)]
    assert sweep.file_order == expected
    for topic, ch in sweep.channels.items():
        times = [m[0] for m in ch.messages]
        assert times == sorted(times), topic
        for i, (log_time, publish_time, sequence, msg) in enumerate(ch.messages):
            assert log_time == publish_time == nanos(msg["t"]), (topic, i)
            assert sequence == i, (topic, i)
        cell = int(topic.split("/")[2])
        roll_t = [m[3]["t"] for m in sweep.channels[f"/cell/{cell}/roll"].messages]
        assert [m[3]["t"] for m in ch.messages] == roll_t, topic


def test_rollstab_metadata_lists_the_runs(sweep: Sweep):
    assert "rollstab" in sweep.metadata
    runs = json.loads(sweep.metadata["rollstab"]["runs"])
    assert [r["cell"] for r in runs] == cells_of(sweep)
    for r in runs:
        md, _ = worst(sweep, r["cell"])
        assert str(r["sample"]) == md["sample"]
        assert r["gains"] == md["gains"]
        assert r["topics"] == {s: f"/cell/{r['cell']}/{s}" for s in STREAMS}
        assert r["points"] == len(sweep.channels[r["topics"]["roll"]].messages)
        assert r["metrics"]["run_time"] == float(md["run_time"])
        assert r["axes"] == {"wave.amplitude": AMPLITUDES[r["cell"] % len(AMPLITUDES)]}


def test_chunks_are_zstd_and_cover_disjoint_time_ranges(sweep: Sweep):
    with (sweep.out / "trajectories.mcap").open("rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[JsonDecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None
        chunks = sorted(summary.chunk_indexes, key=lambda c: c.message_start_time)
        assert chunks, "the file has chunks"
        for c in chunks:
            assert c.compression == "zstd"
            assert c.message_index_offsets, "no chunk is empty"
            assert c.message_start_time <= c.message_end_time
        for a, b in zip(chunks, chunks[1:]):
            assert a.message_end_time < b.message_start_time
        # Reading in log-time order (through the index) gives the file's order.
        topics = [ch.topic for _, ch, _ in reader.iter_messages(log_time_order=True)]
    assert topics == sweep.file_order
