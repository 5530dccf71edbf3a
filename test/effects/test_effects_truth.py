"""The truth generator ("a rig"): isolation from the diagnosis code, bench-log format, none = nominal within
noise, every concealed effect visible, determinism."""
from __future__ import annotations

import ast
import filecmp
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.errors import ConfigError
from clutch_sim_ros.io.benchlog import read_log
from clutch_sim_ros.truth import EFFECT_IDS, SENSOR_FULL_SCALE_PA, generate_case, generate_suite

FORBIDDEN = ("clutch_sim_ros.core.effects", "clutch_sim_ros.analysis")
TRUTH_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                         "clutch_sim_ros", "truth")


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """One case per concealed effect (the 630 mA step at 10 bar only, to stay quick) plus a full
    four-log no-effect case (seed 7)."""
    root = tmp_path_factory.mktemp("truth")
    out = {"none": generate_case("none", 7, str(root / "none"))}
    for eff in EFFECT_IDS:
        out[eff] = generate_case(eff, 7, str(root / eff), tests=[0])
    return out


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x))))


def _residuals(info):
    """Per log: measured minus the nominal plant with the case's (drawn) base parameters."""
    plant = Plant(load_config().with_params(**info.truth["base_params"]))
    out = []
    for path in info.logs:
        log = read_log(path)
        sim = plant.simulate(Inputs.make(log.t, log.current_cmd, log.supply_setpoint(1e6))).p_clutch
        out.append(log.p_clutch - sim)
    return out


def test_truth_never_imports_the_candidates_or_the_diagnosis(tmp_path):
    code = ("import sys, json\n"
            "import clutch_sim_ros.truth as tr\n"
            f"tr.generate_case('sensor_lag', 3, {str(tmp_path)!r}, tests=[0])\n"
            f"print(json.dumps([m for m in sys.modules if m.startswith({FORBIDDEN!r})]))\n")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300,
                         cwd=os.path.dirname(os.path.dirname(TRUTH_DIR)))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout.strip().splitlines()[-1]) == []


def test_truth_source_has_no_forbidden_imports():
    for name in os.listdir(TRUTH_DIR):
        if not name.endswith(".py"):
            continue
        tree = ast.parse(open(os.path.join(TRUTH_DIR, name), encoding="utf-8").read())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                # resolve relative imports against the package (level 1: truth, level 2: clutch_sim_ros)
                prefix = {0: "", 1: "clutch_sim_ros.truth.", 2: "clutch_sim_ros."}[node.level]
                base = (prefix + (node.module or "")).rstrip(".")
                mods = [base] + [f"{base}.{a.name}" for a in node.names]
            else:
                continue
            for m in mods:
                assert not m.startswith(FORBIDDEN), f"{name}:{node.lineno} imports {m}"


def test_logs_parse_and_look_like_a_bench(cases):
    lsb = SENSOR_FULL_SCALE_PA / 4095
    for eff, info in cases.items():
        assert len(info.logs) == (4 if eff == "none" else 1)
        for path in info.logs:
            log = read_log(path)
            assert set(log.columns) == {"time_s", "current_cmd_A", "p_supply_Pa", "p_clutch_Pa"}
            assert np.allclose(np.diff(log.t), 1e-3)
            assert 2.0 <= log.t[-1] <= 3.0
            assert np.allclose(log.current_cmd * 1000, np.round(log.current_cmd * 1000))
            q = log.p_clutch / lsb
            assert np.allclose(q, np.round(q), atol=1e-3)          # 12-bit steps on 0-25 bar
            assert log.p_clutch.min() >= 0 and log.p_clutch.max() <= SENSOR_FULL_SCALE_PA
            assert log.metadata["sample_rate_Hz"] == "1000"
            assert float(log.metadata["p_supply_setpoint_bar"]) in (8.0, 10.0, 12.0)
            text = open(path, encoding="utf-8").read().lower()
            header = "".join(line for line in text.splitlines(True) if line.startswith("#"))
            assert "case" not in log.metadata                      # no case tag to tell cases apart
            for word in EFFECT_IDS + ("none", "effect", "truth"):
                assert word not in header, f"{path}: metadata reveals '{word}'"
        truth = json.load(open(info.truth_path, encoding="utf-8"))
        assert truth["effect"] == eff
        assert os.path.dirname(info.truth_path) == os.path.dirname(info.logs[0])
        assert 0.01e5 <= truth["noise_rms_Pa"] <= 0.03e5
        rngs = load_config().uncertain
        for name, val in truth["base_params"].items():
            assert rngs[name].min <= val <= rngs[name].max
        assert truth["base_outside_ranges"] == []


