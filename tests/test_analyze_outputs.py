"""The table of estimates written in columns (issue 24): the bytes ``csv.writer`` writes for
the same rows (an independent writer: the standard library's), across the block size, with
strings that need quoting, NaN, booleans and integers; Parquet reads back the same rows."""

from __future__ import annotations

import csv
import io
import math

import pytest

from app.analyze.outputs import _BATCH, COLUMNS, EstimateTable


def _rows(n: int) -> list[tuple]:
    links = ["link5", 'odd,"name"', "line\nbreak", ""]
    rows = []
    for i in range(n):
        hit = i % 3 != 0
        f = (lambda x: x) if hit else (lambda x: math.nan)
        rows.append((i * 1e-3, hit, links[i % 4] if hit else "", f(0.1 * i), f(-1.0 / (i + 1)),
                     f(1e-300 * i), f(2.5), f(-0.0), f(1e10 + i), f(3.0), f(4.0), f(7.0 / 3),
                     hit and i % 2 == 0, "valley" if hit else "",
                     ["LOCATED", "AMBIGUOUS", "MODEL DOES NOT FIT"][i % 3] if hit else
                     "NO CONTACT", " ".join(links[: i % 4]) if hit else "",
                     "valley rival" if hit else "", f(0.25),
                     math.nan if i % 7 else 0.5, ["onset", "local", "global", ""][i % 4]))
    return rows


def test_csv_table_is_the_bytes_csv_writer_writes(tmp_path):
    rows = _rows(2 * _BATCH + 17)
    path = tmp_path / "t.csv"
    table = EstimateTable(path, parquet=False)
    for r in rows:
        table.write(r)
    table.close()
    ref = io.StringIO(newline="")
    w = csv.writer(ref)
    w.writerow(COLUMNS)
    for r in rows:
        w.writerow([repr(v) if isinstance(v, float) else v for v in r])
    assert path.read_bytes() == ref.getvalue().encode("utf-8")
    assert table.rows == len(rows)


def test_parquet_table_reads_back_the_rows(tmp_path):
    pq = pytest.importorskip("pyarrow.parquet")
    rows = _rows(_BATCH + 5)
    table = EstimateTable(tmp_path / "t.parquet", parquet=True)
    for r in rows:
        table.write(r)
    table.close()
    back = pq.read_table(tmp_path / "t.parquet").to_pylist()
    assert len(back) == len(rows)
    for got, want in zip(back, rows, strict=True):
        for c, v in zip(COLUMNS, want, strict=True):
            assert (math.isnan(got[c]) and math.isnan(v)) if isinstance(v, float) and \
                math.isnan(v) else got[c] == v, (c, got[c], v)
