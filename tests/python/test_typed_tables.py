"""End to end: the typed tables (summary.parquet, samples.parquet) and the column
dictionary (columns.json) that `rollcli sweep` writes beside the CSV files, read by
polars, pandas and DuckDB as they are: real types, nulls where a value is undefined, and
the CSV's numbers exactly.

The study capsizes some samples and leaves others unsettled, so both the capsize time
and the settling time have values and nulls.
"""

from __future__ import annotations

import json
import math
import subprocess
from pathlib import Path

import duckdb
import pandas as pd
import polars as pl
import pytest
from _rollcli import find_rollcli

STUDY = """\
seed = 3
samples = 16
design = "latin"

[sim]
dt = 0.01
duration = 40.0
settling_band = 0.02

[plant]
beta = 0.1

[wave]
amplitude = [0.05, 0.3]
omega = { from = 0.8, to = 1.0, steps = 3 }
phase = { dist = "uniform", low = 0.0, high = 6.283185307179586 }

[actuator]
mass = 15.0
arm = 3.0
eccentricity = 1.0
omega_max = 0.02

[[gains]]
name = "paper"
k1 = 2.0
k2 = 3.0
"""


@pytest.fixture(scope="module")
def out(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("typed")
    (d / "study.toml").write_text(STUDY)
    subprocess.run(
        [str(find_rollcli()), "sweep", str(d / "study.toml"), "-o", str(d / "out"), "--samples", "--quiet"],
        check=True,
    )
    return d / "out"


def dictionary(out: Path) -> dict:
    return json.loads((out / "columns.json").read_text())


def test_the_dictionary_describes_every_column_of_both_tables(out: Path) -> None:
    d = dictionary(out)
    assert d["tables"] == {
        "summary": ["summary.csv", "summary.parquet"],
        "samples": ["samples.csv", "samples.parquet"],
    }
    for table in ("summary", "samples"):
        header = pd.read_csv(out / f"{table}.csv", nrows=0).columns.tolist()
        entries = [c for c in d["columns"] if c["table"] == table]
        assert [c["name"] for c in entries] == header
        for c in entries:
            assert c["type"] in {"int", "float", "bool", "text"}
            assert c["meaning"], c
    by_name = {(c["table"], c["name"]): c for c in d["columns"]}
    assert by_name[("samples", "capsize_time")]["unit"] == "1/ω0"
    assert by_name[("summary", "wave.omega")]["type"] == "float"


POLARS = {"int": pl.Int64, "float": pl.Float64, "bool": pl.Boolean, "text": pl.String}


def test_polars_reads_real_types_and_nulls(out: Path) -> None:
    d = dictionary(out)
    for table in ("summary", "samples"):
        frame = pl.read_parquet(out / f"{table}.parquet")
        want = {c["name"]: POLARS[c["type"]] for c in d["columns"] if c["table"] == table}
        assert dict(frame.schema) == want
    s = pl.read_parquet(out / "samples.parquet")
    # Arithmetic on the capsize time works, and its nulls are the samples that did not capsize.
    caps = s["capsized"]
    assert caps.any() and not caps.all(), "the study must capsize some samples"
    assert (s["capsize_time"].is_null() == ~caps).all()
    assert (s["capsize_time"] * 2.0).drop_nulls().min() > 0
    assert (s["settling_time"].is_null() == ~s["settled"]).all()


# pandas 2 parses floats exactly only with float_precision="round_trip"; pandas 3 does by
# default and deprecates the argument.
EXACT_FLOATS = {"float_precision": "round_trip"} if int(pd.__version__.split(".")[0]) < 3 else {}


def test_parquet_holds_exactly_the_csv_values(out: Path) -> None:
    for table in ("summary", "samples"):
        csv = pd.read_csv(out / f"{table}.csv", **EXACT_FLOATS)
        parquet = pd.read_parquet(out / f"{table}.parquet")
        assert list(parquet.columns) == list(csv.columns)
        for name in csv.columns:
            a, b = csv[name].tolist(), parquet[name].tolist()
            for x, y in zip(a, b):
                if isinstance(x, float) and math.isnan(x):
                    assert y is None or (isinstance(y, float) and math.isnan(y)), (table, name)
                else:
                    assert x == y, (table, name, x, y)


def test_a_range_gives_the_decimals_a_user_types(out: Path) -> None:
    s = pl.read_parquet(out / "summary.parquet")
    assert sorted(set(s["wave.omega"].to_list())) == [0.8, 0.9, 1.0]
    assert s.filter(pl.col("wave.omega") == 0.9).height == 2


def test_duckdb_queries_the_tables(out: Path) -> None:
    con = duckdb.connect()
    path = str(out / "samples.parquet")
    n, capsized, mean_t = con.execute(
        f"SELECT count(*), count(capsize_time), avg(capsize_time) FROM '{path}'"
    ).fetchone()
    s = pd.read_csv(out / "samples.csv")
    assert n == len(s)
    assert capsized == int(s["capsized"].sum())
    assert math.isclose(mean_t, s["capsize_time"].mean(), rel_tol=1e-15)
    types = {r[0]: r[1] for r in con.execute(f"DESCRIBE SELECT * FROM '{path}'").fetchall()}
    assert types["capsized"] == "BOOLEAN" and types["capsize_time"] == "DOUBLE"
    assert types["cell"] == "BIGINT" and types["gains"] == "VARCHAR"


def test_the_readme_recipe_types_the_csv_from_the_dictionary(out: Path) -> None:
    # The README's polars recipe for the CSV: a schema from columns.json.
    d = dictionary(out)
    kinds = {"int": pl.Int64, "float": pl.Float64, "bool": pl.Boolean, "text": pl.String}
    schema = {c["name"]: kinds[c["type"]] for c in d["columns"] if c["table"] == "samples"}
    s = pl.read_csv(out / "samples.csv", schema=schema)
    assert s.schema["capsize_time"] == pl.Float64
    assert s.equals(pl.read_parquet(out / "samples.parquet"))
