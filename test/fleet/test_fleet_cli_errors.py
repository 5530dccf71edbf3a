"""Bad fleet arguments and inputs: one line naming the file or option, exit 2, no traceback, no cluster started."""
from __future__ import annotations

import pytest

from clutch_sim_ros.cli import main


@pytest.mark.parametrize("argv, message", [
    (["diagnose", "{tmp}/missing", "--out", "{tmp}/r.parquet"], "{tmp}/missing: no such file or directory"),
    (["diagnose", "{tmp}/empty", "--out", "{tmp}/r.parquet"], "no bench logs"),
    (["diagnose", "{tmp}", "--out", "{tmp}/r.parquet", "--preset", "nope"], "unknown diagnosis preset 'nope'"),
    (["diagnose", "{tmp}", "--out", "{tmp}/no/r.parquet"], "does not exist"),
    (["report", "{tmp}/junk.parquet", "--out", "{tmp}/rep"], "{tmp}/junk.parquet: not a readable results Parquet"),
    (["generate", "{tmp}/g", "--units", "0"], "--units must be >= 1"),
])
def test_bad_input_one_line(argv, message, tmp_path, capsys):
    (tmp_path / "junk.parquet").write_text("not parquet")
    (tmp_path / "empty").mkdir()
    rc = main(["fleet", *[a.format(tmp=tmp_path) for a in argv]])
    err = capsys.readouterr().err
    assert rc == 2 and message.format(tmp=tmp_path) in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
