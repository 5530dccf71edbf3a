"""Config loading: every malformed YAML is a ConfigError that names the file and the offending key."""
from __future__ import annotations

import re

import pytest
import yaml

from clutch_sim_ros.core.params import default_config_path, load_config
from clutch_sim_ros.plants.valve_clutch import PARAM_NAMES
from clutch_sim_ros.errors import ConfigError


@pytest.fixture
def raw() -> dict:
    with open(default_config_path(), encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def _write(tmp_path, data) -> str:
    path = tmp_path / "model.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return str(path)


def test_bundled_config_loads_every_parameter():
    cfg = load_config()
    assert set(PARAM_NAMES) == set(cfg.params)
    assert cfg.params.A_C > cfg.params.A_D
    assert set(cfg.uncertain) == {"k_a", "F_0", "C_d", "c_v", "V_dead", "k_pack"}
    for name, rng in cfg.uncertain.items():
        assert rng.min < getattr(cfg.params, name) < rng.max


def test_unknown_parameter_key_is_named(tmp_path, raw):
    raw["parameters"]["k_spring_typo"] = 1.0
    path = _write(tmp_path, raw)
    with pytest.raises(ConfigError, match=r"unknown key 'parameters\.k_spring_typo'") as exc:
        load_config(path)
    assert path in str(exc.value)


def test_unknown_top_level_key_is_named(tmp_path, raw):
    raw["solvr"] = {}
    with pytest.raises(ConfigError, match=r"unknown key 'solvr'"):
        load_config(_write(tmp_path, raw))


def test_missing_parameter_is_named(tmp_path, raw):
    del raw["parameters"]["beta"]
    with pytest.raises(ConfigError, match=r"missing key 'parameters\.beta'"):
        load_config(_write(tmp_path, raw))


def test_non_number_is_named(tmp_path, raw):
    raw["parameters"]["M_v"] = "heavy"
    with pytest.raises(ConfigError, match=r"parameters\.M_v: expected a number, got 'heavy'"):
        load_config(_write(tmp_path, raw))


def test_non_positive_parameter_is_named(tmp_path, raw):
    raw["parameters"]["V0"] = -1.0
    with pytest.raises(ConfigError, match=r"parameters\.V0: must be > 0"):
        load_config(_write(tmp_path, raw))


def test_uncertain_value_out_of_range_is_named(tmp_path, raw):
    raw["parameters"]["k_a"] = 3.0e-3  # range 2.508e-3 .. 2.772e-3
    with pytest.raises(ConfigError, match=r"parameters\.k_a = 0\.003 lies outside uncertain range"):
        load_config(_write(tmp_path, raw))


def test_uncertain_range_missing_bound_is_named(tmp_path, raw):
    del raw["uncertain"]["C_d"]["max"]
    with pytest.raises(ConfigError, match=r"missing key 'uncertain\.C_d\.max'"):
        load_config(_write(tmp_path, raw))


def test_uncertain_unknown_parameter_is_named(tmp_path, raw):
    raw["uncertain"]["not_a_param"] = {"min": 0.0, "max": 1.0}
    with pytest.raises(ConfigError, match=r"uncertain\.not_a_param"):
        load_config(_write(tmp_path, raw))


def test_bad_solver_setting_is_named(tmp_path, raw):
    raw["solver"]["substeps"] = 0
    with pytest.raises(ConfigError, match=r"solver\.substeps"):
        load_config(_write(tmp_path, raw))


def test_invalid_yaml_names_line(tmp_path):
    path = tmp_path / "broken.yaml"
    path.write_text("parameters:\n  rho: [850\n  beta: 1\n")
    with pytest.raises(ConfigError) as exc:
        load_config(str(path))
    assert re.search(r"broken\.yaml:\d+:\d+: not valid YAML", str(exc.value))


def test_missing_file():
    with pytest.raises(ConfigError, match="no such config file"):
        load_config("/nonexistent/model.yaml")


def test_cli_reports_config_error_in_one_line(tmp_path, raw):
    import subprocess
    import sys

    raw["parameters"]["bogus"] = 2.0
    path = _write(tmp_path, raw)
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "linearize", "--config", path, "--current", "0.63"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "parameters.bogus" in proc.stderr and "Traceback" not in proc.stderr
