"""The launch file and the parameter file: compile, reference real executables, keys every node declares."""
from __future__ import annotations

import ast
import os
import py_compile
import re

import pytest
import rclpy
import yaml
from rclpy.parameter import Parameter

from clutch_sim_ros.errors import ConfigError

from ._nodes_support import REPO

LAUNCH = os.path.join(REPO, "launch", "clutch_hil.launch.py")
PARAMS = os.path.join(REPO, "config", "hil.yaml")


def _entry_points() -> set[str]:
    with open(os.path.join(REPO, "setup.py")) as fh:
        return set(re.findall(r'"(\w+) = clutch_sim_ros\.nodes\.\w+:main"', fh.read()))


def test_launch_file_compiles_and_uses_installed_executables(tmp_path):
    py_compile.compile(LAUNCH, cfile=str(tmp_path / "launch.pyc"), doraise=True)
    tree = ast.parse(open(LAUNCH).read())
    execs, names = [], []
    for call in ast.walk(tree):
        if isinstance(call, ast.Call) and getattr(call.func, "id", None) == "Node":
            kw = {k.arg: k.value for k in call.keywords}
            assert ast.literal_eval(kw["package"]) == "clutch_sim_ros"
            execs.append(ast.literal_eval(kw["executable"]))
            names.append(ast.literal_eval(kw["name"]))
    assert sorted(execs) == ["bench_replay", "tcu_controller", "valve_plant"]
    assert set(execs) <= _entry_points()
    assert names == execs  # node names match the params-file sections
    assert any(isinstance(f, ast.FunctionDef) and f.name == "generate_launch_description" for f in tree.body)


@pytest.fixture
def ros_context(ros_domain):
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    yield ctx
    rclpy.shutdown(context=ctx)


def test_params_file_keys_are_declared_by_each_node(ros_context, tmp_path):
    from clutch_sim_ros.nodes.controller_node import TcuControllerNode
    from clutch_sim_ros.nodes.plant_node import ValvePlantNode
    from clutch_sim_ros.nodes.replay_node import BenchReplayNode
    from clutch_sim_ros.io.benchlog import write_csv

    doc = yaml.safe_load(open(PARAMS))
    assert set(doc) == {"/**", "valve_plant", "tcu_controller", "bench_replay"}
    log = tmp_path / "log.csv"
    write_csv(str(log), {"time_s": [0.0, 0.001], "current_cmd_A": [0.0, 0.1]})
    for cls, name in ((ValvePlantNode, "valve_plant"), (TcuControllerNode, "tcu_controller"),
                      (BenchReplayNode, "bench_replay")):
        values = dict(doc[name]["ros__parameters"], **doc["/**"]["ros__parameters"])
        if name == "bench_replay":
            values["log_path"] = str(log)
        node = cls(context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
        for k, v in values.items():
            assert node.get_parameter(k).value == v, f"{name}.{k}"
        node.destroy_node()
    with pytest.raises(ConfigError, match="no_such_key"):
        ValvePlantNode(context=ros_context, parameter_overrides=[Parameter("no_such_key", value=1.0)])
