"""The physics core is ROS-free: importing it (and using it) never loads rclpy."""
from __future__ import annotations

import subprocess
import sys

CODE = """
import sys
import clutch_sim_ros.core
from clutch_sim_ros.core import integrator, plant, params, reference, batch, protocol, registry
from clutch_sim_ros.plants.valve_clutch import kernel, profiles, linearize
from clutch_sim_ros.core.params import load_config
p = plant.Plant(load_config())
p.stepper(0.0, 1e6).step(0.1, 1e6, 1e-3)
bad = sorted(m for m in sys.modules if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py', 'rcl_interfaces'))
print('ROSMODS=' + ','.join(bad))
"""


def test_core_never_imports_rclpy():
    proc = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    line = [ln for ln in proc.stdout.splitlines() if ln.startswith("ROSMODS=")]
    assert line == ["ROSMODS="], proc.stdout
