"""Bad CSV / Parquet logs: `clutch-sim convert` prints one line naming the file (and line and column for CSV),
exits 2, no traceback, and writes nothing, whatever the output form."""
from __future__ import annotations

import os

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from clutch_sim_ros.cli import main as cli_main
from clutch_sim_ros.io import csv_log
from clutch_sim_ros.io.benchlog import read_log, write_log

from ..mcap.helpers import cli

OUTPUTS = ["out.csv", "out.parquet", "out.mcap", "outbag"]
GOOD = "time_s,current_cmd_A,p_clutch_Pa\n0.000,0.1,1\n0.001,0.1,2\n0.002,0.2,3\n"


def _one_line_exit2(capsys, args, *needles):
    capsys.readouterr()
    rc = cli_main(list(args))
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert rc == 2 and len(lines) == 1 and "Traceback" not in err, err
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


CSV_CASES = {
    "text.csv": ("# rig: x\ntime_s,current_cmd_A,p_clutch_Pa\n0.000,0.1,1\n0.001,0.1,2\n0.002,0.1,abc\n",
                 ("text.csv:5: column 'p_clutch_Pa': not a number: 'abc'",)),
    "empty_cell.csv": ("time_s,current_cmd_A\n0.000,0.1\n0.001,\n", ("empty_cell.csv:3: column 'current_cmd_A'",)),
    "missing.csv": ("time_s,p_clutch_Pa\n0,1\n0.001,2\n", ("missing.csv:1", "missing required column 'current_cmd_A'")),
    "back.csv": ("\n# a: b\n\ntime_ms,current_cmd_A\n0,0\n2,0\n\n1,0\n",
                 ("back.csv:8: column 'time_ms': time does not increase",)),
    "inf.csv": ("time_s,current_cmd_A\n0,0\n0.001,inf\n", ("inf.csv:3: column 'current_cmd_A': value is inf",)),
    "fields.csv": ("time_s,current_cmd_A\n0,0\n0.001,0,7\n", ("fields.csv:3: expected 2 fields, got 3",)),
    "dup.csv": ("time_s,current_cmd_A,current_cmd_mA\n0,0,0\n0.001,0,0\n", ("dup.csv:1: column 'current_cmd_mA'",
                                                                           "duplicates")),
    "one_row.csv": ("time_s,current_cmd_A\n0,0\n", ("one_row.csv", "needs at least 2 data rows")),
    "binary.csv": (b"time_s,current_cmd_A\n0,0\n\xff\xfe,1\n", ("binary.csv", "not a text CSV file")),
}


@pytest.mark.parametrize("out", OUTPUTS)
@pytest.mark.parametrize("name", sorted(CSV_CASES))
def test_io_bad_csv_names_line_and_column(tmp_path, capsys, name, out):
    text, needles = CSV_CASES[name]
    src = tmp_path / name
    src.write_bytes(text if isinstance(text, bytes) else text.encode())
    _one_line_exit2(capsys, ["convert", str(src), str(tmp_path / out)], str(src), *needles)
    assert os.listdir(tmp_path) == [name]


def _parquet(tmp_path, name: str, table: pa.Table) -> str:
    path = str(tmp_path / name)
    pq.write_table(table, path)
    return path


def _good_table(**override) -> pa.Table:
    cols = {"time_s": [0.0, 0.001, 0.002], "current_cmd_A": [0.1, 0.1, 0.2], "p_clutch_Pa": [1.0, 2.0, 3.0]}
    cols.update(override)
    return pa.table({k: v for k, v in cols.items() if v is not None})


