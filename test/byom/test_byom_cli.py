"""`clutch-sim diagnose-model` (module clutch_sim_ros.cli.byom): a real run on the actuator recording and
the one-line errors for bad input."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from clutch_sim_ros.cli import SUBCOMMANDS, ArgParser
from clutch_sim_ros.cli import byom as byom_cli
from clutch_sim_ros.errors import CodecError, ConfigError

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODEL = os.path.join(REPO, "examples", "actuator.py")
DATA = os.path.join(REPO, "examples", "data", "hydraulic-actuator", "actuator.csv")


def _run(argv: list[str]) -> int:
    parser = ArgParser(prog="clutch-sim")
    sub = parser.add_subparsers(dest="command", parser_class=ArgParser)
    byom_cli.register(sub)
    args = parser.parse_args(["diagnose-model", *argv])
    return args.func(args)


def test_cli_diagnoses_the_actuator_and_writes_the_report(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = _run([MODEL, DATA, "--input", "u", "--output", "p", "--fit", "1:512", "--validate", "513:1024",
               "--effects", "asymmetric_gain,line_dynamics,dead_time", "--json", str(out), "--quiet",
               "--plot", str(tmp_path / "r.png")])
    assert rc == 0
    assert (tmp_path / "r.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    rep = json.loads(out.read_text())
    assert {e["effect"] for e in rep["effects"]} == {"asymmetric_gain", "line_dynamics"}
    assert rep["verdict"] == "explained" and rep["effect_ids"] == [e["effect"] for e in rep["effects"]]
    assert rep["rmse_after"] < rep["rmse_before"]
    assert "missing physics: asymmetric_gain, line_dynamics" in capsys.readouterr().out


def test_cli_bad_csv_names_file_line_and_field(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("u,p\n0.1,0.2\n0.3,oops\n")
    with pytest.raises(CodecError, match=r"bad.csv: line 3: field 'p': not a number: 'oops'"):
        _run([MODEL, str(bad), "--input", "u", "--output", "p"])
    short = tmp_path / "short.csv"
    short.write_text("u,p\n0.1,0.2\n0.3\n")
    with pytest.raises(CodecError, match="line 3: 1 fields, expected 2"):
        _run([MODEL, str(short), "--input", "u", "--output", "p"])


def test_cli_bad_model_and_ranges(tmp_path):
    notmodel = tmp_path / "m.py"
    notmodel.write_text("X = 1\n")
    with pytest.raises(ConfigError, match="must define MODEL"):
        _run([str(notmodel), DATA, "--input", "u", "--output", "p"])
    with pytest.raises(ConfigError, match="outside 1..1024"):
        _run([MODEL, DATA, "--input", "u", "--output", "p", "--fit", "1:2000"])
    with pytest.raises(ConfigError, match="overlap"):
        _run([MODEL, DATA, "--input", "u", "--output", "p", "--fit", "1:600", "--validate", "500:1024"])


@pytest.mark.skipif("byom" not in SUBCOMMANDS, reason="lead has not added 'byom' to cli SUBCOMMANDS yet")
def test_cli_error_is_one_line_and_exit_2(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("u,p\n0.1,0.2\n0.3,oops\n")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", AMENT_PREFIX_PATH=sys.prefix)
    r = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "diagnose-model", MODEL, str(bad), "--input", "u",
                        "--output", "p"], capture_output=True, text=True, cwd=REPO, env=env, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().count("\n") == 0 and "line 3" in r.stderr and "Traceback" not in r.stderr


def test_cli_takes_rig_specific_effects_from_model_file(tmp_path):
    model_py = tmp_path / "rig_model.py"
    model_py.write_text(
        "import sys\n"
        f"sys.path.insert(0, {os.path.join(REPO, 'examples')!r})\n"
        "from actuator import base_model\n"
        "from clutch_sim_ros.byom import Effect, Param\n"
        "MODEL = base_model()\n"
        "EFFECTS = [Effect('valve_lap_gain', 'direction gain (rig)', 'input',\n"
        "                  lambda x, t, v: x * (1 + v['r'] * (x > 0)), [Param('r', 0.0, 0.0, 3.0, '-')])]\n")
    out = tmp_path / "r.json"
    assert _run([str(model_py), DATA, "--input", "u", "--output", "p", "--fit", "1:512", "--validate", "513:1024",
                 "--effects", "dead_time", "--max-effects", "1", "--json", str(out), "--quiet"]) == 0
    rep = json.loads(out.read_text())
    assert {r["effect"] for r in rep["ranking"]} == {"dead_time", "valve_lap_gain"}
    assert rep["effect"] == "valve_lap_gain"  # the rig's own direction-dependent gain (cf. asymmetric_gain)
    assert rep["fitted_params"]["valve_lap_gain"]["r"]["value"] > 0.5