def test_no_effect_case_is_close_to_but_not_exactly_the_nominal_plant(cases):
    """The rig has its own equations (truth/physics.py): with the drawn base parameters the model follows it
    within the noise except at the fast edges, where the rig's own knees put the fill end and the plate
    contact a sample or two apart."""
    info = cases["none"]
    noise = info.truth["noise_rms_Pa"]
    res = _residuals(info)
    for r in res:
        assert np.median(np.abs(r)) < 0.9 * noise + 200.0     # Gaussian: 0.67 sigma; quantisation ~176 Pa
        assert abs(np.mean(r)) < 1.0 * noise                   # mostly the edges a sample apart
    assert max(float(np.max(np.abs(r))) for r in res) > 10 * noise   # not the model itself


@pytest.mark.parametrize("eff", EFFECT_IDS)
def test_each_concealed_effect_deviates_measurably(cases, eff):
    info = cases[eff]
    noise = info.truth["noise_rms_Pa"]
    worst = max(_rms(r) for r in _residuals(info))
    assert worst > 2.5 * noise, f"{eff}: residual {worst:.0f} Pa vs noise {noise:.0f} Pa"


def test_generation_is_deterministic(cases, tmp_path):
    again = generate_case("dead_time", 7, str(tmp_path / "again"), tests=[0])
    for a, b in zip(cases["dead_time"].logs, again.logs):
        assert filecmp.cmp(a, b, shallow=False)
    assert filecmp.cmp(cases["dead_time"].truth_path, again.truth_path, shallow=False)
    other = generate_case("dead_time", 8, str(tmp_path / "other"), tests=[0])
    assert not filecmp.cmp(cases["dead_time"].logs[0], other.logs[0], shallow=False)


def test_suite_layout_hides_the_effect(tmp_path):
    infos = generate_suite(1, 11, str(tmp_path), n_none=1, effects=["leakage"], tests=[0], n_pair=0, n_ooc=0)
    assert sorted(i.effect for i in infos) == ["leakage", "none"]
    index = json.load(open(tmp_path / "suite.json", encoding="utf-8"))
    assert index["cases"] == ["case_000", "case_001"]
    assert "leakage" not in json.dumps(index)
    for i in infos:
        assert os.path.basename(i.case_dir).startswith("case_")


def test_unknown_truth_effect_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="valve_wobble"):
        generate_case("valve_wobble", 1, str(tmp_path))


def test_suite_has_the_four_kinds_and_wide_bases_only_where_effect_free(tmp_path):
    infos = generate_suite(1, 12, str(tmp_path), n_none=2, effects=["leakage"], tests=[0], n_pair=1, n_ooc=1)
    kinds = sorted(i.truth["kind"] for i in infos)
    assert kinds == ["effect-free", "effect-free", "out-of-catalogue", "pair", "single"]
    pair = next(i for i in infos if i.truth["kind"] == "pair")
    assert len(pair.truth["effects"]) == 2 and "+" in pair.effect and set(pair.truth["params"]) == set(pair.truth["effects"])
    wide = [i for i in infos if i.truth["base_outside_ranges"]]
    assert len(wide) == 1 and wide[0].effect == "none"      # every other effect-free case, and only those
    for i in infos:
        header = "".join(ln for ln in open(i.logs[0], encoding="utf-8") if ln.startswith("#")).lower()
        assert "case:" not in header and i.truth["case"] not in header


def test_wide_base_singles_carry_an_effect_on_a_base_beyond_its_ranges_and_leave_the_rest_of_the_suite_alone(tmp_path):
    plain = generate_suite(1, 13, str(tmp_path / "plain"), n_none=1, effects=["leakage", "dead_time"], tests=[0],
                           n_pair=0, n_ooc=0)
    wide = generate_suite(1, 13, str(tmp_path / "wide"), n_none=1, effects=["leakage", "dead_time"], tests=[0],
                          n_pair=0, n_ooc=0, n_wide=2)
    extra = [i for i in wide if i.truth["kind"] == "single-wide-base"]
    assert sorted(i.effect for i in extra) == ["dead_time", "leakage"]      # the effects in turn
    assert all(i.truth["base_outside_ranges"] for i in extra)
    same = {i.effect: i for i in wide if i.truth["kind"] != "single-wide-base"}
    for i in plain:                         # the other cases are the cases a suite without them draws
        assert filecmp.cmp(i.logs[0], same[i.effect].logs[0], shallow=False)
    single = same["leakage"].truth["params"]
    assert next(i for i in extra if i.effect == "leakage").truth["params"] != single   # a draw of its own