def _corrupt(tmp_path) -> str:
    good = _parquet(tmp_path, "good.parquet", _good_table())
    data = open(good, "rb").read()
    os.unlink(good)
    path = tmp_path / "corrupt.parquet"
    path.write_bytes(data[: len(data) // 2])
    return str(path)


def _not_parquet(tmp_path) -> str:
    path = tmp_path / "text.parquet"
    path.write_text(GOOD)
    return str(path)


PARQUET_CASES = {
    "corrupt": (_corrupt, ("corrupt.parquet", "not a readable Parquet file")),
    "not_parquet": (_not_parquet, ("text.parquet", "not a readable Parquet file")),
    "missing": (lambda d: _parquet(d, "missing.parquet", _good_table(current_cmd_A=None)),
                ("missing.parquet", "missing required column 'current_cmd_A'")),
    "strings": (lambda d: _parquet(d, "strings.parquet", _good_table(p_clutch_Pa=["1", "2", "x"])),
                ("strings.parquet", "column 'p_clutch_Pa'", "expected numbers")),
    "null": (lambda d: _parquet(d, "null.parquet", _good_table(p_clutch_Pa=[1.0, None, 3.0])),
             ("null.parquet", "row 1: column 'p_clutch_Pa' is empty")),
    "nan": (lambda d: _parquet(d, "nan.parquet", _good_table(current_cmd_A=[0.1, 0.1, float("nan")])),
            ("nan.parquet", "row 2: column 'current_cmd_A' is nan")),
    "back": (lambda d: _parquet(d, "back.parquet", _good_table(time_s=[0.0, 0.002, 0.001])),
             ("back.parquet", "row 2: column 'time_s': time does not increase")),
    "unit": (lambda d: _parquet(d, "unit.parquet", _good_table(p_clutch_atm=[1.0, 1.0, 1.0])),
             ("unit.parquet", "column 'p_clutch_atm'", "unknown unit suffix 'atm'")),
}


@pytest.mark.parametrize("out", ["out.csv", "out.mcap"])
@pytest.mark.parametrize("case", sorted(PARQUET_CASES))
def test_io_bad_parquet_names_file_and_column(tmp_path, capsys, case, out):
    make, needles = PARQUET_CASES[case]
    src = make(tmp_path)
    before = sorted(os.listdir(tmp_path))
    _one_line_exit2(capsys, ["convert", src, str(tmp_path / out)], *needles)
    assert sorted(os.listdir(tmp_path)) == before


def test_io_bad_parquet_from_the_console_no_traceback(tmp_path):
    src = _corrupt(tmp_path)
    r = cli("convert", src, str(tmp_path / "o.csv"))
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert r.returncode == 2 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert "corrupt.parquet" in lines[0] and os.listdir(tmp_path) == ["corrupt.parquet"]


def test_io_unknown_output_form_is_refused_before_reading(tmp_path, capsys):
    src = tmp_path / "in.csv"
    src.write_text(GOOD)
    _one_line_exit2(capsys, ["convert", str(src), str(tmp_path / "out.txt")], "out.txt", "unknown log format '.txt'")
    assert os.listdir(tmp_path) == ["in.csv"]


def test_io_failed_write_leaves_nothing(tmp_path):
    """Columns of unequal length cannot be a log: an error, and no output or temp file in any form."""
    cols = {"time_s": np.arange(5) / 1e3, "current_cmd_A": np.zeros(4)}
    for name in ("w.csv", "w.parquet"):
        with pytest.raises(ValueError, match=name):
            write_log(str(tmp_path / name), cols)
    assert os.listdir(tmp_path) == []


LENIENT = {
    "comment between rows": "time_s,current_cmd_A\n0,0.1\n# a note mid-file: kept\n0.001,0.2\n",
    "blank-ish line": "time_s,current_cmd_A\n0,0.1\n   \n0.001,0.2\n",
    "BOM and CRLF": "\ufeff# rig: r\r\ntime_s,current_cmd_A\r\n0,0.1\r\n0.001,0.2\r\n",
    "underscore digits": "time_s,current_cmd_A\n0,1_0\n0.001,2\n",
}


@pytest.mark.parametrize("case", sorted(LENIENT))
def test_io_what_pyarrow_rejects_but_the_careful_parser_accepts_is_read(tmp_path, case):
    path = tmp_path / "l.csv"
    path.write_text(LENIENT[case], encoding="utf-8", newline="")
    a, b = read_log(str(path)), csv_log.read_csv_careful(str(path))
    assert a.metadata == b.metadata and list(a.columns) == list(b.columns)
    assert all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)


def test_io_clean_csv_never_reaches_the_careful_parser(tmp_path, monkeypatch):
    """The careful parser is the error locator only: a clean file is read by pyarrow alone."""
    path = tmp_path / "ok.csv"
    path.write_text("# rig: r\n" + GOOD)

    def careful_called(*_a, **_k):
        raise AssertionError("careful parser used on a clean file")

    monkeypatch.setattr(csv_log, "read_csv_careful", careful_called)
    log = read_log(str(path))
    assert log.metadata == {"rig": "r"} and np.array_equal(log.columns["p_clutch_Pa"], [1.0, 2.0, 3.0])
    bad = tmp_path / "bad.csv"
    bad.write_text(GOOD + "0.003,x,4\n")
    with pytest.raises(AssertionError, match="careful parser used"):
        read_log(str(bad))
